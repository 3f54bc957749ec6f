"""The adaptation task, Static_AS and Dynamic_AS (thesis 4.2-4.3), and the experiment driver."""

import math

import numpy as np
import pytest

from stgmm_lib.rl.action_space import EPSILON_FLOOR, AdaptiveEpsilon, JointActions, PlateauDetector, expansion_order
from stgmm_lib.rl.adaptation import AdaptationTask, adapted_trajectory, run_dynamic_as, run_static_as
from stgmm_lib.rl.experiment import ExperimentSetup, flange_position, run_experiment, run_procedure, table_b4_1
from stgmm_lib.rl.settings import THESIS_TABLE_2_MOC as THESIS_MOC
from stgmm_lib.robot import LEARNING_GOALS, RV2F

NON_PRINCIPAL = (0, 3, 5)  # J1, J4, J6


def make_task(trajectory, goal, **kwargs):
    return AdaptationTask(trajectory, goal, flange_position, RV2F().joint_limits, name="test", **kwargs)


def test_adaptive_epsilon_hand_computed_step():
    eps = AdaptiveEpsilon(THESIS_MOC, NON_PRINCIPAL, epsilon0=0.1, delta=0.3)
    assert eps.active_moc == pytest.approx(0.0529)
    f = (1 - math.exp(-2.0)) / (1 + math.exp(-2.0)) * 0.0529  # eq. 4.2 with |dQ| = 2
    assert eps.information(-2.0) == pytest.approx(f)
    assert eps.update(2.0) == pytest.approx(0.7 * 0.1 + 0.3 * f)  # eq. 4.1
    assert eps.update(0.0) == pytest.approx(0.7 * (0.7 * 0.1 + 0.3 * f))


def test_adaptive_epsilon_stays_in_open_unit_interval():
    rng = np.random.default_rng(0)
    eps = AdaptiveEpsilon(THESIS_MOC, range(6), epsilon0=0.5, delta=0.3)
    values = [eps.update(change) for change in rng.choice([0.0, 1e-3, 5.0, 1e6], size=2000)]
    assert min(values) > 0.0 and max(values) < 1.0
    for _ in range(200):
        assert EPSILON_FLOOR <= eps.update(1e9) < 1.0
    for _ in range(5000):
        assert 0.0 < eps.update(0.0)


def test_adaptive_epsilon_validates():
    with pytest.raises(ValueError, match="sum"):
        AdaptiveEpsilon([0.5] * 6, NON_PRINCIPAL)
    with pytest.raises(ValueError, match="delta"):
        AdaptiveEpsilon(THESIS_MOC, NON_PRINCIPAL, delta=1.0)


def test_expansion_order_is_highest_mu_first():
    assert expansion_order(THESIS_MOC, NON_PRINCIPAL) == (1, 4, 2)  # J2, J5, J3
    assert expansion_order([4.01, 24.61, 47.94, 0.02, 23.41, 0.02], NON_PRINCIPAL) == (4, 1, 2)


def test_joint_actions():
    assert JointActions.allowed([3, 0]).tolist() == [0, 1, 6, 7]
    assert JointActions.joint_of(7) == 3
    with pytest.raises(ValueError, match="0-based"):
        JointActions.allowed([6])


def test_plateau_detector():
    detector = PlateauDetector(window=10, band=150.0)
    assert not any(detector.update(-1000.0 + 500 * k) for k in range(10))  # improving
    detector.reset()
    flags = [detector.update(-5000.0 + (50 if k % 2 else -50)) for k in range(10)]
    assert flags == [False] * 9 + [True]
    detector.reset()
    flags = [detector.update(-5000.0, reached=(k == 3)) for k in range(10)]
    assert not any(flags)  # the goal was reached in the window: not a non-converging trend


def test_adapted_trajectory_keeps_start_and_shifts_end(trajectory):
    offset = np.radians([5.0, -3.0, 0.0, 0.0, 2.0, 0.0])
    adapted = adapted_trajectory(trajectory, offset)
    np.testing.assert_allclose(adapted[0], trajectory[0])
    np.testing.assert_allclose(adapted[-1], trajectory[-1] + offset)


def test_dynamic_as_adds_joints_in_mu_order(trajectory):
    task = make_task(trajectory, [2000.0, 0.0, 0.0], max_steps=5)  # out of reach: every expansion happens
    result = run_dynamic_as(task, initial_joints=NON_PRINCIPAL, moc=THESIS_MOC, random_state=0, window=20,
                            max_trials=200)
    assert not result.converged and result.trials == 200
    assert [text for _, text in result.events] == ["J2 added", "J5 added", "J3 added"]
    assert result.active_joints == tuple(range(6))
    assert result.n_active[0] == 3 and result.n_active[-1] == 6
    assert np.all(np.diff(result.n_active) >= 0)
    assert np.all((result.epsilons > 0) & (result.epsilons < 1))


def test_static_as_aborts_at_2000_and_restarts(trajectory):
    task = make_task(trajectory, [2000.0, 0.0, 0.0], max_steps=2)
    result = run_static_as(task, initial_joints=NON_PRINCIPAL, random_state=0, max_trials=4100)
    assert [trial for trial, _ in result.events] == [2000, 4000]
    assert all(text.startswith("abort and restart with J") for _, text in result.events)
    assert result.trials == 4100 and not result.converged
    np.testing.assert_array_equal(result.n_active[[0, 1999, 2000, 3999, 4000]], [3, 3, 4, 4, 5])
    added = {int(text.split("J")[-1].split()[0]) - 1 for _, text in result.events}
    assert added <= {1, 2, 4}


def test_static_as_adds_random_joints(trajectory):
    task = make_task(trajectory, [2000.0, 0.0, 0.0], max_steps=1)
    first = {run_static_as(task, initial_joints=NON_PRINCIPAL, random_state=s, abort_after=2, max_trials=3).events[0][1]
             for s in range(12)}
    assert len(first) > 1


def test_side_goal_is_learned_within_non_principal_joints(trajectory):
    task = make_task(trajectory, LEARNING_GOALS["B1"])
    for run in (run_dynamic_as(task, initial_joints=NON_PRINCIPAL, moc=THESIS_MOC, random_state=1),
                run_static_as(task, initial_joints=NON_PRINCIPAL, random_state=1)):
        assert run.converged and not run.events
        assert run.final_error_mm <= task.tolerance_mm
        assert run.final_error_mm == pytest.approx(task.end_error_mm(run.offset_rad))
        assert np.all(run.offset_rad[[1, 2, 4]] == 0.0)  # principal joints untouched


def test_high_goal_needs_a_principal_joint(trajectory):
    task = make_task(trajectory, LEARNING_GOALS["A2"])
    dynamic = run_dynamic_as(task, initial_joints=NON_PRINCIPAL, moc=THESIS_MOC, random_state=2)
    assert dynamic.converged and dynamic.events[0][1] == "J2 added"
    assert dynamic.final_error_mm <= task.tolerance_mm


def test_experiment_is_reproducible_and_independent_of_n_jobs(trajectory):
    setup = ExperimentSetup(trajectory, 0.05, np.array(THESIS_MOC), NON_PRINCIPAL)
    kwargs = dict(goals=("C1", "B1"), n_runs=2, seed=5, setup=setup, validate=False, progress=False)
    serial = run_experiment(n_jobs=1, **kwargs)
    parallel = run_experiment(n_jobs=2, **kwargs)
    assert list(serial.columns[:7]) == ["goal", "algorithm", "run", "trials", "converged", "final_error_mm",
                                        "active_joints"]
    assert len(serial) == 8 and serial["converged"].all()
    assert serial["goal"].tolist()[:4] == ["B1"] * 4  # thesis order
    assert serial.equals(parallel)
    wide = table_b4_1(serial)
    assert wide.index[0] == "B1 | 1" and list(wide.columns) == ["Dynamic_AS", "Static_AS"]


def test_learned_reach_is_executed_in_pybullet(trajectory):
    setup = ExperimentSetup(trajectory, 0.05, np.array(THESIS_MOC), NON_PRINCIPAL)
    outcome = run_procedure(setup, "C1", "Dynamic_AS", 1, seed=0)
    assert outcome.result.converged
    assert outcome.pybullet_reached
    assert outcome.pybullet_error_mm == pytest.approx(outcome.result.final_error_mm, abs=0.5)


def test_experiment_validates_names():
    with pytest.raises(ValueError, match="goals"):
        run_experiment(goals=("Z9",), n_runs=1, setup=ExperimentSetup(np.zeros((2, 6)), 0.1, np.ones(6), (0,)))


def test_adapted_trajectory_ramp_is_minimum_jerk(trajectory):
    offset = np.radians([2.0, -1.0, 0.5, 0.0, 3.0, -2.0])
    adapted = adapted_trajectory(trajectory, offset)
    tau = np.linspace(0.0, 1.0, len(trajectory))
    ramp = (adapted - trajectory)[:, 0] / offset[0]
    np.testing.assert_allclose(ramp, 10 * tau**3 - 15 * tau**4 + 6 * tau**5, atol=1e-12)
    with pytest.raises(ValueError, match="N >= 2"):
        adapted_trajectory(trajectory[:1], offset)


def _trials_frame(rows):
    import pandas as pd

    return pd.DataFrame(rows, columns=["goal", "algorithm", "run", "trials"])


def test_means_beside_thesis_and_hypotheses():
    from stgmm_lib.rl.comparison import hypotheses_table, hypothesis_verdicts, mean_trials, means_beside_thesis

    ours = _trials_frame([("A2", "Dynamic_AS", 1, 300), ("A2", "Dynamic_AS", 2, 500), ("A2", "Static_AS", 1, 2400),
                          ("A2", "Static_AS", 2, 4400), ("B1", "Dynamic_AS", 1, 10), ("B1", "Static_AS", 1, 12)])
    thesis = _trials_frame([("A2", "Dynamic_AS", 1, 700), ("A2", "Static_AS", 1, 710), ("B1", "Dynamic_AS", 1, 800),
                            ("B1", "Static_AS", 1, 6800)]).rename(columns={"goal": "learning_goal"})
    assert mean_trials(ours, ["A2"], "Static_AS") == 3400.0
    assert np.isnan(mean_trials(ours, ["C2"], "Static_AS"))
    side = means_beside_thesis(ours, thesis, needs_principal=["A2"])
    assert list(side.index) == ["Dynamic_AS | B1", "Static_AS | B1", "Dynamic_AS | A2", "Static_AS | A2"]  # B4.1 order
    assert side.loc["Static_AS | A2", "trials mean (simulation)"] == 3400.0
    assert side.loc["Static_AS | A2", "trials sd (simulation)"] == pytest.approx(np.std([2400, 4400], ddof=1))
    assert side.loc["Dynamic_AS | B1", "trials mean (thesis)"] == 800.0
    assert side["needs principal joints (simulation)"].tolist() == [False, False, True, True]
    assert side["needs principal joints (thesis)"].tolist() == [True, True, False, False]
    h = hypotheses_table(ours, thesis, needs_principal=["A2"])
    assert h.loc["Dynamic_AS | principal goals", "simulation"] == 400.0
    assert h.loc["Static_AS | non-principal goals", "simulation"] == 12.0
    assert h.loc["Static_AS | principal goals", "thesis"] == 6800.0  # thesis: B1 needs principal joints
    assert h.loc["Dynamic_AS | non-principal goals", "thesis"] == 700.0  # thesis: A2 does not
    assert hypothesis_verdicts(h) == {"H1": True, "H2": True}
    assert hypothesis_verdicts(h, "thesis") == {"H1": True, "H2": True}
    swapped = hypotheses_table(ours, thesis, needs_principal=["B1"])
    assert hypothesis_verdicts(swapped) == {"H1": True, "H2": False}
    with pytest.raises(ValueError, match="lacks the columns"):
        means_beside_thesis(ours.drop(columns="trials"), thesis, needs_principal=["A2"])
    with pytest.raises(ValueError, match="no column"):
        hypothesis_verdicts(h, "report")
