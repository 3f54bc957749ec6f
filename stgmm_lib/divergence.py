"""Kullback-Leibler divergence between Gaussian mixtures (thesis section 2.2.4).

``D_KL(P || Q) = E_P[log p(x) - log q(x)]`` (eq. 2.8) has no closed form for
mixtures.  This module offers the approximations compared by Hershey and
Olsen (2007), all vectorised over component pairs:

``"variational"`` (Hershey & Olsen, the thesis's choice in section 3.5)
    ``sum_a pi_a log( sum_a' pi_a' exp(-D(f_a||f_a')) / sum_b w_b exp(-D(f_a||g_b)) )``
``"matched_bound"`` (Goldberger et al. 2003)
    ``sum_a pi_a ( D(f_a||g_m(a)) + log(pi_a / w_m(a)) )`` with
    ``m(a) = argmin_b D(f_a||g_b) - log w_b``
``"product"`` (Hershey & Olsen's product-of-Gaussians approximation)
    ``sum_a pi_a log( sum_a' pi_a' z_aa' / sum_b w_b t_ab )`` with
    ``z_aa' = int f_a f_a'`` and ``t_ab = int f_a g_b``
``"montecarlo"``
    the sample mean of ``log p(x) - log q(x)`` over ``x ~ P`` (unbiased; see
    :func:`kl_montecarlo` for the standard error)
``"exact"``
    the closed form for two single Gaussians; "variational" and
    "matched_bound" reduce to it when both mixtures have one component.

For many pairs, :func:`symmetric_kl_matrix` (and :func:`variational_kl_matrix`)
compare every mixture of one set with every mixture of another in a few
vectorised operations, with the same numbers as :func:`symmetric_kl` pair by
pair, bit for bit::

    d = symmetric_kl_matrix(MixtureStack(subject_models), MixtureStack(control_models))

Here ``f_a`` are the components of P with weights ``pi_a`` and ``g_b`` those
of Q with weights ``w_b``; ``D(f_a||g_b)`` is the closed-form Gaussian KL.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from scipy.special import logsumexp

from .mixture import GMM

__all__ = [
    "gaussian_kl",
    "gaussian_kl_matrix",
    "kl",
    "kl_montecarlo",
    "symmetric_kl",
    "METHODS",
    "MixtureStack",
    "variational_kl_matrix",
    "symmetric_kl_matrix",
]

METHODS = ("variational", "matched_bound", "product", "montecarlo", "exact")


def _check_pair(p: Any, q: Any) -> None:
    for name, g in (("p", p), ("q", q)):
        if not isinstance(g, GMM):
            raise ValueError(f"{name} must be a stgmm_lib.mixture.GMM, got {type(g).__name__}")
    if p.dim != q.dim:
        raise ValueError(f"p and q have different dimensions ({p.dim} and {q.dim})")


def gaussian_kl(mean_p: Any, cov_p: Any, mean_q: Any, cov_q: Any) -> float:
    """Closed-form ``D_KL(N(mean_p, cov_p) || N(mean_q, cov_q))`` in nats.

    ``0.5 * (tr(S_q^-1 S_p) + (m_q - m_p)^T S_q^-1 (m_q - m_p) - D + ln |S_q| / |S_p|)``.
    """
    p = GMM([1.0], np.reshape(np.asarray(mean_p, float), (1, -1)), np.asarray(cov_p, float)[None])
    q = GMM([1.0], np.reshape(np.asarray(mean_q, float), (1, -1)), np.asarray(cov_q, float)[None])
    return float(gaussian_kl_matrix(p, q)[0, 0])


def gaussian_kl_matrix(p: GMM, q: GMM) -> np.ndarray:
    """Closed-form KL divergences between all component pairs, ``D(f_a || g_b)``.

    Computed with the cached batched Cholesky factors: with ``M_b = L_qb^-1``,
    ``tr(S_qb^-1 S_pa) = ||M_b L_pa||_F^2`` and the Mahalanobis term is
    ``||M_b (mu_qb - mu_pa)||^2``.

    Returns
    -------
    ndarray, shape (K_p, K_q)
        In nats; non-negative up to rounding (clipped at 0).
    """
    _check_pair(p, q)
    inv_lq = inverse_cholesky(q.cholesky)
    return component_kl(p.means, p.cholesky, p.log_det, q.means, inv_lq, q.log_det)


def inverse_cholesky(cholesky: np.ndarray) -> np.ndarray:
    """Inverses ``L^-1`` of a stack of lower Cholesky factors, shape (K, D, D)."""
    d = cholesky.shape[-1]
    return np.linalg.solve(cholesky, np.broadcast_to(np.eye(d), cholesky.shape))


def component_kl(means_p: np.ndarray, chol_p: np.ndarray, log_det_p: np.ndarray,
                 means_q: np.ndarray, inv_chol_q: np.ndarray, log_det_q: np.ndarray) -> np.ndarray:
    """Closed-form ``D(f_a || g_b)`` between two stacks of Gaussian components, shape (A, B), nats, clipped at 0.

    ``f_a = N(means_p[a], chol_p[a] chol_p[a]^T)``, ``g_b`` likewise with ``inv_chol_q[b] = L_qb^-1``
    (:func:`inverse_cholesky`); ``log_det_*`` are ``log |Sigma|``. The stacks may hold the components of any number
    of mixtures: every entry is computed by the same operations whatever else is in the stack.
    """
    d = means_p.shape[1]
    diff = means_q[None, :, :] - means_p[:, None, :]  # (A, B, d)
    if d <= 2:
        trace, maha = _trace_and_mahalanobis_written_out(inv_chol_q, chol_p, diff)
    else:
        # trace term: sum_ik (M_b L_a)_ik^2 with M_b = L_qb^-1; Mahalanobis term ||M_b (mu_qb - mu_pa)||^2
        prod = np.einsum("bij,ajk->abik", inv_chol_q, chol_p)
        trace = np.einsum("abik,abik->ab", prod, prod)
        z = np.einsum("bij,abj->abi", inv_chol_q, diff)
        maha = np.einsum("abi,abi->ab", z, z)
    out = 0.5 * (trace + maha - d + log_det_q[None, :] - log_det_p[:, None])
    return np.maximum(out, 0.0)


def _trace_and_mahalanobis_written_out(inv_chol_q: np.ndarray, chol_p: np.ndarray,
                                       diff: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The trace and Mahalanobis terms of :func:`component_kl` as explicit sums over the D <= 2 coordinates.

    The additions run in the order of ``numpy.einsum``'s loops for these small D, so the numbers are the same as the
    einsum form's, bit for bit (``tests/test_divergence_matrix.py``), about four times faster: einsum's general loop is slow
    on 2 x 2 factors.
    """
    d = chol_p.shape[1]
    trace = maha = None
    for i in range(d):
        for k in range(d):
            entry = inv_chol_q[None, :, i, 0] * chol_p[:, None, 0, k]
            for j in range(1, d):
                entry = entry + inv_chol_q[None, :, i, j] * chol_p[:, None, j, k]
            trace = entry * entry if trace is None else trace + entry * entry
        z = inv_chol_q[None, :, i, 0] * diff[:, :, 0]
        for j in range(1, d):
            z = z + inv_chol_q[None, :, i, j] * diff[:, :, j]
        maha = z * z if maha is None else maha + z * z
    return trace, maha


def _log_gaussian_overlap(p: GMM, q: GMM) -> np.ndarray:
    """``log int f_a(x) g_b(x) dx = log N(mu_a; mu_b, S_a + S_b)`` for all pairs, shape (K_p, K_q)."""
    d = p.dim
    s = p.covariances[:, None] + q.covariances[None, :]  # (Kp, Kq, d, d)
    chol = np.linalg.cholesky(s)
    diff = (p.means[:, None, :] - q.means[None, :, :])[..., None]
    z = np.linalg.solve(chol, diff)[..., 0]
    log_det = 2.0 * np.log(np.diagonal(chol, axis1=-2, axis2=-1)).sum(axis=-1)
    return -0.5 * (d * math.log(2.0 * math.pi) + log_det + np.einsum("abi,abi->ab", z, z))


def _log_weights(g: GMM) -> np.ndarray:
    with np.errstate(divide="ignore"):
        return np.log(g.weights)


def variational_self_terms(p: GMM) -> np.ndarray:
    """``log sum_a' pi_a' exp(-D(f_a||f_a'))`` per component of P, shape (K_p,): the numerator of the
    variational approximation, which does not depend on Q."""
    return logsumexp(_log_weights(p)[None, :] - gaussian_kl_matrix(p, p), axis=1)


def _kl_variational(p: GMM, q: GMM) -> float:
    num = variational_self_terms(p)
    den = logsumexp(_log_weights(q)[None, :] - gaussian_kl_matrix(p, q), axis=1)
    return float(np.sum(p.weights * (num - den)))


def _kl_matched(p: GMM, q: GMM) -> float:
    d_pq = gaussian_kl_matrix(p, q)
    lw_p, lw_q = _log_weights(p), _log_weights(q)
    match = np.argmin(d_pq - lw_q[None, :], axis=1)
    rows = np.arange(p.n_components)
    terms = d_pq[rows, match] + lw_p - lw_q[match]
    keep = p.weights > 0
    return float(np.sum(p.weights[keep] * terms[keep]))


def _kl_product(p: GMM, q: GMM) -> float:
    lw_p, lw_q = _log_weights(p), _log_weights(q)
    num = logsumexp(lw_p[None, :] + _log_gaussian_overlap(p, p), axis=1)
    den = logsumexp(lw_q[None, :] + _log_gaussian_overlap(p, q), axis=1)
    return float(np.sum(p.weights * (num - den)))


def kl_montecarlo(
    p: GMM, q: GMM, n_samples: int = 100_000, random_state: int | np.random.Generator | None = 0
) -> tuple[float, float]:
    """Monte Carlo estimate of ``D_KL(P || Q)`` and its standard error.

    Draws ``n_samples`` points from P and averages ``log p(x) - log q(x)``.

    Returns
    -------
    estimate : float
        In nats.
    standard_error : float
        ``std(log p - log q) / sqrt(n_samples)`` in nats.
    """
    _check_pair(p, q)
    if int(n_samples) != n_samples or n_samples < 2:
        raise ValueError(f"n_samples must be an integer >= 2, got {n_samples!r}")
    x = p.sample(int(n_samples), random_state=random_state)
    ratio = p.logpdf(x) - q.logpdf(x)
    return float(ratio.mean()), float(ratio.std(ddof=1) / math.sqrt(ratio.size))


def kl(
    p: GMM,
    q: GMM,
    method: str = "variational",
    *,
    n_samples: int = 100_000,
    random_state: int | np.random.Generator | None = 0,
) -> float:
    """Approximate ``D_KL(P || Q)`` (eq. 2.8) between two Gaussian mixtures, in nats.

    Parameters
    ----------
    p, q : GMM
        Mixtures of the same dimension (P is the "expected" distribution).
    method : {"variational", "matched_bound", "product", "montecarlo", "exact"}
        See the module docstring.  ``"exact"`` requires single Gaussians.
    n_samples, random_state
        Only for ``"montecarlo"``.

    Returns
    -------
    float

    Notes
    -----
    ``kl(p, p) == 0`` for "variational", "product", "montecarlo" and "exact".
    The matched bound gives 0 for ``kl(p, p)`` when every component is its
    own best match (always the case for equal weights); with unequal weights
    a heavy neighbour can be matched instead and the value becomes negative.
    """
    _check_pair(p, q)
    if method == "variational":
        return _kl_variational(p, q)
    if method == "matched_bound":
        return _kl_matched(p, q)
    if method == "product":
        return _kl_product(p, q)
    if method == "montecarlo":
        return kl_montecarlo(p, q, n_samples=n_samples, random_state=random_state)[0]
    if method == "exact":
        if p.n_components != 1 or q.n_components != 1:
            raise ValueError(
                "method='exact' needs two single Gaussians, got "
                f"K={p.n_components} and K={q.n_components}; use an approximation or 'montecarlo'"
            )
        return float(gaussian_kl_matrix(p, q)[0, 0])
    raise ValueError(f"unknown method {method!r}; choose one of {METHODS}")


def symmetric_kl(p: GMM, q: GMM, method: str = "variational", **kwargs: Any) -> float:
    """Symmetric KL divergence of thesis eq. 2.10, the AVERAGE of both directions.

    ``D_sym(P, Q) = (D_KL(P || Q) + D_KL(Q || P)) / 2`` (the thesis divides
    the sum by 2).  Extra keyword arguments go to :func:`kl`.
    """
    return 0.5 * (kl(p, q, method=method, **kwargs) + kl(q, p, method=method, **kwargs))


# --------------------------------------------------------------------------- many pairs at once
# The variational KL between every mixture of one set and every mixture of another, vectorised: the same numbers as
# kl() / symmetric_kl() pair by pair, bit for bit, in a few array operations per *number of components* instead of
# some twenty per *pair of mixtures*:
# * the closed-form Gaussian KL of every component of one set against every component of the other is one array
#   (component_kl, the formula of gaussian_kl_matrix);
# * the log-sum-exp over the components of the second mixture and the weighted sum over those of the first are
#   taken over blocks of mixtures with the same number of components, so every reduction runs over the same
#   contiguous numbers, in the same order, as in the pairwise function (which is why the results are identical, not
#   merely close);
# * the numerator log sum_a' pi_a' exp(-D(f_a||f_a')) depends on one mixture only and is computed once per mixture
#   (MixtureStack), not once per pair.

_BLOCK_ENTRIES = 1 << 20
"""Component pairs evaluated in one block of array operations (8 MB per intermediate array, some 100 MB in all)."""


class MixtureStack:
    """The components of several Gaussian mixtures of one dimension, stacked for vectorised divergences.

    Parameters
    ----------
    mixtures : sequence of GMM
        At least one mixture; all of the same dimension D.

    Attributes
    ----------
    mixtures : tuple of GMM
    n_components : ndarray of int, shape (n,)
        K of every mixture.
    means, cholesky, inverse_cholesky, log_det, weights, log_weights, self_terms : ndarray
        Per component, the mixtures' components one after the other (shapes (N, D), (N, D, D), (N, D, D), (N,),
        (N,), (N,), (N,) with N the total number of components); ``self_terms`` are
        :func:`stgmm_lib.divergence.variational_self_terms`.
    """

    def __init__(self, mixtures: Sequence[GMM]) -> None:
        mixtures = tuple(mixtures)
        if not mixtures:
            raise ValueError("MixtureStack needs at least one mixture")
        bad = [i for i, g in enumerate(mixtures) if not isinstance(g, GMM)]
        if bad:
            raise ValueError(f"mixtures {bad} are not stgmm_lib.mixture.GMM objects")
        dims = {g.dim for g in mixtures}
        if len(dims) > 1:
            raise ValueError(f"the mixtures have different dimensions {sorted(dims)}")
        self.mixtures = mixtures
        self.n_components = np.array([g.n_components for g in mixtures], dtype=np.int64)
        self._start = np.concatenate([[0], np.cumsum(self.n_components)[:-1]])
        self.means = np.concatenate([g.means for g in mixtures])
        self.cholesky = np.concatenate([g.cholesky for g in mixtures])
        self.inverse_cholesky = np.concatenate([inverse_cholesky(g.cholesky) for g in mixtures])
        self.log_det = np.concatenate([g.log_det for g in mixtures])
        self.weights = np.concatenate([g.weights for g in mixtures])
        with np.errstate(divide="ignore"):
            self.log_weights = np.log(self.weights)
        self.self_terms = np.concatenate([variational_self_terms(g) for g in mixtures])

    def __len__(self) -> int:
        return len(self.mixtures)

    @property
    def dim(self) -> int:
        """Dimension D of the mixtures."""
        return int(self.means.shape[1])

    def groups(self, members: np.ndarray | None = None) -> dict[int, np.ndarray]:
        """``K -> positions`` of the mixtures (of ``members``, default all) with K components."""
        members = np.arange(len(self)) if members is None else np.asarray(members, dtype=np.int64)
        ks = self.n_components[members]
        return {int(k): members[ks == k] for k in np.unique(ks)}

    def rows(self, members: np.ndarray) -> np.ndarray:
        """Indices of the components of ``members`` (positions of mixtures), mixture after mixture."""
        members = np.asarray(members, dtype=np.int64)
        if members.size == 0:
            return np.zeros(0, dtype=np.int64)
        return np.concatenate([np.arange(s, s + k) for s, k in zip(self._start[members], self.n_components[members])])


def _as_stack(mixtures: MixtureStack | Sequence[GMM]) -> MixtureStack:
    return mixtures if isinstance(mixtures, MixtureStack) else MixtureStack(mixtures)


def _chunks(members: np.ndarray, n_components: np.ndarray, n_columns: int) -> list[np.ndarray]:
    """Split ``members`` so that each chunk's components times ``n_columns`` stay under :data:`_BLOCK_ENTRIES`."""
    budget = max(1, _BLOCK_ENTRIES // max(n_columns, 1))
    chunks, current, size = [], [], 0
    for m in members:
        if current and size + n_components[m] > budget:
            chunks.append(np.array(current))
            current, size = [], 0
        current.append(m)
        size += n_components[m]
    if current:
        chunks.append(np.array(current))
    return chunks


def _forward_block(p: MixtureStack, p_members: np.ndarray, q: MixtureStack, q_members: np.ndarray,
                   k_q: int, out: np.ndarray) -> None:
    """``kl(p_i || q_j)`` for the mixtures ``p_members`` against ``q_members`` (all with ``k_q`` components)."""
    cols = q.rows(q_members)
    rows = p.rows(p_members)
    d = component_kl(p.means[rows], p.cholesky[rows], p.log_det[rows],
                     q.means[cols], q.inverse_cholesky[cols], q.log_det[cols])
    # log-sum-exp over each q mixture's components: a contiguous run of k_q numbers per (p component, q mixture)
    den = logsumexp(q.log_weights[cols].reshape(-1, k_q)[None] - d.reshape(len(rows), -1, k_q), axis=-1)
    local = np.concatenate([[0], np.cumsum(p.n_components[p_members])[:-1]])
    for k_p in np.unique(p.n_components[p_members]):
        sel = np.flatnonzero(p.n_components[p_members] == k_p)
        idx = (local[sel][:, None] + np.arange(k_p)[None]).ravel()
        den_k = np.ascontiguousarray(den[idx].reshape(len(sel), k_p, -1).transpose(0, 2, 1))
        w = p.weights[rows][idx].reshape(len(sel), 1, k_p)
        num = p.self_terms[rows][idx].reshape(len(sel), 1, k_p)
        out[np.ix_(p_members[sel], q_members)] = np.sum(w * (num - den_k), axis=-1)


def variational_kl_matrix(p: MixtureStack | Sequence[GMM], q: MixtureStack | Sequence[GMM]) -> np.ndarray:
    """Variational ``D_KL(p_i || q_j)`` (eq. 2.9, Hershey and Olsen) for every mixture ``p_i`` and ``q_j``.

    Parameters
    ----------
    p, q : MixtureStack or sequence of GMM
        Mixtures of one dimension.

    Returns
    -------
    ndarray, shape (len(p), len(q))
        In nats; entry ``[i, j]`` equals ``stgmm_lib.divergence.kl(p_i, q_j)`` exactly.
    """
    p, q = _as_stack(p), _as_stack(q)
    if p.dim != q.dim:
        raise ValueError(f"the two sets have different dimensions ({p.dim} and {q.dim})")
    out = np.empty((len(p), len(q)))
    for k_q, q_members in q.groups().items():
        n_cols = int(k_q * len(q_members))
        for p_members in _chunks(np.arange(len(p)), p.n_components, n_cols):
            _forward_block(p, p_members, q, q_members, k_q, out)
    return out


def symmetric_kl_matrix(p: MixtureStack | Sequence[GMM], q: MixtureStack | Sequence[GMM]) -> np.ndarray:
    """Symmetric variational KL (eq. 2.10, the average of both directions) for every ``p_i`` and ``q_j``.

    Returns
    -------
    ndarray, shape (len(p), len(q))
        In nats; entry ``[i, j]`` equals ``stgmm_lib.divergence.symmetric_kl(p_i, q_j)`` exactly.
    """
    p, q = _as_stack(p), _as_stack(q)
    return 0.5 * (variational_kl_matrix(p, q) + variational_kl_matrix(q, p).T)
