"""Sliders with a static fallback: one plain figure in batch runs, ipywidgets sliders in a live kernel."""

import nbformat
import pytest
from nbclient import NotebookClient

from stgmm_lib.interactive import explore, slider


def test_outside_a_live_kernel_the_figure_is_drawn_once_with_the_defaults():
    calls = []
    assert explore(lambda k, cut, mode: calls.append((k, cut, mode)), k=(1, 12, 1, 6), cut=(1.0, 12.0, 0.5, 6.0),
                   mode=["total", "calinon"]) is None
    assert calls == [(6, 6.0, "total")]
    with pytest.raises(ValueError, match=r"\(min, max, step, value\)"):
        explore(print, k=(1, 12))
    with pytest.raises(ValueError, match="non-empty list of choices"):
        explore(print, k=[])


def test_slider_kinds():
    assert type(slider("k", (1, 12, 1, 6))).__name__ == "IntSlider"
    cut = slider("cut", (1.0, 12.0, 0.5, 6.0))
    assert type(cut).__name__ == "FloatSlider" and cut.value == 6.0 and cut.continuous_update is False
    assert slider("mode", ["a", "b"]).value == "a"


@pytest.mark.parametrize("plain", ["1", None], ids=["batch run", "live kernel"])
def test_in_a_kernel(plain, monkeypatch, tmp_path):
    if plain is None:
        monkeypatch.delenv("STGMM_PLAIN_PROGRESS", raising=False)
    else:
        monkeypatch.setenv("STGMM_PLAIN_PROGRESS", plain)
    nb = nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell(
        "from stgmm_lib.interactive import explore\n"
        "explore(lambda k: print('drawn with', k), k=(1, 12, 1, 6))")])
    NotebookClient(nb, timeout=120, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}}).execute()
    kinds = [set(o.get("data", {})) | {o.output_type} for o in nb.cells[0].outputs]
    widgets = sum("application/vnd.jupyter.widget-view+json" in k for k in kinds)
    assert widgets == (0 if plain else 1), kinds  # shown once, not again as the cell's value
    if plain:
        assert nb.cells[0].outputs[0].text == "drawn with 6\n"
