"""The planner benchmark: MCTS, greedy and random over seeds, to the end of
each episode, on one scenario; then MCTS iterations per second by team size
and thread count, and the memory its trees hold; then how well decisions
keep a time limit, timed from Python around ``act()``.

    python benchmarks/planner.py                 # warehouse, 3 robots, 10 seeds
    python benchmarks/planner.py --seeds 3 --iterations 300 --quick

Prints the tables and writes them as JSON (``--out``).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from dataclasses import asdict, dataclass, fields
from pathlib import Path

import numpy as np
import robocover


@dataclass
class Args:
    scenario: str = "warehouse"
    robots: int = 3
    seeds: int = 10
    iterations: int = 1200
    time_limit: float = 0.75
    checkpoints: str = "25,50,100"
    quick: bool = False
    out: str = "benchmarks/results/planner.json"


def parse() -> Args:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    for f in fields(Args):
        if f.type == "bool" or isinstance(f.default, bool):
            p.add_argument(f"--{f.name}", action="store_true")
        else:
            p.add_argument(f"--{f.name}", type=type(f.default), default=f.default)
    return Args(**vars(p.parse_args()))


def episode(args: Args, name: str, seed: int) -> dict:
    env = robocover.parallel_env(scenario=args.scenario, n_robots=args.robots)
    env.reset(seed=seed)
    policy = robocover.make_policy(
        name, seed=seed, iterations=args.iterations, time_limit=args.time_limit
    )
    curve, latency = [env.metrics()["cpr"]], []
    while env.agents:
        env.step(policy.act(env))
        curve.append(env.metrics()["cpr"])
        stats = getattr(policy, "last_stats", None)
        if stats and stats["phase"] != "cleanup":
            latency.append(stats["wall_ms"])
    m = env.metrics()
    m["curve"], m["latency_ms"] = curve, latency
    return m


def quality(args: Args) -> list[dict]:
    checkpoints = [int(c) for c in args.checkpoints.split(",")]
    rows = []
    for name in robocover.POLICIES:
        runs = [episode(args, name, seed) for seed in range(args.seeds)]
        full = [r["steps_to_full"] for r in runs if r["steps_to_full"] is not None]
        lat = [x for r in runs for x in r["latency_ms"]]
        row = {
            "policy": name,
            "reached_full": f"{len(full)}/{len(runs)}",
            "steps_to_full_mean": float(np.mean(full)) if full else None,
            "overlap_max_mean": float(np.mean([r["overlap_max"] for r in runs])),
            "overlap_max_worst": float(np.max([r["overlap_max"] for r in runs])),
            "contacts_mean": float(np.mean([r["contacts"] for r in runs])),
            "latency_p50_ms": float(np.percentile(lat, 50)) if lat else None,
            "latency_p99_ms": float(np.percentile(lat, 99)) if lat else None,
        }
        for c in checkpoints:
            row[f"cpr@{c}"] = float(
                np.mean([r["curve"][min(c, len(r["curve"]) - 1)] for r in runs])
            )
        rows.append(row)
    return rows


def speed(args: Args) -> list[dict]:
    rows = []
    teams = (1, 3) if args.quick else (1, 3, 8, 16)
    for n in teams:
        for threads in (1, 2):
            env = robocover.parallel_env(scenario=args.scenario, n_robots=n)
            env.reset(seed=0)
            policy = robocover.MCTSPolicy(
                iterations=args.iterations, time_limit=None, threads=threads, seed=0, reuse=False
            )
            walls, its, nbytes = [], 0, 0
            for _ in range(3 if args.quick else 10):
                actions = policy.act(env)
                walls.append(policy.last_stats["wall_ms"])
                its += policy.last_stats["iterations"]
                nbytes = max(nbytes, policy.last_stats["tree_bytes"])
                env.step(actions)
                if not env.agents:
                    env.reset(seed=1)
            rows.append(
                {
                    "robots": n,
                    "threads": threads,
                    "phase": policy.last_stats["phase"],
                    "iterations_per_s": its / (sum(walls) / 1000),
                    "decision_ms_p50": float(np.percentile(walls, 50)),
                    "tree_mb": nbytes / 2**20,
                }
            )
    return rows


def deadlines(args: Args) -> list[dict]:
    rows = []
    teams = (3,) if args.quick else (3, 8, 16)
    for n in teams:
        for limit in (0.05,) if args.quick else (0.05, 0.2):
            env = robocover.parallel_env(scenario=args.scenario, n_robots=n)
            env.reset(seed=0)
            # An iteration budget no decision reaches: the clock ends each.
            policy = robocover.MCTSPolicy(
                iterations=10**7, time_limit=limit, threads=2, seed=0, cleanup_cpr=None
            )
            walls, its = [], []
            for _ in range(5 if args.quick else 15):
                t = time.perf_counter()
                actions = policy.act(env)
                walls.append(time.perf_counter() - t)
                its.append(policy.last_stats["iterations"])
                env.step(actions)
                if not env.agents:
                    env.reset(seed=1)
            rows.append(
                {
                    "robots": n,
                    "limit_ms": limit * 1000,
                    "act_ms_p50": float(np.percentile(walls, 50)) * 1000,
                    "act_ms_worst": max(walls) * 1000,
                    "worst_over_limit": max(walls) / limit,
                    "iterations_p50": float(np.percentile(its, 50)),
                }
            )
    return rows


def show(rows: list[dict]) -> None:
    keys = list(rows[0])
    cells = [
        [
            ("-" if r[k] is None else f"{r[k]:.3f}" if isinstance(r[k], float) else str(r[k]))
            for k in keys
        ]
        for r in rows
    ]
    widths = [max(len(k), *(len(c[i]) for c in cells)) for i, k in enumerate(keys)]
    print("  ".join(k.rjust(w) for k, w in zip(keys, widths)))
    for c in cells:
        print("  ".join(v.rjust(w) for v, w in zip(c, widths)))


def main() -> None:
    args = parse()
    t0 = time.perf_counter()
    print(
        f"{args.scenario}, {args.robots} robots, {args.seeds} seeds, "
        f"MCTS {args.iterations} iterations / {args.time_limit} s"
    )
    q = quality(args)
    show(q)
    print(f"\nMCTS speed ({args.iterations} iterations, no time limit)")
    s = speed(args)
    show(s)
    print("\nDeadlines (2 threads, timed around act())")
    d = deadlines(args)
    show(d)
    result = {
        "args": asdict(args),
        "machine": {
            "cpus": os.cpu_count(),
            "platform": platform.platform(),
            "python": platform.python_version(),
        },
        "quality": q,
        "speed": s,
        "deadlines": d,
        "seconds": time.perf_counter() - t0,
    }
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=2) + "\n")
    print(f"\nwrote {out} ({result['seconds']:.0f} s)")


if __name__ == "__main__":
    main()
