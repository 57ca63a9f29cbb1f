"""RLlib on its new API stack, through its own PettingZoo wrapper
(``ParallelPettingZooEnv``) over ``robocover.parallel_env``: one PPO
iteration on a local Ray instance, every robot mapped to one shared
module. A small budget: this checks that RLlib samples whole episodes and
updates the module, not that it learns."""

import numpy as np
import pytest
import robocover

# RLlib comes with the `rl` extra, which .ci/run installs.
pytest.importorskip("ray.rllib", reason="needs the rl extra")
torch = pytest.importorskip("torch", reason="needs the rl extra")


@pytest.fixture
def local_ray(monkeypatch):
    import ray

    # No usage report: the test runs offline.
    monkeypatch.setenv("RAY_USAGE_STATS_ENABLED", "0")
    ray.init(num_cpus=1, include_dashboard=False, log_to_driver=False)
    yield
    ray.shutdown()


def test_rllib_ppo_iteration_through_parallel_pettingzoo_env(local_ray):
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.rllib.core.rl_module.multi_rl_module import MultiRLModuleSpec
    from ray.rllib.core.rl_module.rl_module import RLModuleSpec
    from ray.rllib.env.wrappers.pettingzoo_env import ParallelPettingZooEnv
    from ray.tune.registry import register_env

    register_env("robocover", lambda cfg: ParallelPettingZooEnv(robocover.parallel_env(**cfg)))
    config = (
        PPOConfig()
        .environment("robocover", env_config={"n_robots": 3, "max_cycles": 40})
        .env_runners(num_env_runners=0, rollout_fragment_length=40)
        .multi_agent(policies={"shared"}, policy_mapping_fn=lambda agent, *_, **__: "shared")
        .rl_module(
            rl_module_spec=MultiRLModuleSpec(
                rl_module_specs={"shared": RLModuleSpec(model_config={"fcnet_hiddens": [32]})}
            )
        )
        .training(train_batch_size_per_learner=240, minibatch_size=60, num_epochs=1)
        .debugging(seed=0)
    )
    algo = config.build_algo()
    try:
        module = algo.get_module("shared")
        before = {k: v.detach().clone() for k, v in module.state_dict().items()}
        result = algo.train()
        runners = result["env_runners"]
        # 240 env steps of 40-step episodes: six whole episodes, 3 robots each.
        assert runners["num_env_steps_sampled_lifetime"] >= 240
        assert runners["num_episodes_lifetime"] >= 5
        assert runners["episode_len_max"] == 40
        assert "shared" in result["learners"]
        after = module.state_dict()
        assert any(not torch.equal(before[k], after[k]) for k in before), "no update"
        # The shared module reads a robot's observation and scores 3 actions.
        env = robocover.parallel_env(n_robots=3)
        obs, _ = env.reset(seed=1)
        batch = torch.from_numpy(np.stack([obs[a] for a in env.agents]))
        out = algo.get_module("shared").forward_inference({"obs": batch})
        assert out["action_dist_inputs"].shape == (3, 3)
    finally:
        algo.stop()
