#!/usr/bin/env python3
"""Set up and run stgmm-kit with nothing but python3 (standard library only).

    python3 dev.py reproduce [--quick] [stgmm reproduce options]   run every notebook, write results/
    python3 dev.py test [pytest options]                            run the unit tests and the notebook checks
    python3 dev.py lab                                              open JupyterLab on notebooks/
    python3 dev.py bench                                            run the benchmarks in benchmarks/
    python3 dev.py notebook notebooks/NN_name.py ...                build NN_name.ipynb from its script, with
                                                                    quick-mode outputs stored for nbval
    python3 dev.py student --out DIR [--only NN ...]                write the student notebooks (no solutions)
    python3 dev.py book [--out DIR] [--only NN ...] [--stored]      build the HTML book in results/book/ from the
                                                                    executed notebooks of results/ (quick runs
                                                                    where there are none)

Each command first creates ``.venv/`` beside this file and installs the kit into it (``pip install -e .[test]``);
the installation is redone only when ``pyproject.toml`` changes.
"""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
import tempfile
import venv
from pathlib import Path

ROOT = Path(__file__).resolve().parent
VENV = ROOT / ".venv"
BIN = VENV / ("Scripts" if os.name == "nt" else "bin")
PYTHON = BIN / ("python.exe" if os.name == "nt" else "python")
STAMP = VENV / ".stgmm-installed"


def ensure_env() -> None:
    """Create the virtual environment and install the kit if ``pyproject.toml`` changed since the last install."""
    wanted = hashlib.sha256((ROOT / "pyproject.toml").read_bytes()).hexdigest()
    if STAMP.exists() and STAMP.read_text().strip() == wanted and PYTHON.exists():
        return
    if not PYTHON.exists():
        print(f"creating virtual environment {VENV}", flush=True)
        venv.EnvBuilder(with_pip=True).create(VENV)
    print("installing stgmm-kit and its dependencies (first run takes a few minutes)", flush=True)
    subprocess.run([str(PYTHON), "-m", "pip", "install", "--quiet", "--upgrade", "pip"], check=True)
    subprocess.run([str(PYTHON), "-m", "pip", "install", "--quiet", "-e", f"{ROOT}[test]"], check=True)
    STAMP.write_text(wanted + "\n")


def run(args: list[str], **kwargs) -> int:
    """Run a command inside the environment and return its exit code."""
    env = dict(os.environ, PATH=f"{BIN}{os.pathsep}{os.environ.get('PATH', '')}")
    env.update(kwargs.pop("env", {}))
    return subprocess.run(args, cwd=kwargs.pop("cwd", ROOT), env=env, **kwargs).returncode


def cmd_reproduce(extra: list[str]) -> int:
    if "--out" not in extra:
        extra = ["--out", str(ROOT / "results"), *extra]
    return run([str(BIN / "stgmm"), "reproduce", *extra])


def cmd_test(extra: list[str]) -> int:
    # conftest.py at the top level puts the notebook checks in quick mode and into a scratch folder;
    # given test paths (tests/test_x.py, notebooks/NN_name.ipynb) run only those
    paths = [] if any(Path(arg.split("::")[0]).exists() for arg in extra) else ["tests", "notebooks"]
    return run([str(PYTHON), "-m", "pytest", *paths, "--nbval-lax", "-p", "no:cacheprovider", *extra])


def cmd_lab(extra: list[str]) -> int:
    return run([str(BIN / "jupyter"), "lab", str(ROOT / "notebooks"), *extra])


def cmd_bench(extra: list[str]) -> int:
    code = 0
    for script in sorted((ROOT / "benchmarks").glob("bench_*.py")):
        print(f"== {script.name}", flush=True)
        code |= run([str(PYTHON), str(script), *extra])
    return code


def cmd_notebook(paths: list[str]) -> int:
    """Build ``.ipynb`` files from jupytext percent scripts and store their quick-mode outputs."""
    if not paths:
        print("usage: python3 dev.py notebook notebooks/NN_name.py ...", file=sys.stderr)
        return 2
    script = (
        "import sys, jupytext, nbformat\n"
        "from nbclient import NotebookClient\n"
        "src, dst, cwd = sys.argv[1:4]\n"
        "nb = jupytext.read(src)\n"
        "nb.metadata['kernelspec'] = {'name': 'python3', 'display_name': 'Python 3', 'language': 'python'}\n"
        "nb.metadata.pop('jupytext', None)\n"
        "NotebookClient(nb, timeout=1800, kernel_name='python3', resources={'metadata': {'path': cwd}}).execute()\n"
        "for cell in nb.cells:\n"
        "    cell.metadata.pop('execution', None)\n"
        "nbformat.write(nb, dst)\n"
    )
    code = 0
    for path in paths:
        src = Path(path).resolve()
        dst = src.with_suffix(".ipynb")
        with tempfile.TemporaryDirectory(prefix="stgmm_nb_") as scratch:
            rc = run([str(PYTHON), "-c", script, str(src), str(dst), str(src.parent)],
                     env={"STGMM_QUICK": "1", "STGMM_OUT_DIR": scratch})
        print(f"{dst.relative_to(ROOT)}: {'built' if rc == 0 else 'FAILED'}", flush=True)
        code |= rc
    return code


def cmd_student(extra: list[str]) -> int:
    return run([str(BIN / "stgmm"), "student", *extra])


def cmd_book(extra: list[str]) -> int:
    defaults = {"--results": ROOT / "results", "--out": ROOT / "results" / "book"}
    for flag, value in defaults.items():
        if flag not in extra:
            extra = [*extra, flag, str(value)]
    return run([str(BIN / "stgmm"), "book", *extra])


COMMANDS = {
    "reproduce": cmd_reproduce,
    "test": cmd_test,
    "lab": cmd_lab,
    "bench": cmd_bench,
    "notebook": cmd_notebook,
    "student": cmd_student,
    "book": cmd_book,
}


def main() -> int:
    if len(sys.argv) < 2 or sys.argv[1] not in COMMANDS:
        print(__doc__, file=sys.stderr)
        return 2
    ensure_env()
    return COMMANDS[sys.argv[1]](sys.argv[2:])


if __name__ == "__main__":
    sys.exit(main())
