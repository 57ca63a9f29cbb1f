import numpy as np
import pytest

import robocover
from conftest import random_legal_actions


def test_act_returns_legal_actions_and_stats(warehouse):
    policy = robocover.MCTSPolicy(iterations=60, seed=1)
    actions = policy.act(warehouse)
    assert set(actions) == set(warehouse.agents)
    masks = warehouse.action_masks()
    assert all(masks[i, actions[a]] == 1 for i, a in enumerate(warehouse.possible_agents))
    stats = policy.last_stats
    assert stats["iterations"] == 60 and sum(stats["root_visits"]) == 60
    assert stats["nodes"] >= 60 and stats["wall_ms"] > 0


def test_same_seed_same_plan_for_any_thread_count(warehouse):
    a = robocover.MCTSPolicy(iterations=120, seed=4, threads=1).act(warehouse)
    b = robocover.MCTSPolicy(iterations=120, seed=4, threads=2).act(warehouse)
    assert a == b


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


def test_mcts_beats_random_after_40_steps():
    cpr = {"mcts": [], "random": []}
    for seed in (0, 1):
        for name in cpr:
            env = robocover.parallel_env(scenario="warehouse")
            env.reset(seed=seed)
            policy = robocover.MCTSPolicy(iterations=150, seed=seed) if name == "mcts" else None
            rng = np.random.default_rng(seed)
            for _ in range(40):
                if not env.agents:
                    break
                env.step(policy.act(env) if policy else random_legal_actions(env, rng))
            cpr[name].append(env.metrics()["cpr"])
    assert np.mean(cpr["mcts"]) > np.mean(cpr["random"]) + 0.05, cpr
