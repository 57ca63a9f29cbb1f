"""BenchMARL: robocover as a custom task (PettingZoo's task class, the env
built by robocover rather than looked up by name), two MAPPO iterations
with parameter sharing and a centralised critic on the state, then the
trained policy plays with the env's action masks."""

import copy

import pytest
import robocover

# BenchMARL comes with the `rl` extra, which .ci/run installs.
pytest.importorskip("benchmarl", reason="needs the rl extra")
torch = pytest.importorskip("torch", reason="needs the rl extra")


from benchmarl.environments.pettingzoo.common import PettingZooClass  # noqa: E402
from torchrl.envs.libs.pettingzoo import PettingZooWrapper  # noqa: E402


# At module level: BenchMARL pickles the task with the experiment's config.
class RobocoverTask(PettingZooClass):
    def get_env_fun(self, num_envs, continuous_actions, seed, device):
        config = copy.deepcopy(self.config)
        return lambda: PettingZooWrapper(
            robocover.parallel_env(**config), return_state=True, seed=seed, device=device
        )

    def supports_continuous_actions(self):
        return False

    def supports_discrete_actions(self):
        return True

    def has_state(self):
        return True

    def has_render(self, env):
        return False

    @staticmethod
    def env_name():
        return "robocover"


def test_benchmarl_mappo_on_a_robocover_task(tmp_path):
    from benchmarl.algorithms import MappoConfig
    from benchmarl.experiment import Experiment, ExperimentConfig
    from benchmarl.models.mlp import MlpConfig

    config = ExperimentConfig.get_from_yaml()
    config.loggers = ["csv"]
    config.max_n_frames = 400
    config.on_policy_collected_frames_per_batch = 200
    config.on_policy_n_envs_per_worker = 2
    config.on_policy_n_minibatch_iters = 1
    config.on_policy_minibatch_size = 100
    config.evaluation = False
    config.render = False
    config.create_json = False
    config.save_folder = str(tmp_path)
    experiment = Experiment(
        task=RobocoverTask("warehouse", {"n_robots": 3, "max_cycles": 40}),
        algorithm_config=MappoConfig.get_from_yaml(),
        model_config=MlpConfig.get_from_yaml(),
        critic_model_config=MlpConfig.get_from_yaml(),
        seed=0,
        config=config,
    )
    before = [p.detach().clone() for p in experiment.policy.parameters()]
    experiment.run()
    assert experiment.total_frames == 400 and experiment.n_iters_performed == 2
    assert any(not torch.equal(a, b) for a, b in zip(before, experiment.policy.parameters()))
    # The csv logger wrote the episode returns of the robots group.
    returns = list(tmp_path.rglob("collection_robot_reward_episode_reward_mean.csv"))
    assert len(returns) == 1 and returns[0].read_text().strip()
    # The policy samples only legal actions: BenchMARL reads the masks.
    with torch.no_grad():
        rollout = experiment.test_env.rollout(
            60, policy=experiment.policy, break_when_any_done=False
        )
    mask, action = rollout["robot", "action_mask"], rollout["robot", "action"]
    assert not mask.all(), "no robot ever had an illegal action"
    assert mask.gather(-1, action.unsqueeze(-1)).all()
