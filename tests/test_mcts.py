import numpy as np
import pytest
import robocover


def test_act_returns_legal_actions_and_stats(warehouse):
    policy = robocover.MCTSPolicy(iterations=60, seed=1)
    actions = policy.act(warehouse)
    assert set(actions) == set(warehouse.agents)
    masks = warehouse.action_masks()
    assert all(masks[i, actions[a]] == 1 for i, a in enumerate(warehouse.possible_agents))
    stats = policy.last_stats
    assert stats["iterations"] == 60 and sum(stats["root_visits"]) == 60
    assert stats["nodes"] >= 60 and stats["wall_ms"] > 0


def test_same_seed_same_decisions_for_any_thread_count():
    def run(threads):
        env = robocover.parallel_env()
        env.reset(seed=4)
        policy = robocover.MCTSPolicy(iterations=120, seed=4, threads=threads, time_limit=None)
        trace = []
        for _ in range(6):
            actions = policy.act(env)
            trace.append((actions, policy.last_stats["root_visits"]))
            env.step(actions)
        return trace

    assert run(1) == run(2)


def test_a_memory_budget_changes_no_decision_and_bounds_the_trees():
    def run(memory_mb):
        env = robocover.parallel_env()
        env.reset(seed=2)
        policy = robocover.MCTSPolicy(
            iterations=600, seed=2, time_limit=None, reuse=True, memory_mb=memory_mb
        )
        trace, peak = [], 0
        for _ in range(8):
            actions = policy.act(env)
            trace.append((actions, policy.last_stats["root_visits"], policy.last_stats["nodes"]))
            peak = max(peak, policy.last_stats["tree_bytes"])
            env.step(actions)
        return trace, peak

    (roomy, roomy_peak), (tight, tight_peak) = run(None), run(0.3)
    assert tight == roomy
    # The budget counts worlds with their fields; nodes and edges come on top.
    assert tight_peak < roomy_peak / 3, (tight_peak, roomy_peak)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"iterations": 0}, "iterations"),
        ({"iterations": -5}, "iterations"),
        ({"c": float("nan")}, "c must be"),
        ({"time_limit": 0.0}, "time_limit"),
        ({"threads": 0}, "threads"),
        ({"seed": -1}, "seed"),
    ],
)
def test_bad_config(kwargs, message):
    with pytest.raises(ValueError, match=message):
        robocover.MCTSPolicy(**kwargs)


def test_mcts_finishes_where_greedy_does():
    # Footprint coverage of the open room by two robots: long episodes of
    # small gains, where a search that strays from the guidance would stall.
    for seed in (0, 1):
        env = robocover.parallel_env(scenario="open", n_robots=2, sensor="footprint", k=1)
        env.reset(seed=seed)
        policy = robocover.MCTSPolicy(iterations=150, seed=seed, time_limit=None)
        while env.agents:
            env.step(policy.act(env))
        assert env.metrics()["cpr"] == 1.0, (seed, env.metrics())


def test_plan_is_timestamped_and_smoothed():
    env = robocover.parallel_env()
    env.reset(seed=2)
    policy = robocover.MCTSPolicy(iterations=300, seed=2, time_limit=None)
    for _ in range(3):
        env.step(policy.act(env))
    plan = policy.plan(env)
    n = len(env.agents)
    steps = len(plan.actions)
    assert steps >= 1 and plan.duration == steps * 1.0
    assert plan.start_time == 3.0, "the env's clock: 3 steps of 1 s"
    # One start time for every robot, then one segment per step.
    assert np.allclose(plan.segment_starts(), 3.0 + np.arange(steps))
    assert plan.knots.shape == (n, steps * 10 + 1, 3)
    assert np.allclose(plan.knots[:, 0], env.poses()[:, :3])
    assert np.allclose(np.diff(plan.times), 0.02) and plan.times[0] == 3.0
    assert np.isclose(plan.times[-1], 3.0 + steps)
    assert plan.poses.shape == (n, len(plan.times), 3) and plan.velocities.shape == (
        n,
        len(plan.times),
        2,
    )
    # The smoothed reference passes through the planned poses.
    idx = np.searchsorted(plan.times, plan.knot_times[-1] - 1e-9)
    assert np.allclose(plan.poses[:, idx], plan.knots[:, -1], atol=1e-6)
    assert plan.actions[0] == {
        a: plan.stats["actions"][i] for i, a in enumerate(env.possible_agents)
    }


def test_smoothing_lowers_peak_accelerations():
    env = robocover.parallel_env()
    env.reset(seed=0)
    policy = robocover.MCTSPolicy(iterations=200, seed=0, time_limit=None)
    raw, smooth = [], []
    for _ in range(12):
        plan = policy.plan(env)
        raw += [t.peak_accel + t.peak_alpha for t in plan.tracking(smoothed=False)]
        smooth += [t.peak_accel + t.peak_alpha for t in plan.tracking(smoothed=True)]
        env.step(plan.actions[0])
    assert np.mean(smooth) < 0.7 * np.mean(raw), (np.mean(smooth), np.mean(raw))


def test_large_teams_plan_decoupled():
    env = robocover.parallel_env(n_robots=16)
    env.reset(seed=0)
    policy = robocover.MCTSPolicy(iterations=100, seed=0, time_limit=None)
    actions = policy.act(env)
    assert len(actions) == 16 and policy.last_stats["phase"] == "decoupled"
    env.step(actions)


def test_more_bad_config():
    with pytest.raises(ValueError, match="iterations"):
        robocover.MCTSPolicy(iterations=2**40)
    with pytest.raises(ValueError, match="mode"):
        robocover.MCTSPolicy(mode="wide")
    with pytest.raises(ValueError, match="overlap_weight"):
        robocover.MCTSPolicy(overlap_weight=-1.0)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"cleanup_cpr": 1.5}, r"cleanup_cpr must be in \[0, 1\]"),
        ({"depth": 1001}, r"depth must be in \[0, 1000\]"),
        ({"threads": 2000}, r"threads must be in \[1, 1024\]"),
        ({"replan_components": -1}, "replan_components must be an integer >= 0"),
        ({"iterations": True}, "iterations must be an integer"),
        ({"c": "1"}, "c must be a number"),
        ({"time_limit": -1.0}, "time_limit"),
        ({"memory_mb": 0.0}, r"memory_mb must be a finite number > 0 or None"),
        ({"memory_mb": float("nan")}, r"memory_mb must be a finite number > 0 or None"),
        ({"memory_mb": "4"}, "memory_mb must be a number"),
    ],
)
def test_planner_domains_are_the_engines(kwargs, message):
    with pytest.raises(robocover.ConfigError, match=message):
        robocover.MCTSPolicy(**kwargs)


def _steps_to_full(env, policy):
    while env.agents:
        env.step(policy.act(env))
    return env.metrics()["steps_to_full"]


def test_eight_robots_plan_as_a_team():
    # The office with eight robots: greedy needs 66 steps on this seed. The
    # search with its completion check plays decoupled moves that finish
    # clearly sooner, and never a move that would finish later (the clean-up
    # phase is checked too).
    env = robocover.parallel_env(scenario="office", n_robots=8)
    env.reset(seed=0)
    greedy = _steps_to_full(env, robocover.make_policy("greedy"))
    env.reset(seed=0)
    policy = robocover.MCTSPolicy(iterations=60, seed=0, time_limit=None)
    planned, promised, choices = 0, [], set()
    while env.agents:
        env.step(policy.act(env))
        planned += 1
        stats = policy.last_stats
        if stats["finish"] is not None:
            promised.append(stats["finish"])
        if stats["phase"] == "decoupled":
            choices.add(stats["choice"])
    assert env.metrics()["steps_to_full"] == planned
    assert planned <= 0.85 * greedy, (planned, greedy)
    assert promised == sorted(promised, reverse=True), "each checked line finishes no later"
    assert promised[-1] == planned
    assert "search" in choices or "rollout" in choices
