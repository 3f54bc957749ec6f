"""Two-way and one-way ANOVA against the thesis's printed SPSS tables (B5.2, B6.2, B8.2) and
against independent least-squares computations on an unbalanced design."""

import math
from decimal import ROUND_HALF_UP, Decimal
from fractions import Fraction

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from stgmm_lib.thesis.reference import load_thesis_rl_trials
from stgmm_lib.stats.anova import one_way_anova, two_way_anova
from stgmm_lib.rl.procedure import analyse_rl_trials
from stgmm_lib.rl.tables import thesis_tables

LABELS = {"algorithm": "Algorithm", "learning_goal": "Learning_Goal"}
COLUMNS = ["Type III Sum of Squares", "df", "Mean Square", "F", "Sig.", "Partial Eta Squared"]
INTERACTION = "Algorithm * Learning_Goal"

# Thesis Table B5.2 as printed ("" = blank cell); footnote a: R Squared = .999 (Adjusted R Squared = .999).
B5_2 = {
    "Corrected Model": ["912458669", "9", "101384296.5", "7913.872", ".000", ".999"],
    "Intercept": ["1172583049", "1", "1172583049", "91529.678", ".000", ".999"],
    "Algorithm": ["577604315.6", "1", "577604315.6", "45086.732", ".000", ".998"],
    "Learning_Goal": ["190486237.3", "4", "47621559.32", "3717.251", ".000", ".994"],
    INTERACTION: ["144368115.7", "4", "36092028.93", "2817.277", ".000", ".992"],
    "Error": ["1152986.400", "90", "12810.960", "", "", ""],
    "Total": ["2086194704", "100", "", "", "", ""],
    "Corrected Total": ["913611655.0", "99", "", "", "", ""],
}
# Thesis Table B6.2 (without goal A2); footnote a: R Squared = .998 (Adjusted R Squared = .998).
B6_2 = {
    "Corrected Model": ["729059361", "7", "104151337.2", "6505.308", ".000", ".998"],
    "Intercept": ["1345734962", "1", "1345734962", "84054.806", ".000", ".999"],
    "Algorithm": ["721969344.8", "1", "721969344.8", "45094.313", ".000", ".998"],
    "Learning_Goal": ["7086931.050", "3", "2362310.350", "147.550", ".000", ".860"],
    INTERACTION: ["3084.700", "3", "1028.233", ".064", ".979", ".003"],
    "Error": ["1152735.000", "72", "16010.208", "", "", ""],
    "Total": ["2075947058", "80", "", "", "", ""],
    "Corrected Total": ["730212095.6", "79", "", "", "", ""],
}
# Thesis Table B8.2 (goal A2 only, trials by algorithm).
B8_2 = {
    "Between Groups": ["1.800", "1", "1.800", ".129", ".724"],
    "Within Groups": ["251.400", "18", "13.967", "", ""],
    "Total": ["253.200", "19", "", "", ""],
}


def printed_decimals(text: str) -> int:
    return len(text.split(".")[1]) if "." in text else 0


def assert_printed(computed: float, printed: str, where: str) -> None:
    """``computed`` rounded half away from zero to the printed decimals equals the printed number."""
    quantum = Decimal(1).scaleb(-printed_decimals(printed))
    rounded = Decimal(repr(float(computed))).quantize(quantum, rounding=ROUND_HALF_UP)
    assert rounded == Decimal(printed), f"{where}: computed {float(computed)!r}, printed {printed}"


def is_tie(exact: Fraction, decimals: int) -> bool:
    """``exact`` lies exactly halfway between two numbers with ``decimals`` places."""
    doubled = 2 * exact * 10**decimals
    return doubled.denominator == 1 and doubled.numerator % 2 == 1


def check_printed_exact(exact: Fraction, printed: str, where: str) -> bool:
    """The exact value rounds to the printed one, or lies exactly halfway and the printed value is a neighbour.

    Returns True at a tie: the printed digit there came from the binary rounding error of SPSS's own sums, and
    either neighbour is the correctly rounded value of the exact one.
    """
    d = printed_decimals(printed)
    if is_tie(exact, d):
        low = Fraction(math.floor(exact * 10**d), 10**d)
        assert Fraction(printed) in (low, low + Fraction(1, 10**d)), f"{where}: exact {exact}, printed {printed}"
        return True
    assert_printed(float(exact), printed, where)
    return False


def spss_text(formatted: str) -> str:
    """SPSS prints fractions without the leading zero (".999"); the kit keeps it."""
    return formatted.replace("0.", ".", 1) if formatted.startswith("0.") else formatted


@pytest.fixture(scope="module")
def trials():
    return load_thesis_rl_trials()


@pytest.fixture(scope="module")
def full(trials):
    return two_way_anova(trials, response="trials", factor_a="algorithm", factor_b="learning_goal", labels=LABELS)


@pytest.fixture(scope="module")
def without_a2(trials):
    return two_way_anova(
        trials[trials["learning_goal"] != "A2"],
        response="trials", factor_a="algorithm", factor_b="learning_goal", labels=LABELS,
    )


def test_shipped_table_b4_1_has_the_published_design(trials):
    assert trials.shape == (100, 4)
    counts = trials.groupby(["learning_goal", "algorithm"]).size()
    assert set(counts) == {10}
    assert sorted(trials["learning_goal"].unique()) == ["A2", "B1", "B2", "C1", "C2"]


# The cells whose exact value lies halfway between two printed values. SPSS printed B5.2's two mean squares below
# the tie and B6.2's corrected total above it: its binary sums fell on either side.
EXACT_TIES = {
    "B5.2": {("Learning_Goal", "Mean Square"), (INTERACTION, "Mean Square")},
    "B6.2": {("Corrected Total", "Type III Sum of Squares")},
}


@pytest.mark.parametrize("which", ["B5.2", "B6.2"])
def test_between_subjects_effects_equal_printed_values(which, full, without_a2):
    anova, printed = (full, B5_2) if which == "B5.2" else (without_a2, B6_2)
    assert list(anova.table.index) == list(printed)
    ties = set()
    for row, cells in printed.items():
        for column, text in zip(COLUMNS, cells, strict=True):
            value = anova.table.at[row, column]
            if text == "":
                assert np.isnan(value), f"{which} {row} {column} should be blank"
            elif column in anova.exact.columns and isinstance(anova.exact.at[row, column], Fraction):
                exact = anova.exact.at[row, column]
                assert value == float(exact)
                if check_printed_exact(exact, text, f"{which} {row} {column}"):
                    ties.add((row, column))
            else:
                assert_printed(value, text, f"{which} {row} {column}")
    assert ties == EXACT_TIES[which]


def test_r_squared_equal_printed_footnotes(full, without_a2):
    assert_printed(full.r_squared, ".999", "B5.2 R squared")
    assert_printed(full.adj_r_squared, ".999", "B5.2 adjusted R squared")
    assert_printed(without_a2.r_squared, ".998", "B6.2 R squared")
    assert_printed(without_a2.adj_r_squared, ".998", "B6.2 adjusted R squared")


def test_interaction_mean_square_is_a_rounding_tie(trials, full):
    # Balanced design: SS_AB = n * sum (cell mean - row mean - column mean + grand mean)^2, exactly.
    cells = {key: [Fraction(int(v)) for v in group] for key, group in trials.groupby(["algorithm", "learning_goal"])["trials"]}
    cell_mean = {key: sum(v) / len(v) for key, v in cells.items()}
    algorithms = sorted({a for a, _ in cell_mean})
    goals = sorted({g for _, g in cell_mean})
    row = {a: sum(cell_mean[a, g] for g in goals) / len(goals) for a in algorithms}
    col = {g: sum(cell_mean[a, g] for a in algorithms) / len(algorithms) for g in goals}
    grand = sum(cell_mean.values()) / len(cell_mean)
    ss = 10 * sum((cell_mean[a, g] - row[a] - col[g] + grand) ** 2 for a in algorithms for g in goals)
    assert ss / 4 == Fraction("36092028.935")  # halfway between the printed .93 and .94
    assert full.exact.at[INTERACTION, "Mean Square"] == ss / 4
    ss_goal = 20 * sum((col[g] - grand) ** 2 for g in goals)
    assert full.exact.at["Learning_Goal", "Mean Square"] == ss_goal / 4 == Fraction("47621559.325")


def test_printed_digits_do_not_depend_on_the_last_bit(trials, full):
    # The same data in another row order give another float summation order, and the same table bit for bit.
    shuffled = two_way_anova(trials.sample(frac=1.0, random_state=5), response="trials", factor_a="algorithm",
                             factor_b="learning_goal", labels=LABELS)
    pd.testing.assert_frame_equal(shuffled.table, full.table, check_exact=True)
    formatted = thesis_tables(analyse_rl_trials(trials))["table_b5_2"].formatted
    assert formatted.at["Learning_Goal", "Mean Square"] == "47621559.33"  # exact .325, halves away from zero


@pytest.mark.parametrize("table_id, printed", [("table_b5_2", B5_2), ("table_b6_2", B6_2)])
def test_formatted_tables_print_like_spss(trials, table_id, printed):
    formatted = thesis_tables(analyse_rl_trials(trials))[table_id].formatted
    ties = EXACT_TIES["B5.2" if table_id == "table_b5_2" else "B6.2"]
    for row, cells in printed.items():
        for column, text in zip(COLUMNS, cells, strict=True):
            shown = spss_text(formatted.at[row, column])
            if (row, column) in ties:  # halves away from zero; the printed value is the other neighbour or this one
                assert abs(Fraction(shown) - Fraction(text)) <= Fraction(1, 10 ** printed_decimals(text))
                continue
            assert shown == text, (table_id, row, column)
    assert spss_text(formatted.at["Corrected Model", "R Squared"]) == (".999" if table_id == "table_b5_2" else ".998")


def test_one_way_anova_equals_table_b8_2(trials):
    table = one_way_anova(trials[trials["learning_goal"] == "A2"], response="trials", factor="algorithm")
    columns = ["Sum of Squares", "df", "Mean Square", "F", "Sig."]
    for row, cells in B8_2.items():
        for column, text in zip(columns, cells, strict=True):
            if text:
                assert_printed(table.at[row, column], text, f"B8.2 {row} {column}")
            else:
                assert np.isnan(table.at[row, column])
    a2 = trials[trials["learning_goal"] == "A2"]
    f_value, p_value = stats.f_oneway(*(g["trials"] for _, g in a2.groupby("algorithm")))
    assert table.at["Between Groups", "F"] == pytest.approx(f_value)
    assert table.at["Between Groups", "Sig."] == pytest.approx(p_value)


# ---------------------------------------------------------------- unbalanced design


def unbalanced_data() -> pd.DataFrame:
    rng = np.random.default_rng(3)
    sizes = {("p", "x"): 2, ("p", "y"): 5, ("p", "z"): 3, ("q", "x"): 6, ("q", "y"): 2, ("q", "z"): 4}
    effect = {("p", "x"): 10.0, ("p", "y"): 14.0, ("p", "z"): 9.0, ("q", "x"): 20.0, ("q", "y"): 13.0, ("q", "z"): 18.0}
    rows = [(a, b, effect[a, b] + rng.normal(0, 2)) for (a, b), n in sizes.items() for _ in range(n)]
    return pd.DataFrame(rows, columns=["a", "b", "y"])


def sum_to_zero_design(data: pd.DataFrame) -> dict[str, np.ndarray]:
    """Deviation-coded columns of each term, built by hand."""
    def coded(column):
        levels = sorted(data[column].unique())
        return np.column_stack([(data[column] == lev).astype(float) - (data[column] == levels[-1]).astype(float)
                                for lev in levels[:-1]])
    a, b = coded("a"), coded("b")
    ab = np.column_stack([a[:, i] * b[:, j] for i in range(a.shape[1]) for j in range(b.shape[1])])
    return {"Intercept": np.ones((len(data), 1)), "a": a, "b": b, "a * b": ab}


def residual_ss(y: np.ndarray, blocks: list[np.ndarray]) -> float:
    x = np.column_stack(blocks)
    beta, *_ = np.linalg.lstsq(x, y, rcond=None)
    return float(np.sum((y - x @ beta) ** 2))


def test_type_iii_sums_of_squares_on_unbalanced_design():
    data = unbalanced_data()
    anova = two_way_anova(data, response="y", factor_a="a", factor_b="b")
    y = data["y"].to_numpy()
    terms = sum_to_zero_design(data)
    sse = residual_ss(y, list(terms.values()))
    for term in terms:
        others = [block for name, block in terms.items() if name != term]
        expected = residual_ss(y, others) - sse
        assert anova.table.at[term, "Type III Sum of Squares"] == pytest.approx(expected, rel=1e-9)
        assert anova.table.at[term, "Partial Eta Squared"] == pytest.approx(expected / (expected + sse))
    assert anova.table.at["Error", "Type III Sum of Squares"] == pytest.approx(sse)
    assert anova.table.at["Error", "df"] == len(data) - 6
    # Unbalanced: the type III effect sums of squares do not add up to the corrected model's.
    effects = anova.table.loc[["a", "b", "a * b"], "Type III Sum of Squares"].sum()
    assert abs(effects - anova.table.at["Corrected Model", "Type III Sum of Squares"]) > 1.0
    assert anova.table.at["Total", "Type III Sum of Squares"] == pytest.approx(np.sum(y**2))


def test_empty_cell_is_rejected():
    data = unbalanced_data()
    data = data[~((data["a"] == "p") & (data["b"] == "x"))]
    with pytest.raises(ValueError, match="empty cell"):
        two_way_anova(data, response="y", factor_a="a", factor_b="b")


def test_missing_column_is_named():
    with pytest.raises(ValueError, match="'nope'"):
        two_way_anova(unbalanced_data(), response="y", factor_a="a", factor_b="nope")
