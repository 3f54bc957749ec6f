"""Bounds on the shoulder cells the arm model can reach (data_synth.feasibility)."""

from __future__ import annotations

import numpy as np
import pytest

from data_synth.cohort import cohort_draws
from data_synth.feasibility import bhatia_davis_sd, reachable_angles, shoulder_feasibility


def test_bhatia_davis_bound_is_attained_by_values_at_the_ends():
    values = np.array([0.0] * 3 + [10.0] * 1)  # mean 2.5 in [0, 10]
    assert bhatia_davis_sd(0.0, 10.0, values.mean(), len(values)) == pytest.approx(values.std(ddof=1))
    rng = np.random.default_rng(0)
    inside = rng.uniform(0.0, 10.0, size=(200, 4))
    bounds = [bhatia_davis_sd(0.0, 10.0, row.mean(), 4) for row in inside]
    assert np.all(inside.std(axis=1, ddof=1) <= np.array(bounds) + 1e-12)
    assert np.isnan(bhatia_davis_sd(0.0, 10.0, 11.0, 4))
    with pytest.raises(ValueError, match="at least 2"):
        bhatia_davis_sd(0.0, 1.0, 0.5, 1)


def test_reachable_postures_put_the_hand_on_the_target_below_the_horizontal():
    subject, _ = cohort_draws(0).subject("C01")
    angles = reachable_angles(subject, "FC", elbow_mean=138.0, elbow_sd=12.0)
    assert len(angles) > 100
    # thesis form: 0 = upper arm horizontal, so every kept SE lies above 0 (the arm below the shoulder's plane)
    assert angles["SE FA"].min() > 0.0
    # the published control mean at FC (21.1 deg) is among the reachable postures
    assert angles["SE FA"].min() < 21.1 < angles["SE FA"].max()


def test_stroke_shoulder_flexion_spread_at_the_ipsilateral_target_is_out_of_reach():
    table = shoulder_feasibility(groups=["stroke"], targets=["FIL"]).set_index("measure")
    se = table.loc["SE FA"]
    # the humerus of a hand on the far ipsilateral target cannot hang: SE stays below about 65 deg, so 16 subject
    # means cannot spread as widely as Table 1's 39.6 deg (accepted from 33.7 deg)
    assert se["high"] < 70.0
    assert se["sd_max"] < se["sd"] - se["sd_tol"]
    assert not se["sd_reachable"] and se["mean_reachable"]
    assert table.loc["SA FA", "both_reachable"]


def test_the_stroke_shoulder_flexion_spread_at_far_centre_needs_the_elbow_spread():
    with_mean_elbow = shoulder_feasibility(groups=["stroke"], targets=["FC"], elbow_span_sd=0.0).set_index("measure")
    with_spread = shoulder_feasibility(groups=["stroke"], targets=["FC"]).set_index("measure")
    accepted = with_spread.loc["SE FA", "sd"] - with_spread.loc["SE FA", "sd_tol"]
    # every subject at the group's published elbow angle: SE cannot spread as widely as Table 1's 38.5 deg
    assert with_mean_elbow.loc["SE FA", "sd_max"] < accepted < with_spread.loc["SE FA", "sd_max"]
