"""The robot's DH chain as an animated GIF."""

import numpy as np
import pytest
from PIL import Image

from stgmm_lib.robot import LEARNING_GOALS, RV2F
from stgmm_lib.robot.animation import _chains, animate_reaches, gif_html


def _reach(end):
    return np.linspace(np.zeros(6), end, 50)


def test_gif_has_one_frame_per_step_and_the_chain_ends_at_the_flange(tmp_path):
    q_end = np.array([0.3, 0.4, 1.2, 0.0, 0.5, 0.0])
    paths = {"demonstrated": _reach(q_end), "adapted": _reach(q_end + 0.1)}
    gif = animate_reaches(paths, tmp_path / "reach.gif", goals_mm={"A1": LEARNING_GOALS["A1"]}, n_frames=8)
    with Image.open(gif) as image:
        assert image.n_frames == 8 and image.size[0] > 100
    assert not list(tmp_path.glob(".*")), "no temporary file is left"
    chain = _chains({"demonstrated": paths["demonstrated"]}, 8)["demonstrated"]
    assert chain.shape == (8, 7, 3)
    assert np.allclose(chain[-1, -1], RV2F().fk(q_end)[:3, 3]), "the last point is the flange at the last posture"
    assert gif_html(gif).startswith('<img src="data:image/gif;base64,R0lGOD')


def test_bad_input_is_refused(tmp_path):
    with pytest.raises(ValueError, match="shape \\(M, 6\\)"):
        animate_reaches({"x": np.zeros((5, 5))}, tmp_path / "a.gif")
    with pytest.raises(ValueError, match="non-finite"):
        animate_reaches({"x": np.full((5, 6), np.nan)}, tmp_path / "a.gif")
    with pytest.raises(ValueError, match="as a .gif"):
        animate_reaches({"x": np.zeros((5, 6))}, tmp_path / "a.mp4")
    assert not list(tmp_path.iterdir())
