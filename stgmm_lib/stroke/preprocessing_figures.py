"""Figures of the preprocessing steps (thesis 3.3-3.4, Appendix A3): filtering, segmentation, joint angles, joint
centres and scaling, as drawn by notebooks 02 and 03.

The notebooks compute every number they show; these functions only draw. Each returns a
:class:`matplotlib.figure.Figure`, which the notebooks save with ``ctx.save_figure``.
"""

from __future__ import annotations

from dataclasses import dataclass

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from .signals import ReachSegmentation

__all__ = [
    "SegmentationPanel",
    "plot_filter_response",
    "plot_segmentation_examples",
    "plot_angles_against_truth",
    "plot_centre_per_posture",
    "plot_scaling_steps",
]

_EVENT_COLOURS = {"onset": "k", "split": "tab:orange", "offset": "tab:red"}


def plot_filter_response(
    freqs_hz: np.ndarray,
    gains: dict[str, np.ndarray],
    minus3_hz: float,
    time_s: np.ndarray,
    speeds: dict[str, np.ndarray],
    *,
    title: str = "",
) -> plt.Figure:
    """Gain of low-pass designs in dB (left) and one speed profile before and after filtering (right).

    Parameters
    ----------
    freqs_hz : ndarray, shape (F,)
        Frequencies, Hz.
    gains : dict of str -> ndarray, shape (F,)
        Amplitude gain (linear) per design; the first is the one applied and is drawn solid, the others dashed.
    minus3_hz : float
        The -3 dB frequency of the applied design, Hz (marked).
    time_s : ndarray, shape (N,)
        Time from the start of the recording, s.
    speeds : dict of str -> ndarray, shape (N,)
        Speed profiles, cm/s; the first is drawn thin and grey (the unfiltered one), the others in colour.
    title : str
        Title of the right panel (the recording).
    """
    fig, (ax, ax_t) = plt.subplots(1, 2, figsize=(12, 4))
    for i, (label, gain) in enumerate(gains.items()):
        ax.plot(freqs_hz, 20 * np.log10(gain), "-" if i == 0 else "--", label=label)
    ax.axhline(-3, color="grey", lw=0.8)
    ax.axvline(minus3_hz, color="C0", lw=0.8, ls=":")
    ax.annotate(f"-3 dB at {minus3_hz:.2f} Hz", (minus3_hz, -3), xytext=(minus3_hz + 2, 0),
                arrowprops={"arrowstyle": "->"})
    ax.set(xlim=(0, freqs_hz.max()), ylim=(-60, 3), xlabel="frequency (Hz)", ylabel="gain (dB)",
           title="zero-phase Butterworth low-pass")
    ax.legend(loc="lower left")
    for i, (label, speed) in enumerate(speeds.items()):
        style = {"color": "0.6", "lw": 0.7} if i == 0 else {"color": f"C{i + 2}", "lw": 1.3}
        ax_t.plot(time_s, speed, label=label, **style)
    ax_t.set(xlabel="time (s)", ylabel="M2 tangential speed (cm/s)", title=title)
    ax_t.legend()
    fig.tight_layout()
    return fig


@dataclass(frozen=True)
class SegmentationPanel:
    """One trial of :func:`plot_segmentation_examples`.

    Attributes
    ----------
    title : str
        Panel title (file, group, target).
    time_s : ndarray, shape (N,)
        Time from the start of the recording, s.
    m2_speed, m3_speed : ndarray, shape (N,)
        Low-passed tangential speeds of the forearm and upper-arm sensors, cm/s.
    segmentation : ReachSegmentation
        Detected onset, split and offset.
    truth : dict of str -> int, optional
        True frames ``{"onset": ..., "split": ..., "offset": ...}`` (negative or missing = none).
    """

    title: str
    time_s: np.ndarray
    m2_speed: np.ndarray
    m3_speed: np.ndarray
    segmentation: ReachSegmentation
    truth: dict | None = None


def plot_segmentation_examples(panels: list[SegmentationPanel], *, margin_s: float = 0.5) -> plt.Figure:
    """Speed profiles with the detected onset, split and offset (solid) and, where known, the true ones (dashed,
    drawn on top so that they stay visible where both coincide), two panels per row."""
    n_rows = int(np.ceil(len(panels) / 2))
    fig, axes = plt.subplots(n_rows, 2, figsize=(12, 3.5 * n_rows), squeeze=False)
    for ax, panel in zip(axes.ravel(), panels):
        t, seg = panel.time_s, panel.segmentation
        ax.plot(t, panel.m2_speed, color="C0", label="M2 (forearm)")
        ax.plot(t, panel.m3_speed, color="C2", label="M3 (upper arm)")
        ax.axhline(seg.threshold, color="C0", lw=0.7, ls=":", label="10 % of the M2 peak")
        for name, colour in _EVENT_COLOURS.items():
            frame = getattr(seg, name)
            if frame is not None:
                ax.axvline(t[frame], color=colour, lw=2.5, alpha=0.45, label=f"{name} (detected)")
            true = (panel.truth or {}).get(name)
            if true is not None and true >= 0:
                ax.axvline(t[int(true)], color=colour, lw=1.0, ls=(0, (4, 2)), label=f"{name} (true)")
        start = max(seg.onset - int(margin_s / (t[1] - t[0])), 0)
        stop = min(seg.offset + int(margin_s / (t[1] - t[0])), len(t) - 1)
        ax.set_xlim(t[start], t[stop])
        ax.set(xlabel="time (s)", ylabel="tangential speed (cm/s)", title=panel.title)
    for ax in axes.ravel()[len(panels):]:
        ax.set_visible(False)
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=5, fontsize=8, frameon=False)
    fig.tight_layout(rect=(0, 0.07 / n_rows, 1, 1))
    return fig


def plot_angles_against_truth(
    rows: dict[str, tuple[pd.DataFrame, pd.DataFrame]], angles: tuple[str, ...]
) -> plt.Figure:
    """Joint angles computed from the files (solid) against the ground truth (dashed), one row per trial.

    Parameters
    ----------
    rows : dict of str -> (DataFrame, DataFrame)
        Row label -> (measured, true) tables with ``time_s`` and the angle columns (deg).
    angles : tuple of str
        The angle columns to draw, one panel each.
    """
    fig, axes = plt.subplots(len(rows), len(angles), figsize=(4.3 * len(angles), 3 * len(rows)), squeeze=False)
    for r, (label, (measured, true)) in enumerate(rows.items()):
        for c, name in enumerate(angles):
            ax = axes[r, c]
            ax.plot(measured["time_s"], measured[name], lw=1, label="from the G4 file")
            ax.plot(true["time_s"], true[name], "k--", lw=1, label="ground truth")
            ax.set_title(f"{label}: {name.replace('_', ' ')}", fontsize=9)
            ax.set(xlabel="time (s)", ylabel="angle (deg)")
    axes[0, 0].legend(fontsize=8)
    fig.tight_layout()
    return fig


def plot_centre_per_posture(centres: pd.DataFrame, *, coordinate: str = "y") -> plt.Figure:
    """Figure A3.2: one coordinate of each joint centre per static posture, from ``c`` (C, filled) and ``l`` (L, open).

    Parameters
    ----------
    centres : DataFrame
        Columns ``posture`` (int), ``joint``, ``from_c_<coordinate>`` and ``from_l_<coordinate>`` (global, cm).
    coordinate : {"x", "y", "z"}
        The coordinate to draw.
    """
    fig, ax = plt.subplots(figsize=(10, 3.5))
    for k, ((joint, part), marker) in enumerate(zip(centres.groupby("joint", sort=False), "os^")):
        ax.plot(part["posture"], part[f"from_c_{coordinate}"], marker, color=f"C{k}", ms=4, label=f"{joint} (C)")
        ax.plot(part["posture"], part[f"from_l_{coordinate}"], marker, color=f"C{k}", ms=7, mfc="none",
                label=f"{joint} (L)")
    ax.set(xlabel="static posture (number)", ylabel=f"centre {coordinate.upper()}, global (cm)")
    ax.legend(ncol=3, fontsize=8)
    fig.tight_layout()
    return fig


def plot_scaling_steps(
    time_s: np.ndarray,
    angle_deg: np.ndarray,
    segmentation: ReachSegmentation,
    scaled: np.ndarray,
    grid: np.ndarray,
    resampled: np.ndarray,
) -> plt.Figure:
    """One trial through eq. 3.3 and the GRNN: the filtered angle with onset and offset, the scaled angle between
    them, and its resampled values on the common grid.

    Parameters
    ----------
    time_s : ndarray, shape (N,)
        Time of the recording, s.
    angle_deg : ndarray, shape (N,)
        Filtered joint angle, deg.
    segmentation : ReachSegmentation
        Onset and offset frames.
    scaled : ndarray, shape (offset - onset + 1,)
        The angle between onset and offset scaled to [-1, 1].
    grid, resampled : ndarray, shape (M,)
        Normalised time grid in [0, 1] and the GRNN estimate on it.
    """
    window = slice(segmentation.onset, segmentation.offset + 1)
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.3))
    axes[0].plot(time_s, angle_deg)
    for frame in (segmentation.onset, segmentation.offset):
        axes[0].axvline(time_s[frame], color="k", ls=":")
    axes[0].set(xlabel="time (s)", ylabel="elbow extension (deg)", title="filtered, with onset and offset")
    axes[1].plot(time_s[window] - time_s[segmentation.onset], scaled)
    axes[1].set(xlabel="time from onset (s)", ylabel="scaled angle [-1, 1]", title="eq. 3.3")
    axes[2].plot(grid, resampled, ".", ms=3)
    axes[2].set(xlabel="normalised time", ylabel="scaled angle [-1, 1]", title=f"GRNN resampled ({len(grid)} points)")
    fig.tight_layout()
    return fig
