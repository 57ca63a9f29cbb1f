"""The ``robocover`` command: ``demo``, ``run`` and ``scenarios``."""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from . import _core
from .errors import RobocoverError
from .parallel import CoverageEnv, parallel_env
from .policies import GreedyPolicy, MCTSPolicy, RandomPolicy

POLICIES = ("mcts", "greedy", "random")


def make_policy(name: str, seed: int, iterations: int, time_limit: float) -> Any:
    if name == "mcts":
        return MCTSPolicy(iterations=iterations, time_limit=time_limit, seed=seed)
    return GreedyPolicy() if name == "greedy" else RandomPolicy(seed)


def episode(env: CoverageEnv, policy: Any, seed: int, steps: int | None, quiet: bool) -> dict[str, Any]:
    """Runs one episode; returns the metrics with the per-step CPR curve."""
    env.reset(seed=seed)
    limit = env.max_cycles if steps is None else min(steps, env.max_cycles)
    curve = [env.metrics()["cpr"]]
    t0 = time.perf_counter()
    live = sys.stdout.isatty()
    width = 30
    for t in range(1, limit + 1):
        env.step(policy.act(env))
        cpr = env.metrics()["cpr"]
        curve.append(cpr)
        last = not env.agents or t == limit
        if quiet or not (last or (t % 5 == 0 if live else t % 50 == 0)):
            continue
        done = int(width * t / limit)
        line = f"  [{'#' * done}{'.' * (width - done)}] step {t:4d}/{limit}  CPR {100 * cpr:5.1f} %"
        # A terminal gets one line redrawn in place, a log one line per report.
        print(f"\r{line}" if live else line, end="\n" if last or not live else "", flush=True)
        if not env.agents:
            break
    metrics = env.metrics()
    metrics["wall_time_s"] = time.perf_counter() - t0
    metrics["cpr_curve"] = curve
    return metrics


def table(metrics: dict[str, Any], k: int) -> str:
    full = metrics["steps_to_full"]
    rows = [
        (f"steps to 100 % (k = {k})", "not reached" if full is None else str(full)),
        (f"CPR at k = {k}", f"{100 * metrics['cpr']:.1f} %"),
        ("CPR at k = 1", f"{100 * metrics['coverage_k1']:.1f} %"),
        ("overlap_max", f"{metrics['overlap_max']:.3f}"),
        ("path length per robot", ", ".join(f"{p:.1f} m" for p in metrics["path_length"])),
        ("contacts", str(metrics["contacts"])),
        ("steps run", str(metrics["steps"])),
        ("wall time", f"{metrics['wall_time_s']:.2f} s"),
    ]
    w = max(len(name) for name, _ in rows)
    return "\n".join(f"  {name:<{w}}  {value}" for name, value in rows)


def write_outputs(out: Path, env: CoverageEnv, metrics: dict[str, Any]) -> None:
    out.mkdir(parents=True, exist_ok=True)
    (out / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n")
    np.savez_compressed(out / "final.npz", counts=env.counts(), coverable=env.coverable(), poses=env.poses())
    (out / "final_map.txt").write_text(env._core.render_ansi())


def cmd_run(args: argparse.Namespace) -> int:
    config = {"k": args.k}
    env = parallel_env(
        scenario=args.scenario, n_robots=args.robots, map=args.map, max_cycles=args.steps, **config
    )
    source = args.map if args.map else args.scenario
    print(f"robocover: {args.policy} policy, {env.num_agents or len(env.possible_agents)} robots, {source}, seed {args.seed}")
    policy = make_policy(args.policy, args.seed, args.iterations, args.time_limit)
    metrics = episode(env, policy, args.seed, args.steps, args.quiet)
    metrics.update(policy=args.policy, scenario=None if args.map else args.scenario, map=args.map, seed=args.seed)
    print(table(metrics, args.k))
    out = Path(args.out)
    write_outputs(out, env, metrics)
    print(f"  wrote {out / 'metrics.json'}, {out / 'final.npz'}, {out / 'final_map.txt'}")
    return 0


def cmd_scenarios(args: argparse.Namespace) -> int:
    header = f"  {'name':<10} {'size':>13} {'robots':>6} {'coverable':>10} {'max steps':>9}  description"
    print(header)
    for name in _core.scenario_names():
        info = _core.scenario_info(name)
        core = _core.CoreEnv(scenario=name, seed=0)
        m = core.map
        area = core.metrics()["coverable_cells"] * m.resolution**2
        print(
            f"  {name:<10} {m.width:>5.1f} x {m.height:<5.1f}m {info['default_robots']:>6} "
            f"{area:>8.1f} m2 {info['max_cycles']:>9}  {info['description']}"
        )
    return 0


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="robocover",
        description="Multi-robot area coverage: run a planner on a warehouse, an office or your own ROS map.",
    )
    sub = p.add_subparsers(dest="command", metavar="COMMAND", required=True)

    def add_run_options(sp: argparse.ArgumentParser, out: str) -> None:
        sp.add_argument("--scenario", default="warehouse", help="built-in scenario (see `robocover scenarios`)")
        sp.add_argument("--map", default=None, help="a ROS map YAML, PNG/PGM image or .npy grid instead of a scenario")
        sp.add_argument("--robots", type=int, default=None, help="team size (scenario default: 3)")
        sp.add_argument("--policy", choices=POLICIES, default="mcts", help="policy that drives the robots")
        sp.add_argument("--iterations", type=int, default=1200, help="MCTS simulations per decision")
        sp.add_argument("--time-limit", type=float, default=0.75, help="MCTS seconds per decision at most")
        sp.add_argument("--seed", type=int, default=0, help="episode seed (start poses, procedural maps)")
        sp.add_argument("--steps", type=int, default=None, help="step budget (scenario default)")
        sp.add_argument("--k", type=int, default=2, help="detections a cell needs to count as covered")
        sp.add_argument("--out", default=out, help=f"output folder (default {out})")
        sp.add_argument("--quiet", action="store_true", help="no progress bar")

    demo = sub.add_parser("demo", help="three robots cover the warehouse; writes robocover-demo/")
    add_run_options(demo, "robocover-demo")
    run = sub.add_parser("run", help="any scenario or map, any built-in policy")
    add_run_options(run, "robocover-run")
    sub.add_parser("scenarios", help="list the built-in scenarios")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    p = parser()
    args = p.parse_args(argv)
    try:
        if args.command == "scenarios":
            return cmd_scenarios(args)
        return cmd_run(args)
    except (RobocoverError, OSError) as err:
        p.exit(2, f"robocover: error: {err}\n")
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
