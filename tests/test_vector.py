import inspect

import gymnasium
import numpy as np
import pytest
import robocover
from gymnasium.vector import AutoresetMode


def test_shapes_dtypes_and_spaces():
    v = robocover.VectorEnv(4, scenario="warehouse", n_robots=3, seed=1, threads=2)
    obs, info = v.reset(seed=1)
    assert obs.shape == (4, 3, 286) and obs.dtype == np.float32
    assert info["action_mask"].shape == (4, 3, 3) and info["action_mask"].dtype == np.int8
    obs, rew, term, trunc, info = v.step(np.zeros((4, 3), np.int64))
    assert rew.shape == (4, 3) and rew.dtype == np.float32
    assert term.shape == trunc.shape == (4, 3) and term.dtype == np.bool_
    assert v.single_observation_space.shape == (286,) and v.single_action_space.n == 3
    assert v.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    assert v.observation_space.contains(obs)


def test_env_i_matches_a_single_env_of_its_seed():
    v = robocover.VectorEnv(3, seed=7, max_cycles=30)
    obs, _ = v.reset(seed=7)
    seed = v.env_seeds[2]
    single = robocover.parallel_env(max_cycles=30)
    sobs, _ = single.reset(seed=seed)
    assert np.array_equal(obs[2], np.stack([sobs[a] for a in single.agents]))
    rng = np.random.default_rng(0)
    for t in range(40):
        masks = v.action_masks()
        acts = (rng.random((3, 3)) * masks.sum(-1)).astype(np.int64)
        obs, rew, term, trunc, _ = v.step(acts)
        if not single.agents:
            sobs, _ = single.reset()
        else:
            sobs, srew, *_ = single.step(
                {a: int(acts[2, i]) for i, a in enumerate(single.possible_agents)}
            )
            assert rew[2, 0] == np.float32(srew["robot_0"])
        assert np.array_equal(obs[2], np.stack([sobs[a] for a in single.possible_agents])), t


def test_autoreset_next_step():
    v = robocover.VectorEnv(2, seed=0, max_cycles=3)
    v.reset(seed=0)
    acts = np.zeros((2, 3), np.int64)
    for _ in range(2):
        _, _, term, trunc, _ = v.step(acts)
        assert not (term | trunc).any()
    _, _, term, trunc, _ = v.step(acts)
    assert trunc.all() and not term.any()
    obs, rew, term, trunc, _ = v.step(acts)
    assert (rew == 0).all() and not (term | trunc).any(), "the reset step"
    assert v.metrics(0)["steps"] == 0


@pytest.mark.parametrize("scenario", ["warehouse", "random"])
def test_same_results_for_any_thread_count(scenario):
    def run(threads):
        # Short episodes, so that the 20 steps include next-step resets
        # (which build new maps in the random scenario).
        v = robocover.VectorEnv(6, scenario=scenario, seed=3, threads=threads, max_cycles=8)
        out = [v.reset(seed=3)[0].copy()]
        rng = np.random.default_rng(1)
        for _ in range(20):
            acts = (rng.random((6, 3)) * v.action_masks().sum(-1)).astype(np.int64)
            obs, rew, term, trunc = v.step(acts)[:4]
            out += [obs.copy(), rew.copy(), trunc.copy()]
        assert any(t.any() for t in out[3::3]), "episodes ended within the run"
        return out

    a, b = run(1), run(2)
    assert all(np.array_equal(x, y) for x, y in zip(a, b))


def test_gymnasium_make_vec():
    env = gymnasium.make_vec(
        "robocover/Coverage-v0", num_envs=3, vectorization_mode="vector_entry_point"
    )
    obs, info = env.reset(seed=2)
    assert obs.shape == (3, 286) and env.single_observation_space.shape == (286,)
    assert env.single_action_space == gymnasium.spaces.MultiDiscrete([3, 3, 3])
    obs, rew, term, trunc, info = env.step(env.action_space.sample())
    assert rew.shape == (3,) and term.shape == (3,)
    assert env.observation_space.contains(obs)


def test_robot_rows_adapter():
    venv = robocover.RobotVecEnv(2, seed=5, max_cycles=4)
    assert venv.num_envs == 6
    obs = venv.reset()
    assert obs.shape == (6, 286)
    for _ in range(4):
        obs, rew, done, infos = venv.step(np.zeros(6, np.int64))
    assert done.all() and all("terminal_observation" in i for i in infos)
    assert obs.shape == (6, 286) and rew.shape == (6,)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"num_envs": 0}, "num_envs"),
        ({"num_envs": 2, "threads": 0}, "threads"),
        ({"num_envs": 2, "n_robots": 0}, "n_robots"),
    ],
)
def test_bad_construction(kwargs, message):
    with pytest.raises(ValueError, match=message):
        robocover.VectorEnv(**kwargs)


def test_bad_actions():
    v = robocover.VectorEnv(2, seed=0)
    v.reset(seed=0)
    with pytest.raises(ValueError, match="shape"):
        v.step(np.zeros((3, 3), np.int64))
    with pytest.raises(ValueError, match="integers"):
        v.step(np.zeros((2, 3), np.float32))
    with pytest.raises(ValueError, match="outside Discrete"):
        v.step(np.full((2, 3), 5))
    with pytest.raises(ValueError, match="negative"):
        v.step(np.full((2, 3), -1))


def test_read_only_buffers_are_an_error_not_a_crash():
    v = robocover.VectorEnv(2, seed=0)
    obs, _ = v.reset(seed=0)
    obs.flags.writeable = False
    with pytest.raises(ValueError, match="writable"):
        v.step(np.zeros((2, 3), np.int64))


def test_robot_rows_seed_applies_to_the_next_reset():
    a = robocover.RobotVecEnv(2, seed=1)
    a.seed(5)
    b = robocover.RobotVecEnv(2, seed=2)
    b.seed(5)
    assert np.array_equal(a.reset(), b.reset())


def test_vector_classes_share_one_constructor():
    signatures = {
        cls: inspect.signature(cls.__init__)
        for cls in (robocover.VectorEnv, robocover.CoverageVectorEnv, robocover.RobotVecEnv)
    }
    assert len(set(signatures.values())) == 1, signatures
    room = np.zeros((12, 12), np.uint8)
    room[0, :] = room[-1, :] = room[:, 0] = room[:, -1] = 1
    starts = [(2.0, 2.0, 0.0), (4.0, 2.0, 0.0)]
    rows = robocover.RobotVecEnv(2, map=room, starts=starts, seed=1)
    assert rows.num_envs == 4 and rows.reset().shape == (4, 256 + 10 + 15)
    a = robocover.CoverageVectorEnv(2, seed=3)
    b = robocover.CoverageVectorEnv(2, seed=3)
    assert np.array_equal(a.reset()[0], b.reset()[0]), "the vector's seed seeds its envs"


def test_robot_vec_env_gives_each_row_its_mask():
    rows = robocover.RobotVecEnv(2, scenario="open", n_robots=3, seed=7)
    batch = robocover.VectorEnv(2, scenario="open", n_robots=3, seed=7)
    rows.reset()
    _, info = batch.reset()
    np.testing.assert_array_equal(rows.action_masks(), info["action_mask"].reshape(6, -1) == 1)
    rng = np.random.default_rng(1)
    # Fewer steps than any episode lasts: the two classes reset differently.
    for _ in range(12):
        legal = rows.action_masks()
        actions = np.array([rng.choice(np.flatnonzero(m)) for m in legal])
        rows.step(actions)
        _, _, _, _, info = batch.step(actions.reshape(2, 3))
        masks = rows.action_masks()
        assert masks.shape == (6, 3) and masks.dtype == bool
        np.testing.assert_array_equal(masks, info["action_mask"].reshape(6, -1) == 1)
    # What sb3-contrib's MaskablePPO calls on a VecEnv: one mask per row.
    per_row = rows.env_method("action_masks")
    assert len(per_row) == 6
    np.testing.assert_array_equal(np.stack(per_row), rows.action_masks())
    np.testing.assert_array_equal(rows.env_method("action_masks", indices=[4])[0], masks[4])


def test_vector_envs_give_action_features_when_asked():
    plain = robocover.VectorEnv(2, n_robots=3, seed=0)
    _, info = plain.reset(seed=0)
    assert "action_features" not in info
    vec = robocover.VectorEnv(2, n_robots=3, seed=0, action_features=True)
    _, info = vec.reset(seed=0)
    feats = info["action_features"]
    assert feats.shape == (2, 3, 3, 5) and feats.dtype == np.float32
    # Env i is the single env reset with env_seeds[i]: the same features.
    single = robocover.parallel_env(n_robots=3, action_features=True)
    _, infos = single.reset(seed=vec.env_seeds[1])
    np.testing.assert_array_equal(feats[1, 2], infos["robot_2"]["action_features"])
    _, _, _, _, info = vec.step(np.zeros((2, 3), np.int64))
    _, _, _, _, infos = single.step(dict.fromkeys(single.agents, 0))
    np.testing.assert_array_equal(
        info["action_features"][1, 0], infos["robot_0"]["action_features"]
    )
    rows = robocover.RobotVecEnv(2, n_robots=3, seed=0, action_features=True)
    rows.reset()
    _, _, _, infos = rows.step(np.zeros(6, np.int64))
    assert len(infos) == 6 and infos[4]["action_features"].shape == (3, 5)
    with pytest.raises(robocover.ConfigError, match="action_features must be True or False"):
        robocover.VectorEnv(2, action_features=1)


def test_one_seed_per_env_starts_each_as_a_lone_env():
    seeds = [5, 9, 2]
    vec = robocover.VectorEnv(3)
    obs, info = vec.reset(seed=np.array(seeds))
    for i, s in enumerate(seeds):
        lone = robocover.parallel_env()
        o, infos = lone.reset(seed=s)
        assert np.array_equal(obs[i], np.stack([o[a] for a in lone.agents]))
        want = np.stack([infos[a]["action_mask"] for a in lone.agents])
        assert np.array_equal(info["action_mask"][i], want)
    with pytest.raises(robocover.ConfigError, match=r"one per env \(3\), got 2 seeds"):
        vec.reset(seed=[1, 2])
    with pytest.raises(robocover.ConfigError, match="seed must be in"):
        vec.reset(seed=[1, 2, -3])
    gym_vec = gymnasium.make_vec(
        "robocover/Coverage-v0", num_envs=3, vectorization_mode="vector_entry_point"
    )
    states, _ = gym_vec.reset(seed=seeds)
    for i, s in enumerate(seeds):
        state, _ = gymnasium.make("robocover/Coverage-v0").reset(seed=s)
        assert np.array_equal(states[i], state)
