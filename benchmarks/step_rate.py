"""Steps per second of `parallel_env.step` through the Python API.

`warehouse`, 3 robots, uniformly drawn legal actions, episodes reset when
they end (the reset is timed too). Prints one line per run; see
`cargo bench -p robocover-core` for the engine alone.

    python benchmarks/step_rate.py [--steps N] [--scenario NAME] [--robots N]
"""

from __future__ import annotations

import argparse
import time
from dataclasses import dataclass

import numpy as np
import robocover


@dataclass
class Args:
    steps: int = 100_000
    scenario: str = "warehouse"
    robots: int = 3
    seed: int = 0


def parse() -> Args:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    for name, default in vars(Args()).items():
        p.add_argument(f"--{name}", type=type(default), default=default)
    return Args(**vars(p.parse_args()))


def run(args: Args) -> float:
    env = robocover.parallel_env(scenario=args.scenario, n_robots=args.robots)
    env.reset(seed=args.seed)
    rng = np.random.default_rng(args.seed)
    # Pre-drawn uniforms keep the policy's cost out of the figure.
    draws = rng.random((args.steps, args.robots))
    agents = env.possible_agents
    t0 = time.perf_counter()
    for t in range(args.steps):
        if not env.agents:
            env.reset()
        masks = env.action_masks()
        legal = masks.sum(axis=1)
        picks = (draws[t] * legal).astype(int)
        env.step({a: int(picks[i]) for i, a in enumerate(agents)})
    elapsed = time.perf_counter() - t0
    return args.steps / elapsed


def main() -> None:
    args = parse()
    rate = run(args)
    print(f"parallel_env.step  {args.scenario}  {args.robots} robots  {rate:,.0f} steps/s")


if __name__ == "__main__":
    main()
