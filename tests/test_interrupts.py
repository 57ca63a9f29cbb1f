"""Ctrl-C inside long engine calls: a search without a time limit, a batch
step, table building. Each call checks for signals every few milliseconds
and raises KeyboardInterrupt; the objects stay usable afterwards.

The signal is sent from a timer thread while the call runs; the calls are
made long enough (hours, without the interrupt) that it cannot land
between them. How soon the exception follows the signal is measured by
``benchmarks/interrupts.py``; here only with a margin no loaded machine
should reach.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest
import robocover

# Far beyond the 100 ms the calls take on this machine (see the benchmark);
# what is checked is that the call stopped at all.
MARGIN_S = 5.0


def interrupted(call, after: float = 0.3) -> float:
    """Runs `call`, sends this process SIGINT `after` seconds in; returns
    the seconds from the signal to the KeyboardInterrupt."""
    sent: list[float] = []

    def send() -> None:
        sent.append(time.perf_counter())
        os.kill(os.getpid(), signal.SIGINT)

    timer = threading.Timer(after, send)
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            call()
        return time.perf_counter() - sent[0]
    finally:
        timer.cancel()


def test_a_search_without_time_limit_stops_and_leaves_the_env_as_it_was():
    env = robocover.parallel_env(scenario="warehouse", n_robots=3)
    env.reset(seed=0)
    before = env.unwrapped.get_state()
    policy = robocover.MCTSPolicy(iterations=10**9, time_limit=None, threads=2, seed=0)
    assert interrupted(lambda: policy.act(env)) < MARGIN_S
    assert env.unwrapped.get_state() == before
    env.step(robocover.GreedyPolicy().act(env))
    assert env.unwrapped.metrics()["steps"] == 1


def test_table_building_stops():
    # 200 x 200 cells with a 60-cell sensor range: about half a minute of
    # line-of-sight tables, within the memory budget.
    grid = np.zeros((200, 200), dtype=np.uint8)
    grid[::20, :] = 1
    grid[:, 10] = 0
    world = robocover.Map(grid, resolution=0.1)
    assert interrupted(lambda: robocover.parallel_env(map=world, sensor_range=6.0)) < MARGIN_S


def test_an_interrupted_batch_step_asks_for_a_reset():
    vec = robocover.VectorEnv(20_000, scenario="warehouse", threads=2)
    vec.reset(seed=0)
    core = vec._core
    actions = np.zeros((20_000, 3), dtype=np.int64)

    def step_forever() -> None:
        while True:
            core.step(actions)

    assert interrupted(step_forever, after=0.5) < MARGIN_S
    # Some envs stepped and others not: stepping on is refused until a reset.
    assert not core.started
    with pytest.raises(robocover.errors.ActionError, match="reset"):
        vec.step(actions)
    vec.reset(seed=0)
    vec.step(actions)


def test_the_cli_stops_mid_decision_and_writes_nothing(tmp_path):
    out = tmp_path / "run"
    child = subprocess.Popen(
        [sys.executable, "-m", "robocover.cli", "run", "--policy", "mcts", "--out", str(out)]
        + ["--iterations", "1000000000", "--time-limit", "3600", "--quiet"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    # Past the env's construction and into the first hour-long decision.
    time.sleep(3.0)
    assert child.poll() is None
    child.send_signal(signal.SIGINT)
    _, err = child.communicate(timeout=MARGIN_S)
    assert child.returncode == 130
    assert "Traceback" not in err
    assert not out.exists() or not any(out.iterdir())
