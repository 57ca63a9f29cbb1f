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
