"""Evaluate the built-in policies on a scenario over several seeds.

    python baselines/evaluate_policies.py --scenario warehouse --robots 3 --seeds 10

Prints, per policy, the mean and spread of the CPR reached, the steps to full
coverage (where reached), overlap_max and contacts.
"""

from __future__ import annotations

import argparse
import statistics
from dataclasses import dataclass, fields

import robocover


@dataclass
class Args:
    scenario: str = "warehouse"
    robots: int = 3
    seeds: int = 10
    steps: int = 300
    policies: str = "mcts,greedy,random"
    iterations: int = 300


def parse() -> Args:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    for f in fields(Args):
        p.add_argument(f"--{f.name}", type=type(f.default), default=f.default)
    return Args(**vars(p.parse_args()))


def evaluate(args: Args, name: str) -> list[dict]:
    results = []
    for seed in range(args.seeds):
        env = robocover.parallel_env(
            scenario=args.scenario, n_robots=args.robots, max_cycles=args.steps
        )
        env.reset(seed=seed)
        policy = robocover.make_policy(name, seed=seed, iterations=args.iterations)
        while env.agents:
            env.step(policy.act(env))
        results.append(env.metrics())
    return results


def main() -> None:
    args = parse()
    print(f"{args.scenario}, {args.robots} robots, {args.seeds} seeds, {args.steps} steps")
    print(
        f"{'policy':<8} {'CPR':>14} {'full':>6} {'steps to full':>14} "
        f"{'overlap_max':>12} {'contacts':>9}"
    )
    for name in args.policies.split(","):
        runs = evaluate(args, name)
        cpr = [r["cpr"] for r in runs]
        full = [r["steps_to_full"] for r in runs if r["steps_to_full"] is not None]
        spread = statistics.pstdev(cpr)
        steps = f"{statistics.mean(full):.1f}" if full else "-"
        overlap = statistics.mean(r["overlap_max"] for r in runs)
        contacts = statistics.mean(r["contacts"] for r in runs)
        print(
            f"{name:<8} {100 * statistics.mean(cpr):6.1f} ± {100 * spread:4.1f} % "
            f"{len(full):>3}/{len(runs):<2} {steps:>14} {overlap:>12.3f} {contacts:>9.1f}"
        )


if __name__ == "__main__":
    main()
