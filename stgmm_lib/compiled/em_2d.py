"""Compiled EM and K-means start for two-dimensional full-covariance Gaussian mixtures (time, angle).

The kernels compute what the general-D numpy path of :mod:`stgmm_lib.mixture` computes (:func:`~stgmm_lib.mixture.
kmeans_init`, :func:`~stgmm_lib.mixture.em_full`, the covariance floor), for D = 2, in loops compiled with numba
(:mod:`stgmm_lib.compiled.jit`):

* **EM**: one pass over the points per iteration fuses the E-step (log densities, log-sum-exp responsibilities,
  the log-likelihood) with the sums of the M-step (``sum_n r_nk [1, x, x x^T]``); inverses and determinants of the
  2x2 covariances are closed-form. A responsibility whose exponent is below :data:`UNDERFLOW` is exactly 0 in
  floating point (``exp(x) == 0`` there), so its exponential and its sums are skipped without changing any result.
* **Covariance floor** (:func:`~stgmm_lib.mixture._apply_floor`): the two eigenvalues of the covariance in
  floor-scaled coordinates are computed in closed form; a covariance above the floor is left as it is, one that
  crosses it is raised along the eigenvector below the floor, ``M + (1 - l1) (l2 I - M) / (l2 - l1)``, and one
  entirely below it becomes ``diag(floor)`` -- the same clipping of eigenvalues at 1 without an eigendecomposition.
* **K-means start**: scikit-learn's k-means++ seeding (``sklearn.cluster.kmeans_plusplus``: the first centre drawn
  uniformly, then ``2 + int(ln K)`` candidates per centre drawn in proportion to the squared distance, the one that
  lowers the potential most kept, distances as ``-2 x.c + |c|^2 + |x|^2`` clipped at 0), fed with the same uniform
  numbers from the same ``RandomState`` stream, followed by Lloyd iterations until the labels stop changing.

Every sum runs in point order, where numpy's matrix products block their sums differently: results agree with the
numpy path to rounding (the comparison is in ``tests/test_em_2d.py`` and ``benchmarks/bench_em_agreement.py``).

Shapes: points ``X`` (N, 2); weights (K,); means (K, 2); covariances (K, 2, 2). Status codes of an EM run:
:data:`OK`, :data:`SINGULAR` (a covariance is not positive definite at the start of an iteration) and
:data:`SINGULAR_AT_END` (the final model's).
"""

from __future__ import annotations

import math

import numpy as np

from .jit import JIT_ENABLED, njit

__all__ = ["OK", "SINGULAR", "SINGULAR_AT_END", "UNDERFLOW", "seeding_uniforms", "kmeans_plusplus", "lloyd",
           "params_from_labels", "em", "fit_components"]

OK, SINGULAR, SINGULAR_AT_END = 0, 1, 2
"""Status of an EM run: converged or stopped at ``max_iter``; failed in an iteration; failed on the final model."""

UNDERFLOW = -72.0
"""Responsibilities ``exp(e)`` with ``e`` below this (relative to the largest term of the point, ``e <= 0``) are set
to 0: ``exp(-72) = 5.4e-32`` is below half a unit in the last place of the point's sum (at least 1), and a
component's sums of N such terms stay below ``N * 5.4e-32``, against the ``10 eps = 2.2e-15`` every component's
count carries (so even an emptied component's mean moves by less than ``N * 2.5e-17``)."""

_BLOCK = 256
"""Points per block of the E-step (the block's log densities stay in the first-level cache)."""

_LOG_2PI = math.log(2.0 * math.pi)
_TINY = float(np.finfo(float).tiny)
_NK_EPS = 10.0 * float(np.finfo(float).eps)
_LOG2E = 1.4426950408889634
_LN2_HI = 6.93147180369123816490e-01  # ln 2 with trailing zero bits: n * _LN2_HI is exact for |n| < 2^11
_LN2_LO = 1.90821492927058770002e-10
_SHIFT = 2.0**52 + 1023.0
"""Added to ``e / ln 2`` (between -104 and 0), it rounds to an integer ``n`` and leaves ``n + 1023``, the biased
exponent of ``2^n``, in the low bits of the mantissa."""
_FUSED = frozenset({"contract"})
"""Floating-point licence of the E-step's element-wise loops: multiply-adds may be fused."""
_PEAK = frozenset({"nnan", "ninf", "nsz", "reassoc"})
"""Floating-point licences of a maximum over finite values: it may be taken in vector lanes."""
_SUMS = frozenset({"reassoc", "contract", "nsz", "arcp"})
"""Floating-point licences of the E-step's sums: they may be reordered (into vector lanes)."""

if JIT_ENABLED:
    from llvmlite import ir
    from numba import types
    from numba.extending import intrinsic

    @intrinsic
    def _exponent_scale(typingctx, shifted):
        """``2^n`` for ``shifted = n + _SHIFT``: its low mantissa bits moved into the exponent field."""

        def codegen(context, builder, signature, args):
            bits = builder.bitcast(args[0], ir.IntType(64))
            return builder.bitcast(builder.shl(bits, ir.Constant(ir.IntType(64), 52)), ir.DoubleType())

        return types.float64(types.float64), codegen
else:
    def _exponent_scale(shifted):
        """``2^n`` for ``shifted = n + _SHIFT`` (plain Python)."""
        return math.ldexp(1.0, int(shifted - _SHIFT))


@njit
def kmeans_plusplus(XT, k, uniforms):
    """k-means++ centres (K, 2) and their point indices (K,) of the points ``XT`` (2, N), as
    ``sklearn.cluster.kmeans_plusplus`` computes them from the same ``uniforms`` (:func:`seeding_uniforms`).

    The first centre is ``RandomState.choice(N, p=1/N)``: ``searchsorted(cumsum(p) / sum(p), u, "right")``;
    each further one is the best of ``2 + int(ln K)`` candidates ``searchsorted(cumsum(D), u * sum(D), "left")``
    (D: squared distances to the nearest centre so far), the one whose potential ``sum(min(D, D_candidate))`` is
    lowest (the first on ties).
    """
    n = XT.shape[1]
    n_local = 2 + int(math.log(k))
    x0, x1 = XT[0], XT[1]
    sq_norms = np.empty(n)
    cdf = np.empty(n)
    acc = 0.0
    for i in range(n):
        sq_norms[i] = x0[i] * x0[i] + x1[i] * x1[i]
        acc += 1.0 / n
        cdf[i] = acc
    first = 0
    for i in range(n):
        if cdf[i] / acc <= uniforms[0]:
            first = i + 1
    index = np.empty(k, np.int64)
    index[0] = min(first, n - 1)
    closest = np.empty(n)
    cumulative = np.empty(n)
    trial = np.empty(n)
    best_row = np.empty(n)
    _distances_to(XT, sq_norms, index[0], closest)
    for i in range(n):
        closest[i] = max(closest[i], 0.0)
    pot = 0.0
    for i in range(n):
        pot += closest[i]
    for c in range(1, k):
        acc = 0.0
        for i in range(n):
            acc += closest[i]
            cumulative[i] = acc
        best_pot, best_id = np.inf, -1
        for j in range(n_local):
            target = uniforms[1 + (c - 1) * n_local + j] * pot
            lo, hi = 0, n  # searchsorted "left": the first i with cumulative[i] >= target
            while lo < hi:
                mid = (lo + hi) // 2
                if cumulative[mid] < target:
                    lo = mid + 1
                else:
                    hi = mid
            candidate = min(lo, n - 1)
            _distances_to(XT, sq_norms, candidate, trial)
            candidate_pot = 0.0
            for i in range(n):
                trial[i] = min(closest[i], max(trial[i], 0.0))
                candidate_pot += trial[i]
            if candidate_pot < best_pot:
                best_pot, best_id = candidate_pot, candidate
                best_row[:] = trial
        pot = best_pot
        closest[:] = best_row
        index[c] = best_id
    centers = np.empty((k, 2))
    for c in range(k):
        centers[c, 0], centers[c, 1] = x0[index[c]], x1[index[c]]
    return centers, index


@njit
def _distances_to(XT, sq_norms, centre, out):
    """Squared distances of every point to point ``centre``, as scikit-learn forms them:
    ``-2 x.c + |c|^2 + |x|^2`` (not yet clipped at 0)."""
    c0, c1 = XT[0, centre], XT[1, centre]
    cc = c0 * c0 + c1 * c1
    x0, x1 = XT[0], XT[1]
    for i in range(XT.shape[1]):
        out[i] = -2.0 * (c0 * x0[i] + c1 * x1[i]) + cc + sq_norms[i]


@njit
def lloyd(XT, centers, max_iter):
    """Lloyd iterations from ``centers`` (K, 2; updated in place) until the labels stop changing; labels (N,).

    Each point goes to the centre with the smallest ``|c|^2 - 2 x.c`` (the first on ties); an empty cluster keeps
    its centre.
    """
    n, k = XT.shape[1], centers.shape[0]
    x0, x1 = XT[0], XT[1]
    labels = np.full(n, -1, np.int64)
    cc = np.empty(k)
    counts = np.empty(k, np.int64)
    sums = np.empty((k, 2))
    for it in range(max_iter):
        for j in range(k):
            cc[j] = centers[j, 0] * centers[j, 0] + centers[j, 1] * centers[j, 1]
        changed = False
        for i in range(n):
            best, best_j = np.inf, 0
            for j in range(k):
                d = cc[j] - 2.0 * (centers[j, 0] * x0[i] + centers[j, 1] * x1[i])
                if d < best:
                    best, best_j = d, j
            changed |= best_j != labels[i]
            labels[i] = best_j
        if it > 0 and not changed:
            break
        counts[:] = 0
        sums[:] = 0.0
        for i in range(n):
            j = labels[i]
            counts[j] += 1
            sums[j, 0] += x0[i]
            sums[j, 1] += x1[i]
        for j in range(k):
            if counts[j] > 0:
                centers[j, 0] = sums[j, 0] / counts[j]
                centers[j, 1] = sums[j, 1] / counts[j]
    return labels


@njit
def _floor_2x2(c00, c01, c11, floor):
    """Covariance raised to ``diag(floor)`` in the Loewner order (see ``mixture._apply_floor``), closed form."""
    s0, s1 = math.sqrt(floor[0]), math.sqrt(floor[1])
    o00, o01, o11 = s0 * s0, s0 * s1, s1 * s1
    a, b, c = c00 / o00, c01 / o01, c11 / o11
    mid = 0.5 * (a + c)
    half = math.hypot(0.5 * (a - c), b)
    low, high = mid - half, mid + half
    if low >= 1.0:
        return c00, c01, c11
    if high <= 1.0:
        return o00, 0.0, o11
    lift = (1.0 - low) / (high - low)  # M + (1 - l1) P1 with the projector P1 = (l2 I - M) / (l2 - l1)
    return (a + lift * (high - a)) * o00, (b - lift * b) * o01, (c + lift * (high - c)) * o11


@njit
def _finish_params(stats, n, reg_covar, floor, use_floor, w, mu, cov):
    """Weights, means and covariances from ``stats[k] = sum_n r_nk [1, x0, x1, x0^2, x0 x1, x1^2]`` (in place)."""
    for j in range(stats.shape[0]):
        nk = stats[j, 0] + _NK_EPS
        m0, m1 = stats[j, 1] / nk, stats[j, 2] / nk
        c00 = stats[j, 3] / nk - m0 * m0 + reg_covar
        c01 = stats[j, 4] / nk - m0 * m1
        c11 = stats[j, 5] / nk - m1 * m1 + reg_covar
        if use_floor:
            c00, c01, c11 = _floor_2x2(c00, c01, c11, floor)
        w[j] = nk / n
        mu[j, 0], mu[j, 1] = m0, m1
        cov[j, 0, 0], cov[j, 0, 1], cov[j, 1, 0], cov[j, 1, 1] = c00, c01, c01, c11


@njit
def params_from_labels(XT, labels, k, reg_covar, floor, use_floor):
    """Starting weights (K,), means (K, 2) and covariances (K, 2, 2) of a hard partition (floored)."""
    stats = np.zeros((k, 6))
    for i in range(XT.shape[1]):
        j = labels[i]
        x0, x1 = XT[0, i], XT[1, i]
        stats[j, 0] += 1.0
        stats[j, 1] += x0
        stats[j, 2] += x1
        stats[j, 3] += x0 * x0
        stats[j, 4] += x0 * x1
        stats[j, 5] += x1 * x1
    w, mu, cov = np.empty(k), np.empty((k, 2)), np.empty((k, 2, 2))
    _finish_params(stats, XT.shape[1], reg_covar, floor, use_floor, w, mu, cov)
    return w, mu, cov


@njit
def _density_terms(w, mu, cov, terms):
    """Rows of ``terms`` (6, K): ``mu0, mu1, P00, 2 P01, P11, log w - (2 log 2 pi + log|Sigma|) / 2`` with
    ``P = Sigma^-1`` in closed form; False if a covariance is not positive definite."""
    for j in range(w.shape[0]):
        c00, c01, c11 = cov[j, 0, 0], cov[j, 0, 1], cov[j, 1, 1]
        det = c00 * c11 - c01 * c01
        if not (c00 > 0.0 and det > 0.0 and math.isfinite(det)):
            return False
        terms[0, j], terms[1, j] = mu[j, 0], mu[j, 1]
        terms[2, j], terms[3, j], terms[4, j] = c11 / det, -2.0 * c01 / det, c00 / det
        terms[5, j] = math.log(max(w[j], _TINY)) - 0.5 * (2.0 * _LOG_2PI + math.log(det))
    return True


@njit(fastmath=_FUSED)
def _log_densities(x0, x1, terms, block):
    """Rows ``0..K-1`` of ``block``: ``log w_k + log g(x_i | mu_k, Sigma_k)`` at the points ``x0, x1`` (length
    ``m``); row K: their maximum over the components."""
    k, m = terms.shape[1], x0.shape[0]
    top = block[k]
    for i in range(m):
        top[i] = -np.inf
    for j in range(k):
        m0, m1, a, b, c, const = terms[0, j], terms[1, j], terms[2, j], terms[3, j], terms[4, j], terms[5, j]
        row = block[j]
        for i in range(m):
            d0, d1 = x0[i] - m0, x1[i] - m1
            value = const - 0.5 * (a * d0 * d0 + b * d0 * d1 + c * d1 * d1)
            row[i] = value
            top[i] = max(top[i], value)


@njit(fastmath=_FUSED)
def _exponentials(block, k, m, live):
    """``block[j, i] = exp(block[j, i] - top_i)`` (0 below :data:`UNDERFLOW`) and their sum ``s_i`` in row K + 1;
    ``live[j]``: whether component j has a nonzero term in the block (the rows of the others are left as they are).

    The exponential is computed in plain arithmetic, within one unit in the last place, so that the loop compiles
    to vector instructions (a call of the C library's ``exp`` does not): ``e = n ln 2 + r`` with the integer ``n``
    rounded by adding :data:`_SHIFT`, ``|r| <= ln(2) / 2`` (Cody and Waite's two-part ``ln 2``), ``exp(r)`` by its
    Taylor series to degree 13 (truncation below 5e-18 relative), and ``2^n`` from the bits of the shifted sum.
    """
    top, total = block[k], block[k + 1]
    for i in range(m):
        total[i] = 0.0
    for j in range(k):
        row = block[j]
        live[j] = _peak(row, top, m) > UNDERFLOW
        if not live[j]:  # the component is far from every point of the block
            continue
        for i in range(m):
            e = row[i] - top[i]
            x = max(e, UNDERFLOW)
            t = x * _LOG2E + _SHIFT
            n = t - _SHIFT
            r = (x - n * _LN2_HI) - n * _LN2_LO
            p = 1.0 / 6227020800.0
            p = p * r + 1.0 / 479001600.0
            p = p * r + 1.0 / 39916800.0
            p = p * r + 1.0 / 3628800.0
            p = p * r + 1.0 / 362880.0
            p = p * r + 1.0 / 40320.0
            p = p * r + 1.0 / 5040.0
            p = p * r + 1.0 / 720.0
            p = p * r + 1.0 / 120.0
            p = p * r + 1.0 / 24.0
            p = p * r + 1.0 / 6.0
            p = p * r + 0.5
            p = p * r + 1.0
            p = p * r + 1.0
            p = p * _exponent_scale(t) if e > UNDERFLOW else 0.0
            row[i] = p
            total[i] += p


@njit(fastmath=_PEAK)
def _peak(row, top, m):
    """``max_i row[i] - top[i]`` over the block (finite values)."""
    out = row[0] - top[0]
    for i in range(1, m):
        out = max(out, row[i] - top[i])
    return out


@njit(fastmath=_SUMS)
def _block_log_likelihood(block, k, m):
    """``sum_i top_i + log s_i`` of a block (the logs taken of products of the ``s_i``, each in [1, K]); row K + 1
    becomes ``1 / s_i``."""
    top, total = block[k], block[k + 1]
    chunk = max(1, int(690.0 / math.log(max(k, 2))))  # K^chunk < 1e300
    out = 0.0
    for i in range(m):
        out += top[i]
    for lo in range(0, m, chunk):
        product = 1.0
        for i in range(lo, min(lo + chunk, m)):
            product *= total[i]
        out += math.log(product)
    for i in range(m):
        total[i] = 1.0 / total[i]
    return out


@njit(fastmath=_SUMS)
def _accumulate(x0, x1, block, k, live, stats):
    """``stats[j] += sum_i r_ij [1, x0, x1, x0^2, x0 x1, x1^2]`` with ``r_ij = block[j, i] / s_i`` (live rows)."""
    inv = block[k + 1]
    for j in range(k):
        if not live[j]:
            continue
        row = block[j]
        s0 = s1 = s2 = s3 = s4 = s5 = 0.0
        for i in range(x0.shape[0]):
            r = row[i] * inv[i]
            y0, y1 = x0[i], x1[i]
            s0 += r
            s1 += r * y0
            s2 += r * y1
            s3 += r * y0 * y0
            s4 += r * y0 * y1
            s5 += r * y1 * y1
        stats[j, 0] += s0
        stats[j, 1] += s1
        stats[j, 2] += s2
        stats[j, 3] += s3
        stats[j, 4] += s4
        stats[j, 5] += s5


@njit
def _e_step(XT, terms, block, stats, accumulate):
    """Total log-likelihood of the points ``XT`` (2, N); with ``accumulate``, ``stats`` (K, 6) becomes
    ``sum_n r_nk [1, x0, x1, x0^2, x0 x1, x1^2]``.

    The points are taken in blocks of ``B`` (scratch ``block``, shape (K + 2, B), in the first-level cache): log
    densities, responsibilities and the sums of the M-step, each a loop along the block's points. The exponentials
    and sums of a component without a nonzero responsibility in the block are skipped: with the points in time
    order (:func:`em` sorts them), a block spans a short stretch of time, and most components lie elsewhere.
    """
    n, k = XT.shape[1], terms.shape[1]
    size = block.shape[1]
    live = np.empty(k, np.bool_)
    if accumulate:
        stats[:] = 0.0
    total = 0.0
    for start in range(0, n, size):
        x0, x1 = XT[0, start:start + size], XT[1, start:start + size]
        m = x0.shape[0]
        _log_densities(x0, x1, terms, block)
        _exponentials(block, k, m, live)
        total += _block_log_likelihood(block, k, m)
        if accumulate:
            _accumulate(x0, x1, block, k, live, stats)
    return total


@njit
def em(XT, w, mu, cov, tol, max_iter, reg_covar, floor, use_floor):
    """EM from ``w, mu, cov`` (updated in place to the final model), as ``mixture.em_full``; points ``XT`` (2, N).

    Returns ``(status, n_iter, converged, log_likelihood)``: EM stops when the mean log-likelihood per point
    changes by less than ``tol``, or after ``max_iter`` iterations; ``log_likelihood`` is that of the final model.
    The points are taken in the order of their first coordinate (time), which changes only the order of the sums.
    """
    n, k = XT.shape[1], w.shape[0]
    XT = XT[:, np.argsort(XT[0], kind="mergesort")]
    terms = np.empty((6, k))
    block = np.empty((k + 2, min(n, _BLOCK)))
    stats = np.empty((k, 6))
    prev = -np.inf
    converged = False
    n_iter = 0
    for it in range(1, max_iter + 1):
        n_iter = it
        if not _density_terms(w, mu, cov, terms):
            return SINGULAR, n_iter, False, np.nan
        mean_ll = _e_step(XT, terms, block, stats, True) / n
        _finish_params(stats, n, reg_covar, floor, use_floor, w, mu, cov)
        if abs(mean_ll - prev) < tol:
            converged = True
            break
        prev = mean_ll
    if not _density_terms(w, mu, cov, terms):
        return SINGULAR_AT_END, n_iter, converged, np.nan
    total = _e_step(XT, terms, block, stats, False)
    if not math.isfinite(total):
        return SINGULAR_AT_END, n_iter, converged, np.nan
    return OK, n_iter, converged, total


@njit
def seeding_uniforms(seed, k):
    """The uniform numbers of one k-means++ seeding: ``RandomState(seed).random_sample(1 + (k - 1) n_local)``,
    ``n_local = 2 + int(ln k)``, by the same Mersenne Twister (MT19937, seeded by ``init_genrand``, 53-bit
    doubles from two 32-bit draws)."""
    state = np.empty(624, np.int64)
    state[0] = seed & 0xFFFFFFFF
    for i in range(1, 624):
        prev = state[i - 1]
        state[i] = (1812433253 * (prev ^ (prev >> 30)) + i) & 0xFFFFFFFF
    count = 1 + (k - 1) * (2 + int(math.log(k)))
    out = np.empty(count)
    pos = 624
    words = np.empty(2, np.int64)
    for c in range(count):
        for half in range(2):
            if pos >= 624:
                for i in range(624):
                    y = (state[i] & 0x80000000) | (state[(i + 1) % 624] & 0x7FFFFFFF)
                    state[i] = state[(i + 397) % 624] ^ (y >> 1) ^ (0x9908B0DF if y & 1 else 0)
                pos = 0
            y = state[pos]
            pos += 1
            y ^= y >> 11
            y ^= (y << 7) & 0x9D2C5680
            y ^= (y << 15) & 0xEFC60000
            y ^= y >> 18
            words[half] = y
        out[c] = ((words[0] >> 5) * 67108864.0 + (words[1] >> 6)) / 9007199254740992.0
    return out


@njit
def fit_components(XT, k, seeds, first_lloyd, tol, max_iter, reg_covar, floor, use_floor):
    """Best of ``len(seeds)`` EM runs with K components on the points ``XT`` (2, N): the highest log-likelihood,
    the first run on ties.

    Run ``r`` starts from the k-means++ seeding of ``RandomState(seeds[r])`` (:func:`seeding_uniforms`) and Lloyd
    iterations (``first_lloyd`` for the first run, 1 -- the seeding's own partition -- for the others). Returns the
    best run's ``w, mu, cov, log_likelihood, n_iter, converged`` (``log_likelihood`` NaN when every run failed) and
    per run its status and iteration count.
    """
    n_runs = seeds.shape[0]
    best_w, best_mu, best_cov = np.zeros(k), np.zeros((k, 2)), np.zeros((k, 2, 2))
    best_ll, best_iter, best_converged, found = np.nan, 0, False, False
    status = np.empty(n_runs, np.int64)
    iters = np.empty(n_runs, np.int64)
    for run in range(n_runs):
        centers, _ = kmeans_plusplus(XT, k, seeding_uniforms(seeds[run], k))
        labels = lloyd(XT, centers, first_lloyd if run == 0 else 1)
        w, mu, cov = params_from_labels(XT, labels, k, reg_covar, floor, use_floor)
        code, n_iter, converged, ll = em(XT, w, mu, cov, tol, max_iter, reg_covar, floor, use_floor)
        status[run], iters[run] = code, n_iter
        if code == OK and (not found or ll > best_ll):
            found = True
            best_w[:], best_mu[:], best_cov[:] = w, mu, cov
            best_ll, best_iter, best_converged = ll, n_iter, converged
    return best_w, best_mu, best_cov, best_ll, best_iter, best_converged, status, iters
