"""Cells: one (scenario, team size, sensor, policy, seed) episode each, keyed
by a hash of everything that decides its result, and the code that plays
one and returns its row.

A cell's result depends on its config alone: the env is reset with the
cell's seed, the policy is seeded from it, and MCTS searches to its
iteration count without a time limit on one thread (its two trees do not
depend on the thread count). So no backend, worker count or order of
execution changes a row, apart from its timings.
"""

from __future__ import annotations

import hashlib
import json
import time
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from .. import __version__, _core
from ..errors import SuiteError
from ..parallel import parallel_env
from ..policies import make_policy
from .suite import PolicySpec, Source, Suite

#: The steps at which every row records the CPR reached.
CPR_AT = (25, 50, 100)


@dataclass(frozen=True)
class Cell:
    source: Source
    n_robots: int
    sensor: str
    k: int
    policy: PolicySpec
    seed: int
    max_cycles: int | None

    def config(self) -> dict[str, Any]:
        """What decides the cell's result (and its labels): the key's input."""
        return {
            "source": asdict(self.source) | {"map_path": None},
            "n_robots": self.n_robots,
            "sensor": self.sensor,
            "k": self.k,
            "policy": {
                "label": self.policy.label,
                "kind": self.policy.kind,
                # The checkpoint's path is where this machine keeps it; its
                # hash is what it is.
                "params": {k: v for k, v in self.policy.params.items() if k != "checkpoint"},
                "checkpoint_sha256": self.policy.checkpoint_sha256,
            },
            "seed": self.seed,
            "max_cycles": self.max_cycles,
        }

    @property
    def key(self) -> str:
        text = json.dumps(self.config(), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()[:20]

    def payload_keys(self) -> tuple[str | None, str | None]:
        """The shared inputs the cell needs: its map file's grid, its checkpoint."""
        grid = f"map:{self.source.map_sha256}" if self.source.map_path else None
        ckpt = f"ppo:{self.policy.checkpoint_sha256}" if self.policy.kind == "ppo" else None
        return grid, ckpt


def make_cells(suite: Suite) -> list[Cell]:
    """Every cell of the suite, in the suite's order (sources, team sizes,
    sensors, policies, seeds); a policy restricted to some team sizes or
    sensors plays only those."""
    cells = []
    for source in suite.sources:
        for n in suite.robots:
            for sensor, k in suite.sensors:
                for policy in suite.policies:
                    if not policy.plays(n, sensor):
                        continue
                    for seed in suite.seeds:
                        cells.append(Cell(source, n, sensor, k, policy, seed, suite.max_cycles))
    if not cells:
        raise SuiteError(f"{suite.path}: the policies' robots and sensors leave no cell to play")
    return cells


def load_payloads(cells: list[Cell]) -> dict[str, Any]:
    """The map grids and PPO checkpoints the cells need, read once here so
    that workers (on other machines too) get them with the task instead of
    opening files they may not have. Checks that each checkpoint fits the
    team sizes it is asked to play."""
    from ..maps import load_map

    out: dict[str, Any] = {}
    for cell in cells:
        grid_key, ckpt_key = cell.payload_keys()
        if grid_key and grid_key not in out:
            m = load_map(cell.source.map_path, resolution=cell.source.resolution)
            out[grid_key] = (np.asarray(m.grid).copy(), m.resolution, tuple(m.origin))
        if ckpt_key and ckpt_key not in out:
            try:
                from .ppo import read_checkpoint
            except ImportError:
                raise SuiteError(
                    f"policy {cell.policy.label!r} needs torch: pip install 'robocover[rl]'"
                ) from None
            out[ckpt_key] = read_checkpoint(cell.policy.params["checkpoint"])
        if ckpt_key:
            saved = out[ckpt_key]
            want = 256 + 5 * cell.n_robots + 15
            if saved["obs_len"] != want:
                trained = (saved["obs_len"] - 271) // 5
                raise SuiteError(
                    f"policy {cell.policy.label!r}: its checkpoint reads the observations of "
                    f"{trained} robots ({saved['obs_len']} numbers), not {cell.n_robots}; "
                    f"restrict it with robots = [{trained}]"
                )
    return out


class _PPOPlayer:
    """A PPO checkpoint behind the ``act(env)`` of the other policies: it
    reads the observations and infos the last reset or step returned."""

    def __init__(self, saved: dict, stochastic: bool, seed: int) -> None:
        import torch

        from .ppo import PPOPolicy, agent_from

        # One thread: workers, not threads, share the machine.
        torch.set_num_threads(1)
        self.policy = PPOPolicy(agent_from(saved), stochastic=stochastic, seed=seed)
        self.last: tuple[dict, dict] = ({}, {})

    def act(self, env: Any) -> dict[str, int]:
        return self.policy.act(*self.last)


def play(cell: Cell, grid: Any = None, checkpoint: Any = None) -> dict[str, Any]:
    """Plays the cell's episode to its end and returns its row: the
    metrics, the CPR at fixed steps and every step, decision latencies and
    wall time."""
    t_setup = time.perf_counter()
    src = cell.source
    env_args: dict[str, Any] = {
        "n_robots": cell.n_robots,
        "sensor": cell.sensor,
        "k": cell.k,
        "max_cycles": cell.max_cycles,
    }
    if src.map_path is not None:
        cells, res, origin = grid
        env_args["map"] = _core.Map(cells, res, origin)
    else:
        env_args["scenario"] = src.scenario
        if src.map_size is not None:
            env_args["map_size"] = src.map_size
    kind, params = cell.policy.kind, cell.policy.params
    if kind == "ppo":
        env_args["action_features"] = True
    env = parallel_env(**env_args)
    if kind == "ppo":
        policy: Any = _PPOPlayer(checkpoint, params.get("stochastic", False), cell.seed)
    elif kind == "mcts":
        policy = make_policy("mcts", seed=cell.seed, time_limit=None, threads=1, **params)
    else:
        policy = make_policy(kind, seed=cell.seed)
    setup = time.perf_counter() - t_setup

    t0 = time.perf_counter()
    observations, infos = env.reset(seed=cell.seed)
    cpr = [env.unwrapped._core.cpr]
    latency = []
    while env.agents:
        if kind == "ppo":
            policy.last = (observations, infos)
        tic = time.perf_counter()
        actions = policy.act(env)
        latency.append(1000 * (time.perf_counter() - tic))
        observations, _, _, _, infos = env.step(actions)
        cpr.append(env.unwrapped._core.cpr)
    wall = time.perf_counter() - t0
    m = env.metrics()
    res = env.unwrapped.map.resolution
    paths = [float(p) for p in m["path_length"]]
    full = m["steps_to_full"] is not None
    # LB1, the footprint bound: every coverable cell swept once by a swath
    # one cell wide, shared by the team (metres of driving per robot).
    lb1 = m["coverable_cells"] * res / cell.n_robots
    lat = np.asarray(latency)
    row: dict[str, Any] = {
        "key": cell.key,
        "scenario": src.label,
        "scenario_name": src.scenario,
        "map_size": src.map_size,
        "map_file": src.map_path,
        "map_sha256": src.map_sha256,
        "n_robots": cell.n_robots,
        "sensor": cell.sensor,
        "k": cell.k,
        "policy": cell.policy.label,
        "policy_kind": kind,
        "policy_params": json.dumps(
            {k: v for k, v in params.items() if k != "checkpoint"}, sort_keys=True
        ),
        "seed": cell.seed,
        "max_cycles": env.max_cycles,
        "steps": m["steps"],
        "full": full,
        "steps_to_full": m["steps_to_full"],
        "cpr": m["cpr"],
        "coverage_k1": m["coverage_k1"],
        "overlap_max": m["overlap_max"],
        "makespan": m["makespan"],
        "path_length": paths,
        "path_length_max": max(paths),
        "path_length_mean": float(np.mean(paths)),
        "contacts": m["contacts"],
        "masked_actions": m["masked_actions"],
        "coverable_cells": m["coverable_cells"],
        "covered_cells": m["covered_cells"],
        "cell_size": res,
        "lb1": lb1,
        "makespan_lb1": max(paths) / lb1 if full and cell.sensor == "footprint" else None,
        **{f"cpr_at_{t}": cpr[min(t, len(cpr) - 1)] for t in CPR_AT},
        "decisions": len(latency),
        "latency_p50_ms": float(np.percentile(lat, 50)) if len(lat) else None,
        "latency_p90_ms": float(np.percentile(lat, 90)) if len(lat) else None,
        "latency_p99_ms": float(np.percentile(lat, 99)) if len(lat) else None,
        "latency_max_ms": float(lat.max()) if len(lat) else None,
        "setup_s": setup,
        "wall_time_s": wall,
        "version": __version__,
        "cpr_curve": cpr,
        "latency_ms": [round(x, 4) for x in latency],
    }
    return row


#: Columns that hold timings: they differ from run to run, the rest never.
TIMING_COLUMNS = (
    "latency_p50_ms",
    "latency_p90_ms",
    "latency_p99_ms",
    "latency_max_ms",
    "setup_s",
    "wall_time_s",
    "latency_ms",
)
