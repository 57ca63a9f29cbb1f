import gymnasium
import numpy as np
import pytest
import robocover


def test_length_and_range_for_three_robots(warehouse):
    obs, _ = warehouse.reset(seed=1)
    for o in obs.values():
        assert o.shape == (286,) and o.dtype == np.float32
        assert o.min() >= 0.0 and o.max() <= 1.0
    rng = np.random.default_rng(0)
    for _ in range(50):
        if not warehouse.agents:
            break
        obs, *_ = warehouse.step({a: int(rng.integers(3)) for a in warehouse.agents})
        for o in obs.values():
            assert o.min() >= 0.0 and o.max() <= 1.0


@pytest.mark.parametrize("n", [1, 5, 16])
def test_length_follows_the_team_size(n):
    env = robocover.parallel_env(n_robots=n)
    obs, _ = env.reset(seed=0)
    assert obs["robot_0"].shape == (256 + 5 * n + 15,)
    assert env.state().shape == (256 + 5 * n + 15,)


def test_pose_blocks_are_ego_first(warehouse):
    obs, _ = warehouse.reset(seed=2)
    state = warehouse.state()
    poses = [state[256 + 5 * i : 256 + 5 * i + 5] for i in range(3)]
    o1 = obs["robot_1"]
    assert np.array_equal(o1[256:261], poses[1])
    assert np.array_equal(o1[261:266], poses[0])
    assert np.array_equal(o1[266:271], poses[2])
    assert np.array_equal(obs["robot_0"], state)
    # The heatmap and components are shared.
    assert np.array_equal(o1[:256], state[:256]) and np.array_equal(o1[-15:], state[-15:])


def test_pose_normalisation_matches_the_poses(warehouse):
    warehouse.reset(seed=4)
    for _ in range(5):
        warehouse.step(dict.fromkeys(warehouse.agents, 0))
    p = warehouse.poses()
    s = warehouse.state()
    for i in range(3):
        x, y, th, v, w = p[i]
        expect = [x / 20.0, y / 20.0, (th % (2 * np.pi)) / (2 * np.pi), v / 0.7, (w + 0.8) / 1.6]
        assert np.allclose(s[256 + 5 * i : 261 + 5 * i], expect, atol=1e-6)


def test_heatmap_is_the_clipped_block_mean(warehouse):
    warehouse.reset(seed=5)
    for _ in range(8):
        warehouse.step(dict.fromkeys(warehouse.agents, 0))
    counts = warehouse.counts().astype(float)
    cov = warehouse.coverable()
    heat = warehouse.state()[:256].reshape(16, 16)
    rows, cols = counts.shape
    rb = ((2 * np.arange(rows) + 1) * 16) // (2 * rows)
    cb = ((2 * np.arange(cols) + 1) * 16) // (2 * cols)
    for br in range(16):
        for bc in range(16):
            block = np.ix_(rb == br, cb == bc)
            c, m = counts[block], cov[block]
            expect = 1.0 if not m.any() else np.minimum(c[m], 5).mean() / 5
            assert heat[br, bc] == pytest.approx(expect, abs=1e-6)


def test_components_are_largest_first_and_above_two_square_metres(warehouse):
    warehouse.reset(seed=0)
    comps = warehouse._core.components()
    assert comps, "the warehouse is not covered after the first scan"
    sizes = [c[0] for c in comps]
    assert sizes == sorted(sizes, reverse=True)
    assert all(n * 0.25 > 2.0 for n in sizes)
    tail = warehouse.state()[-15:].reshape(5, 3)
    for slot, c in zip(tail, comps[:5]):
        assert slot[0] == pytest.approx(c[1] / 20.0, abs=1e-6)
        assert slot[1] == pytest.approx(c[2] / 20.0, abs=1e-6)
        assert slot[2] == pytest.approx(c[3] / np.pi, abs=1e-6)
    if len(comps) < 5:
        assert np.all(tail[len(comps) :] == 0)


def test_action_features_describe_each_action():
    env = robocover.parallel_env(n_robots=2, action_set="raw", obs_mode="dict")
    obs, infos = env.reset(seed=3)
    assert env.observation_space("robot_0")["action_features"].shape == (15, 5)
    for agent, o in obs.items():
        feats, mask = o["action_features"], o["action_mask"]
        assert feats.dtype == np.float32 and feats.shape == (15, 5)
        assert env.observation_space(agent).contains(o)
        assert ((feats >= 0) & (feats <= 1)).all()
        assert not feats[mask == 0].any(), "masked actions read 0"
        # Raw action 7 is hold: no speed, no turn rate, no path, no turn.
        np.testing.assert_allclose(feats[7], [0, 0.5, feats[7][2], 0, 0], atol=1e-6)
        # Forward candidates 0-4 command 0.3 ... 0.7 m/s of v_max 0.7, no turn.
        for a in np.flatnonzero(mask[:5]):
            np.testing.assert_allclose(feats[a][:2], [(0.3 + 0.1 * a) / 0.7, 0.5], atol=1e-6)
            assert feats[a][3] > 0 and feats[a][4] < 1e-6
    # At the first scan something is still in view to gain.
    assert max(o["action_features"][:, 2].max() for o in obs.values()) > 0


def test_action_features_in_infos_only_when_asked():
    plain = robocover.parallel_env(n_robots=2)
    _, infos = plain.reset(seed=0)
    assert "action_features" not in infos["robot_0"]
    asked = robocover.parallel_env(n_robots=2, action_features=True)
    _, infos = asked.reset(seed=0)
    assert infos["robot_0"]["action_features"].shape == (3, 5)
    _, _, _, _, infos = asked.step({"robot_0": 0, "robot_1": 1})
    assert infos["robot_1"]["action_features"].shape == (3, 5)
    gym = gymnasium.make("robocover/Coverage-v0", n_robots=2, action_features=True).unwrapped
    _, info = gym.reset(seed=0)
    assert info["action_features"].shape == (2, 3, 5)
    with pytest.raises(robocover.ConfigError, match="action_features must be True or False"):
        robocover.parallel_env(action_features="yes")
