"""How the cost grows with the cohort and the sweep: chapter 3 for 1x, 2x, 4x cohorts, the RL experiment for 25, 50,
100 procedures, serially and on a Dask LocalCluster of two worker processes.

Run by hand:  nice -n 5 .venv/bin/python benchmarks/bench_scaling.py [--work DIR] [--factors 1 2 4]
              [--procedures 25 50 100] [--joints EE] [--k-max 6] [--trials-per-target 3] [--figure PNG]

Chapter 3 (one synthetic cohort of ``max(factors)`` times Table A1.1, ``stgmm synth --replicate``, written once into
``DIR/cohort_<N>x`` and reused; the cohort of factor f is its first 29 f subjects, which are Table A1.1 and the first
copies of new subjects, linked into ``DIR/cohort_<f>x_of_<N>x``): per factor and mode, the batch (recordings to
trajectories, :func:`stgmm_lib.stroke.process_dataset`), the model sweeps (one BIC sweep K = 2..k-max per subject,
joint and target) and the nearest-neighbour KL scores (vectorised variational KL of every subject against every
control). To keep the run affordable, each subject records ``--trials-per-target`` trials per target in one set and
only ``--joints`` are modelled. RL (thesis 4.3): the experiment's procedures (5 goals x 2 algorithms, run after run,
each learned trajectory executed in PyBullet), the first 25, 50 and 100 of them.

Modes: ``serial`` (``n_jobs=1``, this process) and ``dask local:2`` (a :class:`stgmm_lib.parallel.DaskCluster` of two
worker processes, started once and warmed up before timing), one right after the other for every stage and size, so
that both see the same load. Each stage runs once per mode and size (the growth is read across sizes); the tables of
both modes are compared. Measured: the wall time and the CPU time of the processes that ran the tasks (this process,
or the workers summed): on a shared machine the wall time follows the other users' load, the CPU time much less so,
and the growth exponents and per-task costs are read from both. Printed per stage: times, ratios to the smallest
size, fitted exponents (least squares of log time on log size), the speed-up of the cluster, where the quadratic KL
term overtakes the linear stages, and what a 10x cohort would take on 2 and on 16 workers from the CPU seconds per
task. The raw numbers go to ``DIR/scaling_measurements.json`` (``--report-only`` prints and plots them again).
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
from joblib import Parallel, delayed

from data_synth.cohort import write_cohort
from data_synth.replicate import N_THESIS_SUBJECTS
from stgmm_lib.parallel import DaskCluster
from stgmm_lib.rl import ALGORITHMS, GOAL_ORDER, ExperimentSetup, outcomes_table, run_procedure
from stgmm_lib.stroke import fit_subject_models, kld_scores, process_dataset
from stgmm_lib.workflow import load_or_build_skill_model

MODES = ("serial", "dask local:2")
N_WORKERS = 2
PROJECTION_FACTOR = 10
PROJECTION_WORKERS = (2, 16)


@dataclass
class Stage:
    """Times (s) and task counts of one stage, per mode and size."""

    name: str
    unit: str  # what one task is
    sizes: list = field(default_factory=list)
    tasks: dict = field(default_factory=dict)  # size -> number of tasks
    times: dict = field(default_factory=dict)  # (mode, size) -> wall time, s
    cpu: dict = field(default_factory=dict)  # (mode, size) -> CPU time of the processes that ran the tasks, s

    def exponent(self, mode: str, *, cpu: bool = False) -> float:
        """Slope of log time on log size (least squares); NaN with fewer than two sizes."""
        if len(self.sizes) < 2:
            return float("nan")
        values = self.cpu if cpu else self.times
        return float(np.polyfit(np.log(np.array(self.sizes, dtype=float)),
                                np.log([values[mode, s] for s in self.sizes]), 1)[0])

    def to_json(self) -> dict:
        return {"name": self.name, "unit": self.unit, "sizes": self.sizes, "tasks": list(self.tasks.items()),
                "times": [[m, s, t] for (m, s), t in self.times.items()],
                "cpu": [[m, s, t] for (m, s), t in self.cpu.items()]}

    @classmethod
    def from_json(cls, data: dict) -> "Stage":
        return cls(data["name"], data["unit"], list(data["sizes"]), {s: n for s, n in data["tasks"]},
                   {(m, s): t for m, s, t in data["times"]}, {(m, s): t for m, s, t in data["cpu"]})

    def measured(self) -> "Stage":
        """The stage restricted to the sizes measured in both modes (a run stopped early)."""
        self.sizes = [s for s in self.sizes if all((m, s) in self.times for m in MODES)]
        return self

    def per_task(self, mode: str) -> float:
        """CPU seconds per task at the largest size (of this process, or summed over the workers)."""
        size = max(self.sizes)
        return self.cpu[mode, size] / self.tasks[size]


# ------------------------------------------------------------------------------------------------------ cohorts
def _cohort(work: Path, factor: int, largest: int, trials_per_target: int) -> Path:
    """The cohort of ``factor`` x Table A1.1: the first subjects of the largest cohort (written once), linked."""
    full = work / f"cohort_{largest}x"
    if not (full / "trials.csv").is_file():
        start = time.perf_counter()
        write_cohort(full, seed=0, replicate=largest, trials_per_target=trials_per_target, n_sets=1,
                     calibration=False, progress=True)
        print(f"cohort of {largest} x {N_THESIS_SUBJECTS} subjects written in {time.perf_counter() - start:.0f} s")
    if factor == largest:
        return full
    part = work / f"cohort_{factor}x_of_{largest}x"
    if (part / "trials.csv").is_file():
        return part
    subjects = pd.read_csv(full / "subjects.csv", dtype=str, keep_default_na=False).head(factor * N_THESIS_SUBJECTS)
    keep = set(subjects["subject_id"])
    (part / "recordings").mkdir(parents=True, exist_ok=True)
    truth = pd.read_csv(full / "ground_truth" / "trials.csv")
    for disk_file in truth.loc[truth["subject_id"].isin(keep), "disk_file"]:
        (part / "recordings" / disk_file).symlink_to(full / "recordings" / disk_file)
    trials = pd.read_csv(full / "trials.csv", dtype=str, keep_default_na=False)
    subjects.to_csv(part / "subjects.csv", index=False)
    trials[trials["subject_id"].isin(keep)].to_csv(part / "trials.csv", index=False)
    return part


def _cpu_seconds(cluster) -> float:
    """CPU time so far of the processes that run the tasks: this one (serial) or every worker of the cluster."""
    if cluster is None:
        return time.process_time()
    return float(sum(cluster.client.run(time.process_time).values()))


def _timed(fn, cluster):
    """(wall time, CPU time of the task processes, result) of ``fn()``; on the shared machine the CPU time is the
    measure of work that other users' load does not inflate."""
    cpu, start = _cpu_seconds(cluster), time.perf_counter()
    result = fn()
    return time.perf_counter() - start, _cpu_seconds(cluster) - cpu, result


def _chapter3(folder: Path, cluster, joints: tuple[str, ...], k_max: int) -> dict:
    """Wall and CPU times and tables of the batch, the model sweeps and the KL scores of one cohort."""
    n_jobs = 1 if cluster is None else -1
    batch_t = _timed(lambda: process_dataset(folder, n_jobs=n_jobs, progress=False), cluster)
    batch = batch_t[2]
    fit_t = _timed(lambda: fit_subject_models(batch.trajectories, joints=joints, k_range=range(2, k_max + 1),
                                              n_jobs=n_jobs, progress=False), cluster)
    models = fit_t[2]
    kl_t = _timed(lambda: kld_scores(models, n_jobs=n_jobs, progress=False), cluster)
    scores, matrices = kl_t[2]
    n_pairs = int(sum(np.isfinite(m.to_numpy(dtype=float)).sum() for m in matrices.values()))
    n_files = sum(1 for _ in (folder / "recordings").iterdir())
    return {"times": [t[:2] for t in (batch_t, fit_t, kl_t)], "tasks": (n_files, len(models.models), n_pairs),
            "tables": (batch.trajectories, scores)}


def _rl(setup: ExperimentSetup, n: int, cluster) -> tuple[float, float, pd.DataFrame]:
    """The first ``n`` procedures of the experiment (run after run: every goal and algorithm of run 1, then run 2...)."""
    runs = -(-n // (len(GOAL_ORDER) * len(ALGORITHMS)))
    jobs = [(g, a, r) for r in range(1, runs + 1) for g in GOAL_ORDER for a in ALGORITHMS][:n]
    wall, cpu, outcomes = _timed(lambda: Parallel(n_jobs=1 if cluster is None else -1)(
        delayed(run_procedure)(setup, g, a, r, seed=0) for g, a, r in jobs), cluster)
    return wall, cpu, outcomes_table(outcomes)


def _warm_up(cluster, setup: ExperimentSetup) -> None:
    """Load the kit, its compiled kernels and PyBullet in every process that will run tasks (this one, or every
    worker of the cluster) before anything is timed: one short learning procedure each."""
    if cluster is None:
        run_procedure(setup, "C1", "Dynamic_AS", 1, seed=0)
    else:
        cluster.client.run(run_procedure, setup, "C1", "Dynamic_AS", 1, seed=0)


# ------------------------------------------------------------------------------------------------------ measuring
def _modes(cluster: DaskCluster):
    """Each mode in turn, joblib routed accordingly: (name, None) serially, (name, cluster) on the cluster."""
    cluster.deactivate()
    yield MODES[0], None
    cluster.activate()
    yield MODES[1], cluster
    cluster.deactivate()


def _record(stage: Stage, mode: str, size, timing, tasks: int) -> None:
    (stage.times[mode, size], stage.cpu[mode, size]), stage.tasks[size] = timing, tasks


def measure(args: argparse.Namespace, save) -> tuple[list[Stage], Stage, dict]:
    """Every stage at every size, serially and on the cluster one right after the other (side by side)."""
    work = args.work
    work.mkdir(parents=True, exist_ok=True)
    largest = max(args.factors)
    folders = {f: _cohort(work, f, largest, args.trials_per_target) for f in args.factors}
    stages = [Stage(name, unit, list(args.factors)) for name, unit in
              (("batch", "recording"), ("model sweeps", "model"), ("KL scores", "pair"))]
    rl = Stage("RL experiment", "procedure", sizes=list(args.procedures))
    setup = ExperimentSetup.from_skill_model(load_or_build_skill_model(work / "rl", seed=0))
    tables, identical = {}, {}
    with DaskCluster("local:2", timeout_s=60) as cluster:
        for mode, on in _modes(cluster):
            start = time.perf_counter()
            _warm_up(on, setup)
            print(f"{mode}: warm-up {time.perf_counter() - start:.1f} s"
                  + (f" (scheduler {cluster.scheduler_address}, {len(cluster.workers())} workers)" if on else ""))
        for factor, n in zip(args.factors, args.procedures):  # chapter 3 and RL size by size: a stopped run
            for mode, on in _modes(cluster):                    # still holds both chapters' smaller sizes
                out = _chapter3(folders[factor], on, tuple(args.joints), args.k_max)
                for stage, timing, count in zip(stages, out["times"], out["tasks"]):
                    _record(stage, mode, factor, timing, count)
                tables[mode, factor] = out["tables"]
                print(f"{mode:>12} {factor}x: " + ", ".join(f"{st.name} {w:6.1f} s (CPU {c:6.1f} s)" for st, (w, c)
                                                            in zip(stages, out["times"]))
                      + f"; {out['tasks'][0]} recordings, {out['tasks'][1]} models, {out['tasks'][2]} pairs; "
                      f"load {os.getloadavg()[0]:.1f}", flush=True)
            (traj_a, scores_a), (traj_b, scores_b) = tables[MODES[0], factor], tables[MODES[1], factor]
            identical[f"{factor}x trajectories"] = traj_a.equals(traj_b)
            identical[f"{factor}x KL scores"] = scores_a.equals(scores_b)
            save(stages + [rl], identical)
            for mode, on in _modes(cluster):
                wall, cpu, tables[mode, "rl", n] = _rl(setup, n, on)
                _record(rl, mode, n, (wall, cpu), n)
                print(f"{mode:>12} RL {n} procedures: {wall:6.1f} s (CPU {cpu:6.1f} s; load "
                      f"{os.getloadavg()[0]:.1f})", flush=True)
            identical[f"RL {n}"] = tables[MODES[0], "rl", n].equals(tables[MODES[1], "rl", n])
            save(stages + [rl], identical)
    return stages, rl, identical


# ------------------------------------------------------------------------------------------------------ reporting
def growth_table(stages: list[Stage]) -> pd.DataFrame:
    """Per stage, mode and measure (wall time; CPU time of the task processes): the time at each size, its ratio to
    the smallest size and the fitted exponent; and the wall-time speed-up of the cluster at each size."""
    rows = []
    for stage in stages:
        first = min(stage.sizes)
        for mode in MODES:
            for measure, values in (("wall", stage.times), ("CPU", stage.cpu)):
                row = {"stage": stage.name, "mode": mode, "time": measure}
                row.update({f"{s} (s)": values[mode, s] for s in stage.sizes})
                row.update({f"ratio {s}": values[mode, s] / values[mode, first] for s in stage.sizes[1:]})
                row["exponent"] = stage.exponent(mode, cpu=measure == "CPU")
                rows.append(row)
        rows.append({"stage": stage.name, "mode": "speed-up", "time": "wall",
                     **{f"{s} (s)": stage.times[MODES[0], s] / stage.times[MODES[1], s] for s in stage.sizes}})
    return pd.DataFrame(rows)


def _per_size(stage: Stage, degree: int) -> float:
    """Tasks of a cohort of factor 1, from the largest measured cohort (tasks grow as factor ** degree)."""
    size = max(stage.sizes)
    return stage.tasks[size] / size ** degree


def projections(stages: list[Stage]) -> tuple[dict, pd.DataFrame]:
    """Cohort factors where the quadratic KL term costs as much as the model sweeps and as the whole linear part
    (batch and sweeps), from the serial CPU seconds per task; and the 10x cohort on 2 and 16 workers of their own
    (not shared) cores, from the workers' CPU seconds per task of the cluster run."""
    batch, sweeps, kl = stages
    linear = {s.name: _per_size(s, 1) * s.per_task(MODES[0]) for s in (batch, sweeps)}  # s per factor
    quadratic = _per_size(kl, 2) * kl.per_task(MODES[0])  # s per factor ** 2
    crossover = {"model sweeps": linear["model sweeps"] / quadratic, "batch and sweeps": sum(linear.values()) / quadratic}
    f = PROJECTION_FACTOR
    rows = []
    for stage, degree in ((batch, 1), (sweeps, 1), (kl, 2)):
        n = _per_size(stage, degree) * f ** degree
        row = {"stage": stage.name, "tasks at 10x": int(round(n)), "serial CPU s/task": stage.per_task(MODES[0]),
               "dask worker CPU s/task": stage.per_task(MODES[1])}
        row.update({f"{w} workers (min)": n * stage.per_task(MODES[1]) / w / 60 for w in PROJECTION_WORKERS})
        rows.append(row)
    table = pd.DataFrame(rows)
    total = {"stage": "total", **{c: table[c].sum() for c in table.columns if c.endswith("(min)")}}
    table = pd.concat([table, pd.DataFrame([total])], ignore_index=True)
    table["tasks at 10x"] = table["tasks at 10x"].map(lambda n: "" if pd.isna(n) else f"{int(n)}")
    return crossover, table


def figure(stages: list[Stage], rl: Stage, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker

    fig, (left, right) = plt.subplots(1, 2, figsize=(11, 4.5), constrained_layout=True)
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for axis, group, xlabel in ((left, stages, "cohort size (multiple of the 29 subjects of Table A1.1)"),
                                (right, [rl], "learning procedures")):
        for colour, stage in zip(colours, group):
            for mode, style in zip(MODES, ("-o", "--s")):
                axis.plot(stage.sizes, [stage.times[mode, s] for s in stage.sizes], style, color=colour,
                          label=f"{stage.name}, {mode}: exponent {stage.exponent(mode):.2f} "
                                f"(CPU {stage.exponent(mode, cpu=True):.2f})")
        axis.set_xscale("log")
        axis.set_yscale("log")
        axis.set_xticks(group[0].sizes, [str(s) for s in group[0].sizes])
        axis.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
        axis.set_xlabel(xlabel)
        axis.set_ylabel("wall time (s)")
        axis.grid(True, which="both", alpha=0.3)
        axis.legend(fontsize=8)
    left.set_title("Chapter 3: batch, model sweeps, KL scores")
    right.set_title("Chapter 4: RL experiment")
    fig.suptitle(f"Cost growth on this 2-core machine: serial vs Dask LocalCluster of {N_WORKERS} workers "
                 "(log-log)", fontsize=11)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--work", type=Path, default=None,
                        help="folder of the cohorts (reused by later runs) and the RL setup (default: a temporary one)")
    parser.add_argument("--factors", type=int, nargs="+", default=[1, 2, 4])
    parser.add_argument("--procedures", type=int, nargs="+", default=[25, 50, 100])
    parser.add_argument("--joints", nargs="+", default=["EE"])
    parser.add_argument("--k-max", type=int, default=6)
    parser.add_argument("--trials-per-target", type=int, default=3)
    parser.add_argument("--figure", type=Path, default=None, help="write the growth plot here (PNG)")
    parser.add_argument("--report-only", action="store_true",
                        help="print the tables and draw the plot from WORK/scaling_measurements.json of a former run")
    args = parser.parse_args()
    if len(args.factors) != len(args.procedures):
        parser.error("give as many --procedures as --factors (they are measured pairwise, size by size)")
    if args.work is None:
        with tempfile.TemporaryDirectory(prefix="bench_scaling_") as folder:
            args.work = Path(folder)
            run(args)
    else:
        run(args)


def run(args: argparse.Namespace) -> None:
    """Measure (or read the measurements of a former run), print the tables, draw the plot."""
    start = time.perf_counter()
    print(f"load average at the start: {os.getloadavg()[0]:.1f}")
    saved = args.work / "scaling_measurements.json"

    def save(stages: list[Stage], identical: dict) -> None:  # after every size: a stopped run keeps what it measured
        saved.write_text(json.dumps({"stages": [st.to_json() for st in stages], "identical": identical,
                                     "load_average": os.getloadavg()}, indent=1))

    if args.report_only:
        data = json.loads(saved.read_text())
        stages, identical = [Stage.from_json(d).measured() for d in data["stages"]], data["identical"]
        stages, rl = stages[:3], stages[3]
    else:
        stages, rl, identical = measure(args, save)
    pd.set_option("display.width", 200)
    print("\ngrowth: wall time per size (cohort factor or procedures), ratio to the smallest size, fitted exponent")
    for group in (stages, [rl]):
        print(growth_table(group).to_string(index=False, float_format=lambda v: f"{v:.3g}", na_rep=""))
    crossover, table = projections(stages)
    for what, factor in crossover.items():
        print(f"\nthe KL pairs (serial) cost as much as the {what} at about {factor:.1f} x Table A1.1 "
              f"({factor * N_THESIS_SUBJECTS:.0f} subjects); beyond, the quadratic term dominates them")
    print(f"\n{PROJECTION_FACTOR}x cohort ({PROJECTION_FACTOR * N_THESIS_SUBJECTS} subjects), from the CPU seconds "
          "per task of the largest measured cohort (workers with a core each):")
    print(table.to_string(index=False, float_format=lambda v: f"{v:.3g}"))
    print("\nidentical tables, serial vs dask: " + ", ".join(f"{k}: {'yes' if v else 'NO'}" for k, v in identical.items()))
    if args.figure is not None:
        figure(stages, rl, args.figure)
        print(f"figure: {args.figure}")
    print(f"total {time.perf_counter() - start:.0f} s; load average at the end: {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
