"""Greedy play finishes on procedural maps: every team size, both sensors,
both action sets (a property test over the `random` scenario's layouts)."""

import robocover
from hypothesis import given, settings
from hypothesis import strategies as st


@settings(max_examples=40, deadline=None, derandomize=True, database=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    n_robots=st.integers(1, 8),
    sensor=st.sampled_from(["lidar", "footprint"]),
    action_set=st.sampled_from(["top3", "raw"]),
)
def test_greedy_finishes_random_maps(seed, n_robots, sensor, action_set):
    k = 2 if sensor == "lidar" else 1
    env = robocover.parallel_env(
        scenario="random", n_robots=n_robots, sensor=sensor, k=k, action_set=action_set
    )
    env.reset(seed=seed)
    policy = robocover.GreedyPolicy()
    while env.agents:
        env.step(policy.act(env))
    metrics = env.metrics()
    assert metrics["cpr"] == 1.0, metrics
    assert metrics["masked_actions"] == 0
