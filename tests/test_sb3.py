"""Stable-Baselines3 and sb3-contrib, as researchers train with them:
PPO through SuperSuit's vector conversion (in process and in worker
processes), MaskablePPO on RobotVecEnv with its row masks, PPO on
SubprocVecEnv of Gymnasium envs. Small budgets: these check that training
runs and uses the env's interfaces, not that it learns."""

import numpy as np
import pytest
import robocover
import supersuit as ss

# Stable-Baselines3 and sb3-contrib come with the `rl` extra, which .ci/run
# installs; without it (a first `pip install ".[test]"`) these are skipped.
sb3 = pytest.importorskip("stable_baselines3", reason="needs the rl extra")
sb3_contrib = pytest.importorskip("sb3_contrib", reason="needs the rl extra")


@pytest.mark.parametrize("num_cpus", [0, 2])
def test_sb3_ppo_trains_through_supersuit(num_cpus):
    from stable_baselines3.common.vec_env import VecMonitor

    env = ss.pettingzoo_env_to_vec_env_v1(robocover.parallel_env(n_robots=3, max_cycles=40))
    env = VecMonitor(
        ss.concat_vec_envs_v1(env, 2, num_cpus=num_cpus, base_class="stable_baselines3")
    )
    try:
        model = sb3.PPO("MlpPolicy", env, n_steps=64, batch_size=64, device="cpu")
        model.learn(total_timesteps=1024)
        assert model.num_timesteps >= 1024
        # VecMonitor saw whole episodes (40 steps each) end.
        assert len(model.ep_info_buffer) > 0
    finally:
        env.close()


class _Robots(robocover.RobotVecEnv, sb3.common.vec_env.VecEnv):
    """RobotVecEnv registered as an SB3 VecEnv (its interface is already SB3's)."""

    def __init__(self, *args, **kwargs):
        robocover.RobotVecEnv.__init__(self, *args, **kwargs)
        sb3.common.vec_env.VecEnv.__init__(
            self, self.num_envs, self.observation_space, self.action_space
        )


def test_maskable_ppo_reads_the_row_masks():
    from sb3_contrib.common.maskable.utils import get_action_masks, is_masking_supported

    rows = _Robots(2, scenario="warehouse", n_robots=3, seed=0, max_cycles=40)
    assert is_masking_supported(rows)
    rows.reset()
    masks = get_action_masks(rows)
    assert masks.shape == (6, 3) and masks.dtype == bool and masks[:, 0].all()
    model = sb3_contrib.MaskablePPO("MlpPolicy", rows, n_steps=64, batch_size=64, device="cpu")
    model.learn(total_timesteps=768)
    obs = rows.reset()
    actions, _ = model.predict(obs, action_masks=get_action_masks(rows))
    assert get_action_masks(rows)[np.arange(6), actions].all(), "masked actions chosen"


def test_sb3_ppo_on_subprocess_gymnasium_envs():
    import functools

    from robocover.gym_env import CoverageGymEnv
    from stable_baselines3.common.vec_env import SubprocVecEnv

    make = functools.partial(CoverageGymEnv, n_robots=2, max_cycles=30)
    env = SubprocVecEnv([make, make])
    try:
        model = sb3.PPO("MlpPolicy", env, n_steps=32, batch_size=32, device="cpu")
        model.learn(total_timesteps=128)
        assert model.num_timesteps >= 128
    finally:
        env.close()
