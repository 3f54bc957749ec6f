"""The printed forms of thesis eqs. 2.2, 2.5-2.7 and A3.4, kept to measure what the corrections change, the
consistency check of the printed Table A3.1, and the errata of chapter 4.

The library's :mod:`stgmm_lib.mixture`, :mod:`stgmm_lib.gmr` and :mod:`stgmm_lib.stroke.joint_centers` use the
corrected equations; the functions here switch individual printed forms back on, so notebooks 01 and 03 can show
numerically what each erratum does.
:data:`CHAPTER_4_ERRATA` lists what chapter 4 (with section 2.4.2) prints wrongly and what the kit does instead;
:func:`epsilon_lemma_numbers` computes the numbers that refute the lemma of section 4.2.2 (notebook 07).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from stgmm_lib.mixture import GMM
from stgmm_lib.rl.action_space import EPSILON_FLOOR, AdaptiveEpsilon

__all__ = ["gaussian_integral_on_grid", "gmr_printed_forms", "centre_error_printed", "totals_below_coordinates",
           "Erratum", "CHAPTER_4_ERRATA", "epsilon_lemma_numbers"]


def gaussian_integral_on_grid(n_space: int, *, printed: bool) -> float:
    """Integral of a standard Gaussian density in ``D = n_space + 1`` dimensions, by grid quadrature.

    Parameters
    ----------
    n_space : int
        The thesis's N (spatial dimensions; one more for time), 1 or 2.
    printed : bool
        Normalise by eq. 2.2's printed ``(2 pi)^(N + 1/2)`` instead of the correct ``(2 pi)^((N + 1) / 2)``.

    Returns
    -------
    float
        Dimensionless; 1 for the correct normaliser, ``(2 pi)^(-N / 2)`` for the printed one.
    """
    if n_space not in (1, 2):
        raise ValueError(f"n_space must be 1 or 2 (a grid in 2 or 3 dimensions), got {n_space!r}")
    d = n_space + 1
    grid = np.linspace(-8.0, 8.0, 161 if d <= 2 else 41)
    step = grid[1] - grid[0]
    pts = np.stack(np.meshgrid(*[grid] * d, indexing="ij"), axis=-1).reshape(-1, d)
    exponent = n_space + 0.5 if printed else d / 2
    dens = np.exp(-0.5 * np.sum(pts**2, axis=1)) / (2.0 * np.pi) ** exponent
    return float(dens.sum() * step**d)


def gmr_printed_forms(
    gmm: GMM,
    t: Any,
    *,
    printed_mean: bool = False,
    printed_var: bool = False,
    weights: bool = True,
    mixing: str = "total",
) -> tuple[np.ndarray, np.ndarray]:
    """GMR of dimension 1 on dimension 0 of a 2-D mixture, with the printed equations as options.

    With every option at its default this equals ``stgmm_lib.gmr.regress(gmm, t)``.

    Parameters
    ----------
    gmm : GMM
        Mixture over (input, output), e.g. (normalised time, scaled angle); ``gmm.dim`` must be 2.
    t : array_like, shape (N,)
        Query values of the input.
    printed_mean : bool, default False
        Eq. 2.5's printed mean, gain ``Sigma_st (Sigma_st)^-1 = 1`` instead of ``Sigma_st Sigma_tt^-1``.
    printed_var : bool, default False
        Eq. 2.5's printed conditional variance ``Sigma_ss + Sigma_st^2 / Sigma_tt`` (a plus instead of a minus).
    weights : bool, default True
        Include the mixing weights in the responsibilities (eq. 2.6 as printed drops them).
    mixing : {"total", "calinon"}, default "total"
        Law of total variance, or eq. 2.7's ``sum_i r_i^2 Sigma_hat_i``.

    Returns
    -------
    mean : ndarray, shape (N,)
        Conditional mean (output units).
    var : ndarray, shape (N,)
        Conditional variance (output units squared).
    """
    if not isinstance(gmm, GMM) or gmm.dim != 2:
        raise ValueError("gmm must be a 2-D stgmm_lib.mixture.GMM (input, output)")
    if mixing not in ("total", "calinon"):
        raise ValueError(f"mixing must be 'total' or 'calinon', got {mixing!r}")
    t = np.asarray(t, dtype=float).ravel()
    if t.size == 0 or not np.all(np.isfinite(t)):
        raise ValueError("t must be a non-empty array of finite query values")
    mu_t, mu_s = gmm.means[:, 0], gmm.means[:, 1]
    s_tt, s_st, s_ss = gmm.covariances[:, 0, 0], gmm.covariances[:, 1, 0], gmm.covariances[:, 1, 1]
    slope = np.ones_like(s_st) if printed_mean else s_st / s_tt
    mean_i = mu_s + slope * (t[:, None] - mu_t)
    var_i = s_ss + s_st**2 / s_tt if printed_var else s_ss - s_st**2 / s_tt
    log_r = -0.5 * (t[:, None] - mu_t) ** 2 / s_tt - 0.5 * np.log(s_tt)
    if weights:
        log_r = log_r + np.log(gmm.weights)
    r = np.exp(log_r - log_r.max(axis=1, keepdims=True))
    r /= r.sum(axis=1, keepdims=True)
    mean = (r * mean_i).sum(axis=1)
    if mixing == "calinon":
        var = (r**2 * var_i).sum(axis=1)
    else:
        var = (r * (var_i + (mean_i - mean[:, None]) ** 2)).sum(axis=1)
    return mean, var


def centre_error_printed(c: Any, l: Any, p_parent: Any, p_child: Any) -> np.ndarray:
    """Eq. A3.4 as printed: the distance ``|(p_child + c) - (p_parent + l)|`` with ``c`` and ``l`` added to the sensor
    positions as they are, not rotated from the sensors' frames into the global frame.

    The corrected form, ``|(p_child + R_child c) - (p_parent + R_parent l)|``, is what
    :func:`stgmm_lib.stroke.joint_centers.static_posture_errors` computes; both agree only when the two sensors keep
    the orientation of the global frame.

    Parameters
    ----------
    c, l : array_like, shape (3,)
        The joint centre in child-sensor and in parent-sensor coordinates, cm.
    p_parent, p_child : array_like, shape (..., 3)
        Sensor positions in the global frame, cm.

    Returns
    -------
    ndarray, shape (...)
        Distances, cm.
    """
    c, l = np.asarray(c, dtype=float), np.asarray(l, dtype=float)
    p_parent, p_child = np.asarray(p_parent, dtype=float), np.asarray(p_child, dtype=float)
    if c.shape != (3,) or l.shape != (3,):
        raise ValueError(f"c and l must have shape (3,), got {c.shape} and {l.shape}")
    if p_parent.shape != p_child.shape or p_parent.shape[-1:] != (3,):
        raise ValueError(f"p_parent and p_child must have the same shape (..., 3), got {p_parent.shape} and "
                         f"{p_child.shape}")
    return np.linalg.norm((p_child + c) - (p_parent + l), axis=-1)


def totals_below_coordinates(table: pd.DataFrame, *, total_row: str = "Total error [cm]") -> pd.DataFrame:
    """Check a table in the layout of Table A3.1: is a column's total smaller than one of its coordinate errors?

    A distance is never smaller than the absolute difference of one coordinate, so neither is its mean over the
    postures: a table of means of eq. A3.4 always has each total at least as large as every coordinate error.

    Parameters
    ----------
    table : DataFrame
        Rows ``X error [cm]``, ``Y error [cm]``, ``Z error [cm]`` and ``total_row``; one column per joint centre.
    total_row : str
        Label of the row of totals.

    Returns
    -------
    pandas.DataFrame
        One row per column of ``table``: ``total``, ``largest coordinate error``, the ``coordinate`` row it is in, and
        ``total below a coordinate`` (True where the table cannot be a table of means of eq. A3.4).
    """
    if total_row not in table.index or len(table.index) < 2:
        raise ValueError(f"table needs the row {total_row!r} and at least one coordinate row, got {list(table.index)}")
    values = table.astype(float)
    coordinates = values.drop(index=total_row)
    largest = coordinates.max()
    return pd.DataFrame({
        "total": values.loc[total_row],
        "largest coordinate error": largest,
        "coordinate": coordinates.idxmax(),
        "total below a coordinate": values.loc[total_row] < largest,
    })


@dataclass(frozen=True)
class Erratum:
    """One place where the thesis prints something wrong.

    Attributes
    ----------
    where : str
        Equation or section.
    printed : str
        What the thesis says.
    correct : str
        What holds (and what the kit implements).
    consequence : str
        What it changes for the results.
    """

    where: str
    printed: str
    correct: str
    consequence: str


CHAPTER_4_ERRATA: tuple[Erratum, ...] = (
    Erratum("eq. 2.11 and the text after eq. 2.12",
            "eq. 2.11 discounts Q(S_{t+1}, A_{t+1}) with λ; the text calls λ the discount factor and γ the trace decay",
            "γ discounts and λ decays the traces, as in eq. 2.14, section 4.3.4 and Sutton and Barto",
            "none for the numbers (γ = λ = 0.9); the kernel follows eq. 2.14"),
    Erratum("section 4.2.2, lemma: 0 < f(x) < 1",
            "f(x) = (1 - e^{-|x|}) / (1 + e^{-|x|}) lies strictly between 0 and 1, so 0 < ε_{t+1} < 1",
            "f(x) = tanh(|x| / 2) is 0 at x = 0: once the values stop changing, eq. 4.1 multiplies ε by 1 - δ = 0.7 "
            "per update, so the ε of all later updates sum to a finite number and exploration stops (only finitely "
            "many random actions, almost surely), contrary to the 'infinitely many visits' the proof needs",
            "learning can stall for good on a path that does not reach the goal; the kit keeps ε at or above "
            "0.1 x the summed MoC (settings field epsilon_floor_share; 0 is the printed rule)"),
    Erratum("section 4.2.2, lemma: conditions on α",
            "with 0 < α < 1 constant, sum α_t = ∞ and sum α_t^2 < ∞ both hold",
            "a constant α gives sum α_t^2 = ∞: the second (Robbins-Monro) condition fails",
            "none for the runs (α = 0.5 constant, as in the literature), but the lemma's convergence claim is void"),
    Erratum("section 4.2.2, lemma: the cited result",
            "Melo and Ribeiro (2007) make gradient-descent SARSA with the adaptive ε converge",
            "the cited result covers Q-learning with fixed exploration; on-policy SARSA with tile coding and an ε "
            "that changes with the values is not covered",
            "no convergence guarantee for Dynamic_AS; the kit measures convergence (greedy policy at the goal)"),
    Erratum("sections 4.2.1 and 4.3.4: the constant C",
            "4.2.1: the accumulated reward 'does not change by more than ±C'; 4.3.4: 'C = 150 (number of trials "
            "before adding more DoF)'",
            "one constant named for two quantities (a band of accumulated reward and a number of trials)",
            "the kit uses 150 for both (settings fields plateau_band_mm, plateau_window); the sensitivity table "
            "varies each"),
)
"""Errata of chapter 4 and section 2.4.2, shown in notebook 07."""


def epsilon_lemma_numbers(*, delta: float = 0.3, epsilon0: float = 0.1, alpha: float = 0.5,
                          steps: int = 10_000) -> dict[str, float]:
    """Numbers behind the errata of the lemma of section 4.2.2, computed with the kit's eqs. 4.1-4.2.

    Parameters
    ----------
    delta, epsilon0 : float
        δ and the starting ε of eq. 4.1 (thesis: 0.3 and 0.1).
    alpha : float
        The constant step size (thesis: 0.5).
    steps : int
        Updates summed.

    Returns
    -------
    dict
        ``f(0)`` (eq. 4.2 at a zero value change, all six joints in the action space), ``epsilon after steps``
        (ε after ``steps`` updates with no value change, above the kit's numerical floor), ``sum of epsilon`` (the
        expected number of random actions over those updates; the limit is ``epsilon0 (1 - δ) / δ``),
        ``sum of epsilon limit``, ``sum of alpha squared`` (``steps α²``, growing without bound).
    """
    rule = AdaptiveEpsilon(np.full(6, 1.0 / 6.0), range(6), epsilon0=epsilon0, delta=delta)
    total = 0.0
    for _ in range(int(steps)):
        total += rule.update(0.0)
    return {"f(0)": rule.information(0.0), "epsilon after steps": rule.value, "floor": EPSILON_FLOOR,
            "sum of epsilon": total, "sum of epsilon limit": epsilon0 * (1.0 - delta) / delta,
            "sum of alpha squared": int(steps) * alpha**2}
