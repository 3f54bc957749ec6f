"""The RV-2F-1D moving: its DH chain (Table B2.1) along one or more joint trajectories, as an animated GIF.

No simulator is needed: every frame is the stick figure through the origins of the DH frames 0-6 of
:func:`stgmm_lib.robot.kinematics.forward_frames`, with the flange's path so far and the goals as markers.
"""

from __future__ import annotations

import base64
import os
from collections.abc import Mapping
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.animation import FuncAnimation, PillowWriter

from .kinematics import forward_frames

__all__ = ["animate_reaches", "gif_html"]


def _chains(paths: Mapping[str, np.ndarray], n_frames: int) -> dict[str, np.ndarray]:
    """Joint origins, mm, shape (n_frames, 7, 3), of each trajectory sampled at ``n_frames`` evenly spaced steps."""
    chains = {}
    for label, q in paths.items():
        q = np.asarray(q, dtype=float)
        if q.ndim != 2 or q.shape[1] != 6 or len(q) < 2:
            raise ValueError(f"{label}: a joint trajectory has shape (M, 6) with M >= 2, got {q.shape}")
        if not np.isfinite(q).all():
            raise ValueError(f"{label}: the joint trajectory has non-finite angles")
        steps = np.linspace(0, len(q) - 1, n_frames).round().astype(int)
        chains[label] = forward_frames(q[steps])[:, :, :3, 3]
    return chains


def animate_reaches(paths: Mapping[str, np.ndarray], out: str | os.PathLike, *,
                    goals_mm: Mapping[str, np.ndarray] | None = None, n_frames: int = 36, fps: int = 12,
                    size_in: float = 4.0, dpi: int = 60, title: str = "") -> Path:
    """Write an animated GIF of the robot's DH chain following each joint trajectory at once.

    Parameters
    ----------
    paths : mapping of str to ndarray, shape (M, 6)
        Joint trajectories in radians (Mitsubishi joint angles), by label (the legend), e.g. the demonstrated
        and the adapted reach; each is sampled at ``n_frames`` evenly spaced steps, so they move in step.
    out : path-like
        The ``.gif`` file to write (its folder must exist).
    goals_mm : mapping of str to ndarray, shape (3,), optional
        Goals drawn as red points with their labels, mm in the base frame.
    n_frames, fps : int
        Frames of the animation and frames per second.
    size_in, dpi : float, int
        Figure size (inches, square) and resolution; the defaults give a 240 x 240 pixel GIF.
    title : str
        Title above the axes.

    Returns
    -------
    pathlib.Path
        The GIF written.

    Raises
    ------
    ValueError
        If a trajectory is not (M, 6) with M >= 2 finite angles, or there is none, or ``out`` is not a ``.gif``.
    """
    out = Path(out)
    if out.suffix.lower() != ".gif":
        raise ValueError(f"{out}: the animation is written as a .gif")
    if not paths:
        raise ValueError("no trajectory to animate")
    chains = _chains(paths, int(n_frames))
    points = np.concatenate([c.reshape(-1, 3) for c in chains.values()]
                            + [np.asarray(list((goals_mm or {}).values()), dtype=float).reshape(-1, 3)])
    low, high = points.min(axis=0), points.max(axis=0)
    centre, half = (low + high) / 2, (high - low).max() / 2 * 1.1
    fig = plt.figure(figsize=(size_in, size_in))
    ax = fig.add_subplot(projection="3d")
    ax.set(xlim=(centre[0] - half, centre[0] + half), ylim=(centre[1] - half, centre[1] + half),
           zlim=(max(0.0, centre[2] - half), centre[2] + half), xlabel="x (mm)", ylabel="y (mm)", zlabel="z (mm)")
    ax.view_init(elev=20, azim=-60)
    if title:
        ax.set_title(title, fontsize=8)
    for name, goal in (goals_mm or {}).items():
        ax.scatter(*np.asarray(goal, dtype=float), color="red", s=12)
        ax.text(*np.asarray(goal, dtype=float), f" {name}", fontsize=6, color="red")
    arms, traces = [], []
    for k, label in enumerate(chains):
        (arm,) = ax.plot([], [], [], "-o", color=f"C{k}", lw=2, ms=3, label=label)
        (trace,) = ax.plot([], [], [], ":", color=f"C{k}", lw=1)
        arms.append(arm)
        traces.append(trace)
    ax.legend(loc="upper left", fontsize=6)

    def frame(i: int):
        for arm, trace, chain in zip(arms, traces, chains.values()):
            arm.set_data_3d(*chain[i].T)
            trace.set_data_3d(*chain[: i + 1, -1].T)
        return [*arms, *traces]

    animation = FuncAnimation(fig, frame, frames=int(n_frames), blit=False)
    tmp = out.with_name(f".{out.name}.tmp.gif")
    try:
        animation.save(tmp, writer=PillowWriter(fps=int(fps)), dpi=dpi)
        os.replace(tmp, out)
    finally:
        tmp.unlink(missing_ok=True)
        plt.close(fig)
    return out


def gif_html(path: str | os.PathLike, *, alt: str = "") -> str:
    """An ``<img>`` element holding the GIF itself (base64), for a notebook output that works offline and in the book."""
    data = base64.b64encode(Path(path).read_bytes()).decode("ascii")
    return f'<img src="data:image/gif;base64,{data}" alt="{alt}"/>'
