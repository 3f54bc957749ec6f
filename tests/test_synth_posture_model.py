"""The synthetic reach's posture model (data_synth.movements, data_synth.reaching): the shoulder under a spastic
catch, the compensation effect, the upper-arm limit, and the fast planned outcomes the calibration fits."""

from __future__ import annotations

import numpy as np
import pytest

from data_synth.arm_model import forward_kinematics
from data_synth.calibrate import cohort_moments, load_targets, trial_outcomes
from data_synth.cohort import TARGETS, cohort_draws, simulate_reach, subject_finals
from data_synth.movements import (
    COMPENSATED_EFFECTS,
    MIN_HUMERUS_DOWN,
    GeneratorParameters,
    final_postures,
    posture_draws,
    subject_effects,
)
from data_synth.reaching import FS_HZ, elbow_when_others_stop


@pytest.fixture(scope="module")
def draws():
    return cohort_draws(0)


def _caught_trial(draws):
    """The first protocol trial of a subject with Biceps MAS 2 (a long catch), its plan and trajectory."""
    subject, style = next(draws.subject(sid) for sid in draws.all_subjects["subject_id"]
                          if draws.subject(sid)[1].biceps_mas == 2.0)
    trials = draws.trials(subject, trials_per_target=1)
    (s, t, target), final = trials[1], subject_finals(GeneratorParameters.load(), subject, style, trials)[1]
    return subject, target, final, simulate_reach(subject, style, final, s, t, target)


def test_shoulder_waits_for_the_caught_elbow(draws):
    """Under a catch the shoulder stops where it points the hand at the target with the elbow angle of that moment,
    then follows the completing extension to the final posture: the hand approaches the target along the
    shoulder-target line and ends where the final posture puts it."""
    subject, target, final, (_, plan, q, pose, (_, _, offset), duration) = _caught_trial(draws)
    assert plan.elbow_catch is not None and plan.shoulder_stop is not None
    e_stop = elbow_when_others_stop(plan)
    assert e_stop < plan.final["elbow_extension"] - 3.0  # the catch holds the elbow back
    # the other joints stop at tau_others = 1 (see reach_trajectory); the frame nearest it
    delay, _, hold = plan.elbow_catch
    span = 1.0 + delay + plan.reach_fraction * hold / (1.0 - hold)
    stop_frame = int(round((plan.rest_s + duration / span) * FS_HZ))
    for k, v in plan.shoulder_stop.items():
        assert q[k][stop_frame] == pytest.approx(v, abs=0.5), k
        assert q[k][-1] == pytest.approx(plan.final[k], abs=1e-6), k
    assert q["elbow_extension"][stop_frame] == pytest.approx(e_stop, abs=0.5)
    # at the stop the grasp point lies on the shoulder-target line
    to_grasp = pose.grasp[stop_frame] - pose.centres["shoulder"][stop_frame]
    to_target = subject.targets[target] - pose.centres["shoulder"][stop_frame]
    cosine = to_grasp @ to_target / np.linalg.norm(to_grasp) / np.linalg.norm(to_target)
    assert np.degrees(np.arccos(min(cosine, 1.0))) < 1.0
    # the hand ends where the final posture puts it (no overshoot from the completing extension)
    end = forward_kinematics(subject.geometry, {k: np.array([v]) for k, v in plan.final.items()})
    np.testing.assert_allclose(pose.grasp[-1], end.grasp[0], atol=0.05)
    # the 10 %-of-peak rule ends the movement in the stop's slow approach: the elbow and the shoulder at the offset
    # are those of the stop, not the final ones
    assert offset < stop_frame
    assert abs(q["elbow_extension"][offset] - e_stop) < 3.0 < plan.final["elbow_extension"] - e_stop
    for k, v in plan.shoulder_stop.items():
        assert abs(q[k][offset] - v) < 1.0, k


def test_planned_outcomes_match_the_simulated_offsets():
    """The calibration's fast outcomes (final postures, the shoulder at the stop under a catch) agree with the angles
    the 10 %-of-peak rule measures on the simulated reaches to a few degrees (the calibration's outer loop corrects
    the rest).

    The largest difference is a control's: with its coordination style (an early reach, a large shoulder share of the
    raise) C01's reaches to FCL end with a slow rotation of the upper arm that the forearm's speed hardly shows, so the
    rule stops them up to 20 deg of shoulder angle early; over this subset's two controls that is 9.6 deg of a cell,
    over the whole cohort (13 controls) 6.7 deg (SE FA, control, FIL).
    """
    params = GeneratorParameters.load()
    subjects = ["S01", "S02", "S05", "S09", "S12", "C01", "C04"]
    targets = load_targets()
    targets = targets[targets["measure"].isin(["EE FA", "SA FA", "SE FA"]) & (targets["statistic"] == "mean")]
    kw = dict(trials_per_target=2, subjects=subjects)
    planned = cohort_moments(trial_outcomes(params, **kw), targets)
    simulated = cohort_moments(trial_outcomes(params, simulate=True, **kw), targets)
    assert np.abs(planned - simulated).max() < 10.0
    assert np.median(np.abs(planned - simulated)) < 1.0


def test_compensation_effect_mixes_with_the_given_correlation():
    """Trunk, elbow and swivel effects are uncorrelated with the compensation effect within each group, so that a
    weight w gives mixed effects of SD 1 correlated w (trunk) and -w (elbow, swivel) with it."""
    subjects = cohort_draws(0).all_subjects
    z = subject_effects(subjects, 0)
    for group in ("stroke", "control"):
        g = z[(subjects["group"] == group).to_numpy()]
        np.testing.assert_allclose(g.mean(), 0.0, atol=1e-12)
        np.testing.assert_allclose(g.std(), 1.0)
        for name, sign in COMPENSATED_EFFECTS.items():
            assert abs(np.corrcoef(g["compensation"], g[name])[0, 1]) < 1e-12
            w = 0.8
            mixed = sign * w * g["compensation"] + np.sqrt(1 - w**2) * g[name]
            assert mixed.std() == pytest.approx(1.0)
            assert np.corrcoef(g["compensation"], mixed)[0, 1] == pytest.approx(sign * w)


def test_swivels_past_the_top_keep_the_upper_arm_down(draws):
    """Regression: a swivel near +-180 deg (elbow above the shoulder-target line) once passed the bisection's check,
    which omitted the sign of the upper arm's vertical direction, and left the upper arm pointing upward."""
    table = GeneratorParameters.load().table.copy()
    subject, style = draws.subject("S09")
    for swivel in (-185.0, 178.0):
        table["swivel_deg"], table["swivel_subject_sd_deg"] = swivel, 0.0
        final = final_postures(GeneratorParameters(table), subject, style, list(TARGETS) * 5,
                               posture_draws(subject)[0, :20])
        f, a = np.radians(final["shoulder_flexion"]), np.radians(final["shoulder_abduction"])
        down = 1.0 / np.sqrt(1.0 + np.tan(f) ** 2 + np.tan(a) ** 2)
        assert np.all(np.cos(f) > 0) and np.all(down >= MIN_HUMERUS_DOWN - 1e-6)
        assert np.all(np.abs(final["shoulder_flexion"]) < 90.0)
