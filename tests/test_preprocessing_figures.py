"""The figures of notebooks 02-03 draw what they are given: events where the frames say, labelled axes."""

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from stgmm_lib.stroke import (
    SegmentationPanel,
    plot_angles_against_truth,
    plot_centre_per_posture,
    plot_filter_response,
    plot_scaling_steps,
    plot_segmentation_examples,
    segment_reach,
)

FS = 120.0


def _bell(n=360, peak=180, width=25.0, height=100.0):
    return height * np.exp(-0.5 * ((np.arange(n) - peak) / width) ** 2)


def _labelled(ax):
    return bool(ax.get_xlabel()) and bool(ax.get_ylabel())


def test_segmentation_panels_mark_detected_and_true_frames_and_share_one_legend():
    m2, m3 = _bell(), _bell(height=20.0) * (1.2 - np.exp(-0.5 * ((np.arange(360) - 180) / 8.0) ** 2))
    seg = segment_reach(m2, m3)
    t = np.arange(360) / FS
    truth = {"onset": seg.onset + 2, "split": -1, "offset": seg.offset}
    panels = [SegmentationPanel("a", t, m2, m3, seg, truth), SegmentationPanel("b", t, m2, m3, seg)]
    fig = plot_segmentation_examples(panels * 2 + panels[:1])  # 5 panels: one of 6 axes hidden
    axes = fig.axes
    assert sum(ax.get_visible() for ax in axes) == 5 and all(_labelled(ax) for ax in axes if ax.get_visible())
    vertical = {round(line.get_xdata()[0], 6) for line in axes[0].lines if len(set(line.get_xdata())) == 1}
    assert {round(t[seg.onset], 6), round(t[seg.onset + 2], 6), round(t[seg.offset], 6)} <= vertical
    labels = [text.get_text() for text in fig.legends[0].get_texts()]
    assert "onset (true)" in labels and "split (true)" not in labels and "onset (detected)" in labels
    plt.close(fig)


def test_filter_response_draws_every_gain_in_db_and_marks_the_minus_3_db_point():
    freqs = np.linspace(0.1, 30, 100)
    gains = {"kit": 1 / np.sqrt(1 + (freqs / 6) ** 8), "naive": 1 / (1 + (freqs / 6) ** 4)}
    t = np.arange(240) / FS
    fig = plot_filter_response(freqs, gains, 6.0, t, {"raw": np.ones(240), "smooth": np.ones(240)}, title="x")
    ax, ax_t = fig.axes
    np.testing.assert_allclose(ax.lines[0].get_ydata(), 20 * np.log10(gains["kit"]))
    assert any(np.allclose(line.get_xdata(), 6.0) for line in ax.lines[2:])
    assert _labelled(ax) and _labelled(ax_t) and ax_t.get_title() == "x" and len(ax_t.lines) == 2
    plt.close(fig)


def test_angles_centres_and_scaling_figures_have_one_panel_per_item():
    time = np.arange(10) / FS
    table = pd.DataFrame({"time_s": time, "elbow_extension": np.linspace(160, 100, 10), "shoulder_flexion": 0.0})
    fig = plot_angles_against_truth({"C01": (table, table), "S01": (table, table)},
                                    ("elbow_extension", "shoulder_flexion"))
    assert len(fig.axes) == 4 and all(_labelled(ax) and len(ax.lines) == 2 for ax in fig.axes)
    plt.close(fig)

    centres = pd.DataFrame({"posture": [1, 2, 1, 2], "joint": ["wrist", "wrist", "elbow", "elbow"],
                            "from_c_y": [1.0, 2.0, 3.0, 4.0], "from_l_y": [1.1, 2.1, 3.5, 4.5]})
    fig = plot_centre_per_posture(centres)
    (ax,) = fig.axes
    assert len(ax.lines) == 4 and _labelled(ax)
    assert ax.lines[0].get_color() == ax.lines[1].get_color() != ax.lines[2].get_color()
    np.testing.assert_allclose(ax.lines[3].get_ydata(), [3.5, 4.5])
    plt.close(fig)

    seg = segment_reach(_bell(), _bell())
    n = seg.offset - seg.onset + 1
    fig = plot_scaling_steps(np.arange(360) / FS, _bell(), seg, np.linspace(1, -1, n), np.linspace(0, 1, 50),
                             np.linspace(1, -1, 50))
    assert len(fig.axes) == 3 and all(_labelled(ax) for ax in fig.axes)
    assert fig.axes[2].get_title() == "GRNN resampled (50 points)"
    plt.close(fig)

