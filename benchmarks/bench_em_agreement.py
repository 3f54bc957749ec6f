#!/usr/bin/env python3
"""Notebook 04's model sweep fitted with the numpy EM and with the compiled EM: agreement and CPU time (run by hand).

    OMP_NUM_THREADS=1 PYTHONPATH=. .venv/bin/python benchmarks/bench_em_agreement.py SEGMENTS [--jobs 2]
                                                     [--subjects N] [--reading NAME] [--out DIR]

``SEGMENTS`` is the ``data/ch3_segments.csv.gz`` of a chapter-3 run, e.g. of the full cohort:
``python -m stgmm_lib.cli reproduce --only 02 --out /tmp/em_full``. The sweep is that of
:func:`stgmm_lib.stroke.run_kld_analysis` with notebook 04's full settings (:func:`stgmm_lib.stroke.sweep_settings`):
one model per subject x joint x target over K = 2..30 on the points of a reading (default the kit's,
:func:`stgmm_lib.stroke.prepare_points`), the variational nearest-neighbour KLD
scores, and the split-half models of four subjects per group with their noise floor (no Monte Carlo values, which
are the same computation on the same models). It runs once per backend of :func:`stgmm_lib.mixture.fit_gmm`
(the reading's ``fit_options`` set to ``{"backend": ...}``), without a cache, and reports

* the CPU seconds of each backend's fits and scores (this process and its joblib workers, ``psutil``);
* the models (full-data and split-half) whose selected K differs, with the BIC of both K in both fits, and the
  largest relative difference of the selected models' log-likelihoods where K agrees;
* the largest relative difference of the KLD scores and of the noise floor, and every value differing by more than
  ``1e-6`` relative, with the K of the models involved.

``--out DIR`` writes ``em_agreement_models.csv`` (one row per model) and ``em_agreement_scores.csv`` there.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import pandas as pd
import psutil

from stgmm_lib.stroke import (
    DEFAULT_READING,
    Reading,
    fit_subject_models,
    floor_subjects,
    get_reading,
    kld_scores,
    noise_floor,
    prepare_points,
    sweep_settings,
)

BACKENDS = ("numpy", "compiled")
TOLERANCE = 1e-6
"""Relative agreement required of the scores."""


def cpu_seconds() -> float:
    """CPU time of this process and its live child processes (the joblib workers), s."""
    me = psutil.Process()
    times = [me.cpu_times()] + [child.cpu_times() for child in me.children(recursive=True)]
    return sum(t.user + t.system for t in times)


def run_sweep(points: pd.DataFrame, reading: Reading, backend: str, jobs: int) -> dict:
    """Notebook 04's sweep (as ``run_kld_analysis``) with one EM backend; the model sets, scores and CPU times."""
    settings = sweep_settings(quick=False)
    common = dict(reading=reading.replace(fit_options={"backend": backend}), random_state=0, n_jobs=jobs,
                  progress=False)
    chosen = floor_subjects(points, settings["floor_per_group"])
    start = cpu_seconds()
    wall = time.perf_counter()
    models = fit_subject_models(points, **common)
    halves = [fit_subject_models(points, subjects=chosen, half=h, **common) for h in (0, 1)]
    fits = cpu_seconds() - start
    scores, _ = kld_scores(models, method="variational", progress=False, n_jobs=jobs)
    floor = noise_floor(*halves, method="variational")
    return {"sets": {"full": models, "half 0": halves[0], "half 1": halves[1]}, "scores": scores, "floor": floor,
            "cpu_fits": fits, "cpu_all": cpu_seconds() - start, "wall": time.perf_counter() - wall}


def model_rows(runs: dict) -> pd.DataFrame:
    """One row per model: K, BIC of the selected K and log-likelihood per backend."""
    rows = []
    for name, ref in runs["numpy"]["sets"].items():
        other = runs["compiled"]["sets"][name]
        for key, a in ref.models.items():
            b = other.models[key]
            both = a.bic.index.intersection(b.bic.index)
            rows.append({"set": name, "subject": key[0], "joint": key[1], "target": key[2], "n_points": a.n_points,
                         "k_numpy": a.k, "k_compiled": b.k, "bic_numpy": float(a.bic[a.k]),
                         "bic_compiled": float(b.bic[b.k]),
                         "bic_numpy_at_k_compiled": float(a.bic.get(b.k, np.nan)),
                         "bic_compiled_at_k_numpy": float(b.bic.get(a.k, np.nan)),
                         "max_rel_bic": float(np.max(np.abs(b.bic[both] / a.bic[both] - 1.0))),
                         "evaluated_numpy": len(a.bic), "evaluated_compiled": len(b.bic)})
    return pd.DataFrame(rows)


def compare_values(a: pd.DataFrame, b: pd.DataFrame, keys: list[str], column: str) -> pd.DataFrame:
    merged = a.merge(b, on=keys, suffixes=("_numpy", "_compiled"))
    x, y = merged[f"{column}_numpy"].to_numpy(float), merged[f"{column}_compiled"].to_numpy(float)
    with np.errstate(divide="ignore", invalid="ignore"):
        rel = np.where(x == y, 0.0, np.abs(y - x) / np.maximum(np.abs(x), np.abs(y)))
    return merged.assign(rel_diff=rel)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("segments", help="ch3_segments.csv.gz of a chapter-3 run")
    ap.add_argument("--jobs", type=int, default=2, help="joblib workers (default 2)")
    ap.add_argument("--subjects", type=int, default=None, help="only the first N subjects (default all)")
    ap.add_argument("--reading", default=DEFAULT_READING.name, help="the reading that makes the points")
    ap.add_argument("--out", default=None, help="folder for the per-model and per-score tables")
    args = ap.parse_args()
    segments = pd.read_csv(args.segments, dtype={"subject": str})
    if args.subjects:
        first = sorted(segments["subject"].unique())[:args.subjects]
        segments = segments[segments["subject"].isin(first)]
    reading = get_reading(args.reading)
    points = prepare_points(segments, reading)
    runs = {}
    for backend in BACKENDS:
        runs[backend] = run_sweep(points, reading, backend, args.jobs)
        r = runs[backend]
        n_models = sum(len(s.models) for s in r["sets"].values())
        print(f"{backend:>8}: {n_models} models; CPU {r['cpu_fits']:.1f} s for the fits, {r['cpu_all']:.1f} s with "
              f"the scores; wall {r['wall']:.1f} s ({args.jobs} workers)", flush=True)
    print(f"speed-up of the fits: {runs['numpy']['cpu_fits'] / runs['compiled']['cpu_fits']:.2f}x (CPU time)")

    models = model_rows(runs)
    same = models["k_numpy"] == models["k_compiled"]
    print(f"\nselected K: the same on {same.sum()} of {len(models)} models ({same.mean():.2%}); largest relative BIC "
          f"difference over the K both fitted: {models['max_rel_bic'].max():.1e} (models with the same K: "
          f"{models.loc[same, 'max_rel_bic'].max():.1e})")
    if (~same).any():
        print("models whose K differs (BIC of both K in both fits):")
        print(models.loc[~same, ["set", "subject", "joint", "target", "k_numpy", "k_compiled", "bic_numpy",
                                 "bic_numpy_at_k_compiled", "bic_compiled", "bic_compiled_at_k_numpy"]].to_string())

    keys = ["subject", "group", "joint", "target"]
    scores = compare_values(runs["numpy"]["scores"], runs["compiled"]["scores"], keys, "kld")
    floor = compare_values(runs["numpy"]["floor"], runs["compiled"]["floor"], keys, "kld_split")
    for name, table, column in (("KLD scores", scores, "kld"), ("noise floor", floor, "kld_split")):
        off = table["rel_diff"] > TOLERANCE
        print(f"\n{name}: {len(table)} values, largest relative difference {table['rel_diff'].max():.1e}; "
              f"{off.sum()} differ by more than {TOLERANCE:g}")
        if off.any():
            print(table.loc[off, keys + [f"{column}_numpy", f"{column}_compiled", "rel_diff"]].to_string())
    if args.out:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        models.to_csv(out / "em_agreement_models.csv", index=False)
        scores.to_csv(out / "em_agreement_scores.csv", index=False)


if __name__ == "__main__":
    main()
