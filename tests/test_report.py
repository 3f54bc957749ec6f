"""The reproduction report's comparison of regenerated tables with published values."""

import pandas as pd

from stgmm_lib.notebook import setup_notebook
from stgmm_lib.thesis.report import compare_table, load_reference, write_report


def _reference(rows):
    return pd.DataFrame(rows, columns=["table_id", "row", "column", "value", "decimals"])


def test_exact_within_and_differs():
    ref = _reference([
        ("t", "a", "F", "12.35", 2),
        ("t", "b", "F", "10.0", 1),
        ("t", "c", "F", "5.0", 1),
        ("t", "d", "F", "1.0", 1),
        ("t", "e", "Sig.", "<.001", 0),
    ])
    regen = pd.DataFrame({"F": [12.3549, 10.9, 9.0, None], "Sig.": ["", "", "", ""]}, index=list("abcd"))
    regen.loc["e"] = [None, "<.001"]
    result = compare_table(regen, ref, table_id="t", data_source="synthetic", tolerance=0.10)
    verdicts = dict(zip(result.cells["row"], result.cells["verdict"], strict=True))
    assert verdicts == {
        "a": "reproduced exactly", "b": "within tolerance", "c": "differs", "d": "differs", "e": "reproduced exactly",
    }
    assert result.verdict == "differs"
    assert "synthetic" in result.reason


def test_rounding_boundary_counts_as_exact():
    ref = _reference([("t", "a", "x", ".125", 3), ("t", "a", "y", "3", 0)])
    regen = pd.DataFrame({"x": [0.1254], "y": [3.4]}, index=["a"])
    assert compare_table(regen, ref, table_id="t").verdict == "reproduced exactly"


def test_missing_cell_is_reported():
    ref = _reference([("t", "a", "x", "1", 0)])
    result = compare_table(pd.DataFrame({"y": [1]}, index=["a"]), ref, table_id="t")
    assert result.verdict == "missing"


def test_shipped_reference_file_is_well_formed():
    ref = load_reference()
    assert list(ref.columns[:5]) == ["table_id", "row", "column", "value", "decimals"]
    assert ref["table_id"].str.match(r"^[a-z][a-z0-9_]*$").all()


def test_write_report(tmp_path, monkeypatch):
    monkeypatch.delenv("STGMM_OUT_DIR", raising=False)
    ctx = setup_notebook("99_example", out_dir=tmp_path, quick=True)
    ctx.save_table(pd.DataFrame({"x": [1.0]}, index=["a"]), "table_t", caption="demo", data_source="thesis")
    ctx.note("a finding")
    ref_path = tmp_path / "ref.csv"
    _reference([("table_t", "a", "x", "1.0", 1)]).to_csv(ref_path, index=False)
    path = write_report(tmp_path, header={"mode": "quick"}, timings=[("99_example", 1.0, "ok")], reference_path=ref_path)
    text = path.read_text()
    assert "**mode**: quick" in text and "| table_t | thesis | reproduced exactly |" in text and "a finding" in text


def test_calibrated_cells_are_apart_from_held_out_ones():
    ref = _reference([
        ("t", "g | FA", "NC mean", "100.0", 1), ("t", "g | FA", "NC SD", "10.0", 1),
        ("t", "g | SE", "NC mean", "10.6", 1), ("t", "g | SE", "NC SD", "10.9", 1),
        ("t", "g | KLD", "NC mean", "14.8", 1),
    ])
    regen = pd.DataFrame({"NC mean": [104.0, 13.0, 90.0], "NC SD": [13.0, 10.9, None]},
                         index=["g | FA", "g | SE", "g | KLD"])
    fitted = [("g | FA", "NC mean"), ("g | FA", "NC SD"), ("g | SE", "NC mean"), ("g | SE", "NC SD")]
    result = compare_table(regen, ref, table_id="t", calibrated=fitted)
    cells = result.cells.set_index(["row", "column"])
    assert (cells.loc[fitted, "verdict"] == "calibrated").all()
    assert cells.loc[("g | FA", "NC mean"), "distance"] == "+4.0 % (within 15 %)"
    assert cells.loc[("g | FA", "NC SD"), "distance"] == "+30.0 % (outside 15 %)"
    assert cells.loc[("g | SE", "NC mean"), "distance"] == "+0.22 SD (within 0.25 SD)"  # mean below its SD
    assert cells.loc[("g | KLD", "NC mean"), "verdict"] == "differs"
    assert result.verdict == "differs"  # the held-out cell decides
    assert result.summary() == "4 calibrated (3 within calibration tolerance); held out: 1 differs"
    only_fitted = compare_table(regen.loc[["g | FA"]], ref[ref["row"] == "g | FA"], table_id="t", calibrated=fitted)
    assert only_fitted.verdict == "calibrated"


def test_report_lists_calibrated_cells_separately(tmp_path, monkeypatch):
    monkeypatch.delenv("STGMM_OUT_DIR", raising=False)
    ctx = setup_notebook("99_example", out_dir=tmp_path, quick=True)
    table = pd.DataFrame({"x": [1.0], "y": [5.0]}, index=["a"])
    ctx.save_table(table, "table_t", caption="demo", data_source="synthetic", calibrated=[("a", "x")])
    ref_path = tmp_path / "ref.csv"
    _reference([("table_t", "a", "x", "1.1", 1), ("table_t", "a", "y", "9.0", 1)]).to_csv(ref_path, index=False)
    text = write_report(tmp_path, header={}, reference_path=ref_path).read_text()
    assert "| table_t | synthetic | differs | 1 calibrated (1 within calibration tolerance); held out: 1 differs |" in text
    held, calibrated = text.index("Held-out cells"), text.index("Calibrated cells")
    assert held < calibrated and "-9.1 % (within 15 %)" in text[calibrated:]
