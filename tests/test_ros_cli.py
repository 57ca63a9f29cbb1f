"""The ROS commands: run --bag, record, render of a bag, ros without rclpy,
and their bad input (one line, exit code 2, nothing half-written)."""

from __future__ import annotations

import subprocess
import sys
import time

import pytest
from robocover.cli import main

for extra in ("rosbags", "mcap", "mcap_ros2", "foxglove"):
    pytest.importorskip(extra, reason='needs the ros extra: pip install ".[ros]"')

from mcap.writer import Writer  # noqa: E402
from PIL import Image  # noqa: E402

RUN = ["--steps", "4", "--video", "none", "--no-compare", "--quiet"]
MCTS = ["--policy", "mcts", "--iterations", "40", "--time-limit", "0.5"]


def fails(capsys, argv: list[str], *words: str) -> str:
    with pytest.raises(SystemExit) as exit_:
        main(argv)
    assert exit_.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    for word in words:
        assert word in err, err
    return err


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("cli")
    bag = tmp / "run.mcap"
    assert main(["run", *MCTS, *RUN, "--out", str(tmp / "run"), "--bag", str(bag)]) == 0
    return tmp, bag


def test_a_run_folder_records_to_the_same_bag(recorded):
    tmp, bag = recorded
    again = tmp / "again.mcap"
    assert main(["record", str(tmp / "run"), str(again)]) == 0
    # The same messages, byte for byte: plans rebuilt from the recorded lines.
    assert again.read_bytes() == bag.read_bytes()
    assert sorted(p.name for p in tmp.iterdir()) == ["again.mcap", "run", "run.mcap"]


def test_a_bag_written_in_the_background_passes_its_errors_back(tmp_path):
    from robocover.errors import RobocoverError
    from robocover.ros.bag import BagInBackground

    with BagInBackground(tmp_path, tmp_path / "x.mcap", 2.0, 0.0) as writer:
        with pytest.raises(RobocoverError, match="not a run directory") as raised:
            writer.result()
    assert "\n" not in str(raised.value)
    assert list(tmp_path.iterdir()) == []


def writing(folder) -> bool:
    return any(p.stat().st_size > 0 for p in folder.iterdir())


def test_a_run_that_fails_while_its_bag_is_written_leaves_no_bag(tmp_path):
    from robocover.ros.bag import BagInBackground

    # Long enough that its bag takes a while to write.
    run = ["run", "--policy", "greedy", "--steps", "80", "--video", "none", "--no-compare"]
    assert main([*run, "--quiet", "--out", str(tmp_path / "run")]) == 0
    bags = tmp_path / "bags"
    bags.mkdir()
    with pytest.raises(KeyboardInterrupt):
        with BagInBackground(tmp_path / "run", bags / "x.mcap", 2.0, 0.0) as writer:
            # Stopped mid-write: once its partial file has its header.
            deadline = time.monotonic() + 60
            while not writing(bags) and time.monotonic() < deadline:
                time.sleep(0.001)
            assert writing(bags)
            raise KeyboardInterrupt
    # The writer was stopped, not left to finish, and took its partial file.
    assert writer.process.returncode is not None
    assert list(bags.iterdir()) == []


def test_render_draws_a_bag_with_its_stamps(recorded, capsys):
    tmp, bag = recorded
    out = tmp / "video.gif"
    assert main(["render", str(bag), "--out", str(out)]) == 0
    assert "drew 9 frames" in capsys.readouterr().out  # 4 steps at 2 Hz
    with Image.open(out) as gif:
        assert gif.n_frames == 9
    assert not [p for p in tmp.iterdir() if p.name.startswith(".")]


def test_bad_bags_are_one_line_each(recorded, tmp_path, capsys):
    _, bag = recorded
    truncated = tmp_path / "truncated.mcap"
    truncated.write_bytes(bag.read_bytes()[: bag.stat().st_size // 2])
    fails(capsys, ["render", str(truncated)], "not a complete MCAP file")
    foreign = tmp_path / "foreign.mcap"
    foreign.write_bytes(b"\x89PNG\r\n\x1a\n" + bytes(200))
    fails(capsys, ["render", str(foreign)], "not a complete MCAP file")
    other = tmp_path / "other.mcap"
    with open(other, "wb") as f:
        w = Writer(f)
        w.start(profile="ros2")
        schema = w.register_schema("std_msgs/msg/String", "ros2msg", b"string data")
        w.register_channel("/chatter", "cdr", schema)
        w.finish()
    fails(capsys, ["render", str(other)], "not a robocover bag", "/coverage/robot_states")
    fails(capsys, ["render", str(tmp_path / "missing.mcap")], "no such bag file")
    assert not (tmp_path / "truncated.gif").exists()


def test_unwritable_outputs_fail_before_the_run(recorded, tmp_path, capsys):
    tmp, _ = recorded
    fails(capsys, ["run", *RUN, "--bag", str(tmp_path / "no" / "dir" / "x.mcap")], "cannot write")
    fails(capsys, ["record", str(tmp / "run"), str(tmp_path)], "is a directory")
    fails(capsys, ["record", str(tmp_path), str(tmp_path / "x.mcap")], "not a run directory")
    fails(capsys, ["run", *RUN, "--bag", str(tmp_path / "x.mcap"), "--rate", "0"], "rate")
    assert list(tmp_path.iterdir()) == []


def test_serve_on_a_port_in_use_is_one_line(capsys):
    from robocover.ros.serve import LiveServer

    held = LiveServer({"/map": "nav_msgs/msg/OccupancyGrid"}, port=0)
    try:
        fails(capsys, ["serve", "--port", str(held.port)], "cannot serve", "in use")
    finally:
        held.stop()


def test_the_ros_node_without_rclpy_says_what_is_missing():
    # No ROS here (CI has none): one line, what is missing and how to get it.
    done = subprocess.run(
        [sys.executable, "-m", "robocover.ros.node", "--episodes", "1"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert done.returncode == 2
    assert done.stderr.count("\n") == 1 and "rclpy" in done.stderr and "ROS 2" in done.stderr
    assert "Traceback" not in done.stderr


def test_robocover_ros_without_the_extra_says_how_to_install_it():
    code = (
        "import sys; sys.modules['rosbags'] = None\n"
        "try:\n    import robocover.ros\n"
        "except ImportError as err:\n    print(err)\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert 'pip install "robocover[ros]"' in done.stdout, done.stdout + done.stderr
