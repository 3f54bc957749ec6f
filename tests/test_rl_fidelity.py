"""The open choices of the adaptation experiment: settings, the adaptive ε at work, paired runs, goal grouping."""

import dataclasses

import numpy as np
import pandas as pd
import pytest

from stgmm_lib.rl.adaptation import AdaptationTask, run_dynamic_as
from stgmm_lib.rl.experiment import ExperimentSetup, flange_position, procedure_arguments, procedure_seed
from stgmm_lib.rl.pairing import paired_differences, pairing_summary, pairing_test
from stgmm_lib.rl.reachability import cartesian_non_principal, grouping_table, swapped_non_principal
from stgmm_lib.rl.sensitivity import THESIS_ROW, closest_variant, run_sensitivity, sensitivity_table
from stgmm_lib.rl.settings import (
    DEFAULT_SETTINGS,
    DYNAMIC_ONLY_FIELDS,
    SETTINGS_VARIANTS,
    THESIS_TABLE_2_MOC,
    AdaptationSettings,
    start_return,
)
from stgmm_lib.robot import LEARNING_GOALS, RV2F
from stgmm_lib.thesis import load_thesis_rl_trials

NON_PRINCIPAL = (0, 3, 5)  # J1, J4, J6


@pytest.fixture(scope="module")
def setup(trajectory):
    return ExperimentSetup(trajectory, 0.05, np.array(THESIS_TABLE_2_MOC), NON_PRINCIPAL)


def test_start_return_is_the_discounted_return_of_standing_still():
    d0, gamma = 64.0, 0.9
    assert start_return(d0, gamma) == pytest.approx(-sum(d0 * gamma**k for k in range(2000)))
    with pytest.raises(ValueError, match="gamma"):
        start_return(10.0, 1.0)


def test_settings_validate_and_variants_differ_from_the_default():
    for field, bad in (("initial_value", "optimistic"), ("epsilon_timing", "never"), ("epsilon_scale_mm", -1.0),
                       ("entrance_order", "random"), ("trace", "dutch"), ("max_steps", 0)):
        with pytest.raises(ValueError, match=field):
            dataclasses.replace(DEFAULT_SETTINGS, **{field: bad})
    assert SETTINGS_VARIANTS["default"] == DEFAULT_SETTINGS
    for name, settings in SETTINGS_VARIANTS.items():
        changed = settings.changes_from(DEFAULT_SETTINGS)
        assert (name == "default") == (not changed)
        if name not in ("default", "previous"):
            assert len(changed) == 1, name
    assert set(DYNAMIC_ONLY_FIELDS) < {f.name for f in dataclasses.fields(AdaptationSettings)}


def test_procedure_arguments_follow_the_settings(setup):
    task = setup.task("A2")
    dynamic = procedure_arguments(setup, task, "Dynamic_AS")
    assert dynamic["initial_value"] == pytest.approx(-task.start_distance_mm / 0.1)
    assert dynamic["value_unit_mm"] == pytest.approx(task.start_distance_mm)
    assert dynamic["order"] == (1, 4, 2)  # thesis Table 2: J2, J5, J3
    assert dynamic["trace"] == "accumulating" and dynamic["epsilon_timing"] == "per_step"
    previous = procedure_arguments(setup, task, "Static_AS", SETTINGS_VARIANTS["previous"])
    assert previous["initial_value"] == 0.0 and previous["trace"] == "replacing"
    def first(algorithm, common):
        return np.random.default_rng(procedure_seed(0, "A2", algorithm, 3, common=common)).random()

    assert first("Static_AS", True) == first("Dynamic_AS", True)
    assert first("Static_AS", False) != first("Dynamic_AS", False)


def _rises_after_every_expansion(result):
    eps = result.epsilons
    for trial, _ in result.events:
        before = np.median(eps[max(0, trial - 50):trial])
        after = eps[trial:trial + 50].max()
        assert after > 1.5 * before, (trial, before, after)


def test_epsilon_rises_after_every_expansion_and_falls_as_learning_settles(setup):
    """Eqs. 4.1-4.2 per SARSA step on values in units of d0: each added joint raises ε above what it was just
    before, and ε comes down again once the values settle."""
    task = setup.task("A2")
    arguments = procedure_arguments(setup, task, "Dynamic_AS", DEFAULT_SETTINGS)
    result = run_dynamic_as(task, random_state=3, greedy_random_state=4, **arguments)
    assert result.converged and result.events
    _rises_after_every_expansion(result)
    eps, last = result.epsilons, result.events[-1][0]
    assert eps[-1] < 0.5 * eps[last:].max()


def test_epsilon_rises_after_expansions_without_a_floor(setup):
    """The rise comes from eq. 4.2 itself (its MoC factor grows), not only from the floor."""
    task = setup.task("A2")
    arguments = procedure_arguments(setup, task, "Dynamic_AS", SETTINGS_VARIANTS["no epsilon floor"])
    result = run_dynamic_as(task, random_state=3, greedy_random_state=4, max_trials=500, **arguments)
    assert len(result.events) == 3
    _rises_after_every_expansion(result)


def test_paired_runs_of_table_b4_1():
    thesis = load_thesis_rl_trials()
    wide = paired_differences(thesis)
    assert wide.loc[("B1", 2), "difference"] == 6001 and wide.loc[("B1", 7), "difference"] == 6000
    principal = ["B1", "B2", "C1", "C2"]
    test = pairing_test(thesis, principal, value=6000, tolerance=7, n_permutations=2000, seed=0)
    assert test.observed == 15 and test.runs == 40
    assert test.expected_independent < 3 and test.p_value < 0.001
    summary = pairing_summary(thesis)
    assert summary.loc["A2", "difference min"] >= -9 and summary.loc["A2", "difference max"] <= 9


def test_pairing_of_independent_runs_is_not_flagged():
    rng = np.random.default_rng(0)
    rows = [(g, a, r, int(rng.normal(6800 if a == "Static_AS" else 800, 120)))
            for g in ("B1", "C1") for a in ("Dynamic_AS", "Static_AS") for r in range(1, 11)]
    trials = pd.DataFrame(rows, columns=["goal", "algorithm", "run", "trials"])
    test = pairing_test(trials, ["B1", "C1"], value=6000, tolerance=7, n_permutations=500, seed=1)
    assert test.p_value > 0.01


def test_grouping_readings(trajectory):
    assert swapped_non_principal(THESIS_TABLE_2_MOC, 0, 1) == (1, 3, 5)  # J1 <-> J2: J2, J4, J6
    plane = np.column_stack([np.linspace(0, 300, 20), np.sin(np.linspace(0, 3, 20)) * 100, np.full(20, 50.0)])
    directions = cartesian_non_principal(plane)
    np.testing.assert_allclose(np.abs(directions[:, 0]), [0, 0, 1], atol=1e-9)
    goals = {g: LEARNING_GOALS[g] for g in ("B1", "A2")}
    table = grouping_table(trajectory[-1], goals, flange_position, RV2F().joint_limits,
                           joint_readings={"kit": NON_PRINCIPAL}, direction_readings={"z": directions},
                           tolerance_mm=10.0)
    assert table.loc["kit", "B1"] <= 10.0 < table.loc["kit", "A2"]
    assert table.loc["z", "A2"] <= 10.0 < table.loc["z", "B1"]
    assert table.loc["z", "goals inside"] == "A2"


def test_sensitivity_table_beside_the_thesis(setup, tmp_path):
    variants = {"default": DEFAULT_SETTINGS, "one greedy success": SETTINGS_VARIANTS["one greedy success"],
                "model order": SETTINGS_VARIANTS["model order"]}
    kwargs = dict(variants=variants, goals=("C1",), n_runs=2, seed=1, n_jobs=1, cache_dir=tmp_path, progress=False)
    trials = run_sensitivity(setup, **kwargs)
    assert set(trials["variant"]) == set(variants) and len(trials) == 3 * 2 * 2
    default_static = trials[(trials["variant"] == "default") & (trials["algorithm"] == "Static_AS")]
    reused = trials[(trials["variant"] == "model order") & (trials["algorithm"] == "Static_AS")]
    assert default_static["trials"].tolist() == reused["trials"].tolist()  # Dynamic_AS-only change
    assert len(list(tmp_path.glob("rl_sensitivity_*.csv"))) == 5  # model order: Dynamic_AS only
    again = run_sensitivity(setup, **kwargs)
    pd.testing.assert_frame_equal(trials, again)
    table = sensitivity_table(trials, load_thesis_rl_trials(), needs_principal=(), variants=variants)
    assert table.index[0] == THESIS_ROW and table.loc[THESIS_ROW, "C1 S mean"] == pytest.approx(6801.6)
    assert table.loc["default", "C1 D mean"] == trials.query("variant == 'default' and "
                                                             "algorithm == 'Dynamic_AS'")["trials"].mean()
    assert closest_variant(table) in variants


def test_epsilon_lemma_numbers_refute_the_printed_bounds():
    from stgmm_lib.thesis import CHAPTER_4_ERRATA, epsilon_lemma_numbers

    numbers = epsilon_lemma_numbers(steps=2000)
    assert numbers["f(0)"] == 0.0
    assert numbers["epsilon after steps"] == pytest.approx(numbers["floor"])
    assert numbers["sum of epsilon"] == pytest.approx(numbers["sum of epsilon limit"], abs=2000 * numbers["floor"] + 1e-9)
    assert numbers["sum of alpha squared"] == 2000 * 0.25
    assert any("2.11" in e.where for e in CHAPTER_4_ERRATA)
