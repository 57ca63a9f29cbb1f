"""The training baseline end to end, as a user runs it: ppo_masked.py
trains for a few hundred env-steps, then evaluate.py plays its checkpoint
against greedy, MCTS and random legal play on two seeds. Checks that each
output exists and parses, not that the policy learned."""

import csv
import json
import subprocess
import sys
from pathlib import Path

import pytest

torch = pytest.importorskip("torch", reason="needs the rl extra")

BASELINES = Path(__file__).resolve().parents[1] / "baselines"


def _run(script: str, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, str(BASELINES / script), *args],
        capture_output=True,
        text=True,
        timeout=300,
    )


def test_train_then_evaluate(tmp_path):
    out = tmp_path / "run"
    train = _run(
        "ppo_masked.py",
        *("--total-steps", "320", "--num-envs", "4", "--num-steps", "40"),
        *("--max-cycles", "30", "--threads", "1", "--reference-seeds", "2"),
        *("--out", str(out)),
    )
    assert train.returncode == 0, train.stderr
    with open(out / "progress.csv") as f:
        rows = list(csv.DictReader(f))
    # 320 env-steps in rollouts of 4 envs x 40 steps: two updates.
    assert [int(r["env_steps"]) for r in rows] == [160, 320]
    # 30-step episodes: each rollout of 40 steps ends some.
    assert all(int(r["episodes"]) >= 4 for r in rows)
    assert {"env_s", "inference_s", "learner_s", "policy_loss", "entropy"} <= set(rows[0])
    summary = json.loads((out / "summary.json").read_text())
    assert summary["env_steps"] == 320
    assert set(summary["reference_steps_to_full"]) == {"greedy", "random"}
    assert (out / "learning_curve.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # Plain numbers and tensors: torch's safe loader reads it.
    saved = torch.load(out / "checkpoint.pt", weights_only=True)
    assert saved["args"]["max_cycles"] == 30 and saved["n_actions"] == 3

    evaluation = _run(
        "evaluate.py",
        str(out / "checkpoint.pt"),
        *("--seeds", "2", "--iterations", "30", "--threads", "1", "--at", "5,10,30"),
    )
    assert evaluation.returncode == 0, evaluation.stderr
    report = json.loads((out / "evaluation.json").read_text())
    assert list(report["summary"]) == ["ppo", "greedy", "mcts", "random"]
    assert report["max_cycles"] == 30 and report["seeds"] == [100_000, 100_001]
    for name, row in report["summary"].items():
        assert row["episodes"] == 2
        mean, half = row["steps_to_full"]
        assert 1 <= mean <= 30 and half >= 0
        cpr = [row["cpr_at"][k][0] for k in ("5", "10", "30")]
        assert 0 < cpr[0] <= cpr[1] <= cpr[2] <= 1, (name, cpr)
        assert ("minus_ppo" in row) == (name != "ppo")
    table = (out / "evaluation.md").read_text()
    assert table == evaluation.stdout
    assert len([line for line in table.splitlines() if line.startswith("| ")]) == 5


@pytest.mark.parametrize(
    ("script", "args", "message"),
    [
        ("ppo_masked.py", ["--num-envs", "0"], "--num-envs must be at least 1"),
        ("ppo_masked.py", ["--scenario", "moon", "--total-steps", "1"], "moon"),
        ("ppo_masked.py", ["--activation", "gelu"], "--activation must be one of relu, tanh"),
        ("ppo_masked.py", ["--learner-threads", "0"], "--learner-threads must be at least 1"),
        ("evaluate.py", ["missing.pt"], "no checkpoint file 'missing.pt'"),
        ("evaluate.py", ["--policies", "greedy,best"], "['best']"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(tmp_path, script, args, message):
    result = _run(script, *args, "--out", str(tmp_path))
    assert result.returncode == 2
    assert message in result.stderr.strip().splitlines()[-1]


def test_the_network_reads_a_world_grouped_as_it_reads_its_rows():
    # Grouped by world, the first layer reads the part the robots share
    # once; logits and values must be those of the rows read one by one.
    import numpy as np
    import robocover
    from robocover.bench.ppo import Agent

    envs = robocover.VectorEnv(3, n_robots=4, seed=5, action_features=True)
    obs, infos = envs.reset(seed=5)
    obs, _, _, _, infos = envs.step(np.zeros((3, 4), dtype=np.int64))
    torch.manual_seed(1)
    agent = Agent(obs.shape[-1], envs.single_action_space.n, 16)
    o = torch.from_numpy(obs.copy())
    f = torch.from_numpy(infos["action_features"].copy())
    m = torch.from_numpy(infos["action_mask"].astype(bool))
    # The robots' rows differ (each sees the poses in its own order)...
    assert not torch.equal(o[:, 0], o[:, 1])
    logits, values = agent(o, f, m)
    rows_logits, rows_values = agent(
        o.reshape(12, -1), f.reshape(12, *f.shape[2:]), m.reshape(12, -1)
    )
    assert logits.shape == (3, 4, 3) and values.shape == (3, 4)
    assert torch.allclose(logits.reshape(12, -1), rows_logits, atol=1e-6)
    assert torch.allclose(values.reshape(12), rows_values, atol=1e-6)


def test_a_checkpoint_from_before_the_activation_choice_plays_as_tanh():
    from robocover.bench.ppo import Agent, agent_from

    torch.manual_seed(2)
    old = Agent(286, 3, 8, "tanh")
    saved = {"model": old.state_dict(), "obs_len": 286, "n_actions": 3, "args": {"hidden": 8}}
    obs, features = torch.rand(5, 286), torch.rand(5, 3, 5)
    mask = torch.ones(5, 3, dtype=torch.bool)
    with torch.no_grad():
        want = old(obs, features, mask)
        got = agent_from(saved)(obs, features, mask)
        relu = agent_from({**saved, "args": {"hidden": 8, "activation": "relu"}})(
            obs, features, mask
        )
    assert all(torch.equal(a, b) for a, b in zip(want, got))
    assert not torch.equal(want[0], relu[0])
