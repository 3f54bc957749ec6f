"""The compiled SARSA(λ) kernel (eqs. 2.11-2.14, 4.1-4.2) against plain reference code, and its random stream."""

import pickle
from pathlib import Path

import numpy as np
import pytest

import stgmm_lib
from stgmm_lib.rl import TileCoder, jit, kernel, lattice
from stgmm_lib.rl.experiment import flange_position
from stgmm_lib.rl.kernel import EPSILON_PER_STEP, EPSILON_PER_TRIAL, EpsilonRule
from stgmm_lib.robot import LEARNING_GOALS, RV2F

N_STATES, N_ACTIONS = 7, 3


def chain_features(state):
    """Two active features per state: its own and one shared with its neighbour (pairs 0-1, 2-3, ...)."""
    return np.array([state, N_STATES + state // 2], dtype=np.int64)


def chain_move(state, action):
    """Action 0 moves left, 1 right, 2 stays; the episode ends on stepping right from the last state."""
    if action == 1 and state == N_STATES - 1:
        return None
    return min(max(state + (1 if action == 1 else -1 if action == 0 else 0), 0), N_STATES - 1)


class PlainSarsa:
    """Eqs. 2.11-2.14 with dense arrays, written out plainly; ties broken with the kernel's documented rule."""

    def __init__(self, n_features, *, alpha, gamma, lam, replacing, rng):
        self.w = np.zeros((N_ACTIONS, n_features))
        self.e = np.zeros((N_ACTIONS, n_features))
        self.alpha, self.gamma, self.lam, self.replacing, self.rng = alpha, gamma, lam, replacing, rng

    def q(self, phi, a):
        return sum(self.w[a, i] for i in phi)

    def choose(self, phi, allowed):
        self.rng.random()  # u1: exploration draw (epsilon = 0, never explores)
        u2 = self.rng.random()
        values = [self.q(phi, a) for a in allowed]
        tied = [a for a, v in zip(allowed, values) if v == max(values)]
        return tied[int(u2 * len(tied))]

    def learn(self, phi, a, delta):
        self.e *= self.gamma * self.lam  # eq. 2.12 / 2.14: e_t = γλ e_{t-1} + ∇Q
        for i in phi:
            self.e[a, i] = 1.0 if self.replacing else self.e[a, i] + 1.0
        self.w += self.alpha * delta * self.e  # eq. 2.13


def run_chain(n_steps, *, trace, seed):
    """Drive the kernel and the plain reference side by side for ``n_steps`` SARSA steps (episodes of <= 12)."""
    n_features = N_STATES + N_STATES // 2 + 1
    settings = dict(alpha=0.1, gamma=0.9, lam=0.8)
    learner = kernel.new_learner(N_ACTIONS, n_features, 2, trace=trace, trace_threshold=0.0, **settings)
    plain = PlainSarsa(n_features, replacing=trace == "replacing", rng=np.random.default_rng(seed), **settings)
    uniforms = kernel.RandomStream(np.random.default_rng(seed)).reserve(4 * n_steps + 100)
    allowed = np.arange(N_ACTIONS, dtype=np.int64)
    taken = 0
    while taken < n_steps:
        state = 0
        action = kernel.start(learner, chain_features(state), allowed, 0.0, uniforms)
        plain.e[:] = 0.0
        plain_action = plain.choose(chain_features(state), allowed)
        assert action == plain_action
        for _ in range(12):
            taken += 1
            nxt = chain_move(state, action)
            phi = chain_features(state)
            if nxt is None:
                kernel.end(learner, -1.0)
                plain.learn(phi, plain_action, -1.0 - plain.q(phi, plain_action))
                break
            action, _ = kernel.step(learner, -1.0, chain_features(nxt), allowed, 0.0, uniforms)
            next_action = plain.choose(chain_features(nxt), allowed)
            delta = -1.0 + plain.gamma * plain.q(chain_features(nxt), next_action) - plain.q(phi, plain_action)
            plain.learn(phi, plain_action, delta)
            assert action == next_action
            state, plain_action = nxt, next_action
            if taken >= n_steps:
                break
    return learner, plain


@pytest.mark.parametrize("trace", ["replacing", "accumulating"])
def test_kernel_matches_plain_reference_on_a_chain(trace):
    learner, plain = run_chain(400, trace=trace, seed=4)
    np.testing.assert_allclose(learner.weights, plain.w, rtol=0, atol=1e-12)
    np.testing.assert_allclose(learner.traces, plain.e, rtol=0, atol=1e-12)
    assert np.abs(plain.w).max() > 1.0 and np.count_nonzero(plain.e) > 4  # something was learned and is traced
    stored = learner.trace_index[: learner.n_traces[0]]
    assert len(set(stored.tolist())) == stored.size  # every pair once
    assert {divmod(int(j), learner.weights.shape[1]) for j in stored} == {tuple(p) for p in np.argwhere(plain.e != 0)}


def test_threshold_forgets_small_traces_only():
    pruned = kernel.new_learner(N_ACTIONS, 11, 2, alpha=0.1, gamma=0.9, lam=0.8, trace_threshold=0.05)
    # e = (γλ)^k after k steps: 0.72^9 = 0.052 is kept, 0.72^10 = 0.037 is forgotten
    features, allowed = chain_features(0), np.array([2], dtype=np.int64)
    uniforms = kernel.RandomStream(0).reserve(100)
    kernel.start(pruned, features, allowed, 0.0, uniforms)
    kernel.step(pruned, -1.0, chain_features(3), allowed, 0.0, uniforms)
    for _ in range(9):
        kernel.step(pruned, -1.0, chain_features(3), allowed, 0.0, uniforms)
    assert pruned.traces[2, features[0]] == pytest.approx(0.72**9)
    kernel.step(pruned, -1.0, chain_features(3), allowed, 0.0, uniforms)
    assert pruned.traces[2, features[0]] == 0.0 and pruned.n_traces[0] == 2


def test_choice_takes_two_numbers_and_follows_the_documented_rule():
    learner = kernel.new_learner(4, 3, 1, alpha=0.1, gamma=1.0, lam=0.0)
    learner.weights[:, 0] = [0.0, 5.0, 5.0, -1.0]
    features, allowed = np.array([0]), np.array([0, 2, 3], dtype=np.int64)
    uniforms = kernel.Uniforms(np.array([0.5, 0.9, 0.05, 0.7, 0.5, 0.1]), np.zeros(1, dtype=np.int64))
    assert kernel.choose_action(learner, features, allowed, 0.1, uniforms) == (2, 5.0)  # greedy
    assert kernel.choose_action(learner, features, allowed, 0.1, uniforms) == (3, -1.0)  # explores: allowed[3 * .7]
    assert uniforms.position[0] == 4
    learner.weights[3, 0] = 5.0  # a tie between 2 and 3; u2 = 0.1 picks the first
    assert kernel.choose_action(learner, features, allowed, 0.1, uniforms)[0] == 2
    with pytest.raises(IndexError, match="exhausted"):
        kernel.draw(uniforms)


def test_random_stream_reads_the_generator_in_order():
    expected = np.random.default_rng(7).random(700)
    stream = kernel.RandomStream(7, block=16)
    got = []
    for n in (3, 50, 1, 200, 5):
        uniforms = stream.reserve(n)
        for _ in range(n):
            got.append(kernel.draw(uniforms))
        got.append(stream.uniform())
    np.testing.assert_array_equal(got, expected[: len(got)])


def test_initial_value_starts_every_action_value_there():
    learner = kernel.new_learner(12, 500, 8, alpha=0.1, gamma=0.9, lam=0.9, initial_value=-400.0)
    features = np.arange(0, 400, 50)
    assert kernel.action_value(learner, 7, features) == pytest.approx(-400.0)


def test_active_tiles_match_the_tile_coder():
    rng = np.random.default_rng(0)
    for low, high, tiles, tilings in (([-1.2, -0.07], [0.5, 0.07], 8, 8), ([0, 0, 0], [600, 600, 600], 20, 8)):
        coder = TileCoder(low=low, high=high, n_tiles=tiles, n_tilings=tilings)
        span = np.subtract(high, low)
        states = rng.uniform(np.subtract(low, 0.1 * span), np.add(high, 0.1 * span), size=(400, len(low)))
        out = np.empty(tilings, dtype=np.int64)
        grid = coder.grid()
        for state, expected in zip(states, coder.encode(states), strict=True):
            kernel.active_tiles(grid, state, out)
            np.testing.assert_array_equal(out, expected)
    with pytest.raises(ValueError, match="dense"):
        TileCoder(low=[0.0], high=[1.0], n_tiles=4, n_tilings=4, hash_size=64).grid()


def test_compiled_kinematics_match_the_robot_model():
    robot = RV2F()
    q = np.random.default_rng(1).uniform(robot.joint_limits[:, 0], robot.joint_limits[:, 1], size=(200, 6))
    np.testing.assert_allclose(flange_position(q), robot.fk(q)[:, :3, 3], rtol=0, atol=1e-9)
    np.testing.assert_allclose(flange_position(q[0]), robot.fk(q[0])[:3, 3], rtol=0, atol=1e-9)
    with pytest.raises(ValueError, match="shape"):
        flange_position(np.zeros(5))


def small_lattice_case(goal="A2"):
    from stgmm_lib.rl.adaptation import AdaptationTask

    robot = RV2F()
    trajectory = np.linspace(robot.home, robot.ik(LEARNING_GOALS["A1"], orientation="down"), 20)
    task = AdaptationTask(trajectory, LEARNING_GOALS[goal], flange_position, robot.joint_limits, max_steps=30)
    coder = task.coder()
    learner = kernel.new_learner(12, coder.n_features, coder.n_tilings, alpha=0.5 / 8, gamma=0.9, lam=0.9)
    return task, coder.grid(), task.lattice(), learner


@pytest.mark.parametrize("kind", [EPSILON_PER_STEP, EPSILON_PER_TRIAL])
def test_learning_trial_is_the_kernel_loop_with_its_epsilon_rule(kind):
    """The compiled trial equals the same loop written in Python around the kernel calls, ε rule included."""
    task, grid, lat, compiled = small_lattice_case()
    plain = compiled._replace(**{name: getattr(compiled, name).copy() for name in compiled._fields
                                 if isinstance(getattr(compiled, name), np.ndarray)})
    allowed = np.array([0, 1, 2, 3, 6, 7, 10, 11], dtype=np.int64)
    rule = EpsilonRule(kind, 0.3, 0.25, 1000.0, 1e-9)
    stream_a, stream_b = kernel.RandomStream(3), kernel.RandomStream(3)
    eps_a = eps_b = 0.4
    for _ in range(5):
        outcome = lattice.learning_trial(compiled, grid, lat, allowed, eps_a, rule, stream_a.reserve(62))
        eps_a = outcome.epsilon
        uniforms = stream_b.reserve(62)
        k, start_phi, phi = np.zeros(6, dtype=np.int64), np.empty(8, dtype=np.int64), np.empty(8, dtype=np.int64)
        lattice.observe(lat, grid, k, start_phi)
        action = first = kernel.start(plain, start_phi, allowed, eps_b, uniforms)
        first_value, total, steps = plain.value[0], 0.0, 0
        for steps in range(1, lat.max_steps + 1):
            lattice.move(lat, k, action)
            distance = lattice.observe(lat, grid, k, phi)
            total -= distance
            if distance <= lat.tolerance_mm:
                change = kernel.end(plain, -distance)
            else:
                action, change = kernel.step(plain, -distance, phi, allowed, eps_b, uniforms)
            if kind == EPSILON_PER_STEP:
                eps_b = min(max(0.7 * eps_b + 0.3 * kernel.epsilon_information(rule, change), 1e-9), 1 - 1e-9)
            if distance <= lat.tolerance_mm:
                break
        if kind == EPSILON_PER_TRIAL:
            change = kernel.action_value(plain, first, start_phi) - first_value
            eps_b = min(max(0.7 * eps_b + 0.3 * kernel.epsilon_information(rule, change), 1e-9), 1 - 1e-9)
        assert (outcome.steps, outcome.accumulated_reward) == (steps, pytest.approx(total, abs=1e-9))
        assert eps_a == pytest.approx(eps_b, abs=1e-15)
    np.testing.assert_array_equal(compiled.weights, plain.weights)
    assert eps_a != 0.4


def test_learner_and_stream_survive_pickling():
    task, grid, lat, learner = small_lattice_case("B1")
    allowed = np.array([0, 1, 6, 7], dtype=np.int64)
    stream = kernel.RandomStream(11)
    lattice.learning_trial(learner, grid, lat, allowed, 0.1, kernel.fixed_epsilon(), stream.reserve(62))
    copy_learner, copy_stream = pickle.loads(pickle.dumps((learner, stream)))
    trial = pickle.loads(pickle.dumps(lattice.learning_trial))
    a = lattice.learning_trial(learner, grid, lat, allowed, 0.1, kernel.fixed_epsilon(), stream.reserve(62))
    b = trial(copy_learner, grid, lat, allowed, 0.1, kernel.fixed_epsilon(), copy_stream.reserve(62))
    assert a == b
    np.testing.assert_array_equal(learner.weights, copy_learner.weights)


def test_compiled_code_is_cached_outside_the_source_tree():
    package = Path(stgmm_lib.__file__).resolve().parent
    if jit.JIT_ENABLED:
        assert jit.kernel_cache_dir() is not None and package not in jit.kernel_cache_dir().resolve().parents
        assert any(jit.kernel_cache_dir().glob("*/*.nbi"))
    assert not list(package.rglob("*.nbi")) and not list(package.rglob("*.nbc"))
