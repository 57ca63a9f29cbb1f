"""The completion matrix: every built-in scenario, team size and sensor
(LiDAR with k = 2, footprint with k = 1), several seeds, each policy played
to the end of its episode (the episode's default length). Reports how many
episodes reach full coverage, the mean steps to get there, and for the
footprint sensor the makespan ratio: the longest robot path at full
coverage over LB1 = coverable cells x cell size / N.

    python benchmarks/coverage_matrix.py                       # greedy and sweep, 10 seeds
    python benchmarks/coverage_matrix.py --policies mcts --seeds 2 --sizes 1,3,8
    python benchmarks/coverage_matrix.py --quick               # a smoke run

Prints Markdown tables and writes every episode as JSON (``--out``).
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from dataclasses import asdict, dataclass, fields
from pathlib import Path

import numpy as np
import robocover

SENSORS = (("lidar", 2), ("footprint", 1))


@dataclass
class Args:
    policies: str = "greedy,sweep"
    scenarios: str = ",".join(robocover.scenarios())
    sizes: str = "1,2,3,5,8,16"
    seeds: int = 10
    action_set: str = "top3"
    iterations: int = 1200
    quick: bool = False
    out: str = "benchmarks/results/coverage_matrix.json"


def parse() -> Args:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    for f in fields(Args):
        if isinstance(f.default, bool):
            p.add_argument(f"--{f.name.replace('_', '-')}", action="store_true")
        else:
            p.add_argument(f"--{f.name.replace('_', '-')}", type=type(f.default), default=f.default)
    args = Args(**vars(p.parse_args()))
    if args.quick:
        args.scenarios, args.sizes, args.seeds = "open", "2", 1
    return args


def play(args: Args, policy: str, scenario: str, n: int, sensor: str, k: int, seed: int) -> dict:
    env = robocover.parallel_env(
        scenario=scenario, n_robots=n, sensor=sensor, k=k, action_set=args.action_set
    )
    env.reset(seed=seed)
    options = {"iterations": args.iterations, "time_limit": None} if policy == "mcts" else {}
    player = robocover.make_policy(policy, seed=seed, **options)
    t = time.perf_counter()
    while env.agents:
        env.step(player.act(env))
    m = env.metrics()
    lb1 = m["coverable_cells"] * env.unwrapped._core.map.resolution / n
    return {
        "policy": policy,
        "scenario": scenario,
        "n_robots": n,
        "sensor": sensor,
        "k": k,
        "seed": seed,
        "full": m["steps_to_full"] is not None,
        "steps": m["steps"],
        "steps_to_full": m["steps_to_full"],
        "max_cycles": env.unwrapped._core.max_cycles,
        "cpr": m["cpr"],
        "makespan_over_lb1": max(m["path_length"]) / lb1,
        "overlap_max": m["overlap_max"],
        "seconds": time.perf_counter() - t,
    }


def tables(rows: list[dict], policies: list[str], sizes: list[int]) -> str:
    out = []
    for sensor, k in SENSORS:
        out.append(f"\n**{sensor}, k = {k}**: episodes at full coverage / played,")
        out.append("mean steps to full coverage (makespan / LB1 for the footprint sensor)\n")
        head = "| scenario | policy | " + " | ".join(f"N = {n}" for n in sizes) + " |"
        out += [head, "|" + "---|" * (2 + len(sizes))]
        for scenario in dict.fromkeys(r["scenario"] for r in rows):
            for policy in policies:
                cells = []
                for n in sizes:
                    runs = [
                        r
                        for r in rows
                        if (r["scenario"], r["policy"], r["n_robots"], r["sensor"])
                        == (scenario, policy, n, sensor)
                    ]
                    if not runs:
                        cells.append("-")
                        continue
                    full = [r for r in runs if r["full"]]
                    text = f"{len(full)}/{len(runs)}"
                    if full:
                        text += f", {np.mean([r['steps_to_full'] for r in full]):.0f}"
                        if sensor == "footprint":
                            text += f" ({np.mean([r['makespan_over_lb1'] for r in full]):.2f})"
                    cells.append(text)
                out.append(f"| {scenario} | {policy} | " + " | ".join(cells) + " |")
    return "\n".join(out)


def main() -> None:
    args = parse()
    policies = args.policies.split(",")
    sizes = [int(n) for n in args.sizes.split(",")]
    work = [
        (policy, scenario, n, sensor, k, seed)
        for policy in policies
        for scenario in args.scenarios.split(",")
        for sensor, k in SENSORS
        for n in sizes
        for seed in range(args.seeds)
    ]
    rows = []
    start = time.perf_counter()
    for i, cell in enumerate(work, 1):
        rows.append(play(args, *cell))
        done = sum(r["full"] for r in rows)
        print(
            f"\r{i}/{len(work)} episodes, {done} at full coverage, "
            f"{time.perf_counter() - start:.0f} s",
            end="",
            file=sys.stderr,
            flush=True,
        )
    print(file=sys.stderr)
    print(tables(rows, policies, sizes))
    full = sum(r["full"] for r in rows)
    print(f"\n{full} of {len(rows)} episodes reached full coverage.")
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    meta = {"machine": platform.machine(), "python": platform.python_version()}
    out.write_text(json.dumps({"args": asdict(args), "meta": meta, "episodes": rows}, indent=1))


if __name__ == "__main__":
    main()
