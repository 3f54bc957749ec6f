"""Fixtures shared by the test modules."""

from __future__ import annotations

import numpy as np
import pytest

from stgmm_lib.robot import LEARNING_GOALS, RV2F


@pytest.fixture(scope="module")
def trajectory():
    """A reach from the home posture to A1 with the tool down (stands in for the GMR trajectory)."""
    robot = RV2F()
    end = robot.ik(LEARNING_GOALS["A1"], orientation="down")
    return np.linspace(robot.home, end, 60)
