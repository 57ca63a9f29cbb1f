"""The smoke suite on a local Ray instance of 2 workers gives the rows the
local backend gives: every column but the timings."""

import multiprocessing
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import pytest

pytest.importorskip("ray", reason="needs the bench extra")
pq = pytest.importorskip("pyarrow.parquet", reason="needs the bench extra")

from robocover import bench  # noqa: E402
from robocover.bench.cells import TIMING_COLUMNS  # noqa: E402

CHECKPOINT = Path(__file__).resolve().parents[1] / "docs" / "training" / "checkpoint.pt"


def rows(out):
    return [
        {k: v for k, v in r.items() if k not in TIMING_COLUMNS}
        for r in pq.read_table(out / "results.parquet").to_pylist()
    ]


def compare_backends(tmp_path: Path) -> None:
    local = bench.run(
        "smoke", out=tmp_path / "local", workers=2, checkpoint=str(CHECKPOINT), progress=False
    )
    ray = bench.run(
        "smoke",
        out=tmp_path / "ray",
        backend="ray",
        workers=2,
        checkpoint=str(CHECKPOINT),
        progress=False,
    )
    a, b = rows(local), rows(ray)
    # Every policy, the PPO checkpoint and the MovingAI map among them.
    assert len(a) == 108 and {r["policy"] for r in a} >= {"ppo", "mcts-50", "sweep"}
    assert "rooms" in {r["scenario"] for r in a}
    assert a == b


def test_smoke_on_ray_matches_the_local_backend(tmp_path, monkeypatch):
    # A new local instance, whatever the environment points at.
    monkeypatch.delenv("RAY_ADDRESS", raising=False)
    # In a process of its own: a Ray driver leaves threads and state behind
    # in the process that ran it.
    with ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn")) as pool:
        pool.submit(compare_backends, tmp_path).result()
