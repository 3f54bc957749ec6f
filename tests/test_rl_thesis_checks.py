"""Comparison with the printed values and the thesis's internal inconsistencies in chapter 4."""

import pytest

from stgmm_lib.thesis.reference import load_thesis_rl_trials
from stgmm_lib.rl.procedure import analyse_rl_trials
from stgmm_lib.rl.tables import thesis_tables
from stgmm_lib.thesis.rl_checks import (
    check_text_claims,
    compare_with_printed,
    findings_markdown,
    printed_table_values,
    table_layout_observations,
)


@pytest.fixture(scope="module")
def result():
    return analyse_rl_trials(load_thesis_rl_trials())


@pytest.fixture(scope="module")
def comparison(result):
    tables = thesis_tables(result)
    return compare_with_printed({k: t.values for k, t in tables.items()}, printed_table_values(list(tables)))


def test_every_printed_table_value_is_reproduced(comparison):
    assert set(comparison["table_id"]) == {"table_b5_1", "table_b5_2", "table_b6_1", "table_b6_2", "table_b6_3",
                                           "table_b7_1", "table_b8_1", "table_b8_2"}
    assert not comparison["status"].isin(["differs", "missing"]).any()
    ties = comparison[comparison["status"] == "rounding tie"]
    assert [(r.table_id, r.row, r.column) for r in ties.itertuples()] == [
        ("table_b5_2", "Learning_Goal", "Mean Square"),
        ("table_b5_2", "Algorithm * Learning_Goal", "Mean Square"),
    ]


def test_text_inconsistencies_are_found(result):
    claims = check_text_claims(result).set_index("claim")
    inconsistent = set(claims.index[~claims["consistent"]])
    assert inconsistent == {"dynamic_sd", "static_sd", "static_cv", "full_interaction_F",
                            "b1_c1_ci_lower", "b1_c1_ci_upper", "b2_c2_ci_lower"}
    assert "346.182" in claims.at["dynamic_sd", "explanation"]  # the SD of the five goal means
    assert "Learning_Goal" in claims.at["full_interaction_F", "explanation"]
    assert "truncated" in claims.at["b1_c1_ci_lower", "explanation"]


def test_findings_markdown_lists_everything(result, comparison):
    text = findings_markdown(comparison, check_text_claims(result), table_layout_observations(result))
    assert text.startswith("## ")
    assert "276 of 278" in text and text.count("(a rounding tie)") == 2
    assert text.count("\n- Section 4.4") == 7
    assert "Table B8.1" in text and "Table B5.1" in text
