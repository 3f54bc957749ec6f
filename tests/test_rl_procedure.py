"""The procedure of thesis section 4.3.5 on the published data and on constructed tables."""

import numpy as np
import pandas as pd
import pytest

from stgmm_lib.thesis.reference import load_thesis_rl_trials
from stgmm_lib.rl.procedure import analyse_rl_trials, find_interaction_goals
from stgmm_lib.workflow import load_trials_source
from stgmm_lib.rl.tables import thesis_tables
from stgmm_lib.rl.trials_table import read_trials_table


@pytest.fixture(scope="module")
def thesis_result():
    return analyse_rl_trials(load_thesis_rl_trials())


def synthetic_trials(cell_means: dict[tuple[str, str], float], runs: int = 8, spread: float = 20.0, seed: int = 0):
    """Every cell gets the same deviations (shuffled), so the cell means are exactly ``cell_means``."""
    rng = np.random.default_rng(seed)
    deviations = spread * np.linspace(-1, 1, runs)
    rows = [(goal, run + 1, algorithm, mean + d)
            for (goal, algorithm), mean in cell_means.items() for run, d in enumerate(rng.permutation(deviations))]
    return pd.DataFrame(rows, columns=["learning_goal", "run", "algorithm", "trials"])


def test_culprit_goal_is_a2_on_thesis_data(thesis_result):
    assert thesis_result.interaction_significant
    assert thesis_result.excluded_goals == ("A2",)
    assert thesis_result.interaction_resolved
    step = thesis_result.elimination
    assert step.loc[step["chosen"], "removed_goal"].tolist() == ["A2"]
    # Without A2 the interaction vanishes (thesis: F(3,72) = 0.064, p = .979); without any other goal it stays.
    assert step.set_index("removed_goal").at["A2", "interaction_p"] > 0.05
    assert (step.loc[~step["chosen"], "interaction_p"] < 1e-50).all()


def test_thesis_procedure_produces_all_tables(thesis_result):
    tables = thesis_tables(thesis_result)
    assert list(tables) == ["table_b5_1", "table_b5_2", "table_b6_1", "table_b6_2", "table_b6_3",
                            "table_b7_1", "table_b8_1", "table_b8_2"]
    assert "A2" not in " ".join(tables["table_b6_1"].values.index)
    assert list(tables["table_b8_1"].values.index) == ["Dynamic_AS", "Static_AS", "Total"]
    assert len(tables["table_b7_1"].values) == 12


def test_no_interaction_keeps_all_goals():
    means = {(g, a): 100 + 30 * i + (200 if a == "slow" else 0) for i, g in enumerate("DEF") for a in ("fast", "slow")}
    result = analyse_rl_trials(synthetic_trials(means))
    assert not result.interaction_significant
    assert result.excluded_goals == ()
    assert result.main is result.full
    assert "table_b8_1" not in thesis_tables(result)


def test_two_interacting_goals_are_both_found():
    means = {}
    for goal in "DEFGH":
        for algorithm in ("fast", "slow"):
            means[goal, algorithm] = 500 + (400 if algorithm == "slow" else 0)
    means["G", "slow"] = 500  # G and H show no algorithm effect
    means["H", "slow"] = 450
    excluded, elimination, resolved = find_interaction_goals(synthetic_trials(means, seed=2))
    assert set(excluded) == {"G", "H"}
    assert resolved
    assert elimination["step"].max() == 2
    result = analyse_rl_trials(synthetic_trials(means, seed=2))
    tables = thesis_tables(result)
    assert {"table_b8_1", "table_b8_2"} <= set(tables)
    second = f"table_b8_2_{result.excluded_goals[1].lower()}"
    assert second in tables


def test_unequal_run_counts_are_analysed():
    trials = load_thesis_rl_trials()
    trials = trials[~((trials["learning_goal"] == "B1") & (trials["run"] > 6))]
    result = analyse_rl_trials(trials)
    assert result.excluded_goals == ("A2",)
    assert result.main_descriptives.at["Dynamic_AS | B1", "N"] == 6


def test_regenerated_source_missing_says_to_run_notebook_07(tmp_path):
    with pytest.raises(FileNotFoundError, match="07_rl_adaptation"):
        load_trials_source("regenerated", data_out=tmp_path)


def test_regenerated_and_path_sources(tmp_path):
    trials = load_thesis_rl_trials()
    trials.to_csv(tmp_path / "rl_trials_regenerated.csv", index=False)
    regenerated, source = load_trials_source("regenerated", data_out=tmp_path)
    assert source == "synthetic" and len(regenerated) == 100
    own, source = load_trials_source(str(tmp_path / "rl_trials_regenerated.csv"), data_out=tmp_path)
    assert source == "user" and own["trials"].sum() == trials["trials"].sum()


def test_bad_trials_file_is_named(tmp_path):
    path = tmp_path / "bad.csv"
    path.write_text("learning_goal,run,algorithm,trials\nA,1,x,12\nB,1,x,ten\n")
    with pytest.raises(ValueError, match="bad.csv.*'trials'"):
        read_trials_table(path)
    path.write_text("learning_goal,run,trials\nA,1,12\n")
    with pytest.raises(ValueError, match="bad.csv.*missing column"):
        read_trials_table(path)
    path.write_text("learning_goal,run,algorithm,trials\nA,1,x,12\nA,1,x,13\nB,1,y,3\n")
    with pytest.raises(ValueError, match="more than once"):
        read_trials_table(path)
