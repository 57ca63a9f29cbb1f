import os
import struct
import zlib

import numpy as np
import pytest
import robocover


def write_pgm(path, pixels):
    h, w = pixels.shape
    path.write_bytes(
        b"P5\n# written by the test\n%d %d\n255\n" % (w, h) + pixels.astype(np.uint8).tobytes()
    )


def write_png(path, pixels):
    """A minimal 8-bit greyscale PNG encoder."""
    h, w = pixels.shape
    raw = b"".join(b"\x00" + row.astype(np.uint8).tobytes() for row in pixels)

    def chunk(tag, data):
        return (
            struct.pack(">I", len(data))
            + tag
            + data
            + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF)
        )

    ihdr = struct.pack(">IIBBBBB", w, h, 8, 0, 0, 0, 0)
    path.write_bytes(
        b"\x89PNG\r\n\x1a\n"
        + chunk(b"IHDR", ihdr)
        + chunk(b"IDAT", zlib.compress(raw))
        + chunk(b"IEND", b"")
    )


def room_pixels(h=24, w=30):
    """White floor, black border, a grey unknown patch; image row 0 is the top."""
    px = np.full((h, w), 254, np.uint8)
    px[0, :] = px[-1, :] = px[:, 0] = px[:, -1] = 0
    px[2:5, 20:25] = 205
    return px


def test_ros_yaml_and_pgm(tmp_path):
    px = room_pixels()
    write_pgm(tmp_path / "room.pgm", px)
    (tmp_path / "room.yaml").write_text(
        "image: room.pgm\nresolution: 0.5\norigin: [-2.0, 1.5, 0.0]\nnegate: 0\n"
        "occupied_thresh: 0.65\nfree_thresh: 0.196\n"
    )
    m = robocover.load_map(tmp_path / "room.yaml")
    assert m.shape == (24, 30) and m.resolution == 0.5 and m.origin == (-2.0, 1.5, 0.0)
    g = m.grid
    assert g.dtype == np.uint8
    # Image row 0 (top) is the highest y: the map's last row.
    assert np.array_equal(g, np.flipud(np.where(px == 0, 1, np.where(px == 205, 255, 0))))
    env = robocover.parallel_env(map=tmp_path / "room.yaml", n_robots=2)
    obs, _ = env.reset(seed=0)
    assert obs["robot_0"].shape == (256 + 10 + 15,)
    x, y = env.poses()[:, 0], env.poses()[:, 1]
    assert np.all((x > -2.0) & (x < -2.0 + 15.0) & (y > 1.5) & (y < 1.5 + 12.0))
    assert not env.coverable()[g != 0].any(), "only free cells are coverable"


def test_negate_flips_the_shades(tmp_path):
    px = room_pixels()
    write_pgm(tmp_path / "neg.pgm", 255 - px)
    (tmp_path / "neg.yaml").write_text(
        "image: neg.pgm\nresolution: 0.5\norigin: [0, 0, 0]\nnegate: 1\n"
    )
    plain = tmp_path / "plain.pgm"
    write_pgm(plain, px)
    assert robocover.load_map(tmp_path / "neg.yaml") == robocover.load_map(plain)


def test_png_and_npy(tmp_path):
    px = room_pixels()
    write_png(tmp_path / "room.png", px)
    write_pgm(tmp_path / "room.pgm", px)
    assert robocover.load_map(tmp_path / "room.png") == robocover.load_map(tmp_path / "room.pgm")
    grid = robocover.load_map(tmp_path / "room.png").grid
    np.save(tmp_path / "room.npy", grid)
    assert np.array_equal(robocover.load_map(tmp_path / "room.npy").grid, grid)


def test_array_maps_and_coarsening():
    grid = np.zeros((20, 20), np.uint8)
    grid[0, :] = grid[-1, :] = grid[:, 0] = grid[:, -1] = 1
    env = robocover.parallel_env(map=grid, n_robots=1)
    env.reset(seed=0)
    assert env.map.shape == (20, 20)
    fine = robocover.Map(np.kron(grid, np.ones((2, 2), np.uint8)), 0.25)
    assert np.array_equal(fine.coarsen(0.5).grid, grid)


def test_fixed_starts_are_kept(tmp_path):
    env = robocover.parallel_env(starts=[(2.0, 2.0, 0.0), (4.0, 2.0, 1.0)])
    env.reset(seed=0)
    p1 = env.poses().copy()
    env.reset(seed=9)
    assert np.array_equal(p1, env.poses())
    assert p1[0, 0] == 2.0 and p1[1, 2] == 1.0


def test_scenarios_have_info():
    for name in robocover.scenarios():
        info = robocover.scenario_info(name)
        assert info["default_robots"] >= 1 and info["description"]
        x0, y0, x1, y1 = info["start_zone"]
        assert x1 > x0 and y1 > y0
    assert robocover.scenario_info("random")["procedural"] is True


@pytest.mark.parametrize("n", [1, 16])
def test_team_sizes(n):
    env = robocover.parallel_env(scenario="warehouse", n_robots=n)
    env.reset(seed=0)
    assert len(env.agents) == n


BILLION_LAUGHS = "a: &a [x, x, x, x, x, x, x, x, x]\n" + "".join(
    f"{chr(98 + i)}: &{chr(98 + i)} [{', '.join(['*' + chr(97 + i)] * 9)}]\n" for i in range(8)
)


def test_yaml_aliases_are_refused_at_once(tmp_path):
    bomb = tmp_path / "bomb.yaml"
    bomb.write_text(f"image: m.pgm\nresolution: 0.5\norigin: [0, 0, 0]\n{BILLION_LAUGHS}")
    with pytest.raises(robocover.MapError, match="anchors are not accepted"):
        robocover.load_map(bomb)
    anchored = tmp_path / "anchored.yaml"
    anchored.write_text("image: &i m.pgm\nresolution: 0.5\norigin: [0, 0, 0]\n")
    with pytest.raises(robocover.MapError, match="anchors are not accepted"):
        robocover.load_map(anchored)


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs FIFOs")
def test_special_files_are_refused_before_reading(tmp_path):
    fifo = tmp_path / "map.pgm"
    os.mkfifo(fifo)
    with pytest.raises(robocover.MapError, match="not a regular file"):
        robocover.load_map(fifo)
    folder = tmp_path / "folder.pgm"
    folder.mkdir()
    with pytest.raises(robocover.MapError, match="not a regular file"):
        robocover.load_map(folder)
    for device in ("/dev/zero", "/dev/urandom"):
        yaml = tmp_path / "dev.yaml"
        yaml.write_text(f"image: {device}\nresolution: 0.5\norigin: [0, 0, 0]\n")
        with pytest.raises(robocover.MapError, match=f"{device}: not a regular file"):
            robocover.load_map(yaml)
    # The image path is resolved from the YAML's folder and shown so.
    yaml = tmp_path / "missing.yaml"
    yaml.write_text("image: sub/none.pgm\nresolution: 0.5\norigin: [0, 0, 0]\n")
    with pytest.raises(FileNotFoundError, match=str(tmp_path / "sub" / "none.pgm")):
        robocover.load_map(yaml)


def test_oversized_map_files_are_refused(tmp_path):
    big = tmp_path / "big.yaml"
    big.write_text("image: m.pgm\nresolution: 0.5\norigin: [0, 0, 0]\n" + "#" * (1 << 20))
    with pytest.raises(robocover.MapError, match="larger than 1 MiB"):
        robocover.load_map(big)


def test_random_halls_take_a_size():
    env = robocover.parallel_env(scenario="random", map_size=50, n_robots=8)
    env.reset(seed=3)
    assert env.unwrapped.map.grid.shape == (100, 100)
    # The start strip stretches with the hall.
    assert env.unwrapped.poses()[:, 0].max() <= 49.0
    default = robocover.parallel_env(scenario="random")
    sized = robocover.parallel_env(scenario="random", map_size=20)
    default.reset(seed=5)
    sized.reset(seed=5)
    assert np.array_equal(default.unwrapped.map.grid, sized.unwrapped.map.grid)
    assert np.array_equal(default.unwrapped.poses(), sized.unwrapped.poses())
    with pytest.raises(robocover.ConfigError, match="maze has a fixed map"):
        robocover.parallel_env(scenario="maze", map_size=30)
    with pytest.raises(robocover.ConfigError, match=r"map_size must be in \[10, 100\] m"):
        robocover.parallel_env(scenario="random", map_size=5)


def test_scan_ranges_end_on_wall_faces_and_refuse_bad_input():
    grid = np.zeros((10, 10), np.uint8)
    grid[[0, -1], :] = grid[:, [0, -1]] = 1
    m = robocover.Map(grid, resolution=0.5)
    # From the room's middle the inner wall faces are 2 m away; 1 m of
    # range sees nothing.
    r = m.scan(np.array([[2.5, 2.5, 0.0, 9.0]]), np.array([0.0, np.pi / 2]), 10.0)
    assert r.dtype == np.float32 and r.shape == (1, 2)
    np.testing.assert_array_equal(r, [[2.0, 2.0]])
    assert np.isinf(m.scan(np.array([[2.5, 2.5, 0.0]]), np.array([0.0]), 1.0)).all()
    for poses, angles, range_max, message in [
        (np.zeros((1, 2)), np.zeros(1), 10.0, "x, y and theta"),
        (np.full((1, 3), np.nan), np.zeros(1), 10.0, "finite"),
        (np.zeros((1, 3)), np.array([np.inf]), 10.0, "finite"),
        (np.zeros((1, 3)), np.zeros(1), 0.0, "range_max"),
        (np.zeros((1, 3)), np.zeros(1), float("nan"), "range_max"),
    ]:
        with pytest.raises(robocover.ConfigError, match=message):
            m.scan(poses, angles, range_max)
