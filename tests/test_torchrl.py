"""TorchRL's PettingZooWrapper over the parallel env (use_mask=True): a
100-step rollout through episode ends, driven by a small actor whose
categorical distribution reads the env's action masks (MaskedCategorical),
as TorchRL's multi-agent tutorials build their policies."""

import numpy as np
import pytest
import robocover

# TorchRL and tensordict come with the `rl` extra, which .ci/run installs.
pytest.importorskip("torchrl", reason="needs the rl extra")
torch = pytest.importorskip("torch", reason="needs the rl extra")


def _wrapped(**kwargs):
    from torchrl.envs.libs.pettingzoo import PettingZooWrapper

    return PettingZooWrapper(
        robocover.parallel_env(n_robots=3, max_cycles=40, **kwargs),
        use_mask=True,
        return_state=True,
        seed=0,
    )


def _masked_actor(env):
    from tensordict.nn import TensorDictModule
    from torchrl.modules import MaskedCategorical, ProbabilisticActor

    net = TensorDictModule(
        torch.nn.Linear(286, 3),
        in_keys=[("robot", "observation")],
        out_keys=[("robot", "logits")],
    )
    return ProbabilisticActor(
        net,
        in_keys={"logits": ("robot", "logits"), "mask": ("robot", "action_mask")},
        out_keys=[("robot", "action")],
        distribution_class=MaskedCategorical,
        spec=env.full_action_spec,
    )


def test_torchrl_rollout_with_action_masks():
    env = _wrapped()
    assert env.group_map == {"robot": ["robot_0", "robot_1", "robot_2"]}
    torch.manual_seed(0)
    rollout = env.rollout(100, policy=_masked_actor(env), break_when_any_done=False)
    assert rollout.batch_size == (100,)
    robots = rollout["robot"]
    assert robots["observation"].shape == (100, 3, 286)
    assert robots["action_mask"].shape == (100, 3, 3) and robots["action_mask"][..., 0].all()
    assert not robots["action_mask"].all(), "no robot ever had an illegal action"
    # Every action the actor drew was legal, and the env ran none as hold.
    chosen = robots["action_mask"].gather(-1, robots["action"].unsqueeze(-1))
    assert chosen.all()
    assert not rollout["next", "robot", "info", "masked_action"].any()
    assert robots["mask"].all()
    # 40-step episodes: the env ended two and reset itself in between.
    done = rollout["next", "done"].squeeze(-1)
    assert torch.nonzero(done).squeeze(-1).tolist() == [39, 79]
    rewards = rollout["next", "robot", "reward"].squeeze(-1)
    assert torch.equal(rewards[:, 0], rewards[:, 1]), "the reward is the team's"
    assert rewards.sum() > 0
    assert rollout["state"].shape == (100, 286)


def test_torchrl_reads_the_action_features_of_the_infos():
    env = _wrapped(action_features=True)
    td = env.rollout(5)
    features = td["next", "robot", "info", "action_features"]
    assert features.shape == (5, 3, 3, 5)
    assert ((features >= 0) & (features <= 1)).all()
    # A masked action's features are 0; a legal action moves or turns.
    mask = td["next", "robot", "action_mask"]
    assert (features[~mask] == 0).all()
    assert np.all(features[mask].abs().sum(-1).numpy() > 0)
