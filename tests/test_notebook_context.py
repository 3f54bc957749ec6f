"""The notebook run context: output layout, ids, environment overrides."""

import json

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import pandas as pd
import pytest

from stgmm_lib.notebook import run_mode_text, setup_notebook


@pytest.fixture
def ctx(tmp_path, monkeypatch):
    monkeypatch.delenv("STGMM_OUT_DIR", raising=False)
    monkeypatch.delenv("STGMM_QUICK", raising=False)
    return setup_notebook("99_example", out_dir=tmp_path / "out", quick=False, seed=3)


def test_save_table_writes_csv_markdown_and_metadata(ctx):
    table = pd.DataFrame({"F": [1.5, 2.25]}, index=pd.MultiIndex.from_tuples([("Dynamic_AS", "A1"), ("Static_AS", "A1")]))
    path = ctx.save_table(table, "table_b5_1", caption="Descriptives", data_source="thesis")
    back = pd.read_csv(path, index_col=0)
    assert list(back.index) == ["Dynamic_AS | A1", "Static_AS | A1"]
    assert back["F"].tolist() == [1.5, 2.25]
    assert "Descriptives" in (ctx.tables_dir / "table_b5_1.md").read_text()
    meta = json.loads((ctx.tables_dir / "table_b5_1.json").read_text())
    assert meta["data_source"] == "thesis" and meta["notebook"] == "99_example" and meta["seed"] == 3


def test_bad_ids_and_sources_are_refused(ctx):
    with pytest.raises(ValueError, match="output id"):
        ctx.save_table(pd.DataFrame({"a": [1]}), "Table B5.1")
    with pytest.raises(ValueError, match="data_source"):
        ctx.save_table(pd.DataFrame({"a": [1]}), "table_x", data_source="made up")


def test_save_figure_and_note(ctx):
    fig, ax = plt.subplots()
    ax.plot([0, 1], [0, 1])
    path = ctx.save_figure(fig, "figure_19", caption="Profile plot")
    plt.close(fig)
    assert path.exists() and path.stat().st_size > 1000
    ctx.note("## Finding\nstroke above control")
    assert "stroke above control" in (ctx.notes_dir / "99_example.md").read_text()


def test_environment_overrides(tmp_path, monkeypatch):
    monkeypatch.setenv("STGMM_OUT_DIR", str(tmp_path / "scratch"))
    monkeypatch.setenv("STGMM_QUICK", "1")
    ctx = setup_notebook("99_example", out_dir="ignored", quick=False)
    assert ctx.quick is True
    assert ctx.out_dir == (tmp_path / "scratch").resolve()


def test_missing_data_dir_is_an_error(tmp_path, monkeypatch):
    monkeypatch.delenv("STGMM_OUT_DIR", raising=False)
    with pytest.raises(ValueError, match="not a folder"):
        setup_notebook("99_example", out_dir=tmp_path, data_dir=tmp_path / "nope")


def test_run_mode_text_names_the_mode_and_what_set_it():
    forced = run_mode_text(quick=True, requested=False, forced=True)
    assert "quick-mode run" in forced and "`STGMM_QUICK=1` overrides the parameter cell's `quick = False`" in forced
    assert "(`quick = True`)" in run_mode_text(quick=True, requested=True, forced=False)
    assert "full run** (`quick = False`)" in run_mode_text(quick=False, requested=False, forced=False)


def test_a_full_disk_or_a_read_only_folder_is_reported_with_the_file(ctx, monkeypatch):
    import errno

    def full(self, *args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device")  # what write() raises: no file name

    monkeypatch.setattr(pd.DataFrame, "to_csv", full)
    with pytest.raises(OSError, match=rf"{ctx.tables_dir / 'table_x.csv'}: cannot write \(No space left on device\)"):
        ctx.save_table(pd.DataFrame({"a": [1]}), "table_x", data_source="thesis")
    monkeypatch.setattr(type(ctx.notes_dir), "open", lambda *a, **k: (_ for _ in ()).throw(
        PermissionError(errno.EROFS, "Read-only file system")))
    with pytest.raises(PermissionError, match=rf"{ctx.notes_dir / '99_example.md'}: cannot write \(Read-only file "
                                              r"system\)"):
        ctx.note("a paragraph")
