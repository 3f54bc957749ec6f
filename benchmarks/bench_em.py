#!/usr/bin/env python3
"""The compiled 2-D EM against the kit's numpy EM and a plain scikit-learn loop (run by hand, not a test).

    OMP_NUM_THREADS=1 PYTHONPATH=. .venv/bin/python benchmarks/bench_em.py [--datasets 20] [--repeats 3]

Every timing is CPU time of this process (``time.process_time``) with BLAS/OpenMP limited to one thread
(threadpoolctl, on top of ``OMP_NUM_THREADS=1``), so other users' load on a shared machine inflates it less than wall
time; the three sweeps of a data set run one after the other in the same process, and each time is the minimum
of ``--repeats`` runs (the least disturbed one).

(a) Compilation: the first call of the compiled path in a new process, once with an empty numba cache (the
    kernels are compiled and written to the cache) and once with the cache that call wrote (they are loaded),
    against a second call in the same process.
(b) The BIC sweep K = 2..30 on ``data_synth.toy_trials.reach_like_trials`` (20 trials x 100 samples of
    (t, angle)), per data set:

    * plain: ``GaussianMixture(k, random_state=0, tol=1e-3).fit(X)`` for every K (K-means initialisation, full
      covariances, one start), the lowest BIC;
    * numpy: ``fit_gmm(X, backend="numpy")`` (3 starts per K, covariance floor, early stop);
    * compiled: ``fit_gmm(X, backend="compiled")``, the same sweep;

    and whether numpy and compiled select the same K, with the largest relative difference of their
    log-likelihoods over the K both fitted.
(c) One EM iteration at N = 2000 and K = 5..30, numpy and compiled, from the sweep's first start of each K: a fit
    of ``fixed + per point and component``, beside an estimate of the floor (a fused compiled loop at
    60-100 us per iteration, at the sweep's typical N K of about 30 000 point-components). The numpy path's cost
    depends on the start: exponentials that come out subnormal (exponents between -745 and -708) are slow.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
import warnings

import numpy as np
from sklearn.mixture import GaussianMixture

from data_synth.toy_trials import reach_like_trials
from stgmm_lib import em_full, fit_gmm, kmeans_init
from stgmm_lib.compiled import params_from_labels

TOL = 1e-3
"""EM tolerance of every side (mean log-likelihood per sample)."""

_FIRST_CALL = """
import time, warnings
c = time.process_time()
import numpy as np
from stgmm_lib.mixture import fit_gmm
from data_synth.toy_trials import reach_like_trials
imported = time.process_time() - c
X = reach_like_trials(n_trials=4, n_samples=50, random_state=0)
warnings.simplefilter("ignore")
c = time.process_time(); fit_gmm(X, range(2, 5), backend="compiled"); first = time.process_time() - c
c = time.process_time(); fit_gmm(X, range(2, 5), backend="compiled"); second = time.process_time() - c
print(imported, first, second)
"""


def first_call_costs() -> tuple[list[float], list[float]]:
    """(import, first call, second call) CPU seconds in a new process: with an empty numba cache, then warm."""
    with tempfile.TemporaryDirectory(prefix="bench_em_numba_") as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        runs = [subprocess.run([sys.executable, "-c", _FIRST_CALL], env=env, capture_output=True, text=True,
                               check=True).stdout.split() for _ in range(2)]
    return [float(v) for v in runs[0]], [float(v) for v in runs[1]]


def cpu(fn, repeats: int):
    """Minimum CPU time of ``repeats`` calls (s) and the last result."""
    best, out = np.inf, None
    for _ in range(repeats):
        c = time.process_time()
        out = fn()
        best = min(best, time.process_time() - c)
    return best, out


def plain_sweep(X: np.ndarray) -> int:
    """K of the lowest BIC of a plain loop of scikit-learn fits over K = 2..30."""
    bics = [GaussianMixture(k, random_state=0, tol=TOL).fit(X).bic(X) for k in range(2, 31)]
    return int(np.argmin(bics)) + 2


def kit_sweep(X: np.ndarray, backend: str):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return fit_gmm(X, range(2, 31), tol=TOL, backend=backend)


def bench_sweeps(n_datasets: int, repeats: int) -> None:
    print(f"{'data':>5} {'plain [s]':>9} {'numpy [s]':>9} {'compiled [s]':>12} {'plain/comp':>10} {'numpy/comp':>10}"
          f" {'K plain':>7} {'K numpy':>7} {'K comp':>6} {'max rel dL':>10}")
    totals = np.zeros(3)
    same_k = 0
    for seed in range(n_datasets):
        X = reach_like_trials(n_trials=20, n_samples=100, random_state=seed)
        t_plain, k_plain = cpu(lambda: plain_sweep(X), 1)
        t_numpy, ref = cpu(lambda: kit_sweep(X, "numpy"), repeats)
        t_comp, res = cpu(lambda: kit_sweep(X, "compiled"), repeats)
        both = ref.log_likelihood.index.intersection(res.log_likelihood.index)
        rel = float(np.max(np.abs(res.log_likelihood[both] / ref.log_likelihood[both] - 1.0)))
        same_k += ref.k == res.k
        totals += (t_plain, t_numpy, t_comp)
        print(f"{seed:>5} {t_plain:>9.2f} {t_numpy:>9.3f} {t_comp:>12.3f} {t_plain / t_comp:>10.1f}"
              f" {t_numpy / t_comp:>10.1f} {k_plain:>7} {ref.k:>7} {res.k:>6} {rel:>10.1e}", flush=True)
    print(f"total: plain {totals[0]:.2f} s, numpy {totals[1]:.2f} s, compiled {totals[2]:.2f} s; compiled "
          f"{totals[0] / totals[2]:.1f}x faster than plain (numpy {totals[0] / totals[1]:.1f}x), "
          f"{totals[1] / totals[2]:.1f}x faster than numpy; same K as numpy on {same_k}/{n_datasets} data sets")


def start_seed(k: int, run: int) -> int:
    """Seed of the k-means++ seeding of start ``run`` of K in a sweep with ``random_state=0`` (as ``fit_gmm``)."""
    return int(np.random.default_rng([0, k, run]).integers(0, 2**31 - 1))


def bench_iterations(repeats: int) -> None:
    """One EM iteration from the sweep's first start of each K (its K-means partition), both backends."""
    X = reach_like_trials(n_trials=20, n_samples=100, random_state=0)
    X = X - X.mean(axis=0)
    XT = np.ascontiguousarray(X.T)
    n = len(X)
    floor = np.maximum(1e-4 * X.var(axis=0), 1e-6)
    ks = (5, 10, 15, 20, 30)
    per = {"numpy": [], "compiled": []}
    for k in ks:
        labels = kmeans_init(X, k, np.random.default_rng([0, k, 0]), max_iter=10, backend="numpy")
        w, mu, cov = params_from_labels(XT, labels, k, 1e-6, floor, True)
        for backend, out in per.items():
            def run():
                return em_full(X, w, mu, cov, tol=TOL, max_iter=100, floor=floor, backend=backend)
            t, res = cpu(run, repeats)
            out.append(t / (res.n_iter + 1))  # n_iter iterations and the final E-step
    print(f"{'K':>4} {'N K':>7} {'numpy [us]':>10} {'compiled [us]':>13} {'ratio':>6}")
    for i, k in enumerate(ks):
        print(f"{k:>4} {n * k:>7} {per['numpy'][i] * 1e6:>10.1f} {per['compiled'][i] * 1e6:>13.1f}"
              f" {per['numpy'][i] / per['compiled'][i]:>6.1f}")
    nk = np.array(ks, float) * n
    for backend, out in per.items():
        slope, fixed = np.polyfit(nk, out, 1)
        at = fixed + slope * 30_000
        print(f"  {backend:>8}: {fixed * 1e6:6.1f} us fixed + {slope * 1e9:5.2f} ns per point and component; "
              f"{at * 1e6:6.1f} us at N K = 30 000")
    print("  an estimate: numpy 250 us + 26 ns per point and component (1030 us at N K = 30 000); "
          "floor of a fused compiled loop 60-100 us")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--datasets", type=int, default=20, help="data sets of the sweep comparison (default 20)")
    ap.add_argument("--repeats", type=int, default=3, help="timed runs of each kit sweep; the minimum is kept")
    args = ap.parse_args()
    from threadpoolctl import threadpool_limits

    print(f"OMP_NUM_THREADS={os.environ.get('OMP_NUM_THREADS', 'unset')}, BLAS limited to 1 thread, CPU time")
    print("\n(a) first call of the compiled path in a new process (CPU s: imports, first fit_gmm, second fit_gmm)")
    cold, warm = first_call_costs()
    print(f"  empty numba cache (compiles): imports {cold[0]:.2f}, first call {cold[1]:.2f}, second {cold[2]:.3f}")
    print(f"  cache written (loads):        imports {warm[0]:.2f}, first call {warm[1]:.2f}, second {warm[2]:.3f}")
    with threadpool_limits(limits=1):
        kit_sweep(reach_like_trials(n_trials=4, n_samples=50, random_state=0), "compiled")  # load the kernels
        print("\n(b) BIC sweep K = 2..30, 20 trials x 100 samples (CPU s)")
        bench_sweeps(args.datasets, args.repeats)
        print("\n(c) one EM iteration, N = 2000 (CPU us)")
        bench_iterations(max(args.repeats, 5))


if __name__ == "__main__":
    main()
