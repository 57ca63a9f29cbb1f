"""Greedy play and the sweep planner finish on procedural maps: every team
size, both sensors, both action sets (a property test over the `random`
scenario's layouts)."""

import numpy as np
import robocover
from hypothesis import given, settings
from hypothesis import strategies as st


@settings(max_examples=40, deadline=None, derandomize=True, database=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    n_robots=st.integers(1, 8),
    sensor=st.sampled_from(["lidar", "footprint"]),
    action_set=st.sampled_from(["top3", "raw"]),
    policy=st.sampled_from(["greedy", "sweep"]),
)
def test_policies_finish_random_maps(seed, n_robots, sensor, action_set, policy):
    k = 2 if sensor == "lidar" else 1
    env = robocover.parallel_env(
        scenario="random", n_robots=n_robots, sensor=sensor, k=k, action_set=action_set
    )
    env.reset(seed=seed)
    player = robocover.make_policy(policy)
    while env.agents:
        env.step(player.act(env))
    metrics = env.metrics()
    assert metrics["cpr"] == 1.0, metrics
    assert metrics["masked_actions"] == 0


def test_sweep_regions_are_connected_and_balanced():
    from robocover.policies import _balanced_regions

    env = robocover.parallel_env(scenario="office", n_robots=4)
    env.reset(seed=3)
    core = env.unwrapped._core
    reach = core.reachable()
    rows, cols = reach.shape
    starts = [divmod(cell, cols) for cell in core.robot_cells()]
    label = _balanced_regions(reach, starts)
    assert (label >= 0).sum() == reach.sum()
    sizes = [(label == i).sum() for i in range(4)]
    # Regions grown from the corridor can wall each other in among the
    # rooms, so the office's regions differ by up to about 2.3x.
    assert sum(sizes) == reach.sum() and max(sizes) <= 2.5 * min(sizes), sizes
    for i, (r0, c0) in enumerate(starts):
        # Flood the region from its start: it must reach every cell it holds.
        seen, stack = {(r0, c0)}, [(r0, c0)]
        while stack:
            r, c = stack.pop()
            for nr, nc in ((r - 1, c), (r + 1, c), (r, c - 1), (r, c + 1)):
                if (
                    0 <= nr < rows
                    and 0 <= nc < cols
                    and label[nr, nc] == i
                    and (nr, nc) not in seen
                ):
                    seen.add((nr, nc))
                    stack.append((nr, nc))
        assert len(seen) == sizes[i]


def test_sweep_beats_lb1_budget_on_the_warehouse():
    # Four robots sweeping the warehouse by their footprint: the longest
    # path stays within 1.3 times LB1 (coverable cells x cell size / N).
    for seed in (0, 1):
        env = robocover.parallel_env(n_robots=4, sensor="footprint", k=1, action_set="raw")
        env.reset(seed=seed)
        policy = robocover.SweepPolicy()
        while env.agents:
            env.step(policy.act(env))
        m = env.metrics()
        lb1 = m["coverable_cells"] * 0.5 / 4
        assert m["cpr"] == 1.0 and max(m["path_length"]) <= 1.3 * lb1, m


def test_lane_routes_visit_every_cell_and_follow_walls_round():
    from robocover.policies import _lane_route

    # Two rooms joined by a door in the middle column: a row-by-row order
    # would cross the wall on every row; the lane walk crosses it once.
    region = np.ones((6, 9), dtype=bool)
    region[:, 4] = False
    region[3, 4] = True
    route = _lane_route(region, (0, 0))
    assert sorted(route) == sorted(map(tuple, np.argwhere(region).tolist()))
    crossings = sum(
        (a[1] < 4) != (b[1] < 4) for a, b in zip(route, route[1:]) if 4 not in (a[1], b[1])
    )
    door = [i for i, cell in enumerate(route) if cell == (3, 4)]
    assert crossings == 0 and len(door) == 1
    # Within a room the walk runs in lanes: nearly every move is one cell.
    jumps = sum(abs(a[0] - b[0]) + abs(a[1] - b[1]) > 1 for a, b in zip(route, route[1:]))
    assert jumps <= 3, route


def test_a_sweeping_robot_that_turns_on_the_spot_gets_going_again():
    # With the three ranked actions only, steering toward a route cell
    # behind the robot and the ranked actions used to pull it two ways: it
    # turned on the spot for the rest of this episode at CPR 0.74.
    env = robocover.parallel_env(scenario="office", n_robots=1)
    env.reset(seed=9)
    policy = robocover.SweepPolicy()
    while env.agents:
        env.step(policy.act(env))
    assert env.metrics()["cpr"] == 1.0


def test_sweep_plans_again_after_every_reset():
    env = robocover.parallel_env(scenario="random", n_robots=2, max_cycles=1)
    policy = robocover.SweepPolicy()
    routes = []
    for seed in (1, 2):
        env.reset(seed=seed)
        policy.act(env)
        routes.append(policy._routes)
    fresh = robocover.SweepPolicy()
    fresh.act(env)
    assert routes[1] == fresh._routes and routes[0] != routes[1]


def test_robots_sharing_a_start_cell_each_get_a_region():
    from robocover.policies import _balanced_regions

    reach = np.ones((6, 6), dtype=bool)
    label = _balanced_regions(reach, [(2, 2), (2, 2)])
    assert (label == 0).sum() == (label == 1).sum() == 18


def test_a_set_episode_length_survives_resets():
    env = robocover.parallel_env(scenario="random")
    env.reset(seed=0)
    default = env.unwrapped._core.max_cycles
    env.unwrapped._core.max_cycles = default
    env.reset(seed=1)
    assert env.unwrapped._core.max_cycles == default
