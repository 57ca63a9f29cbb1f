import os

os.environ.setdefault("MPLBACKEND", "Agg")

import imageio.v3 as iio
import numpy as np
import pytest
import robocover
from pettingzoo.test import render_test
from robocover.cli import main
from robocover.render_colours import ROBOT_COLOURS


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
    original = frames.copy()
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
