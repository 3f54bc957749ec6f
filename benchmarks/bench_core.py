#!/usr/bin/env python3
"""Speed and quality of the ST-GMM core against the plain approach (run by hand, not a test).

    .venv/bin/python benchmarks/bench_core.py [--datasets 20] [--repeats 1] [--threads 1]
                                              [--ch3 results/data/ch3_segments.csv.gz --ch3-models 20]

All timings run with BLAS/OpenMP limited to ``--threads`` threads (default 1, via
threadpoolctl) so that the plain and the kit code get the same resources on a shared machine;
both run side by side in the same process, one data set after the other. Times are the CPU time
of this process (``time.process_time``, median of the repeats), which other users' load on a
shared machine does not inflate; the sweep table also gives the wall times.

(a) BIC sweep K = 2..30 on thesis-like (t, angle) data (``data_synth.toy_trials.reach_like_trials``,
    20 trials x 100 samples): ``stgmm_lib.fit_gmm(X)`` against a plain loop of
    ``GaussianMixture(k, random_state=0).fit`` over every K; both BICs (the plain loop's best and the
    selected model's), both times, and the selected BIC of a single K-means start per K
    (``n_init=1``, the sweep before the restarts) for comparison.
(b) GMR mean + covariance of a K = 10 model at 1000 queries: ``stgmm_lib.regress``
    against the ``gmr`` package's ``GMM.predict`` (means only); ratio and the largest
    difference of the means.
(c) Variational KL between two K = 30 mixtures: median time of many repeats.
(d) with ``--ch3``: the same comparison as (a) on the chapter-3 models of a segments table (EE, first
    ``--ch3-models`` subject x target cells, the points of the kit's default reading); the kit without its covariance floor (``collapse_tol=0``: the
    model class of the plain loop, ``reg_covar`` only) and with it (the kit's fits: BIC higher by design where
    the floor binds, since scikit-learn's fits may resolve eq. 3.3's point masses).
"""

from __future__ import annotations

import argparse
import statistics
import time
import warnings
from typing import NamedTuple

import numpy as np
import pandas as pd
from sklearn.mixture import GaussianMixture

from data_synth.toy_trials import reach_like_trials
from stgmm_lib import fit_gmm, kl, regress

TOL = 1e-3
"""EM tolerance of both sides (mean log-likelihood per sample)."""


class Timing(NamedTuple):
    cpu: float
    """Median CPU time of this process, s."""
    wall: float
    """Median wall time, s."""
    result: object
    """Result of the last call."""


def timed(fn, repeats: int) -> Timing:
    """Median CPU and wall times of ``repeats`` calls, and the last result."""
    cpu, wall, out = [], [], None
    for _ in range(repeats):
        c0, w0 = time.process_time(), time.perf_counter()
        out = fn()
        cpu.append(time.process_time() - c0)
        wall.append(time.perf_counter() - w0)
    return Timing(statistics.median(cpu), statistics.median(wall), out)


def plain_sweep(X: np.ndarray) -> tuple[float, int]:
    """Best BIC of a plain loop of scikit-learn fits over K = 2..30 (default settings, fixed seed) and its K."""
    bics = [GaussianMixture(k, random_state=0, tol=TOL).fit(X).bic(X) for k in range(2, 31)]
    return float(min(bics)), int(np.argmin(bics)) + 2


def kit_sweep(X: np.ndarray, **options) -> tuple[float, int, int]:
    """BIC and K of the model ``fit_gmm`` selects over K = 2..30, and the number of K it fitted."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        res = fit_gmm(X, range(2, 31), tol=TOL, **options)
    return float(res.scores[res.k]), res.k, len(res.scores)


def compare(X: np.ndarray, repeats: int, **options) -> dict:
    """One data set: the plain loop and the kit side by side (times in s, BICs)."""
    plain = timed(lambda: plain_sweep(X), repeats)
    kit = timed(lambda: kit_sweep(X, **options), max(repeats, 3))
    (bic_plain, k_plain), (bic_kit, k_kit, n_fitted) = plain.result, kit.result
    bic_single = kit_sweep(X, n_init=1, **options)[0]
    return {"t_plain": plain.cpu, "t_kit": kit.cpu, "wall_plain": plain.wall, "wall_kit": kit.wall,
            "bic_plain": bic_plain, "bic_kit": bic_kit, "k_plain": k_plain, "k_kit": k_kit, "n_fitted": n_fitted,
            "bic_single": bic_single, "slack": 2 * len(X) * TOL}


def print_comparison(rows: pd.DataFrame, label: str) -> str:
    """Print the side-by-side table and its summary; returns the summary line."""
    rows = rows.assign(ratio=rows["t_plain"] / rows["t_kit"], diff=rows["bic_kit"] - rows["bic_plain"],
                       diff_single=rows["bic_single"] - rows["bic_plain"])
    print(f"{label:>8} {'BIC plain':>10} {'BIC kit':>10} {'kit-plain':>9} {'1 start':>8} {'K plain':>7} {'K kit':>6}"
          f" {'K fitted':>8} {'plain [s]':>9} {'kit [s]':>8} {'ratio':>6} {'wall plain':>10} {'wall kit':>9}")
    for name, r in rows.iterrows():
        print(f"{name!s:>8} {r.bic_plain:>10.1f} {r.bic_kit:>10.1f} {r['diff']:>9.1f} {r.diff_single:>8.1f}"
              f" {r.k_plain:>7.0f} {r.k_kit:>6.0f} {r.n_fitted:>8.0f} {r.t_plain:>9.2f} {r.t_kit:>8.3f} {r.ratio:>6.1f}"
              f" {r.wall_plain:>10.2f} {r.wall_kit:>9.3f}")
    # two EM runs that reach the same optimum stop within tol nats per sample of it: their BICs agree to 2 N tol
    no_worse = int((rows["diff"] <= rows["slack"]).sum())
    single = int((rows["diff_single"] <= rows["slack"]).sum())
    total = rows["t_plain"].sum() / rows["t_kit"].sum()
    line = (f"kit BIC no worse than the plain loop's best on {no_worse}/{len(rows)} data sets within the EM tolerance "
            f"(2 N tol = {rows['slack'].iloc[0]:.0f} BIC units; one start per K: {single}/{len(rows)}), "
            f"mean kit - plain {rows['diff'].mean():+.1f} BIC units (one start: {rows['diff_single'].mean():+.1f}), "
            f"worst {rows['diff'].max():+.1f}; speed-up {total:.1f}x in total time, "
            f"median {rows['ratio'].median():.1f}x per data set (CPU time; wall time "
            f"{rows['wall_plain'].sum() / rows['wall_kit'].sum():.1f}x)")
    print(line)
    return line


def bench_sweep(n_datasets: int, repeats: int) -> pd.DataFrame:
    rows = {}
    for seed in range(n_datasets):
        rows[seed] = compare(reach_like_trials(n_trials=20, n_samples=100, random_state=seed), repeats)
        print(f"  data set {seed} done", flush=True)
    return pd.DataFrame.from_dict(rows, orient="index")


def bench_ch3(path: str, n_models: int, repeats: int) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The comparison of (a) on EE models of a segments table, without and with the kit's floor."""
    from stgmm_lib.stroke import DEFAULT_READING, model_points, prepare_points

    table = prepare_points(pd.read_csv(path, dtype={"subject": str}), DEFAULT_READING)
    table = table[table["joint"] == "EE"]
    cells = list(table.groupby(["subject", "target"], sort=True))[:n_models]
    bare, floored = {}, {}
    for (subject, target), cell in cells:
        X, _ = model_points(cell)
        bare[f"{subject}/{target}"] = compare(X, repeats, collapse_tol=0.0)
        floored[f"{subject}/{target}"] = {**bare[f"{subject}/{target}"], **dict(zip(
            ("bic_kit", "k_kit", "n_fitted"), kit_sweep(X))), "bic_single": kit_sweep(X, n_init=1)[0]}
        print(f"  {subject}/{target} done", flush=True)
    return pd.DataFrame.from_dict(bare, orient="index"), pd.DataFrame.from_dict(floored, orient="index")


def bench_gmr(repeats: int) -> tuple[float, float, float]:
    import gmr

    X = reach_like_trials(random_state=0)
    g = fit_gmm(X, k_range=[10]).gmm
    q = np.linspace(0.0, 1.0, 1000)
    ref = gmr.GMM(n_components=g.n_components, priors=g.weights, means=g.means, covariances=g.covariances)
    idx = np.array([0])
    t_gmr, _, mean_gmr = timed(lambda: ref.predict(idx, q[:, None]), repeats)
    t_kit, _, (mean_kit, _cov) = timed(lambda: regress(g, q, covariance="total"), repeats)
    return t_gmr, t_kit, float(np.abs(mean_kit - mean_gmr).max())


def bench_kl(repeats: int) -> tuple[float, float]:
    p = fit_gmm(reach_like_trials(random_state=1), k_range=[30]).gmm
    q = fit_gmm(reach_like_trials(random_state=2), k_range=[30]).gmm
    kl(p, q)  # warm-up
    t, _, value = timed(lambda: kl(p, q, method="variational"), repeats)
    return t, float(value)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--datasets", type=int, default=20, help="synthetic data sets for the BIC sweep (default 20)")
    ap.add_argument("--repeats", type=int, default=1, help="timed repeats of the plain loop per data set (default 1; "
                                                           "the kit's sweep is timed max(repeats, 3) times)")
    ap.add_argument("--threads", type=int, default=1, help="BLAS/OpenMP threads for every timing (default 1)")
    ap.add_argument("--ch3", default=None, help="segments table (ch3_segments.csv.gz) for the check (d)")
    ap.add_argument("--ch3-models", type=int, default=20, help="EE models of the check (d) (default 20)")
    args = ap.parse_args()
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=args.threads):
        run(args)


def run(args: argparse.Namespace) -> None:
    print(f"threads: {args.threads}")

    print("(a) BIC sweep K=2..30, 20 trials x 100 samples of (t, angle)")
    print("    plain: GaussianMixture(k, random_state=0).fit for every K, best BIC (default settings)")
    print("    kit:   fit_gmm(X): vectorised EM, 3 starts per K (K-means, 2 k-means++ seedings), covariance floor,")
    print("           early stop after 6 K without improvement; '1 start': the K-means start alone, n_init=1 (kit - plain)")
    summary_a = print_comparison(bench_sweep(args.datasets, args.repeats), "data")

    print("\n(b) GMR K=10, 1000 queries")
    t_gmr, t_kit, diff = bench_gmr(repeats=50)
    print(f"{'gmr.GMM.predict (means) [ms]':>30} {'regress mean+cov [ms]':>22} {'ratio':>6} {'max |mean diff|':>16}")
    print(f"{t_gmr * 1e3:>30.3f} {t_kit * 1e3:>22.3f} {t_gmr / t_kit:>6.1f} {diff:>16.2e}")

    print("\n(c) variational KL, K=30 vs K=30 (median of 1000 calls)")
    t_kl, value = bench_kl(repeats=1000)
    print(f"{'time [ms]':>10} {'target [ms]':>12} {'KL [nats]':>10}")
    print(f"{t_kl * 1e3:>10.3f} {5.0:>12.1f} {value:>10.4f}")

    summary_d = None
    if args.ch3:
        print(f"\n(d) chapter-3 EE models of {args.ch3}")
        bare, floored = bench_ch3(args.ch3, args.ch3_models, args.repeats)
        print("    kit without the floor (collapse_tol=0: reg_covar only, the plain loop's model class)")
        summary_d = print_comparison(bare, "model")
        print("    kit as used (with the floor; BIC higher where the floor binds, by design)")
        print_comparison(floored, "model")

    print("\nsummary")
    print(f"  (a) {summary_a} (targets: >= 19/20, mean <= 0, >= 5x)")
    print(f"  (b) GMR speed-up {t_gmr / t_kit:.1f}x (target >= 2x), means differ by at most {diff:.1e} (target <= 1e-10)")
    print(f"  (c) variational KL {t_kl * 1e3:.2f} ms (target < 5 ms)")
    if summary_d:
        print(f"  (d) chapter 3, without the floor: {summary_d}")


if __name__ == "__main__":
    main()
