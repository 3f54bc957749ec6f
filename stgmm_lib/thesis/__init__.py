"""The thesis itself: its published values and raw tables, its errata, the checks of its printed chapter-4
statistics, and the reproduction report that sets the kit's results beside the published ones.
"""

from __future__ import annotations

from .ch3_readings import findings_not_shown, kld_fold_errors, readings_table, thesis_kld_cells
from .errata import (
    CHAPTER_4_ERRATA,
    Erratum,
    centre_error_printed,
    epsilon_lemma_numbers,
    gaussian_integral_on_grid,
    gmr_printed_forms,
    totals_below_coordinates,
)
from .reference import load_reference, load_thesis_b9, load_thesis_rl_trials
from .report import CALIBRATION_TOLERANCE, DEFAULT_TOLERANCE, TableComparison, calibration_tolerance, compare_table, write_report
from .rl_checks import (
    check_text_claims,
    compare_with_printed,
    findings_markdown,
    match_summary,
    printed_table_values,
    table_layout_observations,
)

__all__ = [
    "thesis_kld_cells",
    "kld_fold_errors",
    "readings_table",
    "findings_not_shown",
    "load_reference",
    "load_thesis_rl_trials",
    "load_thesis_b9",
    "gaussian_integral_on_grid",
    "gmr_printed_forms",
    "centre_error_printed",
    "totals_below_coordinates",
    "Erratum",
    "CHAPTER_4_ERRATA",
    "epsilon_lemma_numbers",
    "printed_table_values",
    "compare_with_printed",
    "check_text_claims",
    "table_layout_observations",
    "match_summary",
    "findings_markdown",
    "compare_table",
    "TableComparison",
    "write_report",
    "DEFAULT_TOLERANCE",
    "CALIBRATION_TOLERANCE",
    "calibration_tolerance",
]
