import json
import subprocess
import sys

import pytest
from robocover.cli import main

SECTION_8 = {
    "cpr",
    "coverage_k1",
    "steps_to_full",
    "overlap_max",
    "path_length",
    "makespan",
    "contacts",
}


def test_run_writes_metrics(tmp_path, capsys):
    assert (
        main(
            [
                "run",
                "--scenario",
                "open",
                "--policy",
                "random",
                "--steps",
                "15",
                "--out",
                str(tmp_path),
                "--quiet",
            ]
        )
        == 0
    )
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert SECTION_8 <= metrics.keys()
    assert metrics["steps"] == 15 and len(metrics["cpr_curve"]) == 16
    assert (tmp_path / "episode.npz").exists() and (tmp_path / "summary.png").exists()
    assert "CPR at k = 2" in capsys.readouterr().out


@pytest.mark.parametrize(
    "argv, message",
    [
        (["run", "--scenario", "moon"], "unknown scenario"),
        (["run", "--map", "/no/such/map.yaml"], "No such file"),
        (["run", "--robots", "0"], "argument --robots: must be at least 1, got 0"),
        (["run", "--robots", "65"], "n_robots"),
        (["run", "--robots", "abc"], "argument --robots: expected a whole number, got 'abc'"),
        (["run", "--rate", "nan"], "argument --rate: must be a finite number above 0, got nan"),
        (["run", "--start-time", "-1"], "argument --start-time: must be a finite number 0 or"),
        (["run", "--time-limit", "0"], "argument --time-limit: must be a finite number above 0"),
        (["run", "--seed", "-1"], "argument --seed: must be at least 0, got -1"),
        (["run", "--action-set", "all"], "argument --action-set: invalid choice: 'all'"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(argv, message, tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "robocover.cli", *argv, "--out", str(tmp_path)],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0] and "Traceback" not in proc.stderr


def test_scenarios_lists_every_scenario(capsys):
    assert main(["scenarios"]) == 0
    out = capsys.readouterr().out
    for name in ("warehouse", "open", "maze", "office", "random"):
        assert name in out


def test_an_unknown_flag_before_the_command_is_named():
    proc = subprocess.run(
        [sys.executable, "-m", "robocover.cli", "--bogus"], capture_output=True, text=True
    )
    assert proc.returncode == 2 and "'--bogus'" in proc.stderr


@pytest.mark.parametrize(
    "argv",
    [
        ["--iterations", "0"],  # refused by the argument check
        ["--robots", "65"],  # refused by the env, after the folder was made
        ["--scenario", "maze", "--robots", "64"],  # no room to start
    ],
)
def test_a_refused_run_leaves_no_folder_behind(argv, tmp_path):
    out = tmp_path / "fresh" / "er" / "run"
    with pytest.raises(SystemExit) as stop:
        main(["run", "--policy", "greedy", "--out", str(out), *argv])
    assert stop.value.code == 2 and list(tmp_path.iterdir()) == []


def test_an_empty_out_is_refused(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as stop:
        main(["run", "--policy", "greedy", "--out", ""])
    assert stop.value.code == 2 and "--out is empty" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


def test_mp4_without_its_writer_is_refused_before_the_run(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr("robocover.cli.mp4_available", lambda: False)
    with pytest.raises(SystemExit) as stop:
        main(["run", "--policy", "greedy", "--video", "mp4", "--out", str(tmp_path / "r")])
    err = capsys.readouterr().err
    assert stop.value.code == 2 and "robocover[mp4]" in err and "--video gif" in err
    assert not (tmp_path / "r").exists()


def test_one_robot_raw_actions_and_the_output_lines(tmp_path, capsys):
    out = tmp_path / "run"
    argv = ["run", "--robots", "1", "--action-set", "raw", "--sensor", "footprint"]
    argv += ["--policy", "greedy", "--steps", "20", "--video", "none", "--out", str(out)]
    assert main(argv) == 0
    text = capsys.readouterr().out
    assert "1 robot," in text and "1 robots" not in text
    # With k = 1 the CPR at k = 1 is the CPR: one line, not two.
    assert text.count("CPR at k = 1") == 1
    assert f"{out / 'run.json'}" in text
    assert json.loads((out / "run.json").read_text())["env"]["action_set"] == "raw"
    # The recorded raw actions replay into a video at the path asked for.
    video = tmp_path / "elsewhere.gif"
    assert main(["render", str(out), "--out", str(video)]) == 0
    assert video.stat().st_size > 0 and not (out / "coverage.gif").exists()


def test_version():
    proc = subprocess.run(
        [sys.executable, "-m", "robocover.cli", "--version"], capture_output=True, text=True
    )
    assert proc.returncode == 0 and proc.stdout.startswith("robocover ")
