"""Snapshots, pickling and copies: every env class pickles and deep-copies
before and after reset, and the copy continues exactly as the original."""

import copy
import pickle

import gymnasium
import numpy as np
import pytest
import robocover
from robocover.gym_env import CoverageGymEnv

COPIES = {
    "pickle": lambda x: pickle.loads(pickle.dumps(x)),
    "deepcopy": copy.deepcopy,
}


def _parallel_steps(env, rng, steps):
    out = []
    for _ in range(steps):
        if not env.agents:
            env.reset()
        acts = {a: int(rng.integers(0, 3)) for a in env.agents}
        obs, rew, term, trunc, info = env.step(acts)
        out.append((np.stack(list(obs.values())), list(rew.values()), list(term.values())))
    return out


def _same(a, b):
    assert len(a) == len(b)
    for x, y in zip(a, b):
        for u, v in zip(x, y):
            np.testing.assert_array_equal(u, v)


@pytest.mark.parametrize("how", COPIES)
@pytest.mark.parametrize("scenario", ["warehouse", "random"])
def test_parallel_env_copies_continue_step_for_step(how, scenario):
    env = robocover.parallel_env(scenario=scenario, n_robots=3, max_cycles=40)
    fresh = COPIES[how](env)  # before any reset
    assert fresh.possible_agents == env.possible_agents
    env.reset(seed=2)
    rng = np.random.default_rng(0)
    _parallel_steps(env, rng, 15)
    twin = COPIES[how](env)
    assert twin.agents == env.agents
    state = np.random.default_rng(5)
    _same(_parallel_steps(env, copy.deepcopy(state), 60), _parallel_steps(twin, state, 60))


def test_parallel_env_with_a_given_map_pickles():
    grid = np.zeros((16, 16), np.uint8)
    grid[0, :] = grid[-1, :] = grid[:, 0] = grid[:, -1] = 1
    env = robocover.parallel_env(map=robocover.Map(grid, resolution=0.5), n_robots=2)
    env.reset(seed=1)
    twin = pickle.loads(pickle.dumps(env))
    assert twin.unwrapped._core.map == env.unwrapped._core.map
    rng = np.random.default_rng(3)
    _same(_parallel_steps(env, copy.deepcopy(rng), 20), _parallel_steps(twin, rng, 20))


def test_aec_env_pickles():
    env = robocover.env(n_robots=2)
    env.reset(seed=4)
    for _ in range(3):
        env.step(0)
    twin = pickle.loads(pickle.dumps(env))
    for _ in range(6):
        a, b = env.last(), twin.last()
        np.testing.assert_array_equal(a[0], b[0])
        assert a[1:4] == b[1:4]
        env.step(1)
        twin.step(1)


@pytest.mark.parametrize("how", COPIES)
def test_gymnasium_env_copies_continue(how):
    env = CoverageGymEnv(n_robots=3)
    env.reset(seed=7)
    env.step(np.array([1, 0, 2]))
    twin = COPIES[how](env)
    made = COPIES[how](gymnasium.make("robocover/Coverage-v0", n_robots=2))
    made.reset(seed=0)
    for t in range(30):
        act = np.array([t % 3, (t + 1) % 3, 0])
        a, b = env.step(act), twin.step(act)
        np.testing.assert_array_equal(a[0], b[0])
        assert a[1:4] == b[1:4]
        if a[2] or a[3]:
            env.reset()
            twin.reset()


@pytest.mark.parametrize("cls", [robocover.VectorEnv, robocover.CoverageVectorEnv])
def test_vector_envs_pickle_and_continue(cls):
    vec = cls(3, scenario="random", n_robots=2, max_cycles=25, seed=1, threads=2)
    before = pickle.loads(pickle.dumps(vec))
    with pytest.raises(robocover.ActionError, match="reset"):
        before.step(np.zeros((3, 2), np.int64))
    vec.reset(seed=3)
    rng = np.random.default_rng(0)
    for _ in range(10):
        vec.step(rng.integers(0, 1, (3, 2)))
    twin = copy.deepcopy(vec)
    for _ in range(40):
        act = rng.integers(0, 1, (3, 2))
        a, b = vec.step(act), twin.step(act)
        for u, v in zip(a[:4], b[:4]):
            np.testing.assert_array_equal(u, v)


def test_robot_vec_env_pickles_with_its_masks():
    rows = robocover.RobotVecEnv(2, scenario="open", n_robots=2, seed=3)
    rows.reset()
    rows.step(np.zeros(4, np.int64))
    twin = pickle.loads(pickle.dumps(rows))
    np.testing.assert_array_equal(twin.action_masks(), rows.action_masks())
    for _ in range(30):
        a, b = rows.step(np.zeros(4, np.int64)), twin.step(np.zeros(4, np.int64))
        for u, v in zip(a[:3], b[:3]):
            np.testing.assert_array_equal(u, v)


def test_get_and_set_state_roll_back_an_episode():
    env = robocover.parallel_env(n_robots=3)
    env.reset(seed=0)
    saved = env.unwrapped.get_state()
    first = _parallel_steps(env, np.random.default_rng(1), 10)
    # Another line of play from the same state, then back again.
    env.unwrapped.set_state(saved)
    other = _parallel_steps(env, np.random.default_rng(2), 10)
    assert not np.array_equal(other[-1][0], first[-1][0])
    env.unwrapped.set_state(saved)
    _same(first, _parallel_steps(env, np.random.default_rng(1), 10))


def test_bad_states_raise_value_error_and_change_nothing():
    env = robocover.parallel_env(n_robots=3)
    env.reset(seed=0)
    saved = env.unwrapped.get_state()
    counts = env.unwrapped._core.counts().copy()
    for bad in (saved[:-1], saved[: len(saved) // 2], b"", b"garbage" * 10, saved + b"\0"):
        with pytest.raises(ValueError, match="snapshot"):
            env.unwrapped.set_state(bad)
    other = robocover.parallel_env(n_robots=2)
    with pytest.raises(ValueError, match="another map, team size or configuration"):
        other.unwrapped.set_state(saved)
    with pytest.raises(TypeError):
        env.unwrapped.set_state("not bytes")
    np.testing.assert_array_equal(env.unwrapped._core.counts(), counts)


def test_mcts_policy_pickles_and_decides_the_same():
    env = robocover.parallel_env(n_robots=3)
    env.reset(seed=1)
    policy = robocover.MCTSPolicy(iterations=60, time_limit=None, seed=5, threads=1)
    policy.act(env)
    twin_policy, twin_env = pickle.loads(pickle.dumps((policy, env)))
    for _ in range(3):
        a, b = policy.act(env), twin_policy.act(twin_env)
        assert a == b
        env.step(a)
        twin_env.step(b)


def test_a_shallow_copy_has_its_own_engine():
    env = robocover.parallel_env(n_robots=2)
    env.reset(seed=0)
    twin = copy.copy(env)
    assert twin.unwrapped._core is not env.unwrapped._core
    before = env.unwrapped._core.counts().copy()
    for _ in range(5):
        twin.step(dict.fromkeys(twin.agents, 0))
    np.testing.assert_array_equal(env.unwrapped._core.counts(), before)
    assert twin.unwrapped._core.steps == 5 and env.unwrapped._core.steps == 0


def test_copies_keep_their_arguments():
    env = robocover.parallel_env(n_robots=2, action_features=True, obs_mode="dict", k=1)
    env.reset(seed=0)
    twin = pickle.loads(pickle.dumps(env))
    obs, _, _, _, infos = twin.step(dict.fromkeys(twin.agents, 0))
    assert "action_features" in infos["robot_0"] and "action_features" in obs["robot_0"]
    # k = 1 came along: every cell seen once is covered.
    metrics = twin.unwrapped._core.metrics()
    assert metrics["cpr"] == metrics["coverage_k1"] > 0
