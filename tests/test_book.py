"""The HTML book: which executed notebooks it shows, the mode on every page, offline pages checked in Chromium.

The site is built once from notebook 01 run in quick mode by papermill (the path ``dev.py book`` takes where no
full reproduction exists) and notebook 07's stored quick-mode outputs.
"""

import re
from pathlib import Path

import nbformat
import pytest

from headless_chromium import INSTALL_HINT, chromium, find_chromium, wait_for_mathjax
from stgmm_lib.book import (
    MARKER,
    build_book,
    check_book_folder,
    choose_sources,
    recorded_quick,
    stored_sources,
)
from stgmm_lib.cli import run_notebook, run_quick

NOTEBOOKS = Path(__file__).resolve().parent.parent / "notebooks"
PAGES = ("01_gmm_gmr_kld", "07_rl_adaptation")


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    scratch = tmp_path_factory.mktemp("book")
    ran, failures = run_quick([NOTEBOOKS / "01_gmm_gmr_kld.ipynb"], scratch / "runs")
    assert not failures, failures
    sources = [*ran, *stored_sources([NOTEBOOKS / "07_rl_adaptation.ipynb"])]
    return build_book(sources, scratch / "html").parent


def _html(site, name):
    return (site / f"{name}.html").read_text()


def test_every_page_says_its_outputs_are_quick_mode(site):
    for name in PAGES:
        assert "Quick-mode results." in _html(site, name), name
    assert "run for this book by papermill" in _html(site, PAGES[0])
    assert "outputs stored in <code" in _html(site, PAGES[1])
    assert "2 of 2 pages show <strong>quick-mode results</strong>" in _html(site, "index")
    assert (site / MARKER).exists()


def test_pages_load_nothing_from_the_network(site):
    for name in ("index", *PAGES):
        html = _html(site, name)
        external = re.findall(r'<(?:script|link|img)[^>]*(?:src|href)="(?:https?:)?//[^"]*"', html)
        assert not external, f"{name}: {external}"
        if 'class="math' in html:
            assert 'src="_static/mathjax/tex-chtml.js"' in html, f"{name}: MathJax is not served by the book"
    assert (site / "_static" / "mathjax" / "tex-chtml.js").stat().st_size > 100_000
    assert list((site / "_static" / "mathjax" / "output" / "chtml" / "fonts" / "woff-v2").glob("*.woff"))


def test_solutions_are_folded_and_figures_inline(site):
    html = _html(site, PAGES[0])
    assert html.count("Show solution") == 2 and "component_conditional" in html
    images = re.findall(r'<img[^>]*src="([^"]+)"', html)
    assert len(images) >= 2 and all((site / src).exists() for src in images)


def test_a_folder_that_is_not_a_book_is_refused(tmp_path):
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "notes.txt").write_text("keep")
    with pytest.raises(ValueError, match="not a book written by the kit"):
        check_book_folder(tmp_path / "mine")
    (tmp_path / "old").mkdir()
    (tmp_path / "old" / MARKER).write_text("")
    check_book_folder(tmp_path / "old")
    check_book_folder(tmp_path / "new")


def _tiny_notebook(path, extra=""):
    nb = nbformat.v4.new_notebook()
    params = nbformat.v4.new_code_cell('out_dir = "../results"\nquick = False\nseed = 0\ndata_dir = None')
    params.metadata["tags"] = ["parameters"]
    setup = ("from stgmm_lib.notebook import setup_notebook\n"
             f"ctx = setup_notebook({path.stem!r}, out_dir=out_dir, quick=quick, seed=seed, data_dir=data_dir){extra}")
    nb.cells = [nbformat.v4.new_markdown_cell(f"# {path.stem}"), params, nbformat.v4.new_code_cell(setup)]
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
    nbformat.write(nb, path)


def test_full_runs_are_used_and_the_rest_is_named(tmp_path, monkeypatch):
    monkeypatch.delenv("STGMM_QUICK", raising=False)
    monkeypatch.delenv("STGMM_OUT_DIR", raising=False)
    books, executed = tmp_path / "nbs", tmp_path / "results" / "executed"
    books.mkdir()
    for name in ("01_full", "02_quick", "03_stale", "04_missing"):
        _tiny_notebook(books / f"{name}.ipynb")
    run_notebook(books / "01_full.ipynb", executed / "01_full.ipynb", {"out_dir": str(tmp_path / "results")})
    run_notebook(books / "02_quick.ipynb", executed / "02_quick.ipynb",
                 {"out_dir": str(tmp_path / "results"), "quick": True})
    nbformat.write(nbformat.read(books / "01_full.ipynb", as_version=4), executed / "03_stale.ipynb")
    _tiny_notebook(books / "03_stale.ipynb", extra="\nprint('changed')")

    full = nbformat.read(executed / "01_full.ipynb", as_version=4)
    assert recorded_quick(full) is False
    assert "come from a full run" in full.cells[-1].outputs[0]["data"]["text/markdown"]
    usable, to_run, reasons = choose_sources(sorted(books.glob("*.ipynb")), executed)
    assert [(s.name, s.quick) for s in usable] == [("01_full", False), ("02_quick", True)]
    assert "`dev.py reproduce`, finished 20" in usable[0].origin
    assert [p.stem for p in to_run] == ["03_stale", "04_missing"]
    assert "older version of the notebook" in reasons[0] and "no executed copy" in reasons[1]


@pytest.fixture(scope="module")
def browser():
    if find_chromium() is None:
        pytest.skip(INSTALL_HINT)
    with chromium() as driver:
        yield driver


@pytest.mark.parametrize("name", PAGES)
def test_page_in_chromium_has_title_typeset_equations_and_loaded_figures(site, browser, name):
    browser.get((site / f"{name}.html").as_uri())
    if browser.execute_script("return document.querySelectorAll('.math').length"):
        assert wait_for_mathjax(browser) == "ok"
    nb = nbformat.read(NOTEBOOKS / f"{name}.ipynb", as_version=4)
    heading = nb.cells[0].source.splitlines()[0].lstrip("# ")
    assert any("$$" in c.source for c in nb.cells if c.cell_type == "markdown"), f"{name} has no display equation"
    assert browser.title.startswith(heading[:40])
    state = browser.execute_script(
        "return {math: document.querySelectorAll('.math').length,"
        " typeset: document.querySelectorAll('mjx-container').length,"
        " errors: document.querySelectorAll('mjx-merror').length,"
        " text: document.querySelector('article').innerText,"
        " images: [...document.querySelectorAll('article img')].map(i => [i.src, i.complete, i.naturalWidth])};")
    assert state["math"] > 0, "the notebook's LaTeX did not become math on the page"
    assert state["typeset"] >= state["math"], f"{state['typeset']} of {state['math']} equations typeset"
    assert state["errors"] == 0
    assert "$$" not in state["text"] and "\\(" not in state["text"] and "\\[" not in state["text"]
    assert state["images"], "no figure on the page"
    broken = [src for src, complete, width in state["images"] if not (complete and width > 0)]
    assert not broken, f"figures that did not load: {broken}"


def test_plain_book_without_results_uses_the_stored_outputs(tmp_path, monkeypatch, capsys):
    import stgmm_lib.book as book_module
    from stgmm_lib.cli import main

    built = {}
    monkeypatch.setattr(book_module, "build_book", lambda sources, out, **kw: built.update(sources=sources, **kw)
                        or Path(out) / "index.html")
    monkeypatch.setattr("stgmm_lib.cli.run_quick", lambda *a, **k: pytest.fail("nothing is run"))
    assert main(["book", "--out", str(tmp_path / "book"), "--results", str(tmp_path / "none"), "--only", "01"]) == 0
    assert "the book shows the quick-mode outputs stored in the notebooks" in capsys.readouterr().out
    assert [s.origin for s in built["sources"]] == ["outputs stored in `notebooks/` by `dev.py notebook`"]
    assert built["learning_path"] == NOTEBOOKS / "README.md"


@pytest.fixture(scope="module")
def student_site(tmp_path_factory):
    from stgmm_lib.cli import main

    out = tmp_path_factory.mktemp("student") / "book"
    assert main(["book", "--student", "--out", str(out), "--only", "01"]) == 0
    return out


def test_student_book_holds_no_solution_and_has_the_glossary(student_site):
    page = _html(student_site, "01_gmm_gmr_kld")
    solution = nbformat.read(NOTEBOOKS / "01_gmm_gmr_kld.ipynb", as_version=4)
    assert "BEGIN SOLUTION" not in page and "Show solution" not in page
    assert "gain = cov[1, 0] / cov[0, 0]" in "".join(c.source for c in solution.cells)
    assert "gain = cov[1, 0] / cov[0, 0]" not in page
    assert "NotImplementedError" in page and "YOUR CODE HERE" in page
    assert "component_conditional matches the library on all 8" not in page, "the autograder output is dropped"
    assert "selected K = " in page, "the other cells keep their stored outputs"
    glossary = _html(student_site, "glossary")
    for term in ("EE, SA, SE", "NC, FC, FCL, FIL", "MAS", "FMA", "KLD", "BIC", "GMR", "MoC", "Static_AS",
                 "Dynamic_AS", "ST-GMM"):
        assert f"<dt" in glossary and term in glossary, term
    assert "Hershey" in _html(student_site, "bibliography")
    index = _html(student_site, "index")
    assert 'href="learning_path.html"' in index and 'href="glossary.html"' in index
    assert "Learning path" in _html(student_site, "learning_path")
