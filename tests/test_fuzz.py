"""A property suite over maps, configurations and actions through the
public envs: whatever is accepted never crashes, counts never fall, CPR and
observations stay finite and in [0, 1], masks match the action space, and
whatever is refused is refused with a robocover error.

CI runs a few dozen examples per property from a fixed seed; a longer run:
``ROBOCOVER_FUZZ_EXAMPLES=2000 python -m pytest tests/test_fuzz.py``.
"""

from __future__ import annotations

import math
import os

import numpy as np
import robocover
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

EXAMPLES = int(os.environ.get("ROBOCOVER_FUZZ_EXAMPLES", "40"))
fuzz = settings(max_examples=EXAMPLES, deadline=None, derandomize=True, database=None)

#: A config number: the default (None) or a plain value mostly, now and
#: then one at or past the edge of its domain.
EDGY = st.one_of(
    st.none(),
    st.none(),
    st.floats(0.05, 10.0),
    st.sampled_from([math.nan, math.inf, -math.inf, -1.0, 0.0, 1e-300, 1e300, 2.0**64]),
)


@st.composite
def grids(draw):
    rows, cols = draw(st.integers(3, 16)), draw(st.integers(3, 16))
    grid = draw(hnp.arrays(np.uint8, (rows, cols), elements=st.sampled_from([0, 0, 0, 1, 255])))
    grid[rows // 2, cols // 2] = 0
    return grid


@fuzz
@given(
    grid=grids(),
    n_robots=st.integers(1, 4),
    sensor=st.sampled_from(["lidar", "footprint"]),
    action_set=st.sampled_from(["top3", "raw"]),
    actions=st.lists(st.integers(0, 2**64 - 1), min_size=40, max_size=40),
    seed=st.integers(0, 2**64 - 1),
)
def test_any_map_and_actions_keep_the_invariants(grid, n_robots, sensor, action_set, actions, seed):
    try:
        env = robocover.parallel_env(
            map=grid, n_robots=n_robots, sensor=sensor, action_set=action_set
        )
        obs, infos = env.reset(seed=seed)
    except (robocover.MapError, robocover.StartError):
        return  # too small or too closed for the team: refused, not crashed
    size = int(env.action_space(env.agents[0]).n)
    counts = env.unwrapped._core.counts()
    for joint in zip(*[iter(actions)] * n_robots):
        if not env.agents:
            break
        # Mostly legal indices, now and then one past the space or a huge one.
        step = {a: x if x > 2**63 else x % (size + 1) for a, x in zip(env.agents, joint)}
        if any(v >= size for v in step.values()):
            try:
                env.step(step)
            except robocover.ActionError:
                continue
            raise AssertionError(f"an action outside Discrete({size}) was accepted")
        obs, rewards, _, _, infos = env.step(step)
        now = env.unwrapped._core.counts()
        assert (now >= counts).all(), "counts never fall"
        counts = now
        m = env.metrics()
        assert 0.0 <= m["cpr"] <= 1.0 and 0.0 <= m["coverage_k1"] <= 1.0
        for agent in env.agents:
            o = obs[agent]
            assert np.isfinite(o).all() and o.min() >= 0.0 and o.max() <= 1.0
            mask = infos[agent]["action_mask"]
            assert mask.shape == (size,) and set(np.unique(mask)) <= {0, 1} and mask.any()
            assert math.isfinite(rewards[agent])


# Most drawn configurations are refused (any one edge value is enough), so
# this property draws three times as many.
@settings(fuzz, max_examples=3 * EXAMPLES)
@given(
    sensor_range=EDGY,
    fov_deg=EDGY,
    radius=EDGY,
    v_max=EDGY,
    dt=EDGY,
    k=st.one_of(st.none(), st.none(), st.integers(-1, 300)),
    action_set=st.sampled_from(["top3", "raw", "top3", "raw", "all"]),
)
def test_any_configuration_builds_or_is_refused(
    sensor_range, fov_deg, radius, v_max, dt, k, action_set
):
    values = dict(
        sensor_range=sensor_range, fov_deg=fov_deg, robot_radius=radius, v_max=v_max, dt=dt, k=k
    )
    config = {key: v for key, v in values.items() if v is not None}
    try:
        env = robocover.parallel_env(scenario="open", n_robots=2, action_set=action_set, **config)
    except robocover.RobocoverError as err:
        assert str(err), "a refusal names what was wrong"
        return
    env.reset(seed=0)
    env.step(robocover.GreedyPolicy().act(env))
    assert 0.0 <= env.metrics()["cpr"] <= 1.0
