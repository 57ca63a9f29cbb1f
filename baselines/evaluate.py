"""Play a ppo_masked.py checkpoint against greedy, MCTS and random legal play.

    python baselines/evaluate.py runs/ppo/checkpoint.pt --seeds 30

Every policy plays the same held-out seeds (``--first-seed`` on; training
seeds its batch from ``--seed``, a different stream) on the scenario, team
size and episode length the checkpoint was trained on. Reported per policy,
as mean ± the half-width of a 95 % confidence interval (Student's t over the
seeds): steps to full coverage (an episode that never got there counts as
its full length, and the table says how many did), and the CPR after each
of ``--at`` steps (1.0 once an episode has finished). Beside each baseline,
the paired difference of its steps to full coverage from the first policy's
on the same seeds. Writes ``evaluation.json`` (every episode's numbers too)
and ``evaluation.md`` (the table) into ``--out`` (default: the checkpoint's
folder).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import asdict, dataclass, fields
from pathlib import Path

import numpy as np
import robocover
from robocover.bench.ppo import PPOPolicy, load_agent
from scipy import stats


@dataclass
class Args:
    checkpoint: str = ""
    """a checkpoint.pt of ppo_masked.py; needed when the policies include ppo"""
    policies: str = "ppo,greedy,mcts,random"
    seeds: int = 30
    first_seed: int = 100_000
    at: str = "25,50,100"
    """the steps at which CPR is reported"""
    scenario: str = ""
    """default: the checkpoint's (warehouse without one)"""
    robots: int = 0
    """default: the checkpoint's (the scenario's without one)"""
    max_cycles: int = 0
    """default: the checkpoint's (0: the scenario's)"""
    iterations: int = 1200
    """MCTS iterations per decision (no time limit, so results do not depend on the machine)"""
    threads: int = 2
    """MCTS threads"""
    stochastic: bool = False
    """sample the PPO policy instead of taking its most probable action"""
    out: str = ""


def parse(argv: list[str] | None = None) -> Args:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    for f in fields(Args):
        flag = f.name if f.name == "checkpoint" else "--" + f.name.replace("_", "-")
        if f.name == "checkpoint":
            p.add_argument(flag, nargs="?", default=f.default)
        elif isinstance(f.default, bool):
            p.add_argument(flag, action=argparse.BooleanOptionalAction, default=f.default)
        else:
            p.add_argument(flag, type=type(f.default), default=f.default)
    args = Args(**vars(p.parse_args(argv)))
    names = args.policies.split(",")
    unknown = [n for n in names if n != "ppo" and n not in robocover.POLICIES]
    if unknown or not names:
        p.error(f"--policies takes ppo and {', '.join(robocover.POLICIES)}; got {unknown}")
    if "ppo" in names and not Path(args.checkpoint).is_file():
        p.error(f"the policies include ppo, but there is no checkpoint file {args.checkpoint!r}")
    if args.seeds < 2:
        p.error(f"--seeds must be at least 2 (for a confidence interval), got {args.seeds}")
    try:
        at = [int(a) for a in args.at.split(",")]
    except ValueError:
        p.error(f"--at must be comma-separated step counts, got {args.at!r}")
    if any(a < 1 for a in at):
        p.error(f"--at steps must be at least 1, got {args.at!r}")
    return args


def play(env, policy, name: str, seed: int, at: list[int]) -> dict:
    """One episode: steps to full coverage (None if never) and CPR at `at`."""
    observations, infos = env.reset(seed=seed)
    cprs = [env.metrics()["cpr"]]
    while env.agents:
        if name == "ppo":
            actions = policy.act(observations, infos)
        else:
            actions = policy.act(env)
        observations, _, _, _, infos = env.step(actions)
        cprs.append(next(iter(infos.values()))["cpr"])
    metrics = env.metrics()
    return {
        "seed": seed,
        "steps_to_full": metrics["steps_to_full"],
        "steps": len(cprs) - 1,
        # After the episode's end the coverage stays where it ended.
        "cpr_at": {str(k): cprs[min(k, len(cprs) - 1)] for k in at},
    }


def interval(values: list[float]) -> tuple[float, float]:
    """Mean and the half-width of its 95 % Student's t interval."""
    a = np.asarray(values, dtype=float)
    half = stats.t.ppf(0.975, len(a) - 1) * a.std(ddof=1) / math.sqrt(len(a))
    return float(a.mean()), float(half)


def evaluate(args: Args) -> dict:
    saved_args: dict = {}
    agent = None
    names = args.policies.split(",")
    if "ppo" in names:
        agent, saved = load_agent(args.checkpoint)
        saved_args = saved["args"]
    scenario = args.scenario or saved_args.get("scenario", "warehouse")
    robots = args.robots or saved_args.get("robots") or None
    max_cycles = args.max_cycles or saved_args.get("max_cycles") or None
    at = [int(a) for a in args.at.split(",")]
    seeds = range(args.first_seed, args.first_seed + args.seeds)
    results: dict = {}
    for name in names:
        runs = []
        for seed in seeds:
            env = robocover.parallel_env(
                scenario=scenario, n_robots=robots, max_cycles=max_cycles, action_features=True
            )
            if name == "ppo":
                policy = PPOPolicy(agent, stochastic=args.stochastic, seed=seed)
            else:
                policy = robocover.make_policy(
                    name,
                    seed=seed,
                    iterations=args.iterations,
                    time_limit=None,
                    threads=args.threads,
                )
            runs.append(play(env, policy, name, seed, at))
        results[name] = runs
    first = names[0]
    summary = {}
    for name, runs in results.items():
        # An unfinished episode counts as its whole length: a lower bound on
        # its steps to full coverage.
        steps = [r["steps_to_full"] if r["steps_to_full"] is not None else r["steps"] for r in runs]
        row = {
            "full": sum(r["steps_to_full"] is not None for r in runs),
            "episodes": len(runs),
            "steps_to_full": interval(steps),
            "cpr_at": {str(k): interval([r["cpr_at"][str(k)] for r in runs]) for k in at},
        }
        if name != first:
            base = results[first]
            base_steps = [
                r["steps_to_full"] if r["steps_to_full"] is not None else r["steps"] for r in base
            ]
            row["minus_" + first] = interval([a - b for a, b in zip(steps, base_steps)])
        summary[name] = row
    return {
        "scenario": scenario,
        "robots": robots,
        "max_cycles": max_cycles,
        "seeds": list(seeds),
        "args": asdict(args),
        "summary": summary,
        "episodes": results,
    }


def table(report: dict) -> str:
    names = list(report["summary"])
    first = names[0]
    at = list(report["summary"][first]["cpr_at"])
    head = ["policy", "full", "steps to full"] + [f"CPR at {k}" for k in at]
    head.append(f"steps to full minus {first}'s (paired)")
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for name, row in report["summary"].items():
        mean, half = row["steps_to_full"]
        cells = [name, f"{row['full']}/{row['episodes']}", f"{mean:.1f} ± {half:.1f}"]
        cells += [f"{m:.3f} ± {h:.3f}" for m, h in row["cpr_at"].values()]
        diff = row.get("minus_" + first)
        cells.append(f"{diff[0]:+.1f} ± {diff[1]:.1f}" if diff else "")
        lines.append("| " + " | ".join(cells) + " |")
    caption = (
        f"{report['scenario']}, {report['robots'] or 'default'} robots, "
        f"{len(report['seeds'])} seeds ({report['seeds'][0]}-{report['seeds'][-1]}); "
        "mean ± 95 % CI half-width"
    )
    return caption + "\n\n" + "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> None:
    args = parse(argv)
    try:
        report = evaluate(args)
    except robocover.RobocoverError as err:
        print(f"evaluate.py: error: {err}", file=sys.stderr)
        sys.exit(2)
    out = Path(args.out or (Path(args.checkpoint).parent if args.checkpoint else "."))
    out.mkdir(parents=True, exist_ok=True)
    (out / "evaluation.json").write_text(json.dumps(report, indent=1) + "\n")
    text = table(report)
    (out / "evaluation.md").write_text(text)
    print(text, end="")


if __name__ == "__main__":
    main()
