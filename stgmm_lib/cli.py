"""The ``stgmm`` command: run the notebooks in order, write synthetic datasets, rebuild the report.

Usage::

    stgmm reproduce [--quick] [--out DIR] [--data DIR] [--only NN ...] [--seed N] [-p NAME=VALUE ...] [--wait]
                    [--dask ADDRESS|local:N]
    stgmm synth --out DIR [--seed N] [--subjects S01 S02 ...] [--trials-per-target N] [--sets N] [--replicate N]
                [--force]
    stgmm report --out DIR
    stgmm student --out DIR [--only NN ...]
    stgmm check NN [DIR] [--full] [--out OUT]
    stgmm book [--out DIR] [--results DIR] [--only NN ...] [--stored] [--student]
    stgmm notebooks --out DIR [--only NN ...]

``reproduce``, ``student`` and ``book`` run the kit's own notebooks (packaged with it, or ``notebooks/`` of a
source checkout) unless ``--notebooks DIR`` names a folder of them, such as one ``stgmm notebooks`` wrote.

``stgmm reproduce`` keeps the terminal quiet: a progress bar and one line per notebook. What the notebooks' kernels
print outside their cells goes to ``out/executed/NN_name.log``; papermill's and the runner's warnings, and the
warnings the notebooks raised in their cells, are listed in ``report.md``.
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import os
import re
import shutil
import sys
import tempfile
import time
import warnings
from dataclasses import dataclass
from pathlib import Path

from . import __version__
from .notebook import PLAIN_PROGRESS
from .parallel import ClusterError, DaskCluster, dask_cluster, parse_address
from .parameters import BASE_FLAGS, split_assignment, typed_parameters

__all__ = ["main", "find_notebooks", "default_notebook_dir", "packaged_notebook_dir", "copy_notebooks",
           "NotebookFailure", "run_notebook", "run_quick", "CHAPTER3_NOTEBOOKS", "notebook_warnings"]

CHAPTER3_NOTEBOOKS = ("02", "03", "04", "05")
"""Numbers of the notebooks that read a chapter-3 dataset folder (``--data``)."""

BASE_PARAMETERS = tuple(BASE_FLAGS)
"""Parameters every notebook declares (set by ``--out``, ``--quick``, ``--seed`` and ``--data``, never by ``-p``)."""


NOTEBOOK_PATTERN = "[0-9][0-9]_*.ipynb"
"""File names of the kit's ordered notebooks; each has its percent source ``NN_name.py`` beside it."""


def packaged_notebook_dir() -> Path:
    """Where an installed kit keeps its notebooks: ``stgmm_lib/notebooks/`` (written there by the wheel build)."""
    return Path(__file__).resolve().parent / "notebooks"


def default_notebook_dir() -> Path:
    """The kit's own notebooks: those packaged with an installed kit, else ``notebooks/`` of the source checkout.

    Raises
    ------
    ValueError
        If neither folder holds notebooks (an installation without its package data).
    """
    checkout = Path(__file__).resolve().parent.parent / "notebooks"
    for folder in (packaged_notebook_dir(), checkout):
        if any(folder.glob(NOTEBOOK_PATTERN)):
            return folder
    raise ValueError(f"the kit's notebooks are missing: neither {packaged_notebook_dir()} nor {checkout} holds "
                     "NN_*.ipynb; reinstall stgmm-kit, or pass --notebooks DIR")


def _notebook_dir(given: str | None) -> Path:
    """The ``--notebooks`` folder, or the kit's own when none is given."""
    return default_notebook_dir() if given is None else Path(given).expanduser().resolve()


def _notebook_files(books: list[Path]) -> list[Path]:
    """The files ``stgmm notebooks`` copies: each notebook, its percent source, and the folder's README.md."""
    files = []
    for book in books:
        files.append(book)
        if book.with_suffix(".py").is_file():
            files.append(book.with_suffix(".py"))
    readme = books[0].parent / "README.md" if books else None
    return files + ([readme] if readme is not None and readme.is_file() else [])


def copy_notebooks(out_dir: str | os.PathLike, *, only: list[str] | None = None,
                   notebook_dir: str | os.PathLike | None = None) -> tuple[list[Path], list[Path]]:
    """Copy the kit's notebooks, their percent sources and ``README.md`` into a working folder.

    A file of the same name already in ``out_dir`` is kept if it is identical to the kit's, and otherwise makes the
    copy refuse: nothing a user changed or wrote is ever overwritten. Other files in ``out_dir`` are left alone.

    Parameters
    ----------
    out_dir : path-like
        Working folder (created if missing).
    only : list of str, optional
        Notebook numbers to copy (default all), e.g. ``["01", "08"]``.
    notebook_dir : path-like, optional
        Folder to copy from (default :func:`default_notebook_dir`).

    Returns
    -------
    written : list of pathlib.Path
        Files copied into ``out_dir``.
    unchanged : list of pathlib.Path
        Files that were already there, identical.

    Raises
    ------
    ValueError
        If ``out_dir`` is a file, or holds a file of the same name with other content (nothing is copied then).
    """
    source = default_notebook_dir() if notebook_dir is None else Path(notebook_dir)
    files = _notebook_files(find_notebooks(source, only))
    out = Path(out_dir).expanduser().resolve()
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {out} is a file, not a folder: give a folder for the notebooks")
    present = [f for f in files if (out / f.name).exists()]
    differ = [f.name for f in present if (out / f.name).read_bytes() != f.read_bytes()]
    if differ:
        raise ValueError(f"{out} already holds {', '.join(differ)}, different from the kit's; refusing to overwrite "
                         "them: choose another folder, or move those files away")
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for f in files:
        if f in present:
            continue
        fd, tmp = tempfile.mkstemp(dir=out, prefix=f".{f.name}.", suffix=".tmp")
        os.close(fd)
        try:
            shutil.copyfile(f, tmp)
            os.replace(tmp, out / f.name)
        finally:
            Path(tmp).unlink(missing_ok=True)
        written.append(out / f.name)
    return written, [out / f.name for f in present]


def find_notebooks(notebook_dir: Path, only: list[str] | None = None) -> list[Path]:
    """Ordered notebooks ``NN_*.ipynb`` of a folder, optionally only those whose number is in ``only``.

    Raises
    ------
    ValueError
        If the folder has no notebooks or ``only`` names a number that has none.
    """
    books = sorted(p for p in notebook_dir.glob(NOTEBOOK_PATTERN))
    if not books:
        raise ValueError(f"no notebooks NN_*.ipynb in {notebook_dir}")
    if only:
        wanted = {n.zfill(2) for n in only}
        unknown = wanted - {p.name[:2] for p in books}
        if unknown:
            raise ValueError(f"--only {' '.join(sorted(unknown))}: no such notebook in {notebook_dir}")
        books = [p for p in books if p.name[:2] in wanted]
    return books


@dataclass
class NotebookFailure(Exception):
    """A notebook that stopped with an error in one of its cells."""

    notebook: str
    cell: str
    error: str
    executed_copy: Path

    def __str__(self) -> str:
        return f"{self.notebook} failed in {self.cell}: {self.error} (executed copy kept at {self.executed_copy})"


class _Collect(logging.Handler):
    """Keeps the warnings papermill logs, instead of printing them."""

    def __init__(self) -> None:
        super().__init__(logging.WARNING)
        self.messages: list[str] = []

    def emit(self, record: logging.LogRecord) -> None:
        self.messages.append(f"papermill: {record.getMessage()}")


_PAPERMILL_LOG = _Collect()


def _quiet_papermill() -> None:
    logger = logging.getLogger("papermill")
    if _PAPERMILL_LOG not in logger.handlers:
        logger.addHandler(_PAPERMILL_LOG)
    logger.propagate = False


def _declared_parameters(path: Path) -> dict:
    import papermill

    _quiet_papermill()
    return papermill.inspect_notebook(str(path))


def check_parameters(path: Path, parameters: dict) -> None:
    """Raise ValueError naming the notebook if ``parameters`` has a name its parameters cell does not declare."""
    declared = _declared_parameters(path)
    unknown = sorted(set(parameters) - set(declared))
    if unknown:
        raise ValueError(
            f"{path.name}: unknown parameter(s) {', '.join(unknown)}; the notebook declares {', '.join(sorted(declared))}"
        )


def _kernel_manager_class(log, ipc_dir: Path | None):
    """A kernel manager whose kernel writes its own output to ``log`` and talks over IPC sockets in ``ipc_dir``.

    IPC sockets are files only this user can open, so the kernel does not warn that it runs over unencrypted TCP;
    on systems without them (Windows) the kernel keeps TCP on localhost, and its warning goes to the log.
    """
    from jupyter_client.manager import AsyncKernelManager

    class RunKernelManager(AsyncKernelManager):
        async def start_kernel(self, **kw):
            if ipc_dir is not None:
                self.transport = "ipc"
                self.ip = str(ipc_dir / "kernel")
            kw.setdefault("stdout", log)
            kw.setdefault("stderr", log)
            return await super().start_kernel(**kw)

    return RunKernelManager


def run_notebook(path: Path, executed: Path, parameters: dict) -> None:
    """Execute one notebook with papermill, its working directory being the notebook's folder.

    The kernel's own output (outside the cells) goes to ``executed`` with the suffix ``.log``.

    Raises
    ------
    NotebookFailure
        Naming the notebook, the failing cell and line, and the error's last line; the executed copy is kept.
    """
    import papermill
    from papermill.exceptions import PapermillExecutionError

    check_parameters(path, parameters)
    executed.parent.mkdir(parents=True, exist_ok=True)
    ipc_dir = Path(tempfile.mkdtemp(prefix="stgmm-kernel-")) if os.name == "posix" else None
    try:
        with _inline_figures(), _plain_progress(), open(executed.with_suffix(".log"), "w") as log:
            papermill.execute_notebook(
                str(path), str(executed), parameters=parameters, cwd=str(path.parent), kernel_name="python3",
                progress_bar=False, kernel_manager_class=_kernel_manager_class(log, ipc_dir),
            )
    except PapermillExecutionError as err:
        last = (str(err.evalue).strip().splitlines() or [""])[-1]
        raise NotebookFailure(path.name, _describe_cell(executed), f"{err.ename}: {last}", executed) from None
    finally:
        if ipc_dir is not None:
            shutil.rmtree(ipc_dir, ignore_errors=True)


_ANSI = re.compile(r"\x1b\[[0-9;]*m")


@contextlib.contextmanager
def _inline_figures():
    """Let the kernel keep figures in the executed notebook whatever ``MPLBACKEND`` this process has."""
    before = os.environ.get("MPLBACKEND")
    os.environ["MPLBACKEND"] = "module://matplotlib_inline.backend_inline"
    try:
        yield
    finally:
        if before is None:
            os.environ.pop("MPLBACKEND", None)
        else:
            os.environ["MPLBACKEND"] = before


@contextlib.contextmanager
def _plain_progress():
    """Let the kernel draw its progress bars as text: nobody watches a batch run's widgets."""
    before = os.environ.get(PLAIN_PROGRESS)
    os.environ[PLAIN_PROGRESS] = "1"
    try:
        yield
    finally:
        if before is None:
            os.environ.pop(PLAIN_PROGRESS, None)
        else:
            os.environ[PLAIN_PROGRESS] = before


def _describe_cell(executed: Path) -> str:
    """Name the failing cell of an executed notebook: its number among the code cells and the line that raised."""
    import nbformat

    code_cells = [c for c in nbformat.read(str(executed), as_version=4).cells
                  if c.cell_type == "code" and "injected-parameters" not in c.metadata.get("tags", [])]
    for number, cell in enumerate(code_cells, start=1):
        error = next((o for o in cell.get("outputs", []) if o.get("output_type") == "error"), None)
        if error is None:
            continue
        trace = _ANSI.sub("", "\n".join(error.get("traceback", [])))
        found = re.search(r"Cell In\[\d+\], line (\d+)", trace)
        lines = cell.source.splitlines()
        if found and 0 < int(found.group(1)) <= len(lines):
            line_no = int(found.group(1))
            return f"code cell {number}, line {line_no} ({lines[line_no - 1].strip()[:70]!r})"
        first_line = next((line for line in lines if line.strip()), "")
        return f"code cell {number} ({first_line.strip()[:60]!r})"
    return "an unknown cell"


def _positive_int(text: str) -> int:
    """argparse type: a whole number >= 1."""
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 1, got {text!r}")
    return value


_DISPLAY_NOTICES = ("TqdmWarning",)  # how a progress bar is drawn (no widgets in the kernel), not about results
_WARNING_LINE = re.compile(r"^(?:.*?:\d+: )?(?P<category>\w*Warning): (?P<message>.+)$")


def notebook_warnings(executed: Path) -> list[str]:
    """The warnings of an executed notebook, each once with a count.

    Read from its cells' stderr output and from its kernel log (``.log`` beside it), where the warnings of worker
    processes (joblib) land. Notices about how progress bars are drawn are left out: they say nothing about results.
    """
    import nbformat

    texts = [output.get("text", "") for cell in nbformat.read(str(executed), as_version=4).cells
             for output in cell.get("outputs", [])
             if output.get("output_type") == "stream" and output.get("name") == "stderr"]
    log = executed.with_suffix(".log")
    if log.is_file():
        texts.append(log.read_text(errors="replace"))
    counts: dict[str, int] = {}
    for line in "\n".join(texts).splitlines():
        match = _WARNING_LINE.match(line.strip())
        if match and match["category"] not in _DISPLAY_NOTICES:
            text = f"{match['category']}: {match['message'].strip()}"
            counts[text] = counts.get(text, 0) + 1
    return [text + (f" (x{n})" if n > 1 else "") for text, n in counts.items()]


def _parse_assignment(text: str) -> tuple[str, str]:
    """argparse type of ``-p``: ``NAME=VALUE`` split; the value is typed once the notebooks are known."""
    try:
        return split_assignment(text)
    except ValueError as err:
        raise argparse.ArgumentTypeError(str(err)) from None


def _output_folder(text: str) -> Path:
    """The ``--out`` folder, created; a ValueError naming it when it is a file or cannot be written."""
    out = Path(text).expanduser().resolve()
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {out} is a file, not a folder: give a folder for the results")
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / f".stgmm-write-test-{os.getpid()}"
        probe.write_text("")
        probe.unlink()
    except OSError as err:
        raise ValueError(f"--out {out}: cannot write there ({err.strerror or err}); choose a folder you can write to")
    return out


def _data_header(data_dir: str | None, extra: dict) -> str:
    parts = []
    if data_dir is not None:
        parts.append(f"the user's own recordings in {data_dir} (notebooks {', '.join(CHAPTER3_NOTEBOOKS)})")
    if extra.get("trajectories"):
        parts.append(f"the user's own trajectory table {extra['trajectories']} (notebooks 04, 05)")
    if extra.get("trials_source") not in (None, "thesis", "regenerated"):
        parts.append(f"the user's own trials table {extra['trials_source']} (notebook 08)")
    if not parts:
        return "synthetic (generated by the kit) and the thesis's published tables"
    return "; ".join(parts) + "; everything else synthetic or the thesis's"


def _run_books(books: list[Path], out: Path, args: argparse.Namespace, extra: dict, declared: dict,
               data_dir: str | None):
    """Run the notebooks in order; returns (timings, failures, warnings by notebook)."""
    from tqdm.auto import tqdm

    timings, failures, found = [], [], {}
    bar = tqdm(books, desc="notebooks", unit="nb")
    for book in bar:
        bar.set_postfix_str(book.stem)
        params = {"out_dir": str(out), "quick": bool(args.quick), "seed": int(args.seed)}
        if data_dir is not None and book.name[:2] in CHAPTER3_NOTEBOOKS:
            params["data_dir"] = data_dir
        params.update({k: v for k, v in extra.items() if k in declared[book.name]})
        t0 = time.perf_counter()
        try:
            run_notebook(book, out / "executed" / book.name, params)
            status = "ok"
        except NotebookFailure as failure:
            failures.append(failure)
            status = f"FAILED in {failure.cell}: {failure.error}"
        executed = out / "executed" / book.name
        found[book.stem] = notebook_warnings(executed) if executed.is_file() else []
        seconds = time.perf_counter() - t0
        timings.append((book.stem, seconds, status))
        tqdm.write(f"{book.stem}: {seconds:.1f} s {status}")
    return timings, failures, found


def reproduce(args: argparse.Namespace) -> int:
    """Run the notebooks in order and write the report; returns the exit code."""
    from .cache import FolderBusy, folder_lock

    books = find_notebooks(_notebook_dir(args.notebooks), args.only)
    declared = {p.name: _declared_parameters(p) for p in books}
    extra = typed_parameters(args.param or [], declared)  # before anything is created or run
    out = _output_folder(args.out)
    data_dir = None
    if args.data:
        data_dir = str(Path(args.data).expanduser().resolve())
        if not Path(data_dir).is_dir():
            raise ValueError(f"--data {data_dir} is not a folder: give a dataset folder (environment_docs/data_format.md)")
    if args.dask is not None:
        parse_address(args.dask)  # a malformed address fails here, before anything runs
    try:
        with folder_lock(out, wait=args.wait, what="stgmm reproduce"), warnings.catch_warnings(record=True) as caught, \
                dask_cluster(args.dask) as cluster:
            warnings.simplefilter("always")
            return _reproduce_locked(args, out, books, extra, declared, data_dir, caught, cluster)
    except FolderBusy as busy:
        print(f"stgmm reproduce: {busy} (or pass --wait)", file=sys.stderr)
        return 2
    except ClusterError as error:
        print(f"stgmm reproduce: {error}", file=sys.stderr)
        return 2


def cluster_header(cluster: DaskCluster) -> str:
    """The report's line on the Dask cluster of a run: address, scheduler, and each worker with the tasks it ran."""
    info = cluster.describe()
    workers = "; ".join(f"{w['address']} ({w['host']}, {w['threads']} thread{'s' if w['threads'] != 1 else ''}, "
                        f"{w['tasks']} tasks)" for w in info["workers"])
    started = "a local cluster started for the run" if info["started_here"] else "a running scheduler"
    return f"{info['address']}: {started}, scheduler {info['scheduler']}; workers: {workers}"


def _reproduce_locked(args, out: Path, books, extra, declared, data_dir, caught, cluster=None) -> int:
    from .thesis import write_report

    start = time.perf_counter()
    _PAPERMILL_LOG.messages.clear()
    run_extra = extra if cluster is None else {**extra, "dask_address": cluster.scheduler_address}
    timings, failures, found = _run_books(books, out, args, run_extra, declared, data_dir)
    total = time.perf_counter() - start
    header = {
        "mode": "quick" if args.quick else "full",
        "seed": str(args.seed),
        "data": _data_header(data_dir, extra),
        "kit version": __version__,
        "run time": f"{total:.1f} s",
        "finished": time.strftime("%Y-%m-%d %H:%M:%S"),
    }
    if extra:
        header["parameters"] = ", ".join(f"{k}={v!r}" for k, v in extra.items())
    if cluster is not None:
        header["dask"] = cluster_header(cluster)
    runner = list(dict.fromkeys(_PAPERMILL_LOG.messages + [f"{w.category.__name__}: {w.message}" for w in caught]))
    if runner:
        found = {"the runner": runner, **found}
    report = write_report(out, header=header, timings=timings, warnings=found)
    print(f"report: {report}")
    if failures:
        print(f"{len(failures)} notebook(s) failed: " + "; ".join(str(f) for f in failures), file=sys.stderr)
        return 1
    return 0


def synth(args: argparse.Namespace) -> int:
    """Write a synthetic chapter-3 dataset; returns the exit code."""
    from .workflow import write_synthetic_dataset

    path = write_synthetic_dataset(Path(args.out), seed=args.seed, subjects=args.subjects, force=args.force,
                                   trials_per_target=args.trials_per_target, n_sets=args.sets,
                                   replicate=args.replicate)
    print(f"dataset written to {path}")
    return 0


def report(args: argparse.Namespace) -> int:
    """Rebuild ``report.md`` of an existing output folder; returns the exit code."""
    from .thesis import write_report

    out = Path(args.out).expanduser().resolve()
    if not (out / "tables").is_dir():
        raise SystemExit(f"stgmm report: {out} has no tables/ folder; run 'stgmm reproduce --out {out}' first")
    print(f"report: {write_report(out, header={'kit version': __version__, 'rebuilt': time.strftime('%Y-%m-%d %H:%M:%S')})}")
    return 0


def student(args: argparse.Namespace) -> int:
    """Write the student version of the notebooks (solutions removed); returns the exit code."""
    import nbformat

    from .exercises import exercise_cells, write_student_version

    books = find_notebooks(_notebook_dir(args.notebooks), args.only)
    for book, path in zip(books, write_student_version(books, args.out)):
        cells = exercise_cells(nbformat.read(book, as_version=4), name=book.name)
        n_solutions = sum(c.role == "solution" for c in cells)
        print(f"{path}: {n_solutions} exercise(s) to solve" if n_solutions else f"{path}: no exercise")
    return 0


def check(args: argparse.Namespace) -> int:
    """Run a handout's notebook and print the score of its autograder cells; returns 0 for full points."""
    from .grading import check_handout

    folder = Path(args.folder).expanduser().resolve()
    if not folder.is_dir():
        raise ValueError(f"{folder} is not a folder: give the handout folder, e.g. one 'stgmm student --out' wrote")
    (book,) = find_notebooks(folder, [args.number])
    mode = "full" if args.full else "quick"
    print(f"running {book.name} in {mode} mode to grade it (the notebook file is not changed)", flush=True)
    result = check_handout(book, quick=not args.full, out_dir=args.out)
    print(result.report())
    return 0 if result.score == result.points and not result.failed_cells else 1


def notebooks(args: argparse.Namespace) -> int:
    """Copy the notebooks and their percent sources into a working folder; returns the exit code."""
    written, unchanged = copy_notebooks(args.out, only=args.only, notebook_dir=_notebook_dir(args.notebooks))
    out = Path(args.out).expanduser().resolve()
    kept = f"; {len(unchanged)} already there, unchanged" if unchanged else ""
    print(f"{out}: {len(written)} file(s) copied{kept}")
    print(f"open them with 'jupyter lab {out}' (the lab extra), or run them with 'stgmm reproduce --notebooks {out}'")
    return 0


def run_quick(notebooks: list[Path], work_dir: Path) -> tuple[list, list[str]]:
    """Run notebooks in order in quick mode into ``work_dir`` for the book; a failing one is reported and left out.

    Returns
    -------
    sources : list of stgmm_lib.book.BookSource
    failures : list of str
        One line per notebook that failed, naming the failing cell.
    """
    from tqdm.auto import tqdm

    from .book import BookSource

    sources, failures = [], []
    out = work_dir / "outputs"
    for path in tqdm(list(notebooks), desc="quick runs for the book", unit="nb"):
        executed = work_dir / "executed" / path.name
        try:
            run_notebook(path, executed, {"out_dir": str(out), "quick": True})
        except NotebookFailure as failure:
            failures.append(str(failure))
            continue
        sources.append(BookSource(path.stem, executed, True, "run for this book by papermill"))
    return sources, failures


def _book_sources(books: list[Path], args: argparse.Namespace, scratch: Path) -> tuple[list, list[str]]:
    """The pages of the book: stored outputs, or executed copies of a reproduction with quick runs for the rest."""
    from .book import choose_sources, stored_sources, student_sources

    if args.student:
        print("the student's book: the handouts, with the outputs stored in the notebooks outside the exercises")
        return student_sources(books, scratch), []
    if args.stored:
        return stored_sources(books), []
    executed = Path(args.results).expanduser().resolve() / "executed"
    if not executed.is_dir():
        print(f"no executed notebooks in {executed} ('stgmm reproduce' writes them): the book shows the quick-mode "
              "outputs stored in the notebooks; run 'stgmm reproduce' first for full results")
        return stored_sources(books), []
    usable, to_run, reasons = choose_sources(books, executed)
    for reason in reasons:
        print(f"quick run for the book: {reason}")
    if to_run:
        print(f"running {len(to_run)} notebook(s) in quick mode for the book, about a minute each and up to 5 minutes "
              "for 04 and 07 on 2 cores; --stored uses the outputs stored in the notebooks instead")
    ran, failures = run_quick(to_run, scratch) if to_run else ([], [])
    order = {p.stem: i for i, p in enumerate(books)}
    return sorted([*usable, *ran], key=lambda s: order[s.name]), failures


def book(args: argparse.Namespace) -> int:
    """Build the HTML book of the executed notebooks; returns the exit code."""
    from .book import build_book, check_book_folder

    books = find_notebooks(_notebook_dir(args.notebooks), args.only)
    check_book_folder(Path(args.out).expanduser().resolve())
    with tempfile.TemporaryDirectory(prefix="stgmm_book_runs_") as scratch:
        sources, failures = _book_sources(books, args, Path(scratch))
        index = build_book(sources, args.out, left_out=failures, learning_path=books[0].parent / "README.md",
                           title="stgmm-kit: the student's book" if args.student else "stgmm-kit")
    print(f"book: {index} ({len(sources)} pages, {sum(s.quick for s in sources)} with quick-mode results)")
    for failure in failures:
        print(f"left out: {failure}", file=sys.stderr)
    return 1 if failures else 0


NOTEBOOKS_HELP = "folder of notebooks NN_*.ipynb to use, e.g. one 'stgmm notebooks' wrote (default: the kit's own)"


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``stgmm``."""
    parser = argparse.ArgumentParser(prog="stgmm", description=__doc__.split("\n")[0])
    parser.add_argument("--version", action="version", version=f"stgmm-kit {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)

    rep = sub.add_parser("reproduce", help="run the notebooks in order and write tables, figures and report.md")
    rep.add_argument("--quick", action="store_true", help="quick mode (small sweeps, few runs)")
    rep.add_argument("--out", default="results", help="output folder (default: results)")
    rep.add_argument("--data", default=None, help="a chapter-3 dataset folder (default: synthetic)")
    rep.add_argument("--only", nargs="+", metavar="NN", help="run only these notebook numbers, e.g. --only 01 08")
    rep.add_argument("--seed", type=int, default=0, help="seed passed to every notebook (default 0)")
    rep.add_argument("-p", "--param", action="append", type=_parse_assignment, metavar="NAME=VALUE",
                     help="extra parameter for the notebooks that declare it, typed as they declare it, e.g. -p "
                          "trials_source=regenerated (out_dir, quick, seed and data_dir: use --out, --quick, --seed, "
                          "--data)")
    rep.add_argument("--dask", default=None, metavar="ADDRESS",
                     help="run the parallel steps on a Dask cluster: a scheduler address (tcp://host:8786) or local:N "
                          "for N worker processes started for the run (needs the dask extra)")
    rep.add_argument("--wait", action="store_true",
                     help="if another run holds --out, wait until it has finished instead of refusing")
    rep.add_argument("--notebooks", default=None, metavar="DIR", help=NOTEBOOKS_HELP)
    rep.set_defaults(func=reproduce)

    syn = sub.add_parser("synth", help="write a synthetic chapter-3 dataset (G4 recordings) to a folder")
    syn.add_argument("--out", required=True, help="dataset folder to write")
    syn.add_argument("--seed", type=int, default=0)
    syn.add_argument("--subjects", nargs="+", default=None, help="subject ids of Table A1.1, e.g. S01 C03")
    syn.add_argument("--trials-per-target", type=int, default=10, help="trials per target and set (protocol: 10)")
    syn.add_argument("--sets", type=int, default=2, help="sets per subject (protocol: 2)")
    syn.add_argument("--force", action="store_true",
                     help="write into a non-empty folder, replacing only files an earlier stgmm synth wrote there")
    syn.add_argument("--replicate", type=_positive_int, default=1, metavar="N",
                     help="a cohort N times the thesis's: new subjects drawn from the distributions of Table A1.1")
    syn.set_defaults(func=synth)

    rpt = sub.add_parser("report", help="rebuild report.md of an output folder")
    rpt.add_argument("--out", default="results")
    rpt.set_defaults(func=report)

    stu = sub.add_parser("student", help="write the student version of the notebooks (solutions removed)")
    stu.add_argument("--out", required=True, help="folder to write; must be new, empty or a previous student output")
    stu.add_argument("--only", nargs="+", metavar="NN", help="only these notebook numbers")
    stu.add_argument("--notebooks", default=None, metavar="DIR", help=NOTEBOOKS_HELP)
    stu.set_defaults(func=student)

    chk = sub.add_parser("check", help="run a handout's notebook and print the score of its exercises, as nbgrader would")
    chk.add_argument("number", metavar="NN", help="notebook number, e.g. 01")
    chk.add_argument("folder", nargs="?", default="handout", metavar="DIR",
                     help="the handout folder (default: handout)")
    chk.add_argument("--full", action="store_true", help="run in full mode (default: quick, as autograding does)")
    chk.add_argument("--out", default=None, help="keep the notebook's outputs in this folder (default: a scratch one)")
    chk.set_defaults(func=check)

    bk = sub.add_parser("book", help="build a static HTML book of the executed notebooks")
    bk.add_argument("--out", default="results/book", help="site folder (default: results/book)")
    bk.add_argument("--results", default="results", help="output folder of 'stgmm reproduce' (default: results)")
    bk.add_argument("--only", nargs="+", metavar="NN", help="only these notebook numbers")
    bk.add_argument("--stored", action="store_true",
                    help="show the quick-mode outputs stored in the notebooks instead of runs of 'stgmm reproduce'")
    bk.add_argument("--student", action="store_true",
                    help="the student's book: the handouts (no solutions) with the stored outputs of the other cells")
    bk.add_argument("--notebooks", default=None, metavar="DIR", help=NOTEBOOKS_HELP)
    bk.set_defaults(func=book)

    nbs = sub.add_parser("notebooks", help="copy the notebooks and their percent sources into a working folder")
    nbs.add_argument("--out", required=True, help="working folder; files of the same names there are never replaced")
    nbs.add_argument("--only", nargs="+", metavar="NN", help="only these notebook numbers")
    nbs.add_argument("--notebooks", default=None, help=argparse.SUPPRESS)
    nbs.set_defaults(func=notebooks)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``stgmm`` console script."""
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except (ValueError, OSError) as err:
        print(f"stgmm {args.command}: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
