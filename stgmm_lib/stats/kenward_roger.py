"""Kenward-Roger small-sample inference for a random-intercept linear mixed model.

Kenward & Roger (1997, *Biometrics* 53:983-997) correct two things in Wald tests of the fixed effects of a
REML-fitted mixed model: ``cov(beta) = Phi = (X' V^-1 X)^-1`` evaluated at the estimated variance parameters is
too small, and the F statistic built from it is not F distributed with the residual df. They give

* an **adjusted covariance** ``Phi_A = Phi + 2 Phi U Phi`` with
  ``U = sum_ij W_ij (Q_ij - P_i Phi P_j)``  (the ``R_ij`` term of the paper vanishes here because ``V`` is
  linear in the variance components);
* a **scaled F statistic** ``F* = lambda (L beta)' (L Phi_A L')^-1 (L beta) / q`` and its **denominator df**
  ``m``, found by matching the first two moments of ``F*`` to those of an ``F(q, m)`` distribution.

The quantities are those of R's ``pbkrtest`` 0.5 (``vcovAdj``, ``Lb_ddf`` and ``KRmodcomp``), which ``lmerTest``
(``anova(model, ddf = "Kenward-Roger")``) and ``emmeans`` (its default for ``lmer`` models) call:

* variance components ``sigma = (sigma_b^2, sigma^2)`` with ``V = sigma_b^2 G_1 + sigma^2 G_2``,
  ``G_1 = Z Z'`` (1 where two observations share a subject) and ``G_2 = I``;
* ``P_i = -X' V^-1 G_i V^-1 X``, ``Q_ij = X' V^-1 G_i V^-1 G_j V^-1 X``;
* ``W = 2 I_E^-1``, with the expected REML information
  ``(I_E)_ij = tr(V^-1 G_i V^-1 G_j) - 2 tr(Phi Q_ij) + tr(Phi P_i Phi P_j)`` ( = ``tr(P G_i P G_j)``,
  ``P`` the REML projection), i.e. ``W`` is the asymptotic covariance of the variance components;
* for a contrast ``L`` (``q`` rows of full rank): ``Theta = L' (L Phi L')^-1 L``,
  ``A_1 = sum_ij W_ij tr(Theta Phi P_i Phi) tr(Theta Phi P_j Phi)``,
  ``A_2 = sum_ij W_ij tr(Theta Phi P_i Phi Theta Phi P_j Phi)``, and from them ``B, g, c_1, c_2, c_3``,
  ``rho = (1 - A_2/q)^2 (1 + c_1 B) / (q (1 - c_2 B)^2 (1 - c_3 B))``, ``m = 4 + (q + 2) / (q rho - 1)`` and
  ``lambda = m (1 - A_2/q) / (m - 2)``.

For one-row contrasts ``A_1 = A_2`` and ``m = 2 / A_1 = 2 (l' Phi l)^2 / (g' W g)``, ``g_i = d(l' Phi l)/d sigma_i``:
the Satterthwaite df, with the expected instead of the observed information of the variance components, and
``lambda = 1``.

Every matrix is computed from per-subject sums (``V^-1`` is block diagonal with blocks
``(I - c_s 1 1') / sigma^2``, ``c_s = gamma / (1 + n_s gamma)``, ``gamma = sigma_b^2 / sigma^2``), so memory and
time grow with ``n p^2``, not ``n^2``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import stats

__all__ = ["KenwardRoger", "kenward_roger", "full_rank_rows"]


@dataclass(frozen=True)
class KenwardRoger:
    """Kenward-Roger adjustment of one fitted model.

    Attributes
    ----------
    vcov : numpy.ndarray, shape (p, p)
        Unadjusted covariance of the fixed effects ``Phi = (X' V^-1 X)^-1``.
    vcov_adjusted : numpy.ndarray, shape (p, p)
        Adjusted covariance ``Phi_A``.
    p_matrices : numpy.ndarray, shape (2, p, p)
        ``P_1, P_2`` (subject variance, residual variance).
    w : numpy.ndarray, shape (2, 2)
        Asymptotic covariance of ``(sigma_b^2, sigma^2)``: twice the inverse expected REML information.
    """

    vcov: np.ndarray
    vcov_adjusted: np.ndarray
    p_matrices: np.ndarray
    w: np.ndarray

    def _a1_a2(self, lmat: np.ndarray) -> tuple[float, float]:
        phi = self.vcov
        theta = lmat.T @ np.linalg.solve(lmat @ phi @ lmat.T, lmat)
        u = [theta @ phi @ pm @ phi for pm in self.p_matrices]
        tr = np.array([np.trace(ui) for ui in u])
        tr2 = np.array([[np.sum(ui * uj.T) for uj in u] for ui in u])
        return float(tr @ self.w @ tr), float(np.sum(self.w * tr2))

    def ddf(self, lmat: np.ndarray) -> float:
        """Denominator df of the F test of ``L beta = 0`` (``pbkrtest::Lb_ddf``).

        Parameters
        ----------
        lmat : numpy.ndarray, shape (q, p) or (p,)
            Contrast of full row rank.

        Returns
        -------
        float
        """
        lmat = np.atleast_2d(np.asarray(lmat, dtype=float))
        return _moments(*self._a1_a2(lmat), lmat.shape[0])[0]

    def f_test(self, lmat: np.ndarray, beta: np.ndarray) -> tuple[float, float, float, float]:
        """Kenward-Roger F test of ``L beta = 0`` (``pbkrtest::KRmodcomp``; ``lmerTest``'s KR table).

        Parameters
        ----------
        lmat : numpy.ndarray, shape (q, p) or (p,)
            Contrast; rows that are linear combinations of others are removed first.
        beta : numpy.ndarray, shape (p,)
            Fixed-effect estimates.

        Returns
        -------
        (num_df, den_df, F, p) : tuple of float
            ``F`` is the scaled statistic ``lambda F_A``, referred to ``F(num_df, den_df)``.
        """
        lmat = full_rank_rows(np.atleast_2d(np.asarray(lmat, dtype=float)))
        q = lmat.shape[0]
        a1, a2 = self._a1_a2(lmat)
        ddf, scale = _moments(a1, a2, q)
        lb = lmat @ beta
        f_unscaled = float(lb @ np.linalg.solve(lmat @ self.vcov_adjusted @ lmat.T, lb)) / q
        f_value = scale * f_unscaled
        return float(q), float(ddf), float(f_value), float(stats.f.sf(f_value, q, ddf))


def full_rank_rows(lmat: np.ndarray) -> np.ndarray:
    """An orthonormal basis of the row space when ``lmat`` is row-rank deficient (``pbkrtest::force_full_rank``).

    Parameters
    ----------
    lmat : numpy.ndarray, shape (r, p)

    Returns
    -------
    numpy.ndarray, shape (q, p)
        ``lmat`` itself when its rank ``q`` equals ``r``.
    """
    rank = int(np.linalg.matrix_rank(lmat))
    if rank == 0:
        raise ValueError("contrast matrix is zero: nothing to test")
    if rank == lmat.shape[0]:
        return lmat
    q_mat, _ = np.linalg.qr(lmat.T)
    return q_mat[:, :rank].T


def _moments(a1: float, a2: float, q: int) -> tuple[float, float]:
    """Denominator df ``m`` and F scaling ``lambda`` from ``A_1, A_2`` (Kenward & Roger 1997, pbkrtest 0.5)."""
    b = (a1 + 6.0 * a2) / (2.0 * q)
    g = ((q + 1) * a1 - (q + 4) * a2) / ((q + 2) * a2)
    denom = 3 * q + 2 * (1 - g)
    c1, c2, c3 = g / denom, (q - g) / denom, (q + 2 - g) / denom
    v0 = 1.0 + c1 * b
    v0 = 0.0 if abs(v0) < 1e-10 else v0
    v1, v2 = 1.0 - c2 * b, 1.0 - c3 * b
    with np.errstate(divide="ignore", invalid="ignore"):  # degenerate moments give inf / nan, as in R, not an error
        ratio = 1.0 if (abs(1.0 - a2 / q) < 1e-14 and abs(v1) < 1e-14) else np.float64(1.0 - a2 / q) / v1
        rho = ratio**2 * v0 / np.float64(q * v2)
        ddf = 4.0 + (q + 2) / np.float64(q * rho - 1.0)
        scale = 1.0 if abs(ddf - 2.0) < 1e-2 else ddf * (1.0 - a2 / q) / np.float64(ddf - 2.0)
    return float(ddf), float(scale)


def kenward_roger(x: np.ndarray, codes: np.ndarray, var_subject: float, var_residual: float) -> KenwardRoger:
    """Kenward-Roger pieces of ``y = X beta + b_subject + e`` at given variance components.

    Parameters
    ----------
    x : numpy.ndarray, shape (n, p)
        Fixed-effects design matrix.
    codes : numpy.ndarray of int, shape (n,)
        Subject index ``0 .. n_subjects - 1`` of every observation.
    var_subject, var_residual : float
        REML estimates of ``sigma_b^2`` (may be 0 at a singular fit) and ``sigma^2`` (> 0), response units squared.

    Returns
    -------
    KenwardRoger
    """
    if not var_residual > 0:
        raise ValueError("the residual variance must be positive for the Kenward-Roger adjustment")
    n_groups = int(codes.max()) + 1
    sizes = np.bincount(codes, minlength=n_groups).astype(float)
    gamma = var_subject / var_residual
    c = gamma / (1.0 + sizes * gamma)  # per subject

    def group_sum(a):  # Z Z' a: every row replaced by the sum of its subject's rows
        sums = np.zeros((n_groups, a.shape[1]))
        np.add.at(sums, codes, a)
        return sums[codes]

    def v_inv(a):  # V^-1 a
        return (a - c[codes][:, None] * group_sum(a)) / var_residual

    vix = v_inv(x)
    phi = np.linalg.inv(x.T @ vix)
    phi = 0.5 * (phi + phi.T)
    o_mats = [group_sum(vix), vix]  # G_i V^-1 X
    p_mats = np.stack([-(o.T @ vix) for o in o_mats])
    p_mats = 0.5 * (p_mats + np.transpose(p_mats, (0, 2, 1)))
    vi_o = [v_inv(o) for o in o_mats]
    q_mats = [[o_mats[i].T @ vi_o[j] for j in range(2)] for i in range(2)]
    k_tr = _trace_products(sizes, c, var_residual)
    info = np.empty((2, 2))
    for i in range(2):
        for j in range(2):
            info[i, j] = (k_tr[i, j] - 2.0 * np.sum(phi * q_mats[i][j])
                          + np.sum((phi @ p_mats[i]) * (p_mats[j] @ phi)))
    info = 0.5 * (info + info.T)
    if np.min(np.abs(np.linalg.eigvalsh(info))) > 1e-10:
        w = 2.0 * np.linalg.inv(info)
    else:
        w = 2.0 * np.linalg.pinv(info)
    w = 0.5 * (w + w.T)
    u = sum(w[i, j] * (q_mats[i][j] - p_mats[i] @ phi @ p_mats[j]) for i in range(2) for j in range(2))
    phi_a = phi + 2.0 * phi @ u @ phi
    return KenwardRoger(vcov=phi, vcov_adjusted=0.5 * (phi_a + phi_a.T), p_matrices=p_mats, w=w)


def _trace_products(sizes: np.ndarray, c: np.ndarray, var_residual: float) -> np.ndarray:
    """``tr(V^-1 G_i V^-1 G_j)`` for ``G = (Z Z', I)``, summed over the subjects' blocks in closed form.

    A subject's block of ``V^-1`` is ``(I - c 1 1') / sigma^2`` (size ``n``), so with ``s = n (1 - c n)``
    (``= 1' sigma^2 V^-1 1``): ``tr(V^-1 J V^-1 J) = s^2 / sigma^4``, ``tr(V^-1 J V^-1) = n (1 - c n)^2 / sigma^4``
    and ``tr(V^-2) = (n - 2 c n + c^2 n^2) / sigma^4``.
    """
    s = sizes * (1.0 - c * sizes)
    k11 = np.sum(s**2)
    k12 = np.sum(sizes * (1.0 - c * sizes) ** 2)
    k22 = np.sum(sizes - 2.0 * c * sizes + c**2 * sizes**2)
    return np.array([[k11, k12], [k12, k22]]) / var_residual**2

