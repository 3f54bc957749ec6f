"""Gradient-descent SARSA(λ), tile coding and Mountain Car (thesis eqs. 2.11-2.14; Sutton and Barto 2018)."""

import math

import numpy as np
import pytest

from stgmm_lib.rl import SarsaLambda, TileCoder, mountain_car_curve
from stgmm_lib.rl.mountain_car import MountainCar


class Chain:
    """Deterministic chain 0..n-1; action 1 moves right (terminal after n-1), action 0 left; reward -1 per step."""

    def __init__(self, n, rng):
        self.n, self.rng, self.s = n, rng, 0

    def reset(self):
        self.s = int(self.rng.integers(self.n))
        return self.s

    def step(self, action):
        if action == 1:
            if self.s == self.n - 1:
                return None, -1.0, True
            self.s += 1
        else:
            self.s = max(self.s - 1, 0)
        return self.s, -1.0, False


@pytest.mark.parametrize("trace", ["replacing", "accumulating"])
@pytest.mark.parametrize("lam", [0.0, 0.9])
def test_sarsa_lambda_reaches_optimal_values_on_chain(trace, lam):
    n, gamma = 6, 0.9
    env = Chain(n, np.random.default_rng(1))
    agent = SarsaLambda(lambda s: np.array([s]), n, 2, alpha=0.5, gamma=gamma, lam=lam, epsilon=0.0, trace=trace,
                        random_state=0)
    for _ in range(400):
        action = agent.start(env.reset())
        for _ in range(1000):
            state, reward, done = env.step(action)
            if done:
                agent.end(reward)
                break
            action = agent.step(reward, state)
    steps_to_goal = n - np.arange(n)
    optimal = -(1 - gamma**steps_to_goal) / (1 - gamma)
    np.testing.assert_allclose(agent.weights[1], optimal, atol=1e-6)
    assert all(agent.greedy_action(s) == 1 for s in range(n))


@pytest.mark.parametrize("trace", ["replacing", "accumulating"])
def test_traces_decay_as_eq_2_12(trace):
    gamma, lam, alpha = 0.9, 0.8, 0.1
    gl = gamma * lam
    agent = SarsaLambda(lambda s: np.array([s]), 3, 1, alpha=alpha, gamma=gamma, lam=lam, trace=trace)
    agent.start(0)
    assert not agent.traces().any()
    agent.step(-1.0, 1)  # learns for (S0 = 0, A0)
    np.testing.assert_allclose(agent.traces()[0], [1.0, 0.0, 0.0])
    np.testing.assert_allclose(agent.weights[0], [-alpha, 0.0, 0.0])  # eq. 2.13 with delta = R + gamma*0 - 0
    agent.step(-1.0, 0)  # (S1 = 1)
    np.testing.assert_allclose(agent.traces()[0], [gl, 1.0, 0.0])
    agent.step(-1.0, 2)  # (S2 = 0) revisited
    revisit = gl**2 + 1.0 if trace == "accumulating" else 1.0
    np.testing.assert_allclose(agent.traces()[0], [revisit, gl, 0.0])
    agent.start(0)
    assert not agent.traces().any()


def test_sarsa_validates_arguments():
    with pytest.raises(ValueError, match="trace"):
        SarsaLambda(lambda s: np.array([0]), 1, 1, alpha=0.1, gamma=0.9, lam=0.9, trace="dutch")
    with pytest.raises(ValueError, match="alpha"):
        SarsaLambda(lambda s: np.array([0]), 1, 1, alpha=0.0, gamma=0.9, lam=0.9)
    agent = SarsaLambda(lambda s: np.array([0]), 1, 2, alpha=0.1, gamma=0.9, lam=0.9)
    with pytest.raises(ValueError, match="allowed"):
        agent.start(0, allowed=[5])
    with pytest.raises(ValueError, match="before start"):
        agent.step(0.0, 0)


def test_allowed_actions_restrict_choice():
    agent = SarsaLambda(lambda s: np.array([0]), 1, 4, alpha=0.1, gamma=0.9, lam=0.0, epsilon=1.0, random_state=0)
    chosen = {agent.start(0, allowed=[1, 3]) for _ in range(50)}
    assert chosen == {1, 3}


def _tiles3(n_tilings, floats):
    """Sutton's tiles3 coordinates (before hashing) for one state."""
    q = [math.floor(f * n_tilings) for f in floats]
    out = []
    for tiling in range(n_tilings):
        coords, b = [tiling], tiling
        for value in q:
            coords.append((value + b) // n_tilings)
            b += tiling * 2
        out.append(tuple(coords))
    return out


@pytest.mark.parametrize("hash_size", [None, 4096])
def test_tile_coder_partitions_like_sutton_tiles3(hash_size):
    low, high, tiles, tilings = np.array([-1.2, -0.07]), np.array([0.5, 0.07]), 8, 8
    coder = TileCoder(low=low, high=high, n_tiles=tiles, n_tilings=tilings, hash_size=hash_size)
    rng = np.random.default_rng(0)
    states = rng.uniform(low, high, size=(300, 2))
    ours = coder.encode(states)
    assert ours.shape == (300, tilings) and ours.min() >= 0 and ours.max() < coder.n_features
    theirs = [_tiles3(tilings, (tiles * (s - low) / (high - low)).tolist()) for s in states]
    for t in range(tilings):
        same_ours = ours[:, t][:, None] == ours[:, t][None, :]
        keys = [row[t] for row in theirs]
        same_theirs = np.array([[a == b for b in keys] for a in keys])
        if hash_size is None:
            np.testing.assert_array_equal(same_ours, same_theirs)
        else:  # hashing may merge tiles, never split them
            assert np.all(same_ours[same_theirs])
    if hash_size is None:
        assert coder.n_features == tilings * (tiles + 1) ** 2
        assert len(set(ours[0])) == tilings  # one distinct feature per tiling


def test_tile_coder_validates():
    with pytest.raises(ValueError, match="high"):
        TileCoder(low=[0.0], high=[0.0], n_tiles=4, n_tilings=4)
    coder = TileCoder(low=[0.0, 0.0], high=[1.0, 1.0], n_tiles=4, n_tilings=4)
    with pytest.raises(ValueError, match="shape"):
        coder.encode(np.zeros((3, 3)))


def test_mountain_car_dynamics_match_sutton_barto():
    env = MountainCar(0)
    env.position, env.velocity = -0.5, 0.0
    (position, velocity), reward, done = env.step(2)
    expected_v = 0.001 - 0.0025 * math.cos(3 * -0.5)
    assert velocity == pytest.approx(expected_v) and position == pytest.approx(-0.5 + expected_v)
    assert reward == -1.0 and not done
    env.position, env.velocity = -1.19, -0.05
    (position, velocity), _, _ = env.step(0)
    assert position == -1.2 and velocity == 0.0


def test_mountain_car_learns_quickly_and_reproducibly():
    steps = mountain_car_curve(2, 12, alpha=0.5, lam=0.9, seed=3)
    assert steps.shape == (2, 12)
    assert steps[:, 0].mean() > steps[:, -4:].mean()
    assert steps[:, -4:].mean() < 400
    np.testing.assert_array_equal(steps, mountain_car_curve(2, 12, alpha=0.5, lam=0.9, seed=3))


def test_mountain_car_curve_validates_and_caps_episodes():
    with pytest.raises(ValueError, match="max_steps"):
        mountain_car_curve(1, 1, 0.5, 0.9, max_steps=0)
    capped = mountain_car_curve(1, 2, 0.5, 0.9, seed=3, max_steps=5)
    assert capped.shape == (1, 2) and capped.tolist() == [[5, 5]]  # no episode reaches the goal in 5 steps


def test_learner_inputs_that_would_corrupt_learning_are_refused():
    coder = TileCoder(low=[0.0, 0.0], high=[1.0, 1.0], n_tiles=4, n_tilings=4)
    with pytest.raises(ValueError, match=r"state \[nan, 0.5\] is not finite"):
        coder(np.array([np.nan, 0.5]))
    with pytest.raises(ValueError, match=rf"n_features = 10 is smaller than the {coder.n_features} features"):
        SarsaLambda(coder, 10, 2, alpha=0.1, gamma=1.0, lam=0.9)
    for epsilon in (-0.1, 1.5, float("nan")):
        with pytest.raises(ValueError, match=r"epsilon must be a probability in \[0, 1\]"):
            SarsaLambda(coder, coder.n_features, 2, alpha=0.1, gamma=1.0, lam=0.9, epsilon=epsilon)
    agent = SarsaLambda(coder, coder.n_features, 2, alpha=0.1, gamma=1.0, lam=0.9)
    agent.start(np.array([0.2, 0.2]))
    with pytest.raises(ValueError, match="reward must be a finite number, got nan"):
        agent.step(float("nan"), np.array([0.3, 0.3]))
    with pytest.raises(ValueError, match="reward must be a finite number, got inf"):
        agent.end(float("inf"))
    agent.epsilon = 2.0  # changed between steps
    with pytest.raises(ValueError, match="epsilon must be a probability"):
        agent.step(-1.0, np.array([0.3, 0.3]))
    assert not np.isnan(agent.weights).any()
