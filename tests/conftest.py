"""Fixtures shared by the test modules, and the skip of tests that need PyBullet when it is missing.

PyBullet is the ``robot`` extra (wheels for Python 3.11 only). A test that reaches it without it, in its body or a
fixture, raises :class:`stgmm_lib.robot.PyBulletMissing`; it is reported as skipped, with the reason, rather than
failed. Everything else of the suite runs without PyBullet.
"""

from __future__ import annotations

import numpy as np
import pytest

from stgmm_lib.robot import LEARNING_GOALS, RV2F, PyBulletMissing


def _skip_without_pybullet(missing: PyBulletMissing):
    pytest.skip(f"needs PyBullet (the robot extra): {missing}")


@pytest.hookimpl(wrapper=True)
def pytest_runtest_setup(item):
    try:
        return (yield)
    except PyBulletMissing as missing:
        _skip_without_pybullet(missing)


@pytest.hookimpl(wrapper=True)
def pytest_runtest_call(item):
    try:
        return (yield)
    except PyBulletMissing as missing:
        _skip_without_pybullet(missing)


@pytest.fixture(scope="module")
def trajectory():
    """A reach from the home posture to A1 with the tool down (stands in for the GMR trajectory)."""
    robot = RV2F()
    end = robot.ik(LEARNING_GOALS["A1"], orientation="down")
    return np.linspace(robot.home, end, 60)
