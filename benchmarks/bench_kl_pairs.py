"""The nearest-neighbour KL divergences of chapter 3: the pairwise loop the kit had beside the vectorised blocks.

Run by hand:  nice .venv/bin/python benchmarks/bench_kl_pairs.py --out OUT_DIR [--quick] [--factors 1 4 10] [--repeat 5]

OUT_DIR holds (or gets) the chapter-3 tables of notebook 02 and the fitted models (``OUT_DIR/cache/subject_models``,
the cache of notebook 04; fitted here if missing, with the full or ``--quick`` sweep). For every joint and target the
symmetric variational KL of every subject against every control is computed three ways, one after the other in this
process, and the times (median of ``--repeat``) are printed side by side:

* ``pairwise, einsum``: the loop over pairs the kit had (``symmetric_kl`` per pair of subject and control, a pair of
  controls computed once), with the component formula as it was (``numpy.einsum``);
* ``pairwise``: the same loop with the kit's component formula now (written out for 2-D models);
* ``vectorised``: one ``symmetric_kl_matrix`` call per joint and target (:class:`~stgmm_lib.MixtureStack` blocks).

All three must give the same matrices bit for bit (checked). ``--factors`` repeats the cohort's models to cohorts of
that many times the subjects (subject ``S01`` becomes ``S01``, ``S01_r2``, ...; the numbers of pairs grow with the
square), to show how the ratio grows with the cohort. Timings on a shared machine are noisy: compare the ratios, and
read the load average printed beside them.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from pathlib import Path

import numpy as np
from scipy.special import logsumexp

from stgmm_lib import GMM, MixtureStack, symmetric_kl, symmetric_kl_matrix
from stgmm_lib.stroke import model_cells, run_kld_analysis, sweep_settings
from stgmm_lib.workflow import load_ch3_tables


def _gaussian_kl_einsum(p: GMM, q: GMM) -> np.ndarray:
    """The component KL matrix as the kit computed it before (einsum over the Cholesky factors)."""
    d = p.dim
    inv_lq = np.linalg.solve(q.cholesky, np.broadcast_to(np.eye(d), q.cholesky.shape))
    prod = np.einsum("bij,ajk->abik", inv_lq, p.cholesky)
    trace = np.einsum("abik,abik->ab", prod, prod)
    diff = q.means[None, :, :] - p.means[:, None, :]
    z = np.einsum("bij,abj->abi", inv_lq, diff)
    maha = np.einsum("abi,abi->ab", z, z)
    return np.maximum(0.5 * (trace + maha - d + q.log_det[None, :] - p.log_det[:, None]), 0.0)


def _kl_einsum(p: GMM, q: GMM) -> float:
    with np.errstate(divide="ignore"):
        lw_p, lw_q = np.log(p.weights), np.log(q.weights)
    num = logsumexp(lw_p[None, :] - _gaussian_kl_einsum(p, p), axis=1)
    den = logsumexp(lw_q[None, :] - _gaussian_kl_einsum(p, q), axis=1)
    return float(np.sum(p.weights * (num - den)))


def _pairwise(cell, divergence) -> np.ndarray:
    """The loop of the kit's former ``kl_matrix``: every subject against every control, a pair computed once."""
    values = np.full((len(cell.subjects), len(cell.controls)), np.nan)
    done = {}
    for i, a in enumerate(cell.subjects):
        for j, b in enumerate(cell.controls):
            if a == b:
                continue
            key = (b, a) if (b, a) in done else (a, b)
            if key not in done:
                done[key] = divergence(cell.gmms[a], cell.gmms[b])
            values[i, j] = done[key]
    return values


def _vectorised(cell) -> np.ndarray:
    values = symmetric_kl_matrix(MixtureStack([cell.gmms[s] for s in cell.subjects]),
                                 MixtureStack([cell.gmms[c] for c in cell.controls]))
    for i, s in enumerate(cell.subjects):
        if s in cell.controls:
            values[i, cell.controls.index(s)] = np.nan
    return values


def _replicate(cells, factor: int):
    """Every cell with its subjects repeated ``factor`` times (copies named ``<subject>_r2`` ...)."""
    out = []
    for cell in cells:
        names = lambda group: tuple(s if r == 1 else f"{s}_r{r}" for r in range(1, factor + 1) for s in group)  # noqa: E731
        gmms = {s if r == 1 else f"{s}_r{r}": g for r in range(1, factor + 1) for s, g in cell.gmms.items()}
        out.append(type(cell)(cell.joint, cell.target, names(cell.subjects), names(cell.controls), gmms, {}))
    return out


def _median_time(fn, repeat: int) -> tuple[float, list]:
    times, result = [], None
    for _ in range(repeat):
        start = time.perf_counter()
        result = fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times), result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--quick", action="store_true", help="quick sweep (K = 2..8) and quick cohort if fitted here")
    parser.add_argument("--factors", type=int, nargs="+", default=[1, 4])
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()

    trajectories, _, _ = load_ch3_tables(None, args.out, quick=args.quick, progress=False)
    settings = sweep_settings(args.quick)
    run = run_kld_analysis(trajectories, k_range=settings["k_range"], mc_samples=0,
                           cache_dir=args.out / "cache" / "subject_models", progress=False)
    base = model_cells(run.models)
    ks = [m.k for m in run.models.models.values()]
    print(f"models: {len(ks)} (K median {statistics.median(ks):g}, range {min(ks)}-{max(ks)}), "
          f"{len(base)} joint x target cells; load average {os.getloadavg()[0]:.1f}")
    print(f"{'cohort':>6} {'pairs':>8} | {'pairwise, einsum (s)':>20} {'pairwise (s)':>12} {'vectorised (s)':>14} | "
          f"{'speed-up':>8} {'vs einsum':>9} | identical")
    for factor in args.factors:
        cells = _replicate(base, factor)
        n_pairs = sum(len(c.subjects) * len(c.controls) - len(c.controls) for c in cells)
        t_old, old = _median_time(lambda: [_pairwise(c, lambda p, q: 0.5 * (_kl_einsum(p, q) + _kl_einsum(q, p)))
                                           for c in cells], args.repeat)
        t_pair, pair = _median_time(lambda: [_pairwise(c, symmetric_kl) for c in cells], args.repeat)
        t_vec, vec = _median_time(lambda: [_vectorised(c) for c in cells], args.repeat)
        same = all(np.array_equal(a, b, equal_nan=True) and np.array_equal(a, v, equal_nan=True)
                   for a, b, v in zip(old, pair, vec, strict=True))
        print(f"{f'{factor}x':>6} {n_pairs:>8} | {t_old:>20.2f} {t_pair:>12.2f} {t_vec:>14.3f} | "
              f"{t_pair / t_vec:>7.1f}x {t_old / t_vec:>8.1f}x | {'yes' if same else 'NO'}")
    print(f"load average after: {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
