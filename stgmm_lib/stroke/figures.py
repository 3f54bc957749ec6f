"""Figures of chapter 3: sensor frames (notebook 03), thesis Figures 5-10 and the diagnostic plots of notebooks 04-05.

Every function returns a :class:`matplotlib.figure.Figure`; the notebooks save them with ``ctx.save_figure``.
"""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from stgmm_lib.gmr import regress
from stgmm_lib.plotting import draw_gmm_ellipses
from stgmm_lib.stroke.analysis import KLD_JOINTS, TARGETS, Ch3Models, within_group_means
from stgmm_lib.stroke.kinematics import rotation_zyx
from stgmm_lib.stroke.subject_models import SubjectModel, SubjectModelSet, model_points
from stgmm_lib.stroke.readings import Reading, get_reading

__all__ = ["SENSOR_LABELS", "plot_sensor_frames", "plot_kld_by_target", "plot_trajectories", "plot_gmm_example",
           "plot_mas_fma", "plot_measures", "figure_10_caption", "plot_bic_curves", "selection_label", "plot_kl_matrix",
           "plot_approximation", "plot_readings"]

GROUP_COLOURS = {"control": "tab:blue", "stroke": "tab:red"}
JOINT_NAMES = {"EE": "elbow extension", "SA": "shoulder abduction", "SE": "shoulder extension"}
SENSOR_LABELS = ("M1 index MCP", "M2 forearm", "M3 upper arm", "M4 acromion", "M5 sternum")
_AXIS_COLOURS = ("tab:red", "tab:green", "tab:blue")


def plot_sensor_frames(
    ax: plt.Axes,
    positions: np.ndarray,
    orientations: np.ndarray,
    *,
    centres: dict[str, np.ndarray] | None = None,
    axis_length_cm: float = 7.0,
    label: bool = True,
) -> plt.Axes:
    """Draw the five sensors of one sample with their X (red), Y (green), Z (blue) axes on a 3-D axes.

    The G4 frame has Z pointing down; the plot shows height = -Z so that up is up.

    Parameters
    ----------
    ax : matplotlib 3-D Axes
    positions : ndarray, shape (5, 3)
        Sensor positions M1 ... M5, cm.
    orientations : ndarray, shape (5, 3)
        Azimuth, elevation, roll, deg.
    centres : dict of str -> ndarray (3,), optional
        Joint centres to mark (cm).
    axis_length_cm : float
        Length of the drawn axes.
    label : bool
        Annotate the sensors.
    """
    p = np.asarray(positions, dtype=float)
    R = rotation_zyx(*np.asarray(orientations, dtype=float).T)

    def show(v: np.ndarray) -> np.ndarray:
        return np.array([v[..., 0], v[..., 1], -v[..., 2]])

    chain = show(p[[4, 3, 2, 1, 0]])
    ax.plot(*chain, color="0.5", lw=1.5, ls="--")
    for k in range(5):
        for axis in range(3):
            tip = p[k] + axis_length_cm * R[k, :, axis]
            ax.plot(*show(np.stack([p[k], tip])), color=_AXIS_COLOURS[axis], lw=2)
        if label:
            ax.text(*show(p[k]), f"  {SENSOR_LABELS[k]}", fontsize=7)
    if centres:
        for name, c in centres.items():
            ax.scatter(*show(np.asarray(c)), color="k", s=25)
            if label:
                ax.text(*show(np.asarray(c)), f"  {name}", fontsize=7, color="k")
    ax.set_xlabel("X forward [cm]")
    ax.set_ylabel("Y right [cm]")
    ax.set_zlabel("height (-Z) [cm]")
    return ax


def _present_targets(values) -> list[str]:
    seen = set(map(str, values))
    return [t for t in TARGETS if t in seen]


def plot_kld_by_target(scores: pd.DataFrame) -> plt.Figure:
    """Figure 5: nearest-neighbour KLD per target for controls (within group) and stroke (to controls)."""
    fig, axes = plt.subplots(1, 3, figsize=(13, 4.2), sharey=False)
    rng = np.random.default_rng(0)
    targets = _present_targets(scores["target"])
    for ax, joint in zip(axes, KLD_JOINTS, strict=True):
        sub = scores[scores["joint"] == joint]
        for i, target in enumerate(targets):
            for offset, group in ((-0.18, "control"), (0.18, "stroke")):
                vals = sub[(sub["target"] == target) & (sub["group"] == group)]["kld"].dropna().to_numpy()
                if not len(vals):
                    continue
                pos = i + offset
                ax.boxplot(vals, positions=[pos], widths=0.3, showfliers=False,
                           medianprops={"color": GROUP_COLOURS[group]})
                ax.scatter(pos + rng.uniform(-0.07, 0.07, len(vals)), vals, s=12, alpha=0.7,
                           color=GROUP_COLOURS[group], label=group if i == 0 else None)
        ax.set_xticks(range(len(targets)), targets)
        ax.set_yscale("log")
        ax.set_xlabel("target")
        ax.set_ylabel("nearest-neighbour symmetric KLD (nats, log scale)")
        ax.set_title(f"{joint} ({JOINT_NAMES[joint]})")
    axes[0].legend(loc="upper left")
    fig.tight_layout()
    return fig


def plot_trajectories(points: pd.DataFrame, subjects: dict, *, joint: str = "EE",
                      reading: Reading | str | None = None) -> plt.Figure:
    """Figure 6: one joint's angle by time on a reading's axes, per target, for one subject of each group.

    Parameters
    ----------
    points : pandas.DataFrame
        The reading's points (:func:`stgmm_lib.stroke.prepare_points`).
    subjects : dict
        ``row label -> subject id`` (e.g. ``{"control": "C01", "stroke": "S05"}``), one row per entry.
    joint : str
    reading : Reading, str or None
        The reading of ``points`` (axis labels).
    """
    reading = get_reading(reading)
    targets = _present_targets(points["target"])
    fig, axes = plt.subplots(len(subjects), len(targets), figsize=(3.2 * len(targets), 2.8 * len(subjects)),
                             sharex=True, sharey=True, squeeze=False)
    for r, (label, subject) in enumerate(subjects.items()):
        sub = points[(points["subject"] == subject) & (points["joint"] == joint)]
        colour = GROUP_COLOURS.get(label, "k")
        for c, target in enumerate(targets):
            ax = axes[r, c]
            cell = sub[sub["target"] == target]
            keys = [k for k in ("session", "set", "trial") if k in cell.columns]
            for _, trial in cell.groupby(keys):
                ax.plot(trial["time"], trial["value"], color=colour, lw=0.8, alpha=0.6)
            ax.set_title(f"{label} {subject}, {target}")
            if r == len(subjects) - 1:
                ax.set_xlabel(reading.time_label())
            if c == 0:
                ax.set_ylabel(reading.value_label(joint))
    fig.tight_layout()
    return fig


def plot_gmm_example(model: SubjectModel, points: pd.DataFrame, *,
                     reading: Reading | str | None = None) -> plt.Figure:
    """Figures 7-8: the data of one subject's ST-GMM, its components (2 SD ellipses) and the GMR mean +- 2 SD.

    ``points`` are the reading's points the model was fitted to; ``reading`` labels the axes.
    """
    reading = get_reading(reading)
    sel = points[(points["subject"] == model.subject) & (points["joint"] == model.joint)
                 & (points["target"] == model.target)]
    xy, _ = model_points(sel)
    colour = GROUP_COLOURS.get(model.group, "k")
    fig, ax = plt.subplots(figsize=(7, 4.5))
    ax.scatter(xy[:, 0], xy[:, 1], s=3, color="0.6", alpha=0.5, label="trial samples")
    draw_gmm_ellipses(ax, model.gmm, (0, 1), n_std=2.0, color=colour, weight_linewidth=True)
    grid = np.linspace(xy[:, 0].min(), xy[:, 0].max(), 200)
    mean, cov = regress(model.gmm, grid)
    sd = np.sqrt(cov[:, 0, 0])
    ax.plot(grid, mean[:, 0], color="k", lw=2, label="GMR mean")
    ax.fill_between(grid, mean[:, 0] - 2 * sd, mean[:, 0] + 2 * sd, color="k", alpha=0.12, label="GMR ± 2 SD")
    ax.set_xlabel(reading.time_label())
    ax.set_ylabel(reading.value_label(model.joint))
    ax.set_title(f"{model.group} subject {model.subject}, {model.joint}, target {model.target}: "
                 f"{selection_label(model)}, {model.n_trials} trials", fontsize=10)
    ax.legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    return fig


def plot_mas_fma(table: pd.DataFrame) -> plt.Figure:
    """Figure 9: (A) Biceps MAS grade and (B) FMA score versus EE KLD, one point per stroke subject.

    Each subject's EE KLD is its mean over the targets (MAS and FMA do not change between targets); A has a box per
    grade over those subject means, with the number of subjects under each grade.
    """
    stroke = table[table["group"] == "stroke"].dropna(subset=["kld_EE"])
    subjects = (stroke.groupby("subject", as_index=False)
                .agg(kld_EE=("kld_EE", "mean"), mas_biceps=("mas_biceps", "first"), fma=("fma", "first"),
                     n_targets=("kld_EE", "size")))
    grade_text = subjects["mas_biceps"].astype(str)
    grades = [g for g in ("0", "1", "1+", "2", "3", "4") if g in set(grade_text)]
    fig, (ax_a, ax_b) = plt.subplots(1, 2, figsize=(12, 4.5))
    values = [subjects.loc[grade_text == g, "kld_EE"].to_numpy() for g in grades]
    ax_a.boxplot(values, positions=range(len(grades)), widths=0.5, showfliers=False)
    rng = np.random.default_rng(0)
    pos = np.array([grades.index(g) for g in grade_text], dtype=float)
    ax_a.scatter(pos + rng.uniform(-0.12, 0.12, len(pos)), subjects["kld_EE"], s=28, color=GROUP_COLOURS["stroke"],
                 zorder=3, label="subject (mean over targets)")
    ax_a.set_xticks(range(len(grades)), [f"{g}\n(n = {len(v)})" for g, v in zip(grades, values, strict=True)])
    ax_a.set_xlabel("Biceps MAS grade (number of subjects)")
    ax_a.set_ylabel("EE KLD, subject mean over targets (nats)")
    ax_a.set_title("A: Biceps MAS vs elbow extension KLD")
    ax_a.legend(fontsize=8)
    ax_b.scatter(subjects["fma"], subjects["kld_EE"], s=28, color=GROUP_COLOURS["stroke"])
    ax_b.set_xlabel("FMA arm score (of 56 points)")
    ax_b.set_ylabel("EE KLD, subject mean over targets (nats)")
    ax_b.set_title("B: FMA vs elbow extension KLD")
    fig.tight_layout()
    return fig


def plot_measures(models: Ch3Models) -> plt.Figure:
    """Figure 10: marginal means (95 % CI) of time and final angles per target and group.

    The intervals are those of each group's own model (``<group>_<measure> ~ target``) under the thesis's reading,
    or of the pooled group x target model when the models' choice says ``within="pooled"``.
    """
    panels = [("Time", "A: movement time", "movement time (s)"),
              ("EE FA", "B: elbow extension final angle", "EE final angle (deg)"),
              ("SA FA", "C: shoulder abduction final angle", "SA final angle (deg, 90 = arm hanging)"),
              ("SE FA", "D: shoulder extension final angle", "SE final angle (deg, 90 = arm hanging)")]
    fig, axes = plt.subplots(1, 4, figsize=(16, 4))
    for ax, (name, title, ylabel) in zip(axes, panels, strict=True):
        shown = False
        for k, group in enumerate(("control", "stroke")):
            emm = within_group_means(models, name, group)
            if emm is None:
                continue
            order = [t for t in TARGETS if t in set(emm["target"])]
            emm = emm.set_index("target").loc[order]
            x = np.arange(len(order)) + (k - 0.5) * 0.08
            ax.errorbar(x, emm["estimate"], yerr=[emm["estimate"] - emm["lower"], emm["upper"] - emm["estimate"]],
                        marker="o", capsize=3, color=GROUP_COLOURS[group], label=group)
            ax.set_xticks(np.arange(len(order)), order)
            shown = True
        ax.set_visible(shown)
        ax.set_title(title)
        ax.set_xlabel("target")
        ax.set_ylabel(ylabel)
    axes[0].legend()
    fig.tight_layout()
    return fig


def figure_10_caption(models: Ch3Models) -> str:
    """Caption of Figure 10 that says where its intervals come from."""
    source = ("each group's own mixed model (measure ~ target), so each group's interval reflects its own "
              "variance" if models.choice.within == "separate" else
              "the pooled group x target mixed model, whose variance is common to both groups")
    return f"Mean estimates (95 % CI) for the final angle and time per target for each group; intervals from {source}"


def selection_label(model: SubjectModel) -> str:
    """How a model's K was chosen, for figure titles: e.g. ``"K = 12 (lowest BIC)"``."""
    if model.selected_by == "validity":
        label = f"K = {model.k} (lowest BIC of the valid fits; K = {model.k_lowest} lower but invalid)"
    elif model.selected_by == "fallback":
        label = f"K = {model.k} (lowest BIC; no fit valid)"
    else:
        label = f"K = {model.k} (lowest BIC)"
    if model.at_edge == "upper":
        label += ", at the upper end of the K range"
    return label


def plot_bic_curves(models: SubjectModelSet, *, joint: str = "EE") -> plt.Figure:
    """BIC relative to the selected model's against K for every subject and target of one joint, and the selected K.

    Each curve is ``BIC(K) - BIC(selected K)``: zero at the selected K (marked), negative only where a fit with a
    lower BIC was not selected (invalid). The right panel histograms the selected K of all models per group, with
    the group means.
    """
    fig, (ax, ax_k) = plt.subplots(1, 2, figsize=(12, 4))
    for m in models.models.values():
        if m.joint != joint:
            continue
        colour = GROUP_COLOURS.get(m.group, "k")
        rel = m.bic - m.bic.loc[m.k]
        ax.plot(rel.index, rel.to_numpy(), color=colour, lw=0.7, alpha=0.5)
        ax.plot([m.k], [0.0], "o", ms=3, color=colour, alpha=0.7)
    for group, colour in GROUP_COLOURS.items():
        ax.plot([], [], color=colour, marker="o", ms=3, label=f"{group} (dot: selected K)")
    ax.set_yscale("symlog", linthresh=10)
    ax.set_xlabel("number of components K")
    ax.set_ylabel("BIC - BIC of the selected K")
    ax.set_title(f"{joint}: BIC sweep per subject and target")
    ax.legend(fontsize=8)
    summary = models.summary()
    bins = np.arange(summary["k"].min() - 0.5, summary["k"].max() + 1.5)
    for group, colour in GROUP_COLOURS.items():
        ks = summary[summary["group"] == group]["k"]
        if len(ks):
            ax_k.hist(ks, bins=bins, alpha=0.6, color=colour, label=f"{group} (mean {ks.mean():.1f})")
            ax_k.axvline(ks.mean(), color=colour, ls="--", lw=1.2)
    ax_k.set_xlabel("selected K (all joints and targets)")
    ax_k.set_ylabel("number of models")
    ax_k.set_title("selected K per group (dashed: mean)")
    ax_k.legend(fontsize=8)
    fig.tight_layout()
    return fig


def plot_kl_matrix(matrix: pd.DataFrame, groups: dict, *, title: str = "") -> plt.Figure:
    """Heat map of a KL matrix (rows: all subjects, columns: controls), nearest neighbours marked."""
    fig, ax = plt.subplots(figsize=(6, 7))
    data = np.log10(matrix.to_numpy(float))
    im = ax.imshow(data, aspect="auto", cmap="magma_r")
    ax.set_xticks(range(matrix.shape[1]), matrix.columns, rotation=90, fontsize=7)
    ax.set_yticks(range(matrix.shape[0]), matrix.index, fontsize=7)
    for i, tick in enumerate(ax.get_yticklabels()):
        tick.set_color(GROUP_COLOURS.get(groups.get(matrix.index[i]), "k"))
    nn = np.nanargmin(np.where(np.isnan(data), np.inf, data), axis=1)
    ax.scatter(nn, np.arange(len(nn)), marker="o", facecolors="none", edgecolors="cyan", s=30, label="nearest")
    ax.set_xlabel("control subject")
    ax.set_ylabel("subject (red: stroke, blue: control)")
    ax.set_title(title)
    fig.colorbar(im, ax=ax, label="log10 symmetric KLD (nats)")
    fig.tight_layout()
    return fig


def plot_approximation(scores: pd.DataFrame, floor: pd.DataFrame | None) -> plt.Figure:
    """Variational versus Monte Carlo score values, and the split-half noise floor beside the scores."""
    fig, (ax, ax_f) = plt.subplots(1, 2, figsize=(12, 4.5))
    ok = scores.dropna(subset=["kld", "kld_mc"])
    for group, sub in ok.groupby("group"):
        ax.scatter(sub["kld_mc"], sub["kld"], s=12, alpha=0.7, color=GROUP_COLOURS.get(group, "k"), label=group)
    if len(ok):
        lim = [max(min(ok["kld"].min(), ok["kld_mc"].min()), 1e-3), max(ok["kld"].max(), ok["kld_mc"].max())]
        ax.plot(lim, lim, "k--", lw=1, label="identity")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("Monte Carlo symmetric KLD (nats)")
    ax.set_ylabel("variational symmetric KLD (nats)")
    ax.set_title("approximation error of the score pairs")
    ax.legend()
    bins = np.geomspace(max(scores["kld"].min(), 1e-3), scores["kld"].max() * 1.1, 30)
    for group, sub in scores.groupby("group"):
        ax_f.hist(sub["kld"].dropna(), bins=bins, alpha=0.5, color=GROUP_COLOURS.get(group, "k"),
                  label=f"{group} scores")
    if floor is not None and len(floor):
        ax_f.hist(floor["kld_split"].clip(lower=bins[0]), bins=bins, histtype="step", color="k", lw=1.5,
                  label="split-half noise floor")
    ax_f.set_xscale("log")
    ax_f.set_xlabel("symmetric KLD (nats)")
    ax_f.set_ylabel("count")
    ax_f.set_title("scores and the fitting noise floor")
    ax_f.legend()
    fig.tight_layout()
    return fig


def plot_readings(points: dict, subjects: dict, *, joint: str = "EE", target: str = "FC",
                  models: dict | None = None) -> plt.Figure:
    """The same trials under several readings (time axis, eq. 3.3's set, resampling), one panel each.

    Parameters
    ----------
    points : dict
        ``Reading -> its points`` (:func:`stgmm_lib.stroke.prepare_points`), one panel per entry.
    subjects : dict
        ``group label -> subject id``, e.g. ``{"control": "C01", "stroke": "S05"}``; one colour per group.
    joint, target : str
        The cell shown.
    models : dict, optional
        ``reading name -> SubjectModelSet`` fitted to that reading's points; each subject's components are drawn
        (2 SD).
    """
    fig, axes = plt.subplots(1, len(points), figsize=(6 * len(points), 4.2), squeeze=False)
    for ax, (reading, table) in zip(axes[0], points.items(), strict=True):
        for label, subject in subjects.items():
            colour = GROUP_COLOURS.get(label, "k")
            cell = table[(table["subject"] == subject) & (table["joint"] == joint) & (table["target"] == target)]
            keys = [k for k in ("session", "set", "trial") if k in cell.columns]
            for n, (_, trial) in enumerate(cell.groupby(keys)):
                ax.plot(trial["time"], trial["value"], color=colour, lw=0.7, alpha=0.5,
                        label=f"{label} {subject}, trials" if n == 0 else None)
            fits = (models or {}).get(reading.name)
            if fits is not None and (subject, joint, target) in fits.models:
                draw_gmm_ellipses(ax, fits.get(subject, joint, target).gmm, (0, 1), n_std=2.0, color=colour,
                                  weight_linewidth=True)
        ax.set_xlabel(reading.time_label())
        ax.set_ylabel(reading.value_label(joint))
        ax.set_title(f"{joint}, target {target}: reading {reading.name!r}", fontsize=10)
    if models is not None:
        axes[0, 0].plot([], [], color="0.3", lw=1.5, label="model components (2 SD, width by weight)")
    axes[0, 0].legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    return fig
