"""Every malformed input is a ValueError (a robocover error) that names the problem."""

import contextlib
import math
import os
import subprocess
import sys
import threading
import time

import numpy as np
import pytest
import robocover
from robocover import ActionError, ConfigError, MapError, StartError


def room(rows=12, cols=12):
    g = np.zeros((rows, cols), np.uint8)
    g[0, :] = g[-1, :] = g[:, 0] = g[:, -1] = 1
    return g


@pytest.mark.parametrize(
    "grid, message",
    [
        (np.full((6, 6), np.nan), "NaN"),
        (np.array([["a", "b"], ["c", "d"]]), "dtype"),
        (np.zeros((2, 3), complex), "dtype"),
        (np.zeros(10, np.uint8), "2-D"),
        (np.zeros((3, 3, 3), np.uint8), "2-D"),
        (np.zeros((0, 4), np.uint8), "empty"),
        (np.ones((5, 5), np.uint8), "no free cell"),
        (np.full((5, 5), 255, np.uint8), "no free cell"),
        (np.array([[0, 0], [7, 0]]), "value 7"),
        (np.array([[0.0, 0.5], [1.0, 0.0]]), "value 0.5"),
        (np.array([[0, -1], [0, 0]]), "value -1"),
    ],
)
def test_malformed_maps(grid, message):
    with pytest.raises(MapError, match=message):
        robocover.parallel_env(map=grid)


def test_map_class_checks_like_the_env():
    with pytest.raises(MapError, match="NaN"):
        robocover.Map(np.full((3, 3), np.nan))
    assert robocover.Map(np.zeros((3, 3))).grid.dtype == np.uint8


def test_sensor_range_beyond_the_tables_is_refused():
    # Within the range domain, but past what the tables hold at 0.5 m cells.
    with pytest.raises(ConfigError, match="at most 127"):
        robocover.parallel_env(sensor_range=80.0)


def test_huge_maps_are_refused_with_advice():
    with pytest.raises(MapError, match="coarser resolution"):
        robocover.parallel_env(map=np.zeros((1100, 1000), np.uint8), sensor="footprint")


def test_map_errors_are_value_errors():
    assert issubclass(MapError, ValueError) and issubclass(MapError, robocover.RobocoverError)
    with pytest.raises(ValueError):
        robocover.Map(np.zeros((2, 2), np.uint8), resolution=-1.0)
    with pytest.raises(ValueError, match="resolution"):
        robocover.Map(np.zeros((2, 2), np.uint8), resolution=float("nan"))
    with pytest.raises(ValueError, match="yaw"):
        robocover.Map(np.zeros((2, 2), np.uint8), origin=(0.0, 0.0, 0.5))


def test_bad_map_files(tmp_path):
    with pytest.raises(FileNotFoundError):
        robocover.load_map(tmp_path / "missing.yaml")
    with pytest.raises(FileNotFoundError):
        robocover.parallel_env(map=tmp_path / "missing.npy")
    (tmp_path / "bad.yaml").write_text("image: nothing.pgm\norigin: [0, 0, 0]\n")
    with pytest.raises(MapError, match="resolution"):
        robocover.load_map(tmp_path / "bad.yaml")
    (tmp_path / "junk.png").write_bytes(b"not an image")
    with pytest.raises(MapError, match="PGM"):
        robocover.load_map(tmp_path / "junk.png")
    with pytest.raises(MapError, match="file type"):
        robocover.load_map(tmp_path / "map.bmp")
    (tmp_path / "m.yaml").write_text(
        "image: m.pgm\nresolution: 0.5\norigin: [0, 0, 0]\nmode: scale\n"
    )
    with pytest.raises(MapError, match="trinary"):
        robocover.load_map(tmp_path / "m.yaml")
    with pytest.raises(MapError, match="robocover.Map"):
        robocover.parallel_env(map=42)


def test_bad_npy_files(tmp_path):
    (tmp_path / "garbage.npy").write_bytes(b"garbage\n")
    np.save(tmp_path / "objects.npy", np.array([[None, 1]], dtype=object), allow_pickle=True)
    np.save(tmp_path / "whole.npy", np.zeros((40, 40), np.uint8))
    data = (tmp_path / "whole.npy").read_bytes()
    (tmp_path / "truncated.npy").write_bytes(data[: len(data) // 2])
    # A well-formed header that claims 10^10 cells, over a few bytes of data.
    with open(tmp_path / "huge.npy", "wb") as f:
        header = {"descr": "|u1", "fortran_order": False, "shape": (100_000, 100_000)}
        np.lib.format.write_array_header_1_0(f, header)
        f.write(bytes(16))
    for name in ("garbage", "objects", "truncated", "huge"):
        with pytest.raises(MapError, match=f"{name}.npy: not a readable .npy grid"):
            robocover.load_map(tmp_path / f"{name}.npy")
    np.savez(tmp_path / "archive.npz", grid=np.zeros((4, 4), np.uint8))
    (tmp_path / "archive.npz").rename(tmp_path / "archive.npy")
    with pytest.raises(MapError, match=r"archive.npy: not a readable .npy grid \(an .npz"):
        robocover.load_map(tmp_path / "archive.npy")
    np.save(tmp_path / "big.npy", np.zeros((5000, 5000), np.uint8))
    with pytest.raises(MapError, match="big.npy: map grid of 5000 x 5000 cells is larger"):
        robocover.load_map(tmp_path / "big.npy")
    (tmp_path / "folder.npy").mkdir()
    os.mkfifo(tmp_path / "fifo.npy")
    with pytest.raises(MapError, match="fifo.npy: not a regular file"):
        robocover.load_map(tmp_path / "fifo.npy")
    with pytest.raises(MapError, match="folder.npy: not a regular file"):
        robocover.load_map(tmp_path / "folder.npy")


@pytest.mark.parametrize(
    "starts, message",
    [
        ([(0.25, 3.0, 0.0)], "inside an obstacle"),
        ([(3.0, 3.0, 0.0), (30.0, 3.0, 0.0)], "outside the map"),
        ([(3.0, 3.0, 0.0), (3.2, 3.0, 0.0)], "apart"),
        ([(math.nan, 3.0, 0.0)], "not finite"),
        ([(3.0, 3.0)], r"\(x, y, theta\)"),
        ("nonsense", "starts must be"),
        ([], r"n_robots must be in \[1, 64\], got 0"),
    ],
)
def test_bad_starts(starts, message):
    with pytest.raises(StartError, match=message):
        robocover.parallel_env(map=room(), starts=starts)


def test_bad_team_sizes():
    with pytest.raises(StartError, match="n_robots"):
        robocover.parallel_env(n_robots=0)
    with pytest.raises(StartError, match="n_robots"):
        robocover.parallel_env(n_robots=65)
    with pytest.raises(StartError, match="integer"):
        robocover.parallel_env(n_robots="3")
    with pytest.raises(StartError, match="2 start poses"):
        robocover.parallel_env(n_robots=3, starts=[(3.0, 3.0, 0.0), (5.0, 3.0, 0.0)])
    # 16 free cells cannot hold 40 robots whatever start poses are drawn (in
    # the 100 cells of room() a lucky draw placed them about once in 600).
    with pytest.raises(StartError, match="could not place 40 robots"):
        robocover.parallel_env(map=room(6, 6), n_robots=40)


@pytest.mark.parametrize(
    "config, message",
    [
        ({"sensor_range": math.nan}, "sensor_range must be a finite number"),
        ({"sensor_range": math.inf}, "sensor_range must be a finite number"),
        ({"robot_radius": -0.1}, r"robot_radius must be in \[0.01, 10\] m, got -0.1"),
        ({"robot_radius": 1e-300}, r"robot_radius must be in \[0.01, 10\] m, got 1e-300"),
        ({"sensor_range": 400.0}, r"sensor_range must be in \[0.1, 100\] m, got 400"),
        ({"fov_deg": 1e-300}, r"fov_deg must be in \[1, 360\] degrees"),
        ({"v_max": 300.0}, r"v_max must be in \(0, 20\] m/s, got 300"),
        ({"v_max": 2.0**64}, r"v_max must be in \(0, 20\] m/s, got 1.8446744073709552e19"),
        ({"omega_max": 1e300}, r"omega_max must be in \(0, 20\] rad/s, got 1e300"),
        ({"decel": 1e300}, "decel must be in"),
        ({"dt": 1e3}, r"dt must be in \[0.001, 10\] s, got 1000"),
        ({"v_max": 20.0, "dt": 5.0}, r"travel of one step\) must be <= 10 m, got 100"),
        ({"accel_table": [(i * 0.1, 1.0) for i in range(100)]}, "1 to 64"),
        ({"fov_deg": 400.0}, "fov_deg"),
        ({"k": 0}, r"k must be in \[1, 254\]"),
        ({"k": "2"}, "k must be an integer"),
        ({"k": 2.5}, "k must be an integer"),
        ({"target": 1.5}, "target"),
        ({"v_max": True}, "v_max must be a number"),
        ({"dt": 0.0}, r"dt must be in \[0.001, 10\] s, got 0"),
        ({"comm_range": -5.0}, "comm_range"),
        ({"sensor": "sonar"}, "sensor must be"),
        ({"action_set": "all"}, "action_set"),
        ({"obs_mode": "image"}, "obs_mode"),
        ({"accel_table": [(0.5, 1.0), (0.2, 1.0)]}, "increasing"),
        ({"max_cycles": 0}, "max_cycles"),
        ({"max_cycles": 2.0}, "max_cycles must be an integer"),
        ({"time_penalty": math.nan}, "time_penalty"),
        ({"no_such_key": 1}, "unknown config key 'no_such_key'|unknown config key \"no_such_key\""),
        ({"scenario": "moon"}, "unknown scenario"),
        ({"render_mode": "rgb"}, "render_mode"),
    ],
)
def test_bad_config(config, message):
    with pytest.raises(ConfigError, match=message):
        robocover.parallel_env(**config)


def test_bad_seeds():
    env = robocover.parallel_env()
    with pytest.raises(ConfigError, match="seed"):
        env.reset(seed=-1)
    with pytest.raises(ConfigError, match="seed"):
        env.reset(seed="1")
    with pytest.raises(ConfigError, match="seed"):
        env.reset(seed=2**64)


@pytest.mark.parametrize(
    "actions, message",
    [
        ({"robot_0": 0, "robot_1": 0, "robot_2": 3}, r"robot_2: action 3 is outside Discrete\(3\)"),
        (
            {"robot_0": -1, "robot_1": 0, "robot_2": 0},
            r"robot_0: action -1 is outside Discrete\(3\)",
        ),
        (
            {"robot_0": 0, "robot_1": 0, "robot_2": 0, "robot_9": 0},
            "unknown agents \\['robot_9'\\]",
        ),
        ({"robot_0": 0, "robot_1": 0}, "no action for \\['robot_2'\\]"),
        ({"robot_0": 0.0, "robot_1": 0, "robot_2": 0}, "robot_0: action must be an integer"),
        ({"robot_0": "0", "robot_1": 0, "robot_2": 0}, "robot_0: action must be an integer"),
        ({"robot_0": None, "robot_1": 0, "robot_2": 0}, "robot_0: action must be an integer"),
        ({"robot_0": True, "robot_1": 0, "robot_2": 0}, "robot_0: action must be an integer"),
        (
            {"robot_0": 2**70, "robot_1": 0, "robot_2": 0},
            r"robot_0: action 1180591620717411303424 is outside Discrete\(3\)",
        ),
        ([0, 0, 0], "must be a dict"),
    ],
)
def test_bad_actions(warehouse, actions, message):
    with pytest.raises(ActionError, match=message):
        warehouse.step(actions)


def test_numpy_integer_actions_are_accepted(warehouse):
    warehouse.step({"robot_0": np.int64(1), "robot_1": np.int32(0), "robot_2": np.array(2)})


def test_stepping_a_finished_episode(warehouse):
    warehouse.max_cycles = 1
    warehouse.step(dict.fromkeys(warehouse.agents, 0))
    assert warehouse.agents == []
    with pytest.raises(ActionError, match="reset"):
        warehouse.step({})


def test_masked_action_runs_as_hold_and_is_flagged():
    # Facing the west wall from 0.9 m: every forward move (0.25 m or more from rest) hits it.
    env = robocover.parallel_env(map=room(), starts=[(0.9, 3.0, math.pi)], action_set="raw")
    _, infos = env.reset(seed=0)
    mask = infos["robot_0"]["action_mask"]
    assert mask[0] == 0 and mask[7] == 1
    before = env.poses().copy()
    _, _, _, _, infos = env.step({"robot_0": 0})
    assert infos["robot_0"]["masked_action"] is True
    assert np.array_equal(env.poses(), before), "hold keeps the robot where it was"
    assert env.metrics()["masked_actions"] == 1
    _, _, _, _, infos = env.step({"robot_0": 9})
    assert infos["robot_0"]["masked_action"] is False
    assert env.poses()[0, 2] != before[0, 2], "turning in place changes the heading"


@pytest.mark.parametrize(
    "make, message",
    [
        (lambda: robocover.parallel_env(render_scale=65), r"render_scale must be in \[1, 64\]"),
        (lambda: robocover.parallel_env(render_scale=2.0), "render_scale must be an integer"),
        (lambda: robocover.parallel_env(scenario=5), "scenario must be a scenario name"),
        (lambda: robocover.parallel_env(max_cycles=2**70), r"max_cycles must be in \[1, "),
        (lambda: robocover.VectorEnv(2, threads=2000), r"threads must be in \[1, 1024\]"),
        (lambda: robocover.VectorEnv(0), r"num_envs must be in \[1, 65536\], got 0"),
        (lambda: robocover.VectorEnv(10**7), r"num_envs must be in \[1, 65536\], got 10000000"),
        (lambda: robocover.VectorEnv(2**40), r"num_envs must be in \[1, 65536\]"),
        (
            lambda: robocover.VectorEnv(60_000, scenario="open", n_robots=64),
            r"need about \d+ MiB of state and output buffers \(limit 3072 MiB\)",
        ),
        (lambda: robocover.VectorEnv(2, obs_mode="dict"), 'obs_mode must be "vector"'),
        (lambda: robocover.VectorEnv(2).metrics(2), r"env index must be in \[0, 1\]"),
        (lambda: robocover.VectorEnv(2).reset(seed=-1), "seed must be in"),
        (lambda: robocover.parallel_env().reset(seed=True), "seed must be an integer"),
        (lambda: setattr(robocover.parallel_env(), "max_cycles", 0), "max_cycles must be in"),
    ],
)
def test_the_engine_checks_every_domain(make, message):
    with pytest.raises(ConfigError, match=message):
        make()


def test_seed_domain_is_every_64_bit_integer():
    env = robocover.parallel_env()
    env.reset(seed=2**64 - 1)
    with pytest.raises(ConfigError, match="seed must be in"):
        env.reset(seed=2**64)


def test_vector_step_before_reset_is_refused():
    envs = robocover.VectorEnv(2, seed=0)
    with pytest.raises(robocover.ActionError, match="reset"):
        envs.step(np.zeros((2, 3), np.int64))
    envs.reset(seed=0)
    envs.step(np.zeros((2, 3), np.int64))


def test_a_seed_keyword_says_where_seeds_go():
    with pytest.raises(robocover.ConfigError, match=r"reset\(seed="):
        robocover.parallel_env(seed=3)


# Each case in a child process whose address space is limited to 4 GiB:
# what the checks let through must then allocate, and what they refuse must
# be refused before anything large is allocated. A case prints the class of
# the error it got; an abort would end the child without a line.
HOSTILE = {
    "batch": ("robocover.VectorEnv(65536, scenario='warehouse', n_robots=16)", "ConfigError"),
    "wide batch": ("robocover.VectorEnv(60000, scenario='open', n_robots=64)", "ConfigError"),
    "uint8 grid": ("robocover.parallel_env(map=np.zeros((20000, 20000), np.uint8))", "MapError"),
    "float grid": ("robocover.parallel_env(map=np.zeros((20000, 20000), np.float32))", "MapError"),
    "tables": (
        "robocover.parallel_env(map=np.zeros((300, 300), np.uint8), sensor_range=30.0)",
        "MapError",
    ),
    "billion laughs": ("robocover.load_map(sys.argv[2] + '/bomb.yaml')", "MapError"),
    "device image": ("robocover.load_map(sys.argv[2] + '/zero.yaml')", "MapError"),
    "v_max": ("robocover.parallel_env(v_max=300)", "ConfigError"),
    "dt": ("robocover.parallel_env(dt=1e3)", "ConfigError"),
    "long range": (
        "robocover.parallel_env(map=np.zeros((300, 300), np.uint8), sensor_range=63.5)",
        "MapError",
    ),
    "2**40 envs": ("robocover.VectorEnv(2**40)", "ConfigError"),
    "threads": ("robocover.VectorEnv(4, threads=10**5)", "ConfigError"),
    "resolution": ("robocover.Map(np.zeros((8, 8), np.uint8), resolution=1e154)", "MapError"),
    "accel_table": (
        "robocover.parallel_env(accel_table=[(0.1 * i, 1.0) for i in range(100_000)])",
        "ConfigError",
    ),
    "tiny fov": ("robocover.parallel_env(fov_deg=1e-300)", "ConfigError"),
}

CHILD = """
import resource, sys
resource.setrlimit(resource.RLIMIT_AS, (4 << 30, 4 << 30))
import numpy as np, robocover
try:
    exec(sys.argv[1])
    print("accepted")
except (ValueError, MemoryError) as e:
    print(type(e).__name__)
"""


@pytest.mark.parametrize("case", list(HOSTILE))
def test_hostile_input_fails_cleanly_in_a_4_gib_address_space(case, tmp_path):
    from test_maps import BILLION_LAUGHS

    (tmp_path / "bomb.yaml").write_text(
        f"image: m.pgm\nresolution: 0.5\norigin: [0, 0, 0]\n{BILLION_LAUGHS}"
    )
    (tmp_path / "zero.yaml").write_text("image: /dev/zero\nresolution: 0.5\norigin: [0, 0, 0]\n")
    code, error = HOSTILE[case]
    # Well within the 10 s a refusal may take, even on a loaded machine.
    child = subprocess.run(
        [sys.executable, "-c", CHILD, code, str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=30,
    )
    assert child.stdout.split() == [error], child.stderr[-2000:]


def test_a_batch_the_checks_let_through_runs_in_a_4_gib_address_space():
    code = (
        "v = robocover.VectorEnv(65536, scenario='warehouse', threads=2); v.reset(seed=0)\n"
        "for _ in range(3): v.step(np.zeros((65536, 3), np.int64))"
    )
    child = subprocess.run(
        [sys.executable, "-c", CHILD, code], capture_output=True, text=True, timeout=300
    )
    assert child.stdout.split() == ["accepted"], child.stderr[-2000:]


@contextlib.contextmanager
def stepped_elsewhere():
    """A 20,000-env vector (steps of about a third of a second) that another
    thread steps five times while the block runs; yields it and its actions."""
    vec = robocover.VectorEnv(20_000, scenario="warehouse", threads=1)
    vec.reset(seed=0)
    actions = np.zeros((20_000, 3), np.int64)
    stepping = threading.Thread(target=lambda: [vec.step(actions) for _ in range(5)])
    stepping.start()
    time.sleep(0.3)
    try:
        yield vec, actions
    finally:
        stepping.join()


def test_an_env_used_from_two_threads_at_once_says_so():
    env = robocover.parallel_env(scenario="warehouse", n_robots=3)
    env.reset(seed=0)
    policy = robocover.MCTSPolicy(iterations=10**9, time_limit=1.0, threads=1, seed=0)
    searching = threading.Thread(target=policy.act, args=(env,))
    searching.start()
    time.sleep(0.3)
    # The search reads the env for a second yet; stepping it meanwhile is refused.
    with pytest.raises(robocover.ConcurrentUseError, match="two threads at once"):
        env.step(robocover.GreedyPolicy().act(env))
    searching.join()
    with stepped_elsewhere() as (vec, actions):
        with pytest.raises(robocover.ConcurrentUseError, match="VectorEnv is in use"):
            vec.step(actions)
    assert issubclass(robocover.ConcurrentUseError, RuntimeError)


def test_reading_an_env_while_another_thread_steps_it_says_so():
    with stepped_elsewhere() as (vec, _):
        with pytest.raises(robocover.ConcurrentUseError, match="two threads at once"):
            vec.metrics(0)
    assert vec.metrics(0)["steps"] == 5


def test_policies_name_what_they_were_given():
    for policy in (robocover.GreedyPolicy(), robocover.SweepPolicy(), robocover.MCTSPolicy()):
        with pytest.raises(TypeError, match="got NoneType"):
            policy.act(None)
        with pytest.raises(TypeError, match="got VectorEnv"):
            policy.act(robocover.VectorEnv(2))
        with pytest.raises(ActionError, match=r"call env.reset\(\) before act\(\)"):
            policy.act(robocover.parallel_env())
    gym_env = pytest.importorskip("gymnasium").make("robocover/Coverage-v0")
    with pytest.raises(TypeError, match="got CoverageGymEnv"):
        robocover.GreedyPolicy().act(gym_env)
    for name in ("reuse", "finish_check"):
        with pytest.raises(ConfigError, match=f"{name} must be True or False, got 'yes'"):
            robocover.MCTSPolicy(**{name: "yes"})
        with pytest.raises(ConfigError, match=f"{name} must be True or False, got 1"):
            robocover.MCTSPolicy(**{name: 1})
    # numpy's booleans are booleans (a config read from an array, say).
    policy = robocover.MCTSPolicy(iterations=10, reuse=np.True_, finish_check=np.False_)
    env = robocover.parallel_env()
    env.reset(seed=0)
    assert set(policy.act(env)) == set(env.agents)


def test_env_edges_say_what_is_wrong():
    env = robocover.parallel_env()
    with pytest.raises(ActionError, match=r"call reset\(\) before the first step\(\)"):
        env.step({a: 0 for a in env.possible_agents})
    env.reset(seed=0)
    with pytest.raises(ActionError, match=r"unknown agents \[0, 1, 2\]"):
        env.step({0: 0, 1: 0, 2: 0})
    vec = robocover.RobotVecEnv(2)
    vec.reset()
    with pytest.raises(ActionError, match=r"shape \(6,\), got shape \(5,\)"):
        vec.step_async(np.zeros(5, np.int64))
    with pytest.raises(MapError, match=r"origin must be three numbers \(x, y, yaw\), got \(0, 0\)"):
        robocover.Map(np.zeros((4, 4), np.uint8), resolution=0.5, origin=(0, 0))
