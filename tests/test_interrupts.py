"""Ctrl-C inside long engine calls: a search without a time limit, a batch
step, table building. Each call checks for signals every few milliseconds
and raises KeyboardInterrupt; the objects stay usable afterwards.

The signal is sent from a timer thread while the call runs; the calls are
made long enough (hours, without the interrupt) that it cannot land
between them. How soon the exception follows the signal is measured by
``benchmarks/interrupts.py``; here only with a margin no loaded machine
should reach.

Each case runs in a child process, as a user's script does, with SIGINT's
default action restored before it starts (see :func:`sigint_default`). A
child that does not finish in time fails the test instead of hanging it.
"""

from __future__ import annotations

import os
import select
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import robocover

# Far beyond the 100 ms the calls take on this machine (see the benchmark);
# what is checked is that the call stopped at all.
MARGIN_S = 5.0
CHILD_TIMEOUT_S = 300


def sigint_default() -> None:
    """Gives a child SIGINT's default action. A command a non-interactive
    shell starts in the background (``cmd &``, nohup, many CI runners)
    inherits SIGINT ignored, and Python then installs no KeyboardInterrupt
    handler: the signal would be lost and an unlimited search run on."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def in_fresh_process(case: str) -> None:
    """Runs the function `case` of this module in a new interpreter."""
    here = str(Path(__file__).parent)
    code = f"import sys; sys.path.insert(0, {here!r}); import test_interrupts as t; t.{case}()"
    child = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        timeout=CHILD_TIMEOUT_S,
        preexec_fn=sigint_default,
    )
    assert child.returncode == 0, child.stdout + child.stderr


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
    in_fresh_process("search_stops")


def test_table_building_stops():
    in_fresh_process("table_building_stops")


def test_an_interrupted_batch_step_asks_for_a_reset():
    in_fresh_process("batch_step_stops")


def search_stops() -> None:
    env = robocover.parallel_env(scenario="warehouse", n_robots=3)
    env.reset(seed=0)
    before = env.unwrapped.get_state()
    policy = robocover.MCTSPolicy(iterations=10**9, time_limit=None, threads=2, seed=0)
    took = interrupted(lambda: policy.act(env))
    assert took < MARGIN_S, f"the search stopped {took:.2f} s after the signal"
    assert env.unwrapped.get_state() == before
    env.step(robocover.GreedyPolicy().act(env))
    assert env.unwrapped.metrics()["steps"] == 1


def table_building_stops() -> None:
    # 200 x 200 cells with a 60-cell sensor range: about half a minute of
    # line-of-sight tables, within the memory budget.
    grid = np.zeros((200, 200), dtype=np.uint8)
    grid[::20, :] = 1
    grid[:, 10] = 0
    world = robocover.Map(grid, resolution=0.1)
    # Early, while the tables' memory is cleared, and later, in their rows.
    for after in (0.05, 0.3):
        took = interrupted(lambda: robocover.parallel_env(map=world, sensor_range=6.0), after)
        assert took < MARGIN_S, f"signal {after} s in: stopped {took:.2f} s after it"


def batch_step_stops() -> None:
    vec = robocover.VectorEnv(20_000, scenario="warehouse", threads=2)
    vec.reset(seed=0)
    core = vec._core
    actions = np.zeros((20_000, 3), dtype=np.int64)

    def step_forever() -> None:
        while True:
            core.step(actions)

    for _ in range(3):
        took = interrupted(step_forever, after=0.5)
        assert took < MARGIN_S, f"the batch stopped {took:.2f} s after the signal"
        if not core.started:
            break
        # The signal was handled between two steps, in Python, rather than
        # inside one: every env had stepped, and the batch may go on.
        core.step(actions)
    else:
        pytest.fail("in three tries no signal landed in the middle of a batch step")
    # Some envs stepped and others not: stepping on is refused until a reset.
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
        preexec_fn=sigint_default,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )
    # The command names its run once the env is built, right before the
    # first hour-long decision; a fixed wait could end while a slow machine
    # is still importing, before the command handles the signal.
    ready, _, _ = select.select([child.stdout], [], [], CHILD_TIMEOUT_S)
    assert ready, "the command never named its run"
    assert child.stdout.readline().startswith("robocover: mcts policy")
    time.sleep(0.5)
    assert child.poll() is None
    child.send_signal(signal.SIGINT)
    _, err = child.communicate(timeout=MARGIN_S)
    assert child.returncode == 130
    assert "Traceback" not in err
    assert not out.exists() or not any(out.iterdir())
