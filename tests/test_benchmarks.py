"""The benchmark scripts run (in miniature) so they cannot rot."""

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_planner_benchmark_smoke(tmp_path):
    out = tmp_path / "planner.json"
    proc = subprocess.run(
        [
            sys.executable,
            str(ROOT / "benchmarks" / "planner.py"),
            "--seeds",
            "1",
            "--iterations",
            "40",
            "--quick",
            "--scenario",
            "open",
            "--out",
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr
    result = json.loads(out.read_text())
    assert [r["policy"] for r in result["quality"]] == ["mcts", "greedy", "random", "sweep"]
    assert all(r["iterations_per_s"] > 0 for r in result["speed"])
    assert "steps_to_full_mean" in proc.stdout


def test_step_rate_smoke():
    proc = subprocess.run(
        [sys.executable, str(ROOT / "benchmarks" / "step_rate.py"), "--steps", "300"],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr
    assert "steps/s" in proc.stdout


def test_harness_smoke(tmp_path):
    out = tmp_path / "run.json"
    proc = subprocess.run(
        [sys.executable, str(ROOT / "benchmarks" / "run.py"), "--quick", "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr
    result = json.loads(out.read_text())
    assert result["world_step_per_s"] > 0 and result["parallel_env_step_per_s"] > 0
    assert {(r["num_envs"], r["threads"]) for r in result["vector"]} == {
        (1, 1),
        (1, 2),
        (16, 1),
        (16, 2),
    }
    assert result["machine"]["cpus"] >= 1 and result["memory"]["engine_bytes_per_env"] > 0
    # MPE is optional; where mpe2 is installed, the version measured is named.
    mpe = result["mpe"]
    assert mpe is None or (mpe["env"].startswith("simple_spread_v") and mpe["env"] in proc.stdout)


def test_baseline_evaluation_smoke():
    proc = subprocess.run(
        [
            sys.executable,
            str(ROOT / "baselines" / "evaluate_policies.py"),
            "--seeds",
            "1",
            "--steps",
            "10",
            "--iterations",
            "20",
            "--scenario",
            "open",
        ],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr
    assert [line.split()[0] for line in proc.stdout.splitlines()[2:]] == [
        "mcts",
        "greedy",
        "random",
    ]
