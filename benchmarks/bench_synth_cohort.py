"""Time the synthetic ENHANCE cohort writer and compare CSV writers for one recording.

Run by hand: ``.venv/bin/python benchmarks/bench_synth_cohort.py [--out DIR] [--subjects S01 C01 ...]``.
Prints the wall-clock and CPU time of ``data_synth.cohort.write_cohort`` (default: the full 29-subject cohort) and a
side-by-side comparison of the per-file CSV formatting it uses against ``numpy.savetxt`` and ``pandas.to_csv``.
"""

from __future__ import annotations

import argparse
import io
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd

from data_synth.cohort import RECORDING_COLUMNS, ROW_FORMAT, write_cohort


def _time(fn, repeat: int = 20) -> float:
    start = time.perf_counter()
    for _ in range(repeat):
        fn()
    return (time.perf_counter() - start) / repeat


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out", default=None, help="dataset folder (default: a temporary folder, removed)")
    parser.add_argument("--subjects", nargs="+", default=None)
    args = parser.parse_args()

    data = np.random.default_rng(0).normal(size=(420, len(RECORDING_COLUMNS))) * 50
    header = ",".join(RECORDING_COLUMNS)
    writers = {
        "numpy.savetxt (used)": lambda: np.savetxt(io.StringIO(), data, fmt=ROW_FORMAT, header=header, comments=""),
        "one format string": lambda: header + ((ROW_FORMAT + "\n") * len(data)) % tuple(data.ravel()),
        "pandas.to_csv": lambda: pd.DataFrame(data, columns=list(RECORDING_COLUMNS)).to_csv(
            io.StringIO(), index=False, float_format="%.3f"),
    }
    print("CSV formatting of one 420-sample recording (3.5 s):")
    for name, fn in writers.items():
        print(f"  {name:28s} {_time(fn) * 1000:7.2f} ms")

    with tempfile.TemporaryDirectory() as scratch:
        out = Path(args.out) if args.out else Path(scratch) / "cohort"
        wall, cpu = time.perf_counter(), time.process_time()
        write_cohort(out, seed=0, subjects=args.subjects, progress=False)
        wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
        n_files = sum(1 for _ in (out / "recordings").iterdir())
        n_cal = sum(1 for _ in (out / "calibration").rglob("*.csv"))
        size = sum(p.stat().st_size for p in out.rglob("*") if p.is_file()) / 1e6
        print(f"write_cohort: {n_files} trial files + {n_cal} calibration files, {size:.0f} MB")
        print(f"  wall {wall:6.1f} s   cpu {cpu:6.1f} s")


if __name__ == "__main__":
    main()
