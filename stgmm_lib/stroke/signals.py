"""Signal processing of G4 recordings: dropped samples, zero-phase low-pass, speeds, reach segmentation, scaling, GRNN.

Filtering (thesis 3.3.3)
------------------------
Trajectories are low-passed with a Butterworth filter at 6 Hz applied forward and backward
(:func:`scipy.signal.sosfiltfilt`), which cancels the phase lag. Running an order-``n`` filter twice squares its
magnitude response, ``|H_fb(f)| = |H(f)|**2``. A Butterworth filter designed with cutoff ``f_c`` is −3 dB at ``f_c``
for one pass, so forward-backward it would be −6 dB at ``f_c`` and −3 dB only at about ``0.80 f_c`` for ``n = 2``
(4.83 Hz instead of 6 Hz). The design compensates (Winter's correction for dual-pass filters): the bilinear-transform
Butterworth response is ``|H(f)|**2 = 1 / (1 + (tan(pi f / fs) / tan(pi f_d / fs))**(2 n))``, so requiring
``|H_fb(6 Hz)| = |H(6 Hz)|**2 = 1/sqrt(2)`` gives the design cutoff

    tan(pi f_d / fs) = tan(pi f_c / fs) / (sqrt(2) - 1)**(1 / (2 n)),

i.e. ``f_d = 7.45 Hz`` for ``f_c = 6 Hz``, ``fs = 120 Hz``, ``n = 2``. The filter actually applied is therefore an
effective 4th-order zero-phase low-pass whose −3 dB point is exactly 6 Hz (:func:`zero_phase_gain` evaluates it;
the tests check it numerically).

Dropped samples (all-zero rows, thesis 3.3.2) would be huge spikes for a filter, so :func:`fill_dropped` replaces them
first by linear interpolation between the neighbouring valid samples (orientations are unwrapped first so that an
interpolation never crosses the ±180° seam the long way round; leading or trailing gaps take the nearest valid
sample). Files with more than 10 % dropped samples are excluded before this step, so interpolated gaps are short.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from scipy import signal

from .recordings import Recording

__all__ = [
    "CUTOFF_HZ",
    "ONSET_FRACTION",
    "SegmentationError",
    "ReachSegmentation",
    "design_cutoff_hz",
    "butterworth_sos",
    "zero_phase_gain",
    "lowpass",
    "fill_dropped",
    "tangential_velocity",
    "segment_reach",
    "scale_to_unit",
    "grnn_resample",
]

CUTOFF_HZ = 6.0
"""Low-pass cutoff (−3 dB point of the zero-phase filter), Hz (thesis 3.3.3)."""

ONSET_FRACTION = 0.10
"""Onset/offset threshold as a fraction of the peak M2 tangential speed (thesis 3.3.3)."""


def _check_filter_args(fs: float, cutoff_hz: float, order: int) -> None:
    if not fs > 0:
        raise ValueError(f"sampling rate fs must be positive, got {fs}")
    if not 0 < cutoff_hz < fs / 2:
        raise ValueError(f"cutoff_hz must lie in (0, fs/2) = (0, {fs / 2:g}) Hz, got {cutoff_hz}")
    if int(order) != order or order < 1:
        raise ValueError(f"order must be a positive integer, got {order}")


def design_cutoff_hz(cutoff_hz: float = CUTOFF_HZ, fs: float = 120.0, *, order: int = 2) -> float:
    """Design cutoff of the order-``order`` Butterworth whose forward-backward response is −3 dB at ``cutoff_hz``.

    Parameters
    ----------
    cutoff_hz : float
        Wanted −3 dB frequency of the zero-phase (forward-backward) filter, Hz.
    fs : float
        Sampling rate, Hz.
    order : int
        Order of the single-pass Butterworth filter.

    Returns
    -------
    float
        The cutoff, Hz, to give :func:`scipy.signal.butter` (see the module docstring for the derivation).
    """
    _check_filter_args(fs, cutoff_hz, order)
    warped = np.tan(np.pi * cutoff_hz / fs) / (np.sqrt(2.0) - 1.0) ** (1.0 / (2 * order))
    design = float(fs / np.pi * np.arctan(warped))
    if design >= fs / 2:
        raise ValueError(f"cutoff_hz {cutoff_hz} Hz is too close to the Nyquist frequency {fs / 2:g} Hz")
    return design


def butterworth_sos(cutoff_hz: float = CUTOFF_HZ, fs: float = 120.0, *, order: int = 2) -> np.ndarray:
    """Second-order sections of the Butterworth low-pass used by :func:`lowpass` (cutoff already compensated)."""
    return signal.butter(order, design_cutoff_hz(cutoff_hz, fs, order=order), btype="low", fs=fs, output="sos")


def zero_phase_gain(
    freqs_hz: np.ndarray, fs: float = 120.0, *, cutoff_hz: float = CUTOFF_HZ, order: int = 2
) -> np.ndarray:
    """Amplitude gain of the forward-backward filter, ``|H(f)|**2``, at the frequencies ``freqs_hz`` (Hz)."""
    _, h = signal.sosfreqz(butterworth_sos(cutoff_hz, fs, order=order), worN=np.asarray(freqs_hz, float), fs=fs)
    return np.abs(h) ** 2


def lowpass(x: np.ndarray, fs: float, *, cutoff_hz: float = CUTOFF_HZ, order: int = 2, axis: int = 0) -> np.ndarray:
    """Zero-phase Butterworth low-pass, −3 dB at ``cutoff_hz`` after the forward-backward pass.

    Parameters
    ----------
    x : array_like
        Samples along ``axis`` (any other shape); must be finite (fill dropped samples first).
    fs : float
        Sampling rate, Hz.
    cutoff_hz : float
        −3 dB frequency of the zero-phase response, Hz (default 6 Hz).
    order : int
        Single-pass Butterworth order (default 2, i.e. an effective 4th-order zero-phase filter).
    axis : int
        Time axis.

    Returns
    -------
    ndarray
        Filtered samples, same shape as ``x``.
    """
    x = np.asarray(x, dtype=float)
    if not np.all(np.isfinite(x)):
        raise ValueError("lowpass: input contains NaN or infinite values")
    sos = butterworth_sos(cutoff_hz, fs, order=order)
    min_len = 3 * (2 * len(sos) + 1) + 1
    if x.shape[axis] < min_len:
        raise ValueError(f"lowpass: need at least {min_len} samples along axis {axis}, got {x.shape[axis]}")
    return signal.sosfiltfilt(sos, x, axis=axis)


def _interpolate_rows(values: np.ndarray, dropped: np.ndarray) -> np.ndarray:
    n = values.shape[0]
    flat = values.reshape(n, -1).copy()
    good = np.flatnonzero(~dropped)
    bad = np.flatnonzero(dropped)
    for j in range(flat.shape[1]):
        flat[bad, j] = np.interp(bad, good, flat[good, j])
    return flat.reshape(values.shape)


def fill_dropped(recording: Recording) -> Recording:
    """Return a copy of ``recording`` whose dropped samples are linearly interpolated.

    Positions are interpolated directly; orientations are unwrapped along time first (so a gap spanning the ±180°
    seam is bridged the short way) and wrapped back to [−180°, 180°). Leading and trailing gaps take the nearest
    valid sample. The ``dropped`` mask is kept, so the fraction of interpolated samples stays known.
    """
    if not recording.dropped.any():
        return recording
    valid = ~recording.dropped
    if not valid.any():
        raise ValueError(f"{recording.path}: every sample is dropped, nothing to interpolate from")
    positions = _interpolate_rows(recording.positions, recording.dropped)
    orientations = recording.orientations.copy()
    unwrapped = np.unwrap(recording.orientations[valid], period=360.0, axis=0)
    expanded = np.zeros_like(orientations)
    expanded[valid] = unwrapped
    filled = _interpolate_rows(expanded, recording.dropped)
    orientations[recording.dropped] = (filled[recording.dropped] + 180.0) % 360.0 - 180.0
    return replace(recording, positions=positions, orientations=orientations)


def tangential_velocity(positions: np.ndarray, fs: float) -> np.ndarray:
    """Tangential speed ``|dp/dt|`` of one or more sensors.

    Parameters
    ----------
    positions : array_like, shape (N, ..., 3)
        Positions over time (axis 0), cm.
    fs : float
        Sampling rate, Hz.

    Returns
    -------
    ndarray, shape (N, ...)
        Speed in cm/s, from central differences (one-sided at the ends, :func:`numpy.gradient`).
    """
    positions = np.asarray(positions, dtype=float)
    if positions.ndim < 2 or positions.shape[-1] != 3:
        raise ValueError(f"positions must have shape (N, ..., 3), got {positions.shape}")
    if positions.shape[0] < 2:
        raise ValueError("positions need at least 2 samples")
    if not fs > 0:
        raise ValueError(f"sampling rate fs must be positive, got {fs}")
    return np.linalg.norm(np.gradient(positions, 1.0 / fs, axis=0), axis=-1)


class SegmentationError(ValueError):
    """No complete reach movement could be found in a recording."""


@dataclass(frozen=True)
class ReachSegmentation:
    """Frames (0-based sample indices) of one reach-to-grasp movement.

    Attributes
    ----------
    onset, offset : int
        First and last frame of the contiguous run, containing the speed peak, where the M2 (forearm) tangential speed
        is at least the threshold (10 % of its peak).
    split : int or None
        Sub-movement interchange (raise, then reach): the interior local minimum of the M3 (upper arm) speed with the
        largest prominence between onset and offset; None when that speed has no interior local minimum.
    peak : int
        Frame of the peak M2 speed.
    threshold : float
        Speed threshold used, cm/s.
    """

    onset: int
    offset: int
    split: int | None
    peak: int
    threshold: float


def segment_reach(m2_speed: np.ndarray, m3_speed: np.ndarray, *, fraction: float = ONSET_FRACTION) -> ReachSegmentation:
    """Find movement onset, offset and the sub-movement split of a reach (thesis 3.3.3).

    Parameters
    ----------
    m2_speed : array_like, shape (N,)
        Tangential speed of the forearm sensor M2 ("wrist" speed in the thesis), cm/s, already low-passed.
    m3_speed : array_like, shape (N,)
        Tangential speed of the upper-arm sensor M3 ("elbow" speed), cm/s, already low-passed.
    fraction : float
        Threshold as a fraction of the peak M2 speed (default 0.10).

    Returns
    -------
    ReachSegmentation

    Raises
    ------
    SegmentationError
        If the M2 speed has no positive peak, or is above the threshold at the first or last sample (the movement is
        not fully inside the recording).
    """
    m2 = np.asarray(m2_speed, dtype=float)
    m3 = np.asarray(m3_speed, dtype=float)
    if m2.ndim != 1 or m2.shape != m3.shape:
        raise ValueError(f"m2_speed and m3_speed must be 1-D of equal length, got {m2.shape} and {m3.shape}")
    if not 0 < fraction < 1:
        raise ValueError(f"fraction must lie in (0, 1), got {fraction}")
    if not (np.all(np.isfinite(m2)) and np.all(np.isfinite(m3))):
        raise ValueError("speeds contain NaN or infinite values")
    peak = int(np.argmax(m2))
    if not m2[peak] > 0:
        raise SegmentationError("the forearm (M2) sensor does not move")
    threshold = fraction * float(m2[peak])
    below = m2 < threshold
    before = np.flatnonzero(below[:peak])
    after = np.flatnonzero(below[peak:])
    if before.size == 0:
        raise SegmentationError("M2 speed is above 10 % of its peak from the first sample: movement onset not recorded")
    if after.size == 0:
        raise SegmentationError(
            "M2 speed stays above 10 % of its peak until the last sample: movement end not recorded"
        )
    onset = int(before[-1]) + 1
    offset = peak + int(after[0]) - 1
    split = None
    if offset - onset >= 2:
        minima, props = signal.find_peaks(-m3[onset : offset + 1], prominence=0.0)
        if minima.size:
            split = onset + int(minima[np.argmax(props["prominences"])])
    return ReachSegmentation(onset=onset, offset=offset, split=split, peak=peak, threshold=threshold)


def scale_to_unit(x: np.ndarray) -> np.ndarray:
    """Scale a trajectory to [−1, 1] (thesis eq. 3.3): ``2 (x − min x) / (max x − min x) − 1``.

    Parameters
    ----------
    x : array_like, shape (N,)
        Trajectory values (e.g. a joint angle in degrees).

    Returns
    -------
    ndarray, shape (N,)
        Scaled values; the minimum maps to −1 and the maximum to 1.
    """
    x = np.asarray(x, dtype=float)
    if x.ndim != 1 or x.size == 0:
        raise ValueError(f"x must be a non-empty 1-D array, got shape {x.shape}")
    if not np.all(np.isfinite(x)):
        raise ValueError("x contains NaN or infinite values")
    span = float(x.max() - x.min())
    if span == 0:
        raise ValueError("x is constant: eq. 3.3 is undefined (max x = min x)")
    return 2.0 * (x - x.min()) / span - 1.0


def grnn_resample(t: np.ndarray, x: np.ndarray, t_new: np.ndarray, sigma: float | None = None) -> np.ndarray:
    """Resample ``x(t)`` at ``t_new`` with Specht's General Regression Neural Network (Nadaraya–Watson estimator).

    ``x_new(t') = sum_i x_i w_i(t') / sum_i w_i(t')`` with Gaussian weights ``w_i(t') = exp(−(t' − t_i)² / (2 σ²))``.

    Parameters
    ----------
    t : array_like, shape (N,)
        Sample times (any unit, e.g. normalised movement time in [0, 1]).
    x : array_like, shape (N,) or (N, d)
        Sample values.
    t_new : array_like, shape (M,)
        Times to estimate at, same unit as ``t``.
    sigma : float, optional
        Kernel width (the GRNN "spread"), same unit as ``t``. Default: the median spacing of ``t``. With one input
        sample spacing the kernel reaches about ±3 samples, so the estimate interpolates smoothly between neighbouring
        samples without smoothing the already low-passed signal noticeably (for 120 Hz data the Gaussian's gain at
        6 Hz is 0.95), whether the trajectory is stretched or compressed onto the new grid. Larger widths smooth
        more and pull the end points toward the interior (the usual boundary bias of the estimator).

    Returns
    -------
    ndarray, shape (M,) or (M, d)
    """
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    t_new = np.asarray(t_new, dtype=float)
    if t.ndim != 1 or t.size < 2:
        raise ValueError(f"t must be 1-D with at least 2 samples, got shape {t.shape}")
    if x.shape[0] != t.size or x.ndim > 2:
        raise ValueError(f"x must have shape (N,) or (N, d) with N = len(t) = {t.size}, got {x.shape}")
    if t_new.ndim != 1:
        raise ValueError(f"t_new must be 1-D, got shape {t_new.shape}")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(x)) and np.all(np.isfinite(t_new))):
        raise ValueError("t, x and t_new must be finite")
    if sigma is None:
        sigma = float(np.median(np.abs(np.diff(t))))
    if not sigma > 0:
        raise ValueError(f"sigma must be positive, got {sigma}")
    log_w = -0.5 * ((t_new[:, None] - t[None, :]) / sigma) ** 2
    log_w -= log_w.max(axis=1, keepdims=True)
    w = np.exp(log_w)
    w /= w.sum(axis=1, keepdims=True)
    return w @ x
