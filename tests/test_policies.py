"""The built-in policies in both action sets."""

import numpy as np
import pytest
import robocover


def test_greedy_raw_plays_the_best_ranked_feasible_candidate():
    # In top3, action 0 is the best-ranked feasible candidate; in raw, that
    # candidate has its own index. Greedy play must therefore drive both
    # envs of one seed through the same poses, step for step.
    raw = robocover.parallel_env(action_set="raw")
    top3 = robocover.parallel_env()
    raw.reset(seed=1)
    top3.reset(seed=1)
    greedy = robocover.GreedyPolicy()
    chosen = set()
    while raw.agents:
        actions = greedy.act(raw)
        masks = raw.action_masks()
        assert all(masks[i, actions[a]] == 1 for i, a in enumerate(raw.possible_agents))
        chosen.update(actions.values())
        _, _, _, _, infos = raw.step(actions)
        assert not any(info["masked_action"] for info in infos.values())
        top3.step(greedy.act(top3))
        assert np.array_equal(raw.poses(), top3.poses())
    assert top3.agents == []
    assert raw.metrics() == top3.metrics()
    assert raw.metrics()["cpr"] == 1.0 and raw.metrics()["masked_actions"] == 0
    assert len(chosen) > 3, "raw greedy uses candidate indices, not ranks"


def test_random_raw_plays_only_legal_actions():
    env = robocover.parallel_env(action_set="raw", max_cycles=150)
    env.reset(seed=2)
    policy = robocover.RandomPolicy(seed=2)
    chosen = set()
    while env.agents:
        actions = policy.act(env)
        masks = env.action_masks()
        assert all(masks[i, actions[a]] == 1 for i, a in enumerate(env.possible_agents))
        chosen.update(actions.values())
        _, _, _, _, infos = env.step(actions)
        assert not any(info["masked_action"] for info in infos.values())
    assert env.metrics()["masked_actions"] == 0
    assert chosen - {0, 1, 2}, "raw random draws from all 15 candidates"
    assert env.metrics()["cpr"] > 0.5


def test_make_policy_names_every_builtin_policy():
    assert robocover.POLICIES == ("mcts", "greedy", "random", "sweep")
    mcts = robocover.make_policy("mcts", seed=1, iterations=30, time_limit=None)
    assert isinstance(mcts, robocover.MCTSPolicy)
    # One set of options serves every name; greedy and random ignore them.
    assert isinstance(
        robocover.make_policy("greedy", seed=1, iterations=30), robocover.GreedyPolicy
    )
    a = robocover.make_policy("random", seed=4, iterations=30)
    b = robocover.RandomPolicy(seed=4)
    env = robocover.parallel_env()
    env.reset(seed=0)
    assert [a.act(env) for _ in range(5)] == [b.act(env) for _ in range(5)]
    assert isinstance(robocover.make_policy("sweep", iterations=30), robocover.SweepPolicy)
    with pytest.raises(
        robocover.ConfigError, match="policy must be one of mcts, greedy, random, sweep"
    ):
        robocover.make_policy("lawnmower")
