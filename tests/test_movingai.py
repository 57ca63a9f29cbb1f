"""MovingAI .map files: terrain, orientation, resolution, the env and CLI
reading them, and malformed files named by line. Every map is written by
the test itself."""

import subprocess
import sys

import pytest
import robocover
from robocover.movingai import load_movingai

ROOM = """type octile
height 4
width 6
map
@@@@@@
@.GST@
@..WO@
@@@@@@
"""


def write(tmp_path, text, name="m.map", newline="\n"):
    path = tmp_path / name
    path.write_bytes(text.replace("\n", newline).encode())
    return path


@pytest.mark.parametrize("newline", ["\n", "\r\n"])
def test_terrain_and_orientation(tmp_path, newline):
    m = robocover.load_map(write(tmp_path, ROOM, newline=newline), resolution=0.25)
    assert m.resolution == 0.25 and m.grid.shape == (4, 6)
    # The file's top row is the highest y: row 0 of the grid is its last line.
    assert m.grid[0].tolist() == [1] * 6
    # '.', 'G' and swamp 'S' are free; trees, water and out-of-bounds blocked.
    assert m.grid[2].tolist() == [1, 0, 0, 0, 1, 1]
    assert m.grid[1].tolist() == [1, 0, 0, 1, 1, 1]
    assert m.width == 6 * 0.25 and m.height == 4 * 0.25


def test_default_resolution_and_origin(tmp_path):
    m = load_movingai(write(tmp_path, ROOM), origin=(1.0, 2.0, 0.0))
    assert m.resolution == 0.5 and tuple(m.origin) == (1.0, 2.0, 0.0)


def test_an_env_plays_on_a_map_file(tmp_path):
    rows = ["@" * 24] + ["@" + "." * 22 + "@"] * 18 + ["@" * 24]
    text = "type octile\nheight 20\nwidth 24\nmap\n" + "\n".join(rows) + "\n"
    path = write(tmp_path, text)
    env = robocover.parallel_env(map=str(path), n_robots=2, max_cycles=30)
    env.reset(seed=1)
    policy = robocover.GreedyPolicy()
    while env.agents:
        env.step(policy.act(env))
    metrics = env.metrics()
    assert metrics["coverable_cells"] > 0 and metrics["cpr"] > 0.5


def test_the_cli_runs_a_map_file(tmp_path):
    rows = ["@" * 16] + ["@" + "." * 14 + "@"] * 12 + ["@" * 16]
    path = write(tmp_path, "type octile\nheight 14\nwidth 16\nmap\n" + "\n".join(rows) + "\n")
    from robocover.cli import main

    out = tmp_path / "run"
    args = ["run", "--map", str(path), "--policy", "greedy", "--steps", "5", "--video", "none"]
    assert main([*args, "--robots", "1", "--out", str(out), "--quiet"]) == 0
    assert (out / "metrics.json").exists()


@pytest.mark.parametrize(
    ("text", "line", "message"),
    [
        ("type grid\nheight 1\nwidth 1\nmap\n.\n", 1, "expected 'type octile'"),
        ("type octile\nheight x\nwidth 1\nmap\n.\n", 2, "height must be a whole number"),
        ("type octile\nheight 1\nwidht 1\nmap\n.\n", 3, "expected 'width N'"),
        ("type octile\nheight 1\nwidth 1\nmaps\n.\n", 4, "expected 'map'"),
        ("type octile\nheight 0\nwidth 1\nmap\n", 2, "at least 1"),
        ("type octile\nheight 2\nwidth 3\nmap\n...\n..\n", 6, "expected 3 characters"),
        ("type octile\nheight 3\nwidth 2\nmap\n..\n..\n", 7, "expected 3 rows"),
        ("type octile\nheight 2\nwidth 3\nmap\n...\n.x.\n", 6, "column 2: unknown terrain 'x'"),
        ("type octile\nheight 5000\nwidth 5000\nmap\n", 2, "cell limit"),
        ("type octile\nheight 2\n", 3, "ends inside the header"),
    ],
)
def test_malformed_files_name_the_line(tmp_path, text, line, message):
    path = write(tmp_path, text)
    with pytest.raises(robocover.MapError) as err:
        robocover.load_map(path)
    assert f"line {line}:" in str(err.value) and message in str(err.value)
    assert str(path) in str(err.value)


def test_not_ascii_and_not_a_file(tmp_path):
    path = tmp_path / "m.map"
    path.write_bytes(b"type octile\nheight 1\nwidth 1\nmap\n\xff\n")
    with pytest.raises(robocover.MapError, match="line 5: not ASCII"):
        robocover.load_map(path)
    folder = tmp_path / "d.map"
    folder.mkdir()
    with pytest.raises(robocover.MapError, match="not a regular file"):
        robocover.load_map(folder)
    with pytest.raises(FileNotFoundError):
        robocover.load_map(tmp_path / "missing.map")


def test_a_malformed_map_is_one_cli_line(tmp_path):
    path = write(tmp_path, "type octile\nheight 2\nwidth 2\nmap\n..\n.?\n")
    proc = subprocess.run(
        [sys.executable, "-m", "robocover.cli", "run", "--map", str(path), "--out", str(tmp_path)],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "line 6: column 2: unknown terrain '?'" in lines[0]
