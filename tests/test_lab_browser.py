"""The handout in JupyterLab, in headless Chromium: ``dev.py lab HANDOUT`` serves it, Run All goes through the
blank handout of 01 to its last cell in quick mode, and a slider of ``explore`` redraws its figure.

Skipped where Chromium and its driver are not installed (``INSTALL_HINT``).
"""

import importlib.util
import os
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import pytest

from headless_chromium import INSTALL_HINT, chromium, find_chromium
from stgmm_lib.exercises import write_student_version

ROOT = Path(__file__).resolve().parent.parent
NOTEBOOK = ROOT / "notebooks" / "01_gmm_gmr_kld.ipynb"
TOKEN = "stgmm-test-token"

pytestmark = pytest.mark.skipif(find_chromium() is None, reason=INSTALL_HINT)

_CURRENT = "const w = window.jupyterapp && window.jupyterapp.shell.currentWidget;"
_STATE = _CURRENT + """
if (!w || !w.sessionContext || !w.content || !w.content.widgets) return null;
const kernel = w.sessionContext.session && w.sessionContext.session.kernel;
const code = w.content.widgets.filter(c => c.model.type === 'code');
return {status: kernel ? kernel.status : null, cells: code.length,
        run: code.filter(c => c.model.executionCount !== null).length,
        errors: code.flatMap(c => c.model.outputs.toJSON()).filter(o => o.output_type === 'error')
                    .map(o => o.ename + ': ' + o.evalue)};
"""


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _dev():
    spec = importlib.util.spec_from_file_location("dev_script", ROOT / "dev.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture()
def lab(tmp_path):
    """JupyterLab on a fresh handout of 01, as ``dev.py lab HANDOUT`` starts it, in quick mode."""
    (handout,) = write_student_version([NOTEBOOK], tmp_path / "handout")
    port = _free_port()
    options = ["--no-browser", f"--port={port}", "--ServerApp.ip=127.0.0.1", f"--ServerApp.token={TOKEN}",
               "--LabApp.expose_app_in_browser=True", f"--LabApp.workspaces_dir={tmp_path / 'workspaces'}"]
    if hasattr(os, "geteuid") and os.geteuid() == 0:
        options.append("--allow-root")
    command = _dev().lab_command([str(handout.parent), *options])
    assert command[1:3] == ["lab", str(handout.parent)]
    env = dict(os.environ, STGMM_QUICK="1", STGMM_OUT_DIR=str(tmp_path / "out"), PYTHONPATH=str(ROOT),
               JUPYTER_CONFIG_DIR=str(tmp_path / "config"), OMP_NUM_THREADS="1")
    env.pop("STGMM_PLAIN_PROGRESS", None)  # a person runs this one: sliders, not the static figure
    env.pop("MPLBACKEND", None)  # the kernel's own inline backend, not the tests' Agg
    server = subprocess.Popen([sys.executable, "-m", "jupyter", *command[1:]], env=env, cwd=tmp_path,
                              stdout=subprocess.DEVNULL, stderr=open(tmp_path / "lab.log", "w"))
    url = f"http://127.0.0.1:{port}"
    try:
        for _ in range(120):
            try:
                urllib.request.urlopen(f"{url}/api/status?token={TOKEN}", timeout=2)
                break
            except OSError:
                time.sleep(0.5)
        else:
            pytest.fail(f"JupyterLab did not start: {(tmp_path / 'lab.log').read_text()[-2000:]}")
        yield f"{url}/lab/tree/{handout.name}?token={TOKEN}"
    finally:
        server.terminate()
        server.wait(timeout=30)


def _wait(driver, script, until, timeout, what):
    end = time.monotonic() + timeout
    value = None
    while time.monotonic() < end:
        value = driver.execute_script(script)
        if until(value):
            return value
        time.sleep(1)
    pytest.fail(f"{what}: gave up after {timeout} s, last state {value}")


def test_run_all_goes_through_the_blank_handout_and_a_slider_redraws(lab):
    from selenium.webdriver.common.by import By
    from selenium.webdriver.common.keys import Keys

    with chromium(window=(1400, 1000)) as driver:
        driver.get(lab)
        _wait(driver, _STATE, lambda s: s and s["status"] == "idle" and s["cells"] > 20, 120, "opening the handout")
        driver.execute_script(_CURRENT + "window.jupyterapp.commands.execute('notebook:run-all-cells');")
        state = _wait(driver, _STATE, lambda s: s and s["status"] == "idle" and s["run"] == s["cells"], 600,
                      "Run All")
        assert not state["errors"], state["errors"]
        streams = driver.execute_script(_CURRENT + "return w.content.widgets.filter(c => c.model.type === 'code')"
                                        ".flatMap(c => c.model.outputs.toJSON()).filter(o => o.output_type === 'stream')"
                                        ".map(o => o.text).join('');")
        assert streams.count("is not solved yet") == 2, "both graders say the exercise is unsolved"

        # JupyterLab renders only the cells in view: bring the cell of the sliders into view, then use its node
        cell = _CURRENT + ("const i = w.content.widgets.findIndex(c => c.model.sharedModel.getSource()"
                           ".includes('explore(draw_gmr')); const node = w.content.widgets[i].node;")
        driver.execute_script(_CURRENT + "const i = w.content.widgets.findIndex(c => c.model.sharedModel.getSource()"
                              ".includes('explore(draw_gmr')); w.content.activeCellIndex = i;"
                              "w.content.scrollToCell(w.content.widgets[i]);")
        images = cell + "return [...node.querySelectorAll('img')].map(i => i.src);"
        before = _wait(driver, images, bool, 60, "the figure under the sliders")
        handles = driver.find_elements(By.CSS_SELECTOR, ".widget-slider .noUi-handle")
        assert len(handles) == 2, "the K and query-time sliders of 01 render as widgets, once"
        readout = cell + "return node.querySelector('.widget-slider .widget-readout').innerText;"
        label = driver.execute_script(readout)
        handles[0].click()
        handles[0].send_keys(Keys.ARROW_RIGHT)
        after = _wait(driver, images, lambda srcs: srcs and srcs != before, 120, "redrawing after the slider moved")
        assert after != before
        assert driver.execute_script(readout) == str(int(label) + 1)
        assert f"K = {int(label) + 1}:" in driver.execute_script(cell + "return node.innerText;")
