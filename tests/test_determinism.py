import numpy as np
import robocover
from conftest import random_legal_actions


def rollout(seed, steps=300, scenario="warehouse"):
    env = robocover.parallel_env(scenario=scenario, n_robots=3, max_cycles=1000)
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(seed + 100)
    trace = [obs]
    for _ in range(steps):
        if not env.agents:
            obs, _ = env.reset()
        obs, rew, term, trunc, info = env.step(random_legal_actions(env, rng))
        trace.append((obs, rew, term, trunc, info))
    return trace, env.metrics(), env.counts()


def same(a, b):
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(same(a[k], b[k]) for k in a)
    if isinstance(a, (tuple, list)):
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b))
    if isinstance(a, np.ndarray):
        return a.dtype == b.dtype and np.array_equal(a, b)
    return a == b


def test_same_seed_same_300_steps():
    t1, m1, c1 = rollout(7)
    t2, m2, c2 = rollout(7)
    assert same(t1, t2)
    assert m1 == m2
    assert np.array_equal(c1, c2)


def test_different_seed_differs():
    t1, _, _ = rollout(7, steps=5)
    t2, _, _ = rollout(8, steps=5)
    assert not same(t1, t2)


def test_random_scenario_draws_a_map_per_seed():
    env = robocover.parallel_env(scenario="random")
    env.reset(seed=1)
    a = env.map.grid
    env.reset(seed=2)
    b = env.map.grid
    env.reset(seed=1)
    assert not np.array_equal(a, b)
    assert np.array_equal(a, env.map.grid)


def test_reset_with_a_seed_equals_a_fresh_env():
    env = robocover.parallel_env()
    env.reset(seed=3)
    for _ in range(4):
        env.step(dict.fromkeys(env.agents, 0))
    obs_again, _ = env.reset(seed=3)
    fresh = robocover.parallel_env()
    obs_fresh, _ = fresh.reset(seed=3)
    assert same(obs_again, obs_fresh)
    assert np.array_equal(env.poses(), fresh.poses())


def test_unseeded_reset_continues_the_stream():
    env = robocover.parallel_env()
    env.reset(seed=3)
    first = env.poses()
    env.reset()
    assert not np.array_equal(first, env.poses())
