"""Peak MCTS tree memory over the whole matrix: every built-in scenario,
both sensors, 3, 8 and 16 robots (or `--teams`), fresh and reused trees,
either action set.

Runs the engine's `plan` example (a counting allocator: the bytes the
trees really hold, not an estimate) for `--decisions` decisions (or the
whole episode) of `--iterations` on one thread, with the default memory
budget, and prints the peak per cell beside the targets, which hold at
1,200 iterations: 5, 10 and 20 MB for 3, 8 and 16 robots.

    python benchmarks/tree_memory.py [--decisions 40] [--iterations 1200]
        [--teams 3,8,16] [--action-set top3] [--out F.json]

Team sizes without a target (1, 2, 5, ...) are measured and printed with
a dash for the target.
"""

from __future__ import annotations

import argparse
import json
import re
import subprocess
from dataclasses import asdict, dataclass
from pathlib import Path

import robocover
from tqdm import tqdm

SCENARIOS = tuple(robocover.scenarios())
SENSORS = ("lidar", "footprint")
#: Peak tree memory allowed at 1,200 iterations, MB (10^6 bytes).
TARGET_MB = {3: 5.0, 8: 10.0, 16: 20.0}
ROOT = Path(__file__).resolve().parent.parent


@dataclass
class Args:
    decisions: int = 40
    iterations: int = 1200
    teams: str = "3,8,16"
    action_set: str = "top3"
    #: Default: benchmarks/results/tree_memory_ACTION_SET.json.
    out: str = ""


def parse() -> Args:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    for name, default in vars(Args()).items():
        choices = ("top3", "raw") if name == "action_set" else None
        flag = f"--{name.replace('_', '-')}"
        p.add_argument(flag, type=type(default), default=default, choices=choices)
    args = Args(**vars(p.parse_args()))
    args.out = args.out or f"benchmarks/results/tree_memory_{args.action_set}.json"
    return args


def build() -> Path:
    subprocess.run(
        ["cargo", "build", "--release", "--quiet", "-p", "robocover-core", "--example", "plan"],
        cwd=ROOT,
        check=True,
    )
    meta = subprocess.run(
        ["cargo", "metadata", "--format-version", "1", "--no-deps"],
        cwd=ROOT,
        check=True,
        capture_output=True,
        text=True,
    )
    return Path(json.loads(meta.stdout)["target_directory"]) / "release" / "examples" / "plan"


def peak_mb(binary: Path, args: Args, sensor: str, scenario: str, n: int, reuse: bool) -> float:
    cmd = [binary, args.iterations, 1, args.decisions, n, int(reuse), "-"]
    cmd += [scenario, sensor, args.action_set]
    out = subprocess.run([str(c) for c in cmd], capture_output=True, text=True)
    match = re.search(r"peak ([\d.]+) MB", out.stdout)
    if out.returncode != 0 or match is None:
        raise RuntimeError(
            f"{' '.join(map(str, cmd))} failed (exit {out.returncode}): "
            f"{out.stderr.strip() or out.stdout.strip()}"
        )
    return float(match.group(1))


def main() -> None:
    args = parse()
    teams = [int(n) for n in args.teams.split(",")]
    binary = build()
    cells = [
        (s, sc, n, r) for s in SENSORS for n in teams for sc in SCENARIOS for r in (False, True)
    ]
    peaks = {
        cell: peak_mb(binary, args, *cell) for cell in tqdm(cells, desc="tree memory", unit="cell")
    }
    print("| actions | sensor | robots | target | " + " | ".join(SCENARIOS) + " |")
    print("|---|---|---|---|" + "---|" * len(SCENARIOS))
    for sensor in SENSORS:
        for n in teams:
            line = [
                f"{peaks[sensor, sc, n, False]:.1f} / {peaks[sensor, sc, n, True]:.1f}"
                for sc in SCENARIOS
            ]
            target = f"{TARGET_MB[n]:g} MB" if n in TARGET_MB else "-"
            cells = " | ".join(line)
            print(f"| {args.action_set} | {sensor} | {n} | {target} | {cells} |")
    print(f"(peak MB, fresh / reused trees, {args.action_set} actions)")
    for n in teams:
        worst = max(mb for (_, _, m, _), mb in peaks.items() if m == n)
        if n not in TARGET_MB:
            print(f"{n} robots: worst {worst:.1f} MB (no target)")
            continue
        verdict = "within" if worst <= TARGET_MB[n] else "OVER"
        print(f"{n} robots: worst {worst:.1f} MB, {verdict} the {TARGET_MB[n]:g} MB target")
    rows = [
        {
            "sensor": s,
            "scenario": sc,
            "robots": n,
            "reuse": r,
            "action_set": args.action_set,
            "peak_mb": mb,
        }
        for (s, sc, n, r), mb in peaks.items()
    ]
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({"args": asdict(args), "rows": rows}, indent=2) + "\n")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
