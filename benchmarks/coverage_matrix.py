"""The completion matrix: every built-in scenario, team size and sensor
(LiDAR with k = 2, footprint with k = 1), several seeds, each policy played
to the end of its episode (the episode's default length). Reports how many
episodes reach full coverage, the mean steps to get there, and for the
footprint sensor the makespan ratio: the longest robot path at full
coverage over LB1 = coverable cells x cell size / N. When greedy is among
the policies, every other policy is also compared with it seed by seed:
mean steps to full coverage with a 95 % confidence interval, the ratio to
greedy, and the episodes that took longer than greedy's. For MCTS it also
counts the lock-step decisions: decoupled decisions in which every robot
had the same root statistics.

    python benchmarks/coverage_matrix.py                       # greedy and sweep, 10 seeds
    python benchmarks/coverage_matrix.py --policies greedy,mcts --sizes 3,5,8,16 --sensors lidar
    python benchmarks/coverage_matrix.py --quick               # a smoke run

Prints Markdown tables and writes every episode as JSON (``--out``); each
episode is also appended to ``--out`` with ``.jsonl`` as it finishes, so an
interrupted run keeps what it measured (``--from-jsonl`` prints its tables).
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from concurrent.futures import ProcessPoolExecutor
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
    sensors: str = "lidar,footprint"
    seeds: int = 10
    first_seed: int = 0
    """seeds first_seed .. first_seed + seeds - 1 (to extend an earlier run)"""
    action_set: str = "top3"
    iterations: int = 1200
    workers: int = 2
    """processes playing episodes at once (each MCTS search on one thread)"""
    from_jsonl: str = ""
    """print the tables of a run's .jsonl log instead of playing"""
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
    options = {}
    if policy == "mcts":
        options = {"iterations": args.iterations, "time_limit": None, "threads": 1}
    player = robocover.make_policy(policy, seed=seed, **options)
    t = time.perf_counter()
    decoupled = lockstep = 0
    while env.agents:
        # Decoupled root visits are robot-major, one entry per legal action.
        arms = env.unwrapped.action_masks().sum(axis=1)
        env.step(player.act(env))
        stats = getattr(player, "last_stats", None)
        if stats and stats["phase"] == "decoupled":
            per_robot = np.split(np.asarray(stats["root_visits"]), np.cumsum(arms)[:-1])
            decoupled += 1
            lockstep += all(np.array_equal(v, per_robot[0]) for v in per_robot)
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
        "decoupled_decisions": decoupled,
        "lockstep_decisions": lockstep,
        "seconds": time.perf_counter() - t,
    }


def interval(x: list[float]) -> tuple[float, float]:
    """Mean and the half-width of its 95 % confidence interval (Student's t)."""
    from scipy import stats

    if len(x) < 2:
        return float(np.mean(x)), float("nan")
    half = stats.t.ppf(0.975, len(x) - 1) * np.std(x, ddof=1) / np.sqrt(len(x))
    return float(np.mean(x)), float(half)


def versus_greedy(rows: list[dict]) -> str:
    """Each policy against greedy on the same seeds: steps to full coverage
    (the episode length where it was not reached), mean and 95 % interval."""
    steps = {}
    for r in rows:
        key = (r["policy"], r["sensor"], r["scenario"], r["n_robots"])
        steps.setdefault(key, {})[r["seed"]] = r["steps_to_full"] or r["max_cycles"] + 1
    out = ["\n**Against greedy**: steps to full coverage on the same seeds, mean ± 95 % interval\n"]
    out += ["| policy | sensor | scenario | N | steps | greedy | ratio | longer than greedy |"]
    out += ["|---|---|---|---|---|---|---|---|"]
    for (policy, sensor, scenario, n), mine in steps.items():
        greedy = steps.get(("greedy", sensor, scenario, n))
        if policy == "greedy" or not greedy:
            continue
        seeds = sorted(set(mine) & set(greedy))
        (m, h), (g, gh) = interval([mine[s] for s in seeds]), interval([greedy[s] for s in seeds])
        longer = sum(mine[s] > greedy[s] for s in seeds)
        out.append(
            f"| {policy} | {sensor} | {scenario} | {n} | {m:.1f} ± {h:.1f} | {g:.1f} ± {gh:.1f} "
            f"| {m / g:.3f} | {longer} of {len(seeds)} |"
        )
    mcts = [r for r in rows if r["policy"] == "mcts"]
    decoupled = sum(r["decoupled_decisions"] for r in mcts)
    if decoupled:
        lockstep = sum(r["lockstep_decisions"] for r in mcts)
        out.append(
            f"\nLock-step: {lockstep} of {decoupled} decoupled MCTS decisions "
            f"({100 * lockstep / decoupled:.1f} %) had every robot on the same root statistics."
        )
    return "\n".join(out)


def tables(rows: list[dict], policies: list[str], sizes: list[int]) -> str:
    out = []
    for sensor, k in SENSORS:
        if not any(r["sensor"] == sensor for r in rows):
            continue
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


def report(rows: list[dict], policies: list[str], sizes: list[int]) -> None:
    print(tables(rows, policies, sizes))
    if "greedy" in policies and len(policies) > 1:
        print(versus_greedy(rows))
    full = sum(r["full"] for r in rows)
    print(f"\n{full} of {len(rows)} episodes reached full coverage.")


def main() -> None:
    args = parse()
    policies = args.policies.split(",")
    sizes = [int(n) for n in args.sizes.split(",")]
    if args.from_jsonl:
        rows = [json.loads(line) for line in Path(args.from_jsonl).read_text().splitlines()]
        report(rows, policies, sizes)
        return
    sensors = args.sensors.split(",")
    unknown = set(sensors) - {s for s, _ in SENSORS}
    if unknown or args.workers < 1 or args.first_seed < 0:
        sys.exit(
            f"--sensors takes lidar and footprint, --workers at least 1, --first-seed"
            f" at least 0: {args}"
        )
    # Small teams first and each seed's policies together, so that a run
    # cut short still holds paired episodes of every scenario.
    work = [
        (policy, scenario, n, sensor, k, seed)
        for n in sizes
        for sensor, k in SENSORS
        if sensor in sensors
        for scenario in args.scenarios.split(",")
        for seed in range(args.first_seed, args.first_seed + args.seeds)
        for policy in policies
    ]
    rows = []
    start = time.perf_counter()
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    log = out.with_suffix(".jsonl").open("w")
    with ProcessPoolExecutor(args.workers) as pool:
        done_rows = pool.map(play, [args] * len(work), *zip(*work))
        for i, row in enumerate(done_rows, 1):
            rows.append(row)
            log.write(json.dumps(row) + "\n")
            log.flush()
            done = sum(r["full"] for r in rows)
            print(
                f"\r{i}/{len(work)} episodes, {done} at full coverage, "
                f"{time.perf_counter() - start:.0f} s",
                end="",
                file=sys.stderr,
                flush=True,
            )
    print(file=sys.stderr)
    log.close()
    report(rows, policies, sizes)
    meta = {"machine": platform.machine(), "python": platform.python_version()}
    out.write_text(json.dumps({"args": asdict(args), "meta": meta, "episodes": rows}, indent=1))


if __name__ == "__main__":
    main()
