"""Reproduction report: every regenerated table beside the thesis's published values.

The published values live in one machine-readable file, ``stgmm_lib/thesis/data/thesis_values.csv``, with the columns
``table_id, row, column, value, decimals``: one row per printed cell, ``value`` as printed and ``decimals`` the number
of decimals the thesis prints. A regenerated table (``out_dir/tables/<id>.csv``, first column = row label) is
matched to it cell by cell on ``(row, column)``.

Verdicts, per cell and per table:

* **reproduced exactly**: equal at the printed precision, ``|regenerated - published| <= 0.5 * 10**-decimals`` up to
  floating-point error (an exact tie such as 0.935 printed as .93 counts as equal);
* **within tolerance**: relative difference at most the table's tolerance (default 15 %);
* **differs**: anything else, with the reason taken from the table's data source (synthetic data cannot give the
  thesis's numbers, which come from the real recordings);
* **missing**: a published cell the regenerated table does not have;
* **calibrated**: a published cell the data were fitted to (the synthetic cohort's generator is calibrated to
  Table 1's kinematic cells and set to the exclusion rates of thesis 3.7, see ``data_synth.calibrate``), so its
  agreement is by construction and never a reproduction. Its ``distance`` says how close the fit came: the relative
  difference, or for a mean near 0 (smaller than its published SD) the difference in published SDs, against the
  calibration tolerance (:func:`calibration_tolerance`). A table's verdict and the held-out counts leave calibrated
  cells out, and the report lists them apart from the held-out cells.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from stgmm_lib.thesis.reference import load_reference

__all__ = ["compare_table", "TableComparison", "write_report", "calibration_tolerance", "DEFAULT_TOLERANCE",
           "CALIBRATION_TOLERANCE"]

DEFAULT_TOLERANCE = 0.15
"""Relative tolerance for "within tolerance" when a table's metadata sets none."""

CALIBRATION_TOLERANCE = 0.15
"""Relative tolerance of a calibrated cell (a quarter of the published SD for a mean near 0, see
:func:`calibration_tolerance`)."""

EXACT, WITHIN, DIFFERS, MISSING = "reproduced exactly", "within tolerance", "differs", "missing"
CALIBRATED = "calibrated"

_REASONS = {
    "thesis": "computed from the thesis's own published data: a difference here is an error of the kit or a typo of the thesis (see the notes)",
    "synthetic": "regenerated from synthetic data: the thesis's values come from its real recordings, so only the directions of its findings can be compared (see the notes)",
    "user": "computed from the user's own data, not from the thesis's recordings, so its values are the user's findings rather than a reproduction",
}


def _number(text: object) -> float | None:
    if text is None:
        return None
    if isinstance(text, (int, float)):
        return None if isinstance(text, float) and math.isnan(text) else float(text)
    cleaned = str(text).strip().replace(",", "").replace("\u2212", "-")
    try:
        value = float(cleaned)
    except ValueError:
        return None
    return None if math.isnan(value) else value


def calibration_tolerance(thesis: float, thesis_sd: float | None = None) -> tuple[float, bool]:
    """Tolerance of a calibrated cell and whether it is measured in published SDs.

    15 % of the published value; for a mean whose published SD is larger than the mean itself ("near 0", where a
    relative band would be needlessly strict), a quarter of that SD if that is wider.

    Parameters
    ----------
    thesis : float
        Published value.
    thesis_sd : float, optional
        Published SD belonging to a mean (None for an SD, a rate, ...).

    Returns
    -------
    tolerance : float
        In the cell's units.
    in_sd : bool
        True when the SD rule applies.
    """
    relative = CALIBRATION_TOLERANCE * abs(thesis)
    if thesis_sd is not None and abs(thesis) < thesis_sd and 0.25 * thesis_sd > relative:
        return 0.25 * thesis_sd, True
    return relative, False


def _calibration_distance(difference: float, thesis: float, thesis_sd: float | None) -> str:
    tol, in_sd = calibration_tolerance(thesis, thesis_sd)
    where = "within" if abs(difference) <= tol + 1e-12 else "outside"
    if in_sd:
        return f"{difference / thesis_sd:+.2f} SD ({where} 0.25 SD)"
    if thesis == 0:
        return f"{difference:+.3g} ({where} tolerance)"
    return f"{100.0 * difference / abs(thesis):+.1f} % ({where} {100 * CALIBRATION_TOLERANCE:.0f} %)"


def _published_sd(reference: pd.DataFrame, row: str, column: str) -> float | None:
    """The published SD of a mean cell (column ``<x> mean`` -> ``<x> SD`` in the same row), if there is one."""
    if not column.endswith(" mean"):
        return None
    hit = reference[(reference["row"] == row) & (reference["column"] == column[: -len("mean")] + "SD")]
    return _number(hit["value"].iloc[0]) if len(hit) else None


@dataclass(frozen=True)
class TableComparison:
    """The cell-by-cell comparison of one regenerated table with the thesis.

    Attributes
    ----------
    table_id : str
    cells : pandas.DataFrame
        Columns ``row, column, thesis, regenerated, difference, verdict, distance`` (``distance`` only for calibrated
        cells).
    verdict : str
        Table verdict: the worst verdict of the held-out cells ("calibrated" when every cell is calibrated).
    reason : str
        Why values may differ, from the table's data source.
    """

    table_id: str
    cells: pd.DataFrame
    verdict: str
    reason: str

    def counts(self) -> dict[str, int]:
        """Number of cells per verdict."""
        return self.cells["verdict"].value_counts().to_dict()

    def summary(self) -> str:
        """One line of counts, calibrated cells apart: e.g. ``64 calibrated (60 within calibration tolerance);
        held out: 2 within tolerance, 53 differs``."""
        held = self.cells[self.cells["verdict"] != CALIBRATED]["verdict"].value_counts()
        parts = ", ".join(f"{n} {v}" for v, n in held.items())
        calibrated = self.cells[self.cells["verdict"] == CALIBRATED]
        if calibrated.empty:
            return parts
        within = int(calibrated["distance"].str.contains("within").sum())
        text = f"{len(calibrated)} calibrated ({within} within calibration tolerance)"
        return f"{text}; held out: {parts}" if parts else text


def compare_table(
    regenerated: pd.DataFrame,
    reference: pd.DataFrame,
    *,
    table_id: str,
    data_source: str = "synthetic",
    tolerance: float | None = None,
    calibrated: Iterable[tuple[str, str]] | None = None,
) -> TableComparison:
    """Compare a regenerated table with its published cells.

    Parameters
    ----------
    regenerated : pandas.DataFrame
        The table as saved (index = row label).
    reference : pandas.DataFrame
        Published cells of this table (see :func:`load_reference`).
    table_id : str
        Id of the table.
    data_source : str
        ``"thesis"``, ``"synthetic"`` or ``"user"``.
    tolerance : float, optional
        Relative tolerance for "within tolerance"; :data:`DEFAULT_TOLERANCE` when None.
    calibrated : iterable of (row, column), optional
        Cells the data were fitted to: verdict "calibrated", with their distance to the published value.

    Returns
    -------
    TableComparison
    """
    tol = DEFAULT_TOLERANCE if tolerance is None else float(tolerance)
    fitted = {(str(r), str(c)) for r, c in (calibrated or ())}
    regen = regenerated.copy()
    regen.index = [str(label) for label in regen.index]
    regen.columns = [str(label) for label in regen.columns]
    rows = []
    for cell in reference.itertuples(index=False):
        thesis_text = cell.value
        if cell.row in regen.index and cell.column in regen.columns:
            value = regen.at[cell.row, cell.column]
            if isinstance(value, pd.Series):  # duplicated labels: take the first
                value = value.iloc[0]
        else:
            rows.append((cell.row, cell.column, thesis_text, "", "", MISSING, ""))
            continue
        thesis_num, regen_num = _number(thesis_text), _number(value)
        if thesis_num is None or regen_num is None:
            same = str(value).strip() == str(thesis_text).strip()
            rows.append((cell.row, cell.column, thesis_text, str(value), "", EXACT if same else DIFFERS, ""))
            continue
        difference = regen_num - thesis_num
        decimals = 0 if pd.isna(cell.decimals) else int(cell.decimals)
        distance = ""
        if (cell.row, cell.column) in fitted:
            verdict = CALIBRATED
            distance = _calibration_distance(difference, thesis_num, _published_sd(reference, cell.row, cell.column))
        elif abs(difference) <= 0.5 * 10.0**-decimals + 1e-9 * max(1.0, abs(thesis_num)):  # ties round either way
            verdict = EXACT
        elif abs(difference) <= tol * abs(thesis_num):
            verdict = WITHIN
        else:
            verdict = DIFFERS
        shown = f"{regen_num:.{max(decimals, 0)}f}" if decimals <= 6 else repr(regen_num)
        rows.append((cell.row, cell.column, thesis_text, shown, f"{difference:+.{max(decimals, 0)}f}", verdict,
                     distance))
    cells = pd.DataFrame(rows, columns=["row", "column", "thesis", "regenerated", "difference", "verdict", "distance"])
    order = [EXACT, WITHIN, DIFFERS, MISSING]
    held = [order.index(v) for v in cells["verdict"] if v != CALIBRATED]
    verdict = order[max(held)] if held else (CALIBRATED if len(cells) else EXACT)
    return TableComparison(table_id, cells, verdict, _REASONS.get(data_source, data_source))


def _table_section(comparison: TableComparison, meta: dict) -> str:
    lines = [f"### {comparison.table_id}: {meta.get('caption', '')}".rstrip(": "), ""]
    lines.append(f"Data: {meta.get('data_source', '?')} (notebook {meta.get('notebook', '?')}). ")
    lines.append(f"**Verdict: {comparison.verdict}** ({comparison.summary()}).")
    if comparison.verdict not in (EXACT, CALIBRATED):
        lines.append(f"Why: {comparison.reason}.")
    cells = comparison.cells
    calibrated = cells["verdict"] == CALIBRATED
    if not calibrated.any():
        return "\n".join(lines + ["", cells.drop(columns="distance").to_markdown(index=False), ""])
    if (~calibrated).any():
        lines += ["", "Held-out cells (not fitted to the thesis):", "",
                  cells[~calibrated].drop(columns="distance").to_markdown(index=False)]
    lines += ["", "Calibrated cells: the synthetic data were fitted to these published values (see "
              "`data_synth.calibrate`), so agreement here is by construction, not a reproduction:", "",
              cells[calibrated].to_markdown(index=False), ""]
    return "\n".join(lines)


def _run_section(out: Path, header: dict[str, str], timings: list | None, warnings: dict | None) -> list[str]:
    """Header lines, whether the data came from the user, the notebooks' times and the warnings."""
    parts = ["# Reproduction report", ""]
    parts += [f"- **{key}**: {value}" for key, value in header.items()]
    parts.append("")
    metas = [json.loads(m.read_text()) for m in sorted((out / "tables").glob("*.json"))]
    users = [meta.get("id", "?") for meta in metas if meta.get("data_source") == "user"]
    if users:
        parts += [f"**The data came from the user**: {len(users)} table(s) ({', '.join(users)}) were computed from the "
                  "user's own data; where the thesis printed the same table its values are shown beside them, as a "
                  "comparison, not a reproduction.", ""]
    if timings:
        parts += ["## Notebooks", "", "| notebook | time (s) | status |", "|---|---:|---|"]
        parts += [f"| {name} | {seconds:.1f} | {status} |" for name, seconds, status in timings]
        parts.append("")
    if warnings and any(warnings.values()):
        parts += ["## Warnings", ""]
        for name, messages in warnings.items():
            parts += [f"- {name}: {message}" for message in messages]
        parts.append("")
    return parts


def write_report(
    out_dir: str | Path,
    *,
    header: dict[str, str],
    timings: list[tuple[str, float, str]] | None = None,
    reference_path: str | Path | None = None,
    warnings: dict[str, list[str]] | None = None,
) -> Path:
    """Write ``out_dir/report.md``.

    Parameters
    ----------
    out_dir : path-like
        Output root of a run (with ``tables/``, ``figures/``, ``notes/``).
    header : dict
        Lines for the top of the report, e.g. mode, seeds, kit version, run time.
    timings : list of (notebook, seconds, status), optional
        How long each notebook took.
    reference_path : path-like, optional
        Reference file (default: the kit's).
    warnings : dict of str -> list of str, optional
        Warnings per notebook (and of the runner), listed in their own section.

    Returns
    -------
    pathlib.Path
        The report's path.
    """
    out = Path(out_dir)
    reference = load_reference(reference_path)
    parts = _run_section(out, header, timings, warnings)
    summary, sections = [], []
    tables_dir = out / "tables"
    for meta_path in sorted(tables_dir.glob("*.json")):
        meta = json.loads(meta_path.read_text())
        table_id = meta["id"]
        published = reference[reference["table_id"] == table_id]
        if published.empty:
            summary.append((table_id, meta.get("data_source", ""), "no published values", "", meta.get("caption", "")))
            continue
        regenerated = pd.read_csv(tables_dir / f"{table_id}.csv", index_col=0, dtype=str, keep_default_na=False)
        comparison = compare_table(
            regenerated, published, table_id=table_id, data_source=meta.get("data_source", "synthetic"),
            tolerance=meta.get("tolerance"), calibrated=[tuple(c) for c in meta.get("calibrated_cells", [])],
        )
        summary.append(
            (table_id, meta.get("data_source", ""), comparison.verdict, comparison.summary(), meta.get("caption", ""))
        )
        sections.append(_table_section(comparison, meta))
    parts += ["## Tables", "", "| table | data | verdict | cells | caption |", "|---|---|---|---|---|"]
    parts += [f"| {t} | {d} | {v} | {c} | {cap} |" for t, d, v, c, cap in summary]
    parts.append("")
    not_regenerated = sorted(set(reference["table_id"]) - {row[0] for row in summary})
    if not_regenerated:
        parts += [f"Published tables not regenerated in this run: {', '.join(not_regenerated)}.", ""]
    figures = sorted((out / "figures").glob("*.png"))
    if figures:
        parts += ["## Figures", ""]
        for fig in figures:
            meta_path = fig.with_suffix(".json")
            caption = json.loads(meta_path.read_text()).get("caption", "") if meta_path.exists() else ""
            parts.append(f"- [{fig.stem}](figures/{fig.name}){': ' + caption if caption else ''}")
        parts.append("")
    notes = sorted((out / "notes").glob("*.md"))
    if notes:
        parts += ["## Findings and notes", ""]
        for note in notes:
            parts += [f"### {note.stem}", "", note.read_text().strip(), ""]
    if sections:
        parts += ["## Tables cell by cell", ""] + sections
    path = out / "report.md"
    path.write_text("\n".join(parts) + "\n")
    return path
