"""Top-level pytest configuration.

The notebook checks (``pytest notebooks --nbval-lax``) run the committed notebooks in quick mode and write their
outputs into a scratch folder, never into the source tree: the kernels inherit ``STGMM_QUICK`` and
``STGMM_OUT_DIR`` from this process (see ``stgmm_lib.notebook.setup_notebook``), and ``STGMM_PLAIN_PROGRESS``,
which draws the progress bars as text (``stgmm_lib.notebook.progress_bar``). Without PyBullet (the ``robot``
extra) the robot notebooks 06 and 07 are skipped with the reason.

Under pytest-xdist (``dev.py test`` runs ``-n auto --dist loadgroup``) every test file stays on one worker, so its
module-scoped fixtures are built once, and the notebooks of one chapter run one after the other on one worker, in
their order, since notebooks 03-05 read what notebook 02 wrote into the shared output folder (and 07-08 what 06
wrote); notebooks 01 and 09 stand alone. Tests marked ``slow`` run only
with ``--run-slow``.
"""

import importlib.util
import os
import tempfile

import pytest

os.environ.setdefault("MPLBACKEND", "Agg")
os.environ["STGMM_QUICK"] = "1"
os.environ["STGMM_PLAIN_PROGRESS"] = "1"
os.environ.setdefault("STGMM_OUT_DIR", tempfile.mkdtemp(prefix="stgmm_nbval_"))

ROBOT_NOTEBOOKS = ("06_robot_skill_model.ipynb", "07_rl_adaptation.ipynb")
"""Notebooks that execute the robot in PyBullet."""


NOTEBOOK_CHAINS = {"02": "chapter 3", "03": "chapter 3", "04": "chapter 3", "05": "chapter 3",
                   "06": "chapter 4", "07": "chapter 4", "08": "chapter 4"}
"""Notebooks that read what an earlier one wrote into the shared output folder run on one worker, in order."""


def _worker_group(name: str) -> str:
    if name.endswith(".ipynb"):
        return f"notebooks of {NOTEBOOK_CHAINS.get(name[:2], name)}"
    return name


def pytest_addoption(parser):
    parser.addoption("--run-slow", action="store_true",
                     help="also run the tests marked slow (every blank handout executed top to bottom)")


def pytest_collection_modifyitems(config, items):
    if not config.getoption("--run-slow"):
        later = pytest.mark.skip(reason="slow: run with python3 dev.py test --run-slow")
        for item in items:
            if "slow" in item.keywords:
                item.add_marker(later)
    if config.pluginmanager.hasplugin("xdist"):
        for item in items:
            item.add_marker(pytest.mark.xdist_group(_worker_group(item.path.name)))
    if importlib.util.find_spec("pybullet") is not None:
        return
    skip = pytest.mark.skip(reason="the notebook executes the robot in PyBullet: pip install 'stgmm-kit[robot]'")
    for item in items:
        if item.path.name in ROBOT_NOTEBOOKS:
            item.add_marker(skip)
