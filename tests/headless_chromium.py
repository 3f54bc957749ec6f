"""Headless Chromium for the book's checks and screenshots (Debian's ``chromium`` and ``chromium-driver``).

The browser starts with a fresh profile, no background traffic and a proxy that leads nowhere, so a page that
tried to load anything from the network would show it: only files of the book itself can load.
"""

from __future__ import annotations

import contextlib
import shutil
import tempfile

INSTALL_HINT = ("headless Chromium is not installed: run 'apt-get install -y chromium chromium-driver' "
                "(see environment_docs/running.md)")

FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
         "--disable-component-update", "--disable-sync", "--no-first-run", "--proxy-server=127.0.0.1:9")


def find_chromium() -> tuple[str, str] | None:
    """Paths of the browser and its driver, or None when either is missing."""
    browser = shutil.which("chromium") or shutil.which("chromium-browser")
    driver = shutil.which("chromedriver")
    return (browser, driver) if browser and driver else None


@contextlib.contextmanager
def chromium(window: tuple[int, int] = (1280, 900)):
    """A selenium driver of headless Chromium with a fresh profile; closed on exit."""
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    found = find_chromium()
    if found is None:
        raise RuntimeError(INSTALL_HINT)
    browser, driver_path = found
    with tempfile.TemporaryDirectory(prefix="stgmm_chromium_") as profile:
        options = webdriver.ChromeOptions()
        options.binary_location = browser
        for flag in FLAGS:
            options.add_argument(flag)
        options.add_argument(f"--window-size={window[0]},{window[1]}")
        options.add_argument(f"--user-data-dir={profile}")
        driver = webdriver.Chrome(service=Service(driver_path), options=options)
        try:
            driver.set_script_timeout(60)
            yield driver
        finally:
            driver.quit()


def wait_for_mathjax(driver) -> str:
    """Wait until MathJax has typeset the page; returns ``"ok"`` or the error MathJax reported."""
    return driver.execute_async_script(
        "const done = arguments[arguments.length - 1];"
        "if (!window.MathJax || !MathJax.startup) { done('MathJax did not load'); return; }"
        "MathJax.startup.promise.then(() => done('ok'), e => done(String(e)));"
    )
