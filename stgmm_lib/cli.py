"""The ``stgmm`` command: run the notebooks in order, write synthetic datasets, rebuild the report.

Usage::

    stgmm reproduce [--quick] [--out DIR] [--data DIR] [--only NN ...] [--seed N] [-p NAME=VALUE ...]
    stgmm synth --out DIR [--seed N] [--subjects S01 S02 ...]
    stgmm report --out DIR
    stgmm student --out DIR [--only NN ...]
    stgmm book [--out DIR] [--results DIR] [--only NN ...] [--stored]
"""

from __future__ import annotations

import argparse
import ast
import contextlib
import os
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

from . import __version__

__all__ = ["main", "find_notebooks", "NotebookFailure", "run_notebook", "run_quick", "CHAPTER3_NOTEBOOKS"]

CHAPTER3_NOTEBOOKS = ("02", "03", "04", "05")
"""Numbers of the notebooks that read a chapter-3 dataset folder (``--data``)."""

BASE_PARAMETERS = ("out_dir", "quick", "seed", "data_dir")
"""Parameters every notebook declares."""


def default_notebook_dir() -> Path:
    """The kit's ``notebooks/`` folder (beside the ``stgmm_lib`` package in a source checkout)."""
    return Path(__file__).resolve().parent.parent / "notebooks"


def find_notebooks(notebook_dir: Path, only: list[str] | None = None) -> list[Path]:
    """Ordered notebooks ``NN_*.ipynb`` of a folder, optionally only those whose number is in ``only``.

    Raises
    ------
    ValueError
        If the folder has no notebooks or ``only`` names a number that has none.
    """
    books = sorted(p for p in notebook_dir.glob("[0-9][0-9]_*.ipynb"))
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


def _declared_parameters(path: Path) -> dict:
    import papermill

    return papermill.inspect_notebook(str(path))


def check_parameters(path: Path, parameters: dict) -> None:
    """Raise ValueError naming the notebook if ``parameters`` has a name its parameters cell does not declare."""
    declared = _declared_parameters(path)
    unknown = sorted(set(parameters) - set(declared))
    if unknown:
        raise ValueError(
            f"{path.name}: unknown parameter(s) {', '.join(unknown)}; the notebook declares {', '.join(sorted(declared))}"
        )


def run_notebook(path: Path, executed: Path, parameters: dict) -> None:
    """Execute one notebook with papermill, its working directory being the notebook's folder.

    Raises
    ------
    NotebookFailure
        Naming the notebook and the failing cell; the executed copy is kept.
    """
    import papermill
    from papermill.exceptions import PapermillExecutionError

    check_parameters(path, parameters)
    executed.parent.mkdir(parents=True, exist_ok=True)
    try:
        with _inline_figures():
            papermill.execute_notebook(
                str(path), str(executed), parameters=parameters, cwd=str(path.parent), kernel_name="python3",
                progress_bar=False,
            )
    except PapermillExecutionError as err:
        raise NotebookFailure(path.name, _describe_cell(executed), f"{err.ename}: {err.evalue}",
                              executed) from None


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


def _describe_cell(executed: Path) -> str:
    """Name the failing cell of an executed notebook by its number among the original code cells and its first line."""
    import nbformat

    code_cells = [c for c in nbformat.read(str(executed), as_version=4).cells
                  if c.cell_type == "code" and "injected-parameters" not in c.metadata.get("tags", [])]
    for number, cell in enumerate(code_cells, start=1):
        if any(output.get("output_type") == "error" for output in cell.get("outputs", [])):
            first_line = next((line for line in cell.source.splitlines() if line.strip()), "")
            return f"code cell {number} ({first_line.strip()[:60]!r})"
    return "an unknown cell"


def _parse_assignment(text: str) -> tuple[str, object]:
    name, sep, value = text.partition("=")
    if not sep or not name.strip().isidentifier():
        raise argparse.ArgumentTypeError(f"-p expects NAME=VALUE, got {text!r}")
    try:
        parsed = ast.literal_eval(value)
    except (ValueError, SyntaxError):
        parsed = value
    return name.strip(), parsed


def reproduce(args: argparse.Namespace) -> int:
    """Run the notebooks in order and write the report; returns the exit code."""
    from tqdm.auto import tqdm

    from .thesis import write_report

    out = Path(args.out).expanduser().resolve()
    books = find_notebooks(Path(args.notebooks), args.only)
    extra = dict(args.param or [])
    declared = {p.name: _declared_parameters(p) for p in books}
    for name in extra:
        if not any(name in params for params in declared.values()):
            raise SystemExit(f"stgmm reproduce: no selected notebook declares the parameter {name!r}")
    data_dir = str(Path(args.data).expanduser().resolve()) if args.data else None
    timings, failures = [], []
    start = time.perf_counter()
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
            tqdm.write(f"error: {failure}", file=sys.stderr)
        seconds = time.perf_counter() - t0
        timings.append((book.stem, seconds, status))
        tqdm.write(f"{book.stem}: {seconds:.1f} s {status}")
    total = time.perf_counter() - start
    header = {
        "mode": "quick" if args.quick else "full",
        "seed": str(args.seed),
        "data": data_dir or "synthetic (generated by the kit)",
        "kit version": __version__,
        "run time": f"{total:.1f} s",
        "finished": time.strftime("%Y-%m-%d %H:%M:%S"),
    }
    if extra:
        header["parameters"] = ", ".join(f"{k}={v!r}" for k, v in extra.items())
    report = write_report(out, header=header, timings=timings)
    print(f"report: {report}")
    if failures:
        print(f"{len(failures)} notebook(s) failed: " + "; ".join(str(f) for f in failures), file=sys.stderr)
        return 1
    return 0


def synth(args: argparse.Namespace) -> int:
    """Write a synthetic chapter-3 dataset; returns the exit code."""
    from .workflow import write_synthetic_dataset

    path = write_synthetic_dataset(Path(args.out), seed=args.seed, subjects=args.subjects)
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

    books = find_notebooks(Path(args.notebooks), args.only)
    for book, path in zip(books, write_student_version(books, args.out)):
        cells = exercise_cells(nbformat.read(book, as_version=4), name=book.name)
        n_solutions = sum(c.role == "solution" for c in cells)
        print(f"{path}: {n_solutions} exercise(s) to solve" if n_solutions else f"{path}: no exercise")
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
    from .book import choose_sources, stored_sources

    if args.stored:
        return stored_sources(books), []
    executed = Path(args.results).expanduser().resolve() / "executed"
    usable, to_run, reasons = choose_sources(books, executed)
    if not executed.is_dir():
        print(f"no executed notebooks in {executed} ('stgmm reproduce' writes them): "
              f"running {len(to_run)} notebook(s) in quick mode for the book")
    else:
        for reason in reasons:
            print(f"quick run for the book: {reason}")
    ran, failures = run_quick(to_run, scratch) if to_run else ([], [])
    order = {p.stem: i for i, p in enumerate(books)}
    return sorted([*usable, *ran], key=lambda s: order[s.name]), failures


def book(args: argparse.Namespace) -> int:
    """Build the HTML book of the executed notebooks; returns the exit code."""
    from .book import build_book, check_book_folder

    books = find_notebooks(Path(args.notebooks), args.only)
    check_book_folder(Path(args.out).expanduser().resolve())
    with tempfile.TemporaryDirectory(prefix="stgmm_book_runs_") as scratch:
        sources, failures = _book_sources(books, args, Path(scratch))
        index = build_book(sources, args.out, left_out=failures)
    print(f"book: {index} ({len(sources)} pages, {sum(s.quick for s in sources)} with quick-mode results)")
    for failure in failures:
        print(f"left out: {failure}", file=sys.stderr)
    return 1 if failures else 0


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
                     help="extra parameter for the notebooks that declare it, e.g. -p trials_source=regenerated")
    rep.add_argument("--notebooks", default=str(default_notebook_dir()), help=argparse.SUPPRESS)
    rep.set_defaults(func=reproduce)

    syn = sub.add_parser("synth", help="write a synthetic chapter-3 dataset (G4 recordings) to a folder")
    syn.add_argument("--out", required=True, help="dataset folder to write")
    syn.add_argument("--seed", type=int, default=0)
    syn.add_argument("--subjects", nargs="+", default=None, help="subject ids of Table A1.1, e.g. S01 C03")
    syn.set_defaults(func=synth)

    rpt = sub.add_parser("report", help="rebuild report.md of an output folder")
    rpt.add_argument("--out", default="results")
    rpt.set_defaults(func=report)

    stu = sub.add_parser("student", help="write the student version of the notebooks (solutions removed)")
    stu.add_argument("--out", required=True, help="folder to write; must be new, empty or a previous student output")
    stu.add_argument("--only", nargs="+", metavar="NN", help="only these notebook numbers")
    stu.add_argument("--notebooks", default=str(default_notebook_dir()), help=argparse.SUPPRESS)
    stu.set_defaults(func=student)

    bk = sub.add_parser("book", help="build a static HTML book of the executed notebooks")
    bk.add_argument("--out", default="results/book", help="site folder (default: results/book)")
    bk.add_argument("--results", default="results", help="output folder of 'stgmm reproduce' (default: results)")
    bk.add_argument("--only", nargs="+", metavar="NN", help="only these notebook numbers")
    bk.add_argument("--stored", action="store_true",
                    help="show the quick-mode outputs stored in the notebooks instead of runs of 'stgmm reproduce'")
    bk.add_argument("--notebooks", default=str(default_notebook_dir()), help=argparse.SUPPRESS)
    bk.set_defaults(func=book)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``stgmm`` console script."""
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except ValueError as err:
        print(f"stgmm {args.command}: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
