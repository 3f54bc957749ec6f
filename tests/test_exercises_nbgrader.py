"""nbgrader itself, from its own environment, with the kit's kernel: it passes a solution notebook and fails the
blank handout (environment_docs/exercises.md, "With nbgrader itself").

nbgrader is not a dependency of the kit. The test runs the ``nbgrader`` named by ``STGMM_NBGRADER`` or found on
PATH, and is skipped when there is none.
"""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from stgmm_lib.exercises import write_student_version

ROOT = Path(__file__).resolve().parent.parent
NOTEBOOK = ROOT / "notebooks" / "01_gmm_gmr_kld.ipynb"
NBGRADER = os.environ.get("STGMM_NBGRADER") or shutil.which("nbgrader")

pytestmark = pytest.mark.skipif(
    not NBGRADER, reason="nbgrader is not installed (pip install nbgrader in any environment, then set "
                         "STGMM_NBGRADER=/path/to/bin/nbgrader or put it on PATH)")


@pytest.fixture(scope="module")
def validate(tmp_path_factory):
    """``nbgrader validate`` with the kit's Python registered as the kernel ``stgmm``, in quick mode."""
    jupyter = tmp_path_factory.mktemp("jupyter")
    kernel = jupyter / "kernels" / "stgmm"
    kernel.mkdir(parents=True)
    (kernel / "kernel.json").write_text(json.dumps({
        "argv": [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"],
        "display_name": "stgmm-kit", "language": "python"}))
    env = dict(os.environ, JUPYTER_PATH=str(jupyter), STGMM_QUICK="1", PYTHONPATH=str(ROOT),
               STGMM_OUT_DIR=str(tmp_path_factory.mktemp("out")), STGMM_PLAIN_PROGRESS="1")

    def run(path: Path) -> str:
        done = subprocess.run([NBGRADER, "validate", str(path), "--ExecutePreprocessor.kernel_name=stgmm",
                               "--ExecutePreprocessor.timeout=1800"],
                              capture_output=True, text=True, env=env, cwd=path.parent, timeout=3600)
        return done.stdout + done.stderr

    return run


def test_nbgrader_passes_the_solution(validate, tmp_path):
    copy = tmp_path / NOTEBOOK.name
    shutil.copy(NOTEBOOK, copy)
    out = validate(copy)
    assert "Success! Your notebook passes all the tests." in out, out[-3000:]


def test_nbgrader_fails_the_blank_handout(validate, tmp_path):
    (handout,) = write_student_version([NOTEBOOK], tmp_path / "handout")
    out = validate(handout)
    assert "VALIDATION FAILED ON 2 CELL(S)" in out, out[-3000:]
    assert "is not solved yet" in out
