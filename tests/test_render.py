import json
import os
import shutil
import subprocess
import sys

os.environ.setdefault("MPLBACKEND", "Agg")

import imageio.v3 as iio
import numpy as np
import pytest
import robocover
from pettingzoo.test import render_test
from robocover.cli import main
from robocover.record import CAPTION_PX
from robocover.render_colours import CELL_COLOURS, ROBOT_COLOURS


def test_render_test_over_every_mode():
    render_test(lambda render_mode=None: robocover.env(render_mode=render_mode))


def test_frames_show_the_robots_where_they_are():
    env = robocover.parallel_env(render_mode="rgb_array", render_scale=6)
    env.reset(seed=3)
    for _ in range(4):
        env.step(dict.fromkeys(env.agents, 0))
    frame = env.render()
    assert frame.shape == (40 * 6, 40 * 6, 3) and frame.dtype == np.uint8
    for i, (x, y) in enumerate(env.poses()[:, :2]):
        px, py = int(x / 0.5 * 6), int(frame.shape[0] - y / 0.5 * 6)
        # The robot's disc is drawn in its colour around its centre (the
        # heading tick is white, so look at the pixel just behind it).
        theta = env.poses()[i, 2]
        bx, by = int(px - 2 * np.cos(theta)), int(py + 2 * np.sin(theta))
        assert tuple(frame[by, bx]) == ROBOT_COLOURS[i], (i, frame[by, bx])


def test_the_cell_legend_names_the_frame_colours():
    env = robocover.parallel_env(scenario="office", render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render().reshape(-1, 3)
    legend = {rgb for _, rgb in CELL_COLOURS}
    named = np.array([tuple(p) in legend for p in frame[::7]])
    # All but the robots, their swept cells and the outlines of what is left.
    assert named.mean() > 0.8
    assert len(legend) == len(CELL_COLOURS), "one colour per meaning"


def test_bad_render_scale():
    with pytest.raises(ValueError, match="render_scale"):
        robocover.parallel_env(render_mode="rgb_array", render_scale=0)


def test_run_writes_a_video_that_render_reproduces(tmp_path, capsys):
    out = tmp_path / "run"
    argv = [
        "run",
        "--scenario",
        "open",
        "--policy",
        "greedy",
        "--steps",
        "12",
        "--out",
        str(out),
        "--quiet",
    ]
    assert main(argv) == 0
    for name in ("metrics.json", "episode.npz", "run.json", "coverage.gif", "summary.png"):
        assert (out / name).exists(), name
    frames = iio.imread(out / "coverage.gif", index=None)
    assert frames.shape[0] == 13, "the first scan and 12 steps"
    # Each frame: the map (40 x 40 cells at 8 px), and its caption below.
    assert frames.shape[1:3] == (320 + CAPTION_PX, 320)
    captions = frames[:, 320:]
    assert (captions.min(axis=(1, 2, 3)) < 128).all(), "every caption has text"
    assert not np.array_equal(captions[0], captions[-1]), "the caption follows the run"
    original = frames.copy()
    for argv, message in [
        (["--out", str(tmp_path / "v.png")], "ends in .gif or .mp4"),
        (["--out", str(tmp_path / "v.gif"), "--video", "mp4"], "does not end in .mp4"),
    ]:
        with pytest.raises(SystemExit) as stop:
            main(["render", str(out), *argv])
        assert stop.value.code == 2 and message in capsys.readouterr().err
    (out / "coverage.gif").unlink()
    assert main(["render", str(out)]) == 0
    assert np.array_equal(iio.imread(out / "coverage.gif", index=None), original)


def test_render_refuses_a_folder_that_is_no_run(tmp_path):
    with pytest.raises(SystemExit) as err:
        main(["render", str(tmp_path)])
    assert err.value.code == 2


def test_matplotlib_animation_of_a_run(tmp_path):
    out = tmp_path / "run"
    assert (
        main(
            [
                "run",
                "--scenario",
                "open",
                "--policy",
                "random",
                "--steps",
                "6",
                "--out",
                str(out),
                "--quiet",
                "--video",
                "none",
                "--no-compare",
            ]
        )
        == 0
    )
    assert not (out / "coverage.gif").exists()
    assert main(["render", str(out), "--style", "matplotlib"]) == 0
    frames = iio.imread(out / "animation.gif", index=None)
    assert frames.shape[0] == 7 and frames.shape[-1] in (3, 4)
    assert not np.array_equal(frames[0], frames[-1]), "the frames follow the run"
    meta = iio.immeta(out / "animation.gif")
    assert meta["duration"] == 200 and meta["loop"] == 0, "5 frames/s, looping"


def test_demo_end_to_end(tmp_path, capsys):
    out = tmp_path / "demo"
    assert main(["demo", "--iterations", "40", "--steps", "8", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "mcts policy" in text and "planning latency p50 / p99" in text
    assert iio.imread(out / "coverage.gif", index=None).shape[0] == 9
    assert (out / "summary.png").stat().st_size > 10_000


@pytest.fixture(scope="module")
def map_run(tmp_path_factory):
    """A short run on a map file, as ``robocover run --map`` records it."""
    folder = tmp_path_factory.mktemp("map_run")
    grid = np.zeros((16, 16), np.uint8)
    grid[0, :] = grid[-1, :] = grid[:, 0] = grid[:, -1] = 1
    np.save(folder / "room.npy", grid)
    out = folder / "run"
    argv = ["run", "--map", str(folder / "room.npy"), "--policy", "greedy", "--steps", "5"]
    assert main([*argv, "--out", str(out), "--quiet", "--no-compare"]) == 0
    return out


def render_cli(*argv):
    return subprocess.run(
        [sys.executable, "-m", "robocover.cli", "render", *map(str, argv)],
        capture_output=True,
        text=True,
    )


def one_line_exit_2(proc, message):
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2 and "Traceback" not in proc.stderr, proc.stderr
    assert len(lines) == 1 and message in lines[0], lines


def test_a_run_folder_opens_no_file_it_names_unless_trusted(map_run, tmp_path):
    run = tmp_path / "run"
    shutil.copytree(map_run, run)
    meta = json.loads((run / "run.json").read_text())
    meta["env"]["map"] = "/etc/passwd"
    (run / "run.json").write_text(json.dumps(meta))
    # The recorded grid stands in for the map file: the replay matches.
    assert render_cli(run).returncode == 0
    assert (run / "coverage.gif").exists()
    # Trusted, the named file is loaded, and it is no map.
    one_line_exit_2(render_cli(run, "--trust"), "/etc/passwd")


@pytest.mark.parametrize(
    "edit, message",
    [
        (lambda run: (run / "run.json").write_text("{not json"), "not valid JSON"),
        (lambda run: (run / "run.json").write_text("[1, 2]"), "'env' object"),
        (
            lambda run: (run / "run.json").write_text(
                json.dumps({"env": {"map": None, "shell": "rm -rf /"}, "seed": 0})
            ),
            "unknown env settings ['shell']",
        ),
        (
            lambda run: (run / "run.json").write_text(json.dumps({"env": {}, "seed": -3})),
            "seed must be an integer",
        ),
        (
            lambda run: (run / "episode.npz").write_bytes((run / "episode.npz").read_bytes()[:100]),
            "not a readable .npz file",
        ),
        (
            lambda run: np.savez(run / "episode.npz", actions=np.zeros((2, 3))),
            "'poses' missing",
        ),
    ],
)
def test_a_malformed_run_folder_is_one_line_and_exit_2(map_run, tmp_path, edit, message):
    run = tmp_path / "run"
    shutil.copytree(map_run, run)
    edit(run)
    one_line_exit_2(render_cli(run), message)


@pytest.mark.parametrize("fps", ["0", "-1", "nan", "fast"])
def test_render_refuses_a_bad_frame_rate(map_run, fps):
    proc = render_cli(map_run, "--fps", fps)
    assert proc.returncode == 2 and "--fps" in proc.stderr and "Traceback" not in proc.stderr


def test_run_checks_its_output_folder_before_planning(tmp_path):
    taken = tmp_path / "file"
    taken.write_text("")
    proc = subprocess.run(
        [sys.executable, "-m", "robocover.cli", "run", "--out", str(taken), "--quiet"],
        capture_output=True,
        text=True,
    )
    one_line_exit_2(proc, "exists and is not a folder")
    assert "robocover: mcts policy" not in proc.stdout, "nothing was planned"
