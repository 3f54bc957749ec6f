"""Tests of the zero-phase filter, dropped-sample filling, speeds, reach segmentation, scaling and GRNN resampling."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import signal
from scipy.optimize import brentq

from g4_files import FS, minimum_jerk, reach_frame, write
from stgmm_lib.stroke.recordings import load_recording
from stgmm_lib.stroke.signals import (
    SegmentationError,
    butterworth_sos,
    design_cutoff_hz,
    fill_dropped,
    grnn_resample,
    lowpass,
    scale_to_unit,
    segment_reach,
    tangential_velocity,
    zero_phase_gain,
)


def _minus_3db(gain) -> float:
    return brentq(lambda f: gain(f) - 1 / np.sqrt(2), 0.5, 30.0)


@pytest.mark.parametrize("order", [2, 4])
def test_zero_phase_filter_is_minus_3db_at_6hz(order):
    assert _minus_3db(lambda f: zero_phase_gain([f], FS, order=order)[0]) == pytest.approx(6.0, abs=1e-6)
    # the uncorrected design would be -3 dB well below 6 Hz after the forward-backward pass
    naive = signal.butter(order, 6.0, fs=FS, output="sos")
    naive_point = _minus_3db(lambda f: abs(signal.sosfreqz(naive, worN=[f], fs=FS)[1][0]) ** 2)
    assert naive_point < 5.5
    assert design_cutoff_hz(6.0, FS, order=order) > 6.0


def test_filtfilt_attenuates_measured_sines_as_designed():
    t = np.arange(4000) / FS
    for f in (1.0, 6.0, 15.0):
        y = lowpass(np.sin(2 * np.pi * f * t), FS)
        amplitude = np.sqrt(2) * np.std(y[500:-500])
        assert amplitude == pytest.approx(zero_phase_gain([f], FS)[0], abs=0.005)
        if f == 6.0:
            assert amplitude == pytest.approx(1 / np.sqrt(2), abs=0.005)
    # zero phase: the filtered 2 Hz sine peaks where the input peaks
    x = np.sin(2 * np.pi * 2.0 * t)
    y = lowpass(x, FS)
    lag = np.argmax(np.correlate(y[500:-500], x[500:-500], "full")) - (len(x) - 1001)
    assert lag == 0


def test_lowpass_validates_input():
    with pytest.raises(ValueError, match="NaN"):
        lowpass(np.array([0.0, np.nan] * 20), FS)
    with pytest.raises(ValueError, match="at least"):
        lowpass(np.zeros(5), FS)
    with pytest.raises(ValueError, match="cutoff_hz"):
        butterworth_sos(70.0, FS)


def test_fill_dropped_interpolates_positions_and_orientations_across_the_seam(tmp_path):
    frame = reach_frame(240)
    truth = frame.copy()
    frame.iloc[150:156, 1:] = 0.0
    rec = load_recording(write(frame, tmp_path / "g4_ILDAkS1T1PRE.csv"))
    filled = fill_dropped(rec)
    assert filled.dropped.sum() == 6  # mask kept
    np.testing.assert_allclose(filled.positions[150:156, 1, 0], truth.loc[150:155, "M2_x"], atol=0.5)
    roll_error = (filled.orientations[150:156, 0, 2] - truth.loc[150:155, "M1_roll"].to_numpy() + 180) % 360 - 180
    assert np.abs(roll_error).max() < 1.0  # short way round the +-180 deg seam
    assert np.all(np.abs(filled.orientations) <= 180.0)
    assert fill_dropped(load_recording(write(truth, tmp_path / "g4_ILDAkS1T2PRE.csv"))).dropped.sum() == 0


def test_tangential_velocity_of_uniform_motion():
    t = np.arange(50) / FS
    positions = np.stack([3.0 * t, 4.0 * t, np.zeros_like(t)], axis=1)
    np.testing.assert_allclose(tangential_velocity(positions, FS), 5.0)
    stacked = np.stack([positions, 2 * positions], axis=1)
    assert tangential_velocity(stacked, FS).shape == (50, 2)
    with pytest.raises(ValueError, match="shape"):
        tangential_velocity(np.zeros((10, 2)), FS)


def _speeds(noise_cm=0.0, seed=0, start=120, stop=240, n=480):
    frame = reach_frame(n, start=start, stop=stop, seed=seed, noise_cm=noise_cm)
    positions = frame[[f"M{k}_{c}" for k in (2, 3) for c in "xyz"]].to_numpy().reshape(-1, 2, 3)
    speed = tangential_velocity(lowpass(positions, FS), FS)
    return speed[:, 0], speed[:, 1]


def test_segment_reach_matches_the_10_percent_rule_of_a_minimum_jerk_profile():
    n, start, stop = 480, 120, 240
    m2, m3 = _speeds()
    seg = segment_reach(m2, m3)
    # analytic minimum-jerk speed is 10 % of peak at s = 0.0635 and 0.9365 of the movement
    s = np.arange(n) - start
    exact_speed = np.gradient(minimum_jerk(n, start, stop))
    above = np.flatnonzero(exact_speed >= 0.1 * exact_speed.max())
    assert abs(seg.onset - above[0]) <= 2 and abs(seg.offset - above[-1]) <= 2
    assert abs(seg.split - (start + stop) // 2) <= 3
    assert seg.onset < seg.split < seg.offset
    assert m2[seg.onset] >= seg.threshold > m2[seg.onset - 1]
    assert m2[seg.offset] >= seg.threshold > m2[seg.offset + 1]
    assert s.size == n


def test_segment_reach_is_robust_to_g4_noise():
    ref = segment_reach(*_speeds())
    for seed in range(5):
        seg = segment_reach(*_speeds(noise_cm=0.2, seed=seed))
        assert abs(seg.onset - ref.onset) <= 3 and abs(seg.offset - ref.offset) <= 3


def test_segment_reach_failures():
    m2, m3 = _speeds()
    with pytest.raises(SegmentationError, match="onset not recorded"):
        segment_reach(m2[150:], m3[150:])  # recording starts during the reach
    with pytest.raises(SegmentationError, match="end not recorded"):
        segment_reach(m2[:200], m3[:200])  # recording stops during the reach
    with pytest.raises(SegmentationError, match="does not move"):
        segment_reach(np.zeros(100), np.zeros(100))
    with pytest.raises(ValueError, match="equal length"):
        segment_reach(np.zeros(100), np.zeros(99))


def test_segment_reach_without_submovements_has_no_split():
    x = np.concatenate([np.zeros(20), np.sin(np.linspace(0, np.pi, 60)), np.zeros(20)])
    seg = segment_reach(x, x)
    assert seg.split is None


def test_scale_to_unit_is_eq_3_3():
    x = np.array([10.0, 30.0, 20.0, 50.0])
    np.testing.assert_allclose(scale_to_unit(x), [-1.0, 0.0, -0.5, 1.0])
    with pytest.raises(ValueError, match="constant"):
        scale_to_unit(np.ones(5))
    with pytest.raises(ValueError, match="1-D"):
        scale_to_unit(np.ones((2, 2)))


def test_grnn_resample_is_nadaraya_watson():
    rng = np.random.default_rng(0)
    t = np.sort(rng.uniform(0, 1, 30))
    x = np.sin(3 * t)
    t_new = np.linspace(0, 1, 7)
    sigma = 0.05
    w = np.exp(-((t_new[:, None] - t[None, :]) ** 2) / (2 * sigma**2))
    np.testing.assert_allclose(grnn_resample(t, x, t_new, sigma), (w @ x) / w.sum(axis=1))
    both = grnn_resample(t, np.stack([x, 2 * x], axis=1), t_new, sigma)
    np.testing.assert_allclose(both[:, 1], 2 * both[:, 0])


def test_grnn_default_bandwidth_resamples_a_smooth_trajectory_accurately():
    for n in (80, 240):  # a control-length and a stroke-length movement onto 100 points
        t = np.linspace(0, 1, n)
        x = scale_to_unit(minimum_jerk(n, 0, n - 1))
        t_new = np.linspace(0, 1, 100)
        y = grnn_resample(t, x, t_new)
        exact = 2 * (10 * t_new**3 - 15 * t_new**4 + 6 * t_new**5) - 1
        interior = slice(5, 95)
        assert np.max(np.abs(y[interior] - exact[interior])) < 0.01
        assert np.max(np.abs(y - exact)) < 0.05  # boundary bias stays small
    with pytest.raises(ValueError, match="sigma"):
        grnn_resample(t, x, t_new, sigma=0.0)
    with pytest.raises(ValueError, match="shape"):
        grnn_resample(t, x[:-1], t_new)
