import gymnasium
import numpy as np
import pytest
import robocover  # noqa: F401  (registers robocover/Coverage-v0)
from gymnasium.utils.env_checker import check_env


def test_registered_env_passes_the_checker():
    env = gymnasium.make("robocover/Coverage-v0", scenario="warehouse", n_robots=3)
    check_env(env.unwrapped, skip_render_check=True)


@pytest.mark.parametrize("obs_mode", ["vector", "dict"])
def test_spaces_and_a_short_episode(obs_mode):
    env = gymnasium.make(
        "robocover/Coverage-v0", scenario="open", n_robots=4, obs_mode=obs_mode, max_cycles=20
    )
    assert env.action_space == gymnasium.spaces.MultiDiscrete([3] * 4)
    obs, info = env.reset(seed=5)
    assert env.observation_space.contains(obs)
    assert info["action_mask"].shape == (4, 3)
    steps = 0
    while True:
        obs, reward, terminated, truncated, info = env.step(np.zeros(4, dtype=np.int64))
        steps += 1
        assert env.observation_space.contains(obs)
        assert isinstance(reward, float)
        if terminated or truncated:
            break
    assert steps <= 20


def test_check_env_with_dict_observations():
    check_env(
        gymnasium.make("robocover/Coverage-v0", obs_mode="dict").unwrapped, skip_render_check=True
    )


def test_bad_joint_actions_are_rejected():
    env = gymnasium.make("robocover/Coverage-v0").unwrapped
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"integers of shape \(3,\)"):
        env.step([0, 0])
    with pytest.raises(ValueError, match=r"integers of shape \(3,\)"):
        env.step(np.array([0.0, 1.0, 0.0]))
    with pytest.raises(ValueError, match="outside Discrete"):
        env.step([0, 0, 3])


def test_reset_and_step_infos_have_the_same_keys_and_types():
    # TorchRL builds its info spec from reset and checks every step against it.
    env = gymnasium.make("robocover/Coverage-v0", n_robots=2).unwrapped
    _, first = env.reset(seed=0)
    _, _, _, _, later = env.step(np.zeros(2, dtype=np.int64))
    assert first.keys() == later.keys()
    for key in first:
        assert type(first[key]) is type(later[key]), key
        if isinstance(first[key], np.ndarray):
            assert first[key].dtype == later[key].dtype and first[key].shape == later[key].shape
    assert first["reward_coverage"] == first["reward_time"] == first["reward_contact"] == 0.0

    par = robocover.parallel_env(n_robots=2)
    _, first = par.reset(seed=0)
    _, _, _, _, later = par.step(dict.fromkeys(par.agents, 0))
    for agent in par.possible_agents:
        assert first[agent].keys() == later[agent].keys()
        for key in first[agent]:
            assert type(first[agent][key]) is type(later[agent][key]), key
