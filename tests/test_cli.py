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
        (["run", "--robots", "0"], "n_robots"),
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
