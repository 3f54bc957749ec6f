"""Without numba (or with ``STGMM_JIT=0``) the same kernels run as plain Python: same results, a one-line notice."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from stgmm_lib.rl import jit

SCRIPT = """
import json, sys
{prelude}
import numpy as np
from stgmm_lib.rl import jit, mountain_car_curve
from stgmm_lib.rl.adaptation import AdaptationTask, run_dynamic_as
from stgmm_lib.rl.experiment import flange_position
from stgmm_lib.robot import LEARNING_GOALS, RV2F

robot = RV2F()
trajectory = np.linspace(robot.home, robot.ik(LEARNING_GOALS["A1"], orientation="down"), 20)
task = AdaptationTask(trajectory, LEARNING_GOALS["B1"], flange_position, robot.joint_limits)
result = run_dynamic_as(task, initial_joints=(0, 3, 5), moc=[5.16, 19.8, 44.81, 0.09, 30.09, 0.04], random_state=5)
steps = mountain_car_curve(1, 2, 0.5, 0.9, seed=2, max_steps=400)
print(json.dumps({{"jit": jit.JIT_ENABLED, "steps": steps.tolist(), "trials": result.trials,
                  "returns": result.returns.tolist(), "offset": result.offset_rad.tolist()}}))
"""


def run_script(prelude: str = "", **env: str) -> tuple[dict, str]:
    completed = subprocess.run([sys.executable, "-c", SCRIPT.format(prelude=prelude)], capture_output=True, text=True,
                               env={**os.environ, **env}, timeout=600, check=True)
    return json.loads(completed.stdout.strip().splitlines()[-1]), completed.stderr


@pytest.fixture(scope="module")
def compiled():
    if not jit.JIT_ENABLED:
        pytest.skip(f"the kernels are not compiled here ({jit.PLAIN_REASON})")
    return run_script()[0]


@pytest.mark.parametrize(("prelude", "env", "reason"), [
    ("", {"STGMM_JIT": "0"}, "STGMM_JIT=0 is set"),
    ("sys.modules['numba'] = None  # as if numba were not installed", {}, "numba is not installed"),
])
def test_plain_python_path_gives_the_compiled_results(compiled, prelude, env, reason):
    plain, stderr = run_script(prelude, **env)
    assert compiled["jit"] and not plain["jit"]
    assert plain["steps"] == compiled["steps"] and plain["trials"] == compiled["trials"]
    np.testing.assert_allclose(plain["returns"], compiled["returns"], rtol=1e-12)
    np.testing.assert_allclose(plain["offset"], compiled["offset"], rtol=0, atol=1e-15)
    notices = [line for line in stderr.splitlines() if "plain Python" in line]
    assert len(notices) == 1 and reason in notices[0]
