"""How soon Ctrl-C stops a long engine call: a search without a time limit,
a batch step of 20,000 envs, and line-of-sight tables that take half a
minute, the tables at three moments of their building (clearing the
memory first, then the sight lines). Each case runs in a child process
that SIGINT reaches mid-call; the time is from the signal to the child's
``except KeyboardInterrupt``.

    python benchmarks/interrupts.py [--repeats 5]
"""

from __future__ import annotations

import argparse
import signal
import subprocess
import sys
import time

CHILD = """
import sys, time, numpy as np, robocover
case = sys.argv[1]
try:
    if case == "search":
        env = robocover.parallel_env(scenario="warehouse", n_robots=3)
        env.reset(seed=0)
        policy = robocover.MCTSPolicy(iterations=10**9, time_limit=None, threads=2)
        print("ready", flush=True)
        policy.act(env)
    elif case == "tables":
        grid = np.zeros((200, 200), dtype=np.uint8)
        grid[::20, :] = 1
        grid[:, 10] = 0
        world = robocover.Map(grid, resolution=0.1)
        print("ready", flush=True)
        robocover.parallel_env(map=world, sensor_range=6.0)
    else:
        vec = robocover.VectorEnv(20_000, scenario="warehouse", threads=2)
        vec.reset(seed=0)
        actions = np.zeros((20_000, 3), dtype=np.int64)
        print("ready", flush=True)
        while True:
            vec._core.step(actions)
except KeyboardInterrupt:
    print("interrupted", flush=True)
"""


def latency(case: str, after: float) -> float:
    # SIGINT's default action restored: started from a background shell the
    # child would inherit it ignored, and Python would install no handler.
    child = subprocess.Popen(
        [sys.executable, "-c", CHILD, case],
        stdout=subprocess.PIPE,
        text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    assert child.stdout is not None
    if child.stdout.readline().strip() != "ready":
        raise SystemExit(f"{case}: the child did not start")
    time.sleep(after)
    sent = time.perf_counter()
    child.send_signal(signal.SIGINT)
    line = child.stdout.readline().strip()
    took = time.perf_counter() - sent
    child.wait()
    if line != "interrupted":
        raise SystemExit(f"{case}: the child ended without KeyboardInterrupt")
    return took


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeats", type=int, default=5)
    args = p.parse_args()
    print(f"{'call':>8}  {'signal at':>9}  {'median ms':>9}  {'worst ms':>8}")
    for case, after in [("search", 1.0), ("step", 1.0)] + [("tables", t) for t in (0.05, 0.3, 1.0)]:
        runs = sorted(latency(case, after) * 1000 for _ in range(args.repeats))
        print(f"{case:>8}  {after:8.2f}s  {runs[len(runs) // 2]:9.1f}  {runs[-1]:8.1f}")


if __name__ == "__main__":
    main()
