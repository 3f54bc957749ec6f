#!/usr/bin/env python3
"""Speed of the ST-GMM core against the plain approach (run by hand, not a test).

    .venv/bin/python benchmarks/bench_core.py [--datasets 8] [--repeats 3] [--threads 1]

All timings run with BLAS/OpenMP limited to ``--threads`` threads (default 1, via
threadpoolctl) so that the plain and the kit code get the same resources on a shared machine.

(a) BIC sweep K = 2..30 on thesis-sized (t, angle) data (20 trials x 100 samples):
    ``stgmm_lib.mixture.fit_gmm`` against a loop of ``GaussianMixture(k).fit`` with
    default settings; the time ratio and the best BIC of both.
(b) GMR mean + covariance of a K = 10 model at 1000 queries: ``stgmm_lib.gmr.regress``
    against the ``gmr`` package's ``GMM.predict`` (means only); ratio and the largest
    difference of the means.
(c) Variational KL between two K = 30 mixtures: median time of many repeats.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
from sklearn.mixture import GaussianMixture

from data_synth.toy_trials import reach_like_trials
from stgmm_lib import fit_gmm, kl, regress


def timed(fn, repeats: int) -> tuple[float, object]:
    """Median wall time (s) of ``repeats`` calls and the last result."""
    times, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), out


def plain_sweep(X: np.ndarray) -> float:
    """Best BIC of a plain loop of scikit-learn fits over K = 2..30 (default settings, fixed seed)."""
    return min(GaussianMixture(k, random_state=0).fit(X).bic(X) for k in range(2, 31))


def bench_sweep(n_datasets: int, repeats: int) -> list[tuple]:
    rows = []
    for seed in range(n_datasets):
        X = reach_like_trials(n_trials=20, n_samples=100, random_state=seed)
        t_plain, best_plain = timed(lambda X=X: plain_sweep(X), repeats)
        t_kit, res = timed(lambda X=X: fit_gmm(X), max(repeats, 5))
        t_full, _ = timed(lambda X=X: fit_gmm(X, patience=None), repeats)
        rows.append((seed, t_plain, t_kit, best_plain, res.scores[res.k], res.k, len(res.scores), t_full))
    return rows


def bench_gmr(repeats: int) -> tuple[float, float, float]:
    import gmr

    X = reach_like_trials(random_state=0)
    g = fit_gmm(X, k_range=[10]).gmm
    q = np.linspace(0.0, 1.0, 1000)
    ref = gmr.GMM(n_components=g.n_components, priors=g.weights, means=g.means, covariances=g.covariances)
    idx = np.array([0])
    t_gmr, mean_gmr = timed(lambda: ref.predict(idx, q[:, None]), repeats)
    t_kit, (mean_kit, _cov) = timed(lambda: regress(g, q, covariance="total"), repeats)
    return t_gmr, t_kit, float(np.abs(mean_kit - mean_gmr).max())


def bench_kl(repeats: int) -> tuple[float, float]:
    p = fit_gmm(reach_like_trials(random_state=1), k_range=[30]).gmm
    q = fit_gmm(reach_like_trials(random_state=2), k_range=[30]).gmm
    kl(p, q)  # warm-up
    t, value = timed(lambda: kl(p, q, method="variational"), repeats)
    return t, float(value)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--datasets", type=int, default=8, help="synthetic subjects for the BIC sweep (default 8)")
    ap.add_argument("--repeats", type=int, default=3, help="repeats of the plain sweep per subject (default 3)")
    ap.add_argument("--threads", type=int, default=1, help="BLAS/OpenMP threads for every timing (default 1)")
    args = ap.parse_args()
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=args.threads):
        run(args)


def run(args: argparse.Namespace) -> None:
    print(f"threads: {args.threads}")

    print("(a) BIC sweep K=2..30, 20 trials x 100 samples of (t, angle)")
    print("    plain: GaussianMixture(k, random_state=0).fit for every K (default settings)")
    print("    kit:   fit_gmm(X) (vectorised EM + K-means init, early stop of the sweep after 6 K without improvement)")
    rows = bench_sweep(args.datasets, args.repeats)
    print("    kit, all K: fit_gmm(X, patience=None) (vectorisation alone, every K fitted)")
    print(
        f"{'data':>5} {'plain [s]':>10} {'kit [s]':>8} {'ratio':>6} {'all K [s]':>10} {'ratio':>6}"
        f" {'BIC plain':>11} {'BIC kit':>11} {'kit-plain':>10} {'K kit':>6} {'K fitted':>8}"
    )
    for seed, tp, tk, bp, bk, k, nk, tf in rows:
        print(
            f"{seed:>5} {tp:>10.3f} {tk:>8.3f} {tp / tk:>6.1f} {tf:>10.3f} {tp / tf:>6.1f}"
            f" {bp:>11.1f} {bk:>11.1f} {bk - bp:>10.1f} {k:>6} {nk:>8}"
        )
    tp_all = sum(r[1] for r in rows)
    tk_all = sum(r[2] for r in rows)
    tf_all = sum(r[7] for r in rows)
    # two EM runs that reach the same optimum stop within tol = 1e-3 nats per sample of it:
    # their BICs agree only to about 2 N tol
    slack = 2 * 20 * 100 * 1e-3
    no_worse = sum(r[4] <= r[3] + slack for r in rows)
    strictly = sum(r[4] <= r[3] for r in rows)
    print(
        f"{'all':>5} {tp_all:>10.3f} {tk_all:>8.3f} {tp_all / tk_all:>6.1f} {tf_all:>10.3f} {tp_all / tf_all:>6.1f}"
        f"   kit BIC no worse than plain on {no_worse}/{len(rows)} data sets within the EM tolerance"
        f" (2 N tol = {slack:.0f} BIC units), strictly lower or equal on {strictly}/{len(rows)}"
    )

    print("\n(b) GMR K=10, 1000 queries")
    t_gmr, t_kit, diff = bench_gmr(repeats=50)
    print(f"{'gmr.GMM.predict (means) [ms]':>30} {'regress mean+cov [ms]':>22} {'ratio':>6} {'max |mean diff|':>16}")
    print(f"{t_gmr * 1e3:>30.3f} {t_kit * 1e3:>22.3f} {t_gmr / t_kit:>6.1f} {diff:>16.2e}")

    print("\n(c) variational KL, K=30 vs K=30 (median of 1000 calls)")
    t_kl, value = bench_kl(repeats=1000)
    print(f"{'time [ms]':>10} {'target [ms]':>12} {'KL [nats]':>10}")
    print(f"{t_kl * 1e3:>10.3f} {5.0:>12.1f} {value:>10.4f}")

    print("\nsummary")
    print(
        f"  (a) sweep speed-up {tp_all / tk_all:.1f}x (target >= 5x; {tp_all / tf_all:.1f}x without early stop),"
        f" BIC no worse on {no_worse}/{len(rows)} data sets (strictly on {strictly})"
    )
    print(f"  (b) GMR speed-up {t_gmr / t_kit:.1f}x (target >= 2x), means differ by at most {diff:.1e} (target <= 1e-10)")
    print(f"  (c) variational KL {t_kl * 1e3:.2f} ms (target < 5 ms)")


if __name__ == "__main__":
    main()
