"""Built-in policies. Each has ``act(env) -> {agent: action}`` for a
:class:`robocover.parallel.CoverageEnv` (or anything whose ``unwrapped`` is
one)."""

from __future__ import annotations

import os
from typing import Any

import numpy as np

from . import _core, convert
from .errors import ConfigError
from .plan import Plan, make_plan

POLICIES = ("mcts", "greedy", "random")


def make_policy(name: str, seed: int | None = None, **options: Any) -> Any:
    """The built-in policy called ``name`` (one of ``POLICIES``). ``options``
    are ``MCTSPolicy``'s keywords; greedy and random have none and take no
    notice of them, so that one set of options serves every name."""
    if name == "mcts":
        return MCTSPolicy(seed=seed, **options)
    if name == "greedy":
        return GreedyPolicy()
    if name == "random":
        return RandomPolicy(seed)
    raise ConfigError(f"policy must be one of {', '.join(POLICIES)}, got {name!r}")


def _per_agent(base: Any, actions: list[int]) -> dict[str, int]:
    """A joint action (robot 0 first) as the dict ``step`` takes."""
    return {a: actions[base.possible_agents.index(a)] for a in base.agents}


class GreedyPolicy:
    """Every robot's best-scored feasible candidate: action 0 in ``top3``,
    that candidate's own index with ``action_set="raw"``."""

    def act(self, env: Any) -> dict[str, int]:
        base = env.unwrapped
        return _per_agent(base, base._core.best_actions())


class RandomPolicy:
    """Uniform over each robot's legal actions, from a seeded generator."""

    def __init__(self, seed: int | None = None) -> None:
        self._rng = np.random.default_rng(convert.policy_seed(seed))

    def act(self, env: Any) -> dict[str, int]:
        base = env.unwrapped
        masks = base.action_masks()
        out = {}
        for agent in base.agents:
            legal = np.flatnonzero(masks[base.possible_agents.index(agent)])
            out[agent] = int(self._rng.choice(legal))
        return out


class MCTSPolicy:
    """Monte Carlo Tree Search over joint actions, run in the engine.

    Each decision runs ``iterations`` simulations (stopping early after
    ``time_limit`` seconds; None for no limit) over two root-parallel trees
    on ``threads`` threads (default: every core), and plays the most visited
    action. Teams up to 4 robots search joint actions (3^N per node), larger
    ones per-robot (decoupled) statistics; ``mode`` forces either. Trees are
    kept between decisions when the world is where the last plan led.
    With ``time_limit=None`` and a ``seed`` the decisions do not depend on
    the thread count or the machine's speed; with a time limit that cuts a
    search short they can. ``last_stats`` holds the last decision's phase,
    iterations, wall time, nodes (and how many were reused), depth, root
    visits, chosen actions, expected CPR gain and tree bytes.
    """

    def __init__(
        self,
        iterations: int = 1200,
        time_limit: float | None = 0.75,
        c: float = 1.414,
        threads: int | None = None,
        seed: int | None = None,
        depth: int = 2,
        mode: str = "auto",
        overlap_weight: float = 10.0,
        reuse: bool = True,
        replan_components: int | None = 5,
        cleanup_cpr: float | None = 0.95,
    ) -> None:
        self.threads = (os.cpu_count() or 1) if threads is None else threads
        self._planner = _core.CorePlanner(
            iterations=iterations,
            time_limit=convert.optional_number("time_limit", time_limit),
            c=convert.number("c", c),
            threads=self.threads,
            depth=depth,
            mode=mode,
            overlap_weight=convert.number("overlap_weight", overlap_weight),
            reuse=bool(reuse),
            replan_components=replan_components,
            cleanup_cpr=convert.optional_number("cleanup_cpr", cleanup_cpr),
        )
        self._rng = np.random.default_rng(convert.policy_seed(seed))
        self.last_stats: dict[str, Any] | None = None

    def act(self, env: Any) -> dict[str, int]:
        base = env.unwrapped
        return _per_agent(base, self._decide(base))

    def plan(self, env: Any, start_time: float | None = None) -> Plan:
        """Decides like :meth:`act` and returns the timestamped, smoothed plan
        of the line the search expects to follow; ``plan.actions[0]`` is the
        decision. ``start_time`` defaults to the env's clock (steps x dt)."""
        base = env.unwrapped
        self._decide(base)
        stats = self.last_stats or {}
        line = stats.get("line") or [stats["actions"]]
        return make_plan(base, line, start_time, stats)

    def _decide(self, base: Any) -> list[int]:
        core = base._core
        if core.steps == 0:
            self._planner.clear()
        actions, self.last_stats = self._planner.plan(core, int(self._rng.integers(2**63)))
        return actions
