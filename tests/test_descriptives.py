"""Descriptive statistics against thesis Tables B5.1, B6.1 and B8.1."""

from decimal import ROUND_HALF_UP, Decimal

import pytest

from stgmm_lib.thesis.reference import load_thesis_rl_trials
from stgmm_lib.stats.descriptives import cell_descriptives, group_descriptives

# Table B5.1 as printed: mean, SD, N (the Total rows of each algorithm and the grand Total print no N).
B5_1 = {
    "Dynamic_AS | A2": ("715.500", "2.5055", "10"), "Dynamic_AS | B1": ("806.000", "136.0956", "10"),
    "Dynamic_AS | B2": ("1440.100", "127.6275", "10"), "Dynamic_AS | C1": ("789.600", "121.9309", "10"),
    "Dynamic_AS | C2": ("1353.600", "123.5873", "10"), "Dynamic_AS | Total": ("1020.960", "331.3026", ""),
    "Static_AS | A2": ("716.100", "4.6536", "10"), "Static_AS | B1": ("6826.600", "91.5013", "10"),
    "Static_AS | B2": ("7452.800", "150.8817", "10"), "Static_AS | C1": ("6801.600", "136.6489", "10"),
    "Static_AS | C2": ("7341.100", "115.4089", "10"), "Static_AS | Total": ("5827.640", "2597.6010", ""),
    "Total | A2": ("715.800", "3.6505", "20"), "Total | B1": ("3816.300", "3090.5644", "20"),
    "Total | B2": ("4446.450", "3087.4474", "20"), "Total | C1": ("3795.600", "3086.6656", "20"),
    "Total | C2": ("4347.350", "3073.7267", "20"), "Total | Total": ("3424.300", "3037.8283", ""),
}
B6_1_TOTALS = {
    "Dynamic_AS | Total": ("1097.325", "328.6308", "40"), "Static_AS | Total": ("7105.525", "321.4877", "40"),
    "Total | Total": ("4101.425", "3040.2617", "80"),
}
# Table B8.1 (goal A2; rows "1" = Dynamic_AS, "2" = Static_AS): N, mean, SD, SE, CI, min, max.
B8_1 = {
    "Dynamic_AS": ("10", "715.500", "2.5055", ".7923", "713.708", "717.292", "712.0", "720.0"),
    "Static_AS": ("10", "716.100", "4.6536", "1.4716", "712.771", "719.429", "710.0", "724.0"),
    "Total": ("20", "715.800", "3.6505", ".8163", "714.092", "717.508", "710.0", "724.0"),
}


def assert_printed(computed: float, printed: str, where: str) -> None:
    decimals = len(printed.split(".")[1]) if "." in printed else 0
    rounded = Decimal(repr(float(computed))).quantize(Decimal(1).scaleb(-decimals), rounding=ROUND_HALF_UP)
    assert rounded == Decimal(printed), f"{where}: computed {float(computed)!r}, printed {printed}"


@pytest.fixture(scope="module")
def trials():
    return load_thesis_rl_trials()


def test_cell_descriptives_equal_table_b5_1(trials):
    table = cell_descriptives(trials, response="trials", row_factor="algorithm", col_factor="learning_goal")
    assert list(table.index) == list(B5_1)
    for row, printed in B5_1.items():
        for column, text in zip(["Mean", "Std. Deviation", "N"], printed, strict=True):
            if text:
                assert_printed(table.at[row, column], text, f"B5.1 {row} {column}")
    assert table.loc[["Dynamic_AS | Total", "Static_AS | Total", "Total | Total"], "N"].tolist() == [50, 50, 100]


def test_cell_descriptives_without_a2_equal_table_b6_1_totals(trials):
    table = cell_descriptives(trials[trials["learning_goal"] != "A2"], response="trials",
                              row_factor="algorithm", col_factor="learning_goal")
    assert len(table) == 15
    for row, printed in B6_1_TOTALS.items():
        for column, text in zip(["Mean", "Std. Deviation", "N"], printed, strict=True):
            assert_printed(table.at[row, column], text, f"B6.1 {row} {column}")


def test_group_descriptives_equal_table_b8_1(trials):
    table = group_descriptives(trials[trials["learning_goal"] == "A2"], response="trials", factor="algorithm")
    columns = ["N", "Mean", "Std. Deviation", "Std. Error", "Lower Bound", "Upper Bound", "Minimum", "Maximum"]
    assert list(table.columns) == columns
    for row, printed in B8_1.items():
        for column, text in zip(columns, printed, strict=True):
            assert_printed(table.at[row, column], text, f"B8.1 {row} {column}")


def test_missing_column_is_named(trials):
    with pytest.raises(ValueError, match="'goal'"):
        group_descriptives(trials, response="trials", factor="goal")
