"""The performance harness: one run measures, on this machine, side by side

1. the engine's world step (one core, no Python), ``parallel_env.step``
   through Python, and ``VectorEnv.step`` for several batch sizes and thread
   counts (env-steps/s and robot-steps/s);
2. PettingZoo MPE ``simple_spread`` (package mpe2, if installed: v4 from
   mpe2 1.2, v3 before; the version measured is printed and saved) as the
   reference a user would otherwise pick, and the ratio;
3. MCTS iterations per second and decision latency;
4. memory per env of a large VectorEnv.

Results go to ``benchmarks/results/run-<time>.json`` with machine info, so
runs can be compared.

    python benchmarks/run.py            # the full table (a few minutes)
    python benchmarks/run.py --quick    # a smoke run
"""

from __future__ import annotations

import argparse
import importlib
import json
import os
import platform
import resource
import sys
import time
from pathlib import Path

import numpy as np
import robocover
from robocover import _core

sys.path.insert(0, str(Path(__file__).parent))
from step_rate import Args as StepArgs  # noqa: E402
from step_rate import run as parallel_rate  # noqa: E402


def vector_rate(num_envs: int, threads: int, steps: int) -> float:
    v = robocover.VectorEnv(num_envs, seed=0, threads=threads)
    v.reset(seed=0)
    rng = np.random.default_rng(0)
    draws = rng.random((steps, num_envs, v.n_robots))
    t0 = time.perf_counter()
    for t in range(steps):
        legal = v.action_masks().sum(-1)
        v.step((draws[t] * legal).astype(np.int64))
    return num_envs * steps / (time.perf_counter() - t0)


def mpe_rate(steps: int) -> dict | None:
    """Steps per second of MPE's simple_spread, in whichever version the
    installed mpe2 ships (v3 up to mpe2 1.1, v4 from 1.2), and which one."""
    try:
        import mpe2
    except ImportError:
        return None
    for version in ("v4", "v3"):
        name = f"simple_spread_{version}"
        try:
            module = importlib.import_module(f"mpe2.{name}")
        except ImportError:
            continue
        env = module.parallel_env(max_cycles=10**9)
        env.reset(seed=0)
        t0 = time.perf_counter()
        for _ in range(steps):
            env.step({a: env.action_space(a).sample() for a in env.agents})
        rate = steps / (time.perf_counter() - t0)
        return {"env": name, "mpe2": getattr(mpe2, "__version__", None), "steps_per_s": rate}
    return None


def mcts_speed(decisions: int) -> dict:
    env = robocover.parallel_env()
    env.reset(seed=0)
    out = {}
    for threads in (1, 2):
        policy = robocover.MCTSPolicy(
            iterations=1200, time_limit=None, threads=threads, seed=0, reuse=False
        )
        walls, its = [], 0
        for _ in range(decisions):
            env.step(policy.act(env))
            walls.append(policy.last_stats["wall_ms"])
            its += policy.last_stats["iterations"]
        out[f"{threads}_threads"] = {
            "iterations_per_s": its / (sum(walls) / 1000),
            "latency_p50_ms": float(np.percentile(walls, 50)),
            "latency_p99_ms": float(np.percentile(walls, 99)),
        }
    return out


def memory_per_env(num_envs: int) -> dict:
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    v = robocover.VectorEnv(num_envs, seed=0, threads=1)
    v.reset(seed=0)
    after = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return {
        "num_envs": num_envs,
        "engine_bytes_per_env": v._core.bytes_per_env,
        "rss_kb_per_env": (after - before) / num_envs,
    }


def main() -> None:
    p = argparse.ArgumentParser(description="robocover's performance harness")
    p.add_argument(
        "--quick", action="store_true", help="a few hundred steps of each, for a smoke run"
    )
    p.add_argument(
        "--out", default=None, help="JSON file (default benchmarks/results/run-<time>.json)"
    )
    args = p.parse_args()
    quick = args.quick
    result: dict = {
        "machine": {
            "cpus": os.cpu_count(),
            "platform": platform.platform(),
            "processor": platform.processor(),
            "python": platform.python_version(),
            "robocover": robocover.__version__,
        },
        "started": time.strftime("%Y-%m-%dT%H:%M:%S"),
    }
    # Memory first, while the process's high-water mark is still low.
    result["memory"] = memory_per_env(64 if quick else 4096)
    world = _core.bench_world_steps(300 if quick else 200_000)
    py = parallel_rate(StepArgs(steps=300 if quick else 50_000))
    print(f"world step (engine, 1 core)      {world:12,.0f} steps/s")
    print(f"parallel_env.step (Python)       {py:12,.0f} steps/s")
    result["world_step_per_s"], result["parallel_env_step_per_s"] = world, py
    sizes = (1, 16) if quick else (1, 16, 256, 1024, 4096)
    rows = []
    print(f"\n{'num_envs':>8} {'threads':>7} {'env-steps/s':>13} {'robot-steps/s':>14}")
    for n in sizes:
        for threads in (1, 2):
            steps = 20 if quick else max(20, min(2000, 200_000 // n))
            rate = vector_rate(n, threads, steps)
            rows.append(
                {
                    "num_envs": n,
                    "threads": threads,
                    "env_steps_per_s": rate,
                    "robot_steps_per_s": 3 * rate,
                }
            )
            print(f"{n:>8} {threads:>7} {rate:>13,.0f} {3 * rate:>14,.0f}")
    result["vector"] = rows
    mpe = result["mpe"] = mpe_rate(300 if quick else 20_000)
    if mpe:
        best = max(r["env_steps_per_s"] for r in rows)
        result["ratio_vector_best_to_mpe"] = best / mpe["steps_per_s"]
        label = f"MPE {mpe['env']} (mpe2 {mpe['mpe2']})"
        print(
            f"\n{label:<32} {mpe['steps_per_s']:12,.0f} steps/s  "
            f"(best VectorEnv is {best / mpe['steps_per_s']:.0f}x)"
        )
    else:
        print("\nMPE simple_spread: not installed (pip install mpe2) - no reference ratio")
    result["mcts"] = mcts_speed(2 if quick else 20)
    for k, v in result["mcts"].items():
        print(
            f"MCTS 1200 iterations, {k:>9}: {v['iterations_per_s']:9,.0f} it/s, "
            f"p50 {v['latency_p50_ms']:.1f} ms, p99 {v['latency_p99_ms']:.1f} ms"
        )
    m = result["memory"]
    print(
        f"memory per env: {m['engine_bytes_per_env'] / 1024:.1f} KB of engine state, "
        f"{m['rss_kb_per_env']:.1f} KB resident"
    )
    out = (
        Path(args.out)
        if args.out
        else Path(__file__).parent / "results" / f"run-{time.strftime('%Y%m%d-%H%M%S')}.json"
    )
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=2) + "\n")
    print(f"\nwrote {out}")


if __name__ == "__main__":
    main()
