#!/usr/bin/env python3
"""Set up and run stgmm-kit with nothing but python3 (standard library only).

    python3 dev.py reproduce [--quick] [stgmm reproduce options]   run every notebook, write results/
    python3 dev.py test [pytest options]                            run the unit tests and the notebook checks
    python3 dev.py lab [DIR] [Jupyter options]                      open JupyterLab on DIR (default notebooks/, the
                                                                    solutions); students open their handout folder
    python3 dev.py bench                                            run the benchmarks in benchmarks/
    python3 dev.py notebook notebooks/NN_name.py ...                build NN_name.ipynb from its script, with
                                                                    quick-mode outputs stored for nbval
    python3 dev.py student --out DIR [--only NN ...]                write the student notebooks (no solutions)
    python3 dev.py check NN [DIR]                                   run notebook NN of the handout DIR (default
                                                                    handout/) in quick mode and print its score
    python3 dev.py book [--out DIR] [--only NN ...] [--stored]      build the HTML book in results/book/ from the
                        [--student]                                 executed notebooks of results/ (the outputs
                                                                    stored in the notebooks where there are none);
                                                                    --student: the handout's book, no solutions
    python3 dev.py lock [uv pip compile options]                    refresh requirements/lock.txt to the newest
                                                                    versions the bounds in pyproject.toml allow
    python3 dev.py --newest COMMAND ...                             run COMMAND in .venv-newest/, the newest
                                                                    versions instead of the locked ones

Each command first creates ``.venv/`` beside this file and installs the kit into it with the tested versions:
``pip install -c requirements/lock.txt -e .[test,lab]``. The installation is redone only when ``pyproject.toml`` or
the lock file changes. With ``--newest`` the environment is ``.venv-newest/``, upgraded to the newest releases the
bounds allow at every call (``pip install --upgrade --upgrade-strategy eager -e .[test,lab]``), so that
``python3 dev.py --newest test`` tests the stack a new user would get.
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
LOCK = ROOT / "requirements" / "lock.txt"
EXTRAS = "test,lab"
LOCK_COMMAND = ["pip", "compile", "pyproject.toml", "--extra", "test", "--extra", "lab", "--universal",
                "--python-version", "3.11", "--output-file", "requirements/lock.txt"]
"""``uv pip compile`` arguments of the lock: every supported Python (3.11 and newer) in one file, with markers."""


class Env:
    """The virtual environment the commands run in: ``.venv`` (locked versions) or ``.venv-newest``."""

    def __init__(self, name: str) -> None:
        self.path = ROOT / name
        self.bin = self.path / ("Scripts" if os.name == "nt" else "bin")
        self.python = self.bin / ("python.exe" if os.name == "nt" else "python")
        self.stamp = self.path / ".stgmm-installed"


ENV = Env(".venv")


def ensure_env(*, newest: bool = False) -> None:
    """Create the environment and install the kit: with the lock file, again when ``pyproject.toml`` or the lock
    changed; with ``newest``, upgraded to the newest allowed versions at every call."""
    inputs = [ROOT / "pyproject.toml"] + ([] if newest else [LOCK])
    wanted = hashlib.sha256(b"".join(p.read_bytes() for p in inputs)).hexdigest()
    if not newest and ENV.stamp.exists() and ENV.stamp.read_text().strip() == wanted and ENV.python.exists():
        return
    if not ENV.python.exists():
        print(f"creating virtual environment {ENV.path}", flush=True)
        venv.EnvBuilder(with_pip=True).create(ENV.path)
    pip = [str(ENV.python), "-m", "pip", "install", "--quiet"]
    subprocess.run([*pip, "--upgrade", "pip"], check=True)
    if newest:
        print("installing stgmm-kit with the newest versions its bounds allow", flush=True)
        subprocess.run([*pip, "--upgrade", "--upgrade-strategy", "eager", "-e", f"{ROOT}[{EXTRAS}]"], check=True)
    else:
        print("installing stgmm-kit and the tested versions of its dependencies (first run takes a few minutes)",
              flush=True)
        subprocess.run([*pip, "-c", str(LOCK), "-e", f"{ROOT}[{EXTRAS}]"], check=True)
    ENV.stamp.write_text(wanted + "\n")


def run(args: list[str], **kwargs) -> int:
    """Run a command inside the environment and return its exit code."""
    env = dict(os.environ, PATH=f"{ENV.bin}{os.pathsep}{os.environ.get('PATH', '')}")
    env.update(kwargs.pop("env", {}))
    return subprocess.run(args, cwd=kwargs.pop("cwd", ROOT), env=env, **kwargs).returncode


def cmd_reproduce(extra: list[str]) -> int:
    if "--out" not in extra:
        extra = ["--out", str(ROOT / "results"), *extra]
    return run([str(ENV.bin / "stgmm"), "reproduce", *extra])


def cmd_test(extra: list[str]) -> int:
    # conftest.py at the top level puts the notebook checks in quick mode and into a scratch folder;
    # given test paths (tests/test_x.py, notebooks/NN_name.ipynb) run only those
    paths = [] if any(Path(arg.split("::")[0]).exists() for arg in extra) else ["tests", "notebooks"]
    # two or more workers (pytest-xdist): each test file on one worker, the notebooks in order on one (conftest.py)
    return run([str(ENV.python), "-m", "pytest", *paths, "--nbval-lax", "-p", "no:cacheprovider",
                "-n", "auto", "--dist", "loadgroup", *extra])


ROOT_HINT = ("JupyterLab refuses to run as root. Run it as an ordinary user, or, in a container where root is the "
             "only user, pass --allow-root: python3 dev.py lab {folder} --allow-root")


def lab_command(extra: list[str]) -> list[str]:
    """``jupyter lab DIR [options]``: DIR is the first argument unless that is an option (default ``notebooks/``);
    the options go to Jupyter as they are (``--port 8899``, ``--no-browser``, ``--ServerApp.token=...``).

    Raises
    ------
    SystemExit
        If DIR is not a folder, or this process runs as root without ``--allow-root`` (with the way round it).
    """
    folders = extra[:1] if extra and not extra[0].startswith("-") else []
    folder = Path(folders[0]).expanduser().resolve() if folders else ROOT / "notebooks"
    options = extra[len(folders):]
    if not folder.is_dir():
        raise SystemExit(f"dev.py lab: {folder} is not a folder (write a handout with "
                         "'python3 dev.py student --out handout', then 'python3 dev.py lab handout')")
    if hasattr(os, "geteuid") and os.geteuid() == 0 and "--allow-root" not in options:
        raise SystemExit("dev.py lab: " + ROOT_HINT.format(folder=folders[0] if folders else "notebooks"))
    return [str(ENV.bin / "jupyter"), "lab", str(folder), *options]


def cmd_lab(extra: list[str]) -> int:
    return run(lab_command(extra))


def cmd_check(extra: list[str]) -> int:
    """``stgmm check NN DIR [options]``: DIR (default ``handout/`` beside this file) as an absolute path."""
    args, positional, rest = list(extra), [], iter(range(len(extra)))
    for i in rest:
        if args[i] == "--out" and i + 1 < len(args):
            args[i + 1] = str(Path(args[i + 1]).expanduser().resolve())
            next(rest, None)  # the option's value
        elif not args[i].startswith("-"):
            positional.append(i)
    if len(positional) == 1:
        args.insert(positional[0] + 1, str(ROOT / "handout"))
    elif len(positional) >= 2:
        args[positional[1]] = str(Path(args[positional[1]]).expanduser().resolve())
    return run([str(ENV.bin / "stgmm"), "check", *args])


def cmd_bench(extra: list[str]) -> int:
    code = 0
    for script in sorted((ROOT / "benchmarks").glob("bench_*.py")):
        print(f"== {script.name}", flush=True)
        code |= run([str(ENV.python), str(script), *extra])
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
        "nb.metadata['jupytext'] = {'formats': 'ipynb,py:percent'}  # paired: JupyterLab opens one notebook\n"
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
            rc = run([str(ENV.python), "-c", script, str(src), str(dst), str(src.parent)],
                     env={"STGMM_QUICK": "1", "STGMM_OUT_DIR": scratch, "STGMM_PLAIN_PROGRESS": "1"})
        print(f"{dst.relative_to(ROOT)}: {'built' if rc == 0 else 'FAILED'}", flush=True)
        code |= rc
    return code


def cmd_student(extra: list[str]) -> int:
    return run([str(ENV.bin / "stgmm"), "student", *extra])


def cmd_book(extra: list[str]) -> int:
    defaults = {"--results": ROOT / "results", "--out": ROOT / "results" / "book"}
    for flag, value in defaults.items():
        if flag not in extra:
            extra = [*extra, flag, str(value)]
    return run([str(ENV.bin / "stgmm"), "book", *extra])


def cmd_lock(extra: list[str]) -> int:
    """Refresh requirements/lock.txt: the newest versions the bounds allow, for every supported Python (uv)."""
    subprocess.run([str(ENV.python), "-m", "pip", "install", "--quiet", "uv"], check=True)
    return run([str(ENV.python), "-m", "uv", *LOCK_COMMAND, "--upgrade", *extra])


COMMANDS = {
    "reproduce": cmd_reproduce,
    "test": cmd_test,
    "lab": cmd_lab,
    "bench": cmd_bench,
    "notebook": cmd_notebook,
    "student": cmd_student,
    "check": cmd_check,
    "book": cmd_book,
    "lock": cmd_lock,
}


def main(argv: list[str]) -> int:
    global ENV
    if argv[:1] in (["-h"], ["--help"]):
        print(__doc__)
        return 0
    newest = argv[:1] == ["--newest"]
    if newest:
        argv = argv[1:]
        ENV = Env(".venv-newest")
    if not argv or argv[0] not in COMMANDS:
        print(__doc__, file=sys.stderr)
        return 2
    ensure_env(newest=newest)
    return COMMANDS[argv[0]](argv[1:])


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
