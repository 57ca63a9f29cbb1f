"""Built-in policies. Each has ``act(env) -> {agent: action}`` for a
:class:`robocover.parallel.CoverageEnv` (or anything whose ``unwrapped`` is
one)."""

from __future__ import annotations

import numbers
import os
from typing import Any

import numpy as np

from .errors import ConfigError
from .world import check_seed


class GreedyPolicy:
    """Always the best-scored feasible candidate (action 0)."""

    def act(self, env: Any) -> dict[str, int]:
        return dict.fromkeys(env.unwrapped.agents, 0)


class RandomPolicy:
    """Uniform over each robot's legal actions, from a seeded generator."""

    def __init__(self, seed: int | None = None) -> None:
        self._rng = np.random.default_rng(check_seed(seed))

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

    Each decision searches ``iterations`` simulations (stopping early at
    ``time_limit`` seconds) over two root-parallel trees on ``threads``
    threads (default: every core), and plays the most visited joint action.
    With an iteration budget and a ``seed`` the decision does not depend on
    the thread count. ``last_stats`` holds the last decision's iterations,
    wall time, tree nodes, depth, root visit counts and expected CPR gain.
    """

    def __init__(
        self,
        iterations: int = 1200,
        time_limit: float = 0.75,
        c: float = 1.414,
        threads: int | None = None,
        seed: int | None = None,
        depth: int = 2,
    ) -> None:
        for name, value in (("iterations", iterations), ("depth", depth)):
            if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < (1 if name == "iterations" else 0):
                raise ConfigError(f"{name} must be an integer >= {1 if name == 'iterations' else 0}, got {value!r}")
        for name, value in (("time_limit", time_limit), ("c", c)):
            if isinstance(value, bool) or not isinstance(value, numbers.Real) or not np.isfinite(value):
                raise ConfigError(f"{name} must be a finite number, got {value!r}")
        if time_limit <= 0:
            raise ConfigError(f"time_limit must be > 0, got {time_limit!r}")
        if c < 0:
            raise ConfigError(f"c must be >= 0, got {c!r}")
        if threads is not None and (isinstance(threads, bool) or not isinstance(threads, numbers.Integral) or threads < 1):
            raise ConfigError(f"threads must be None or an integer >= 1, got {threads!r}")
        self.iterations, self.time_limit, self.c, self.depth = int(iterations), float(time_limit), float(c), int(depth)
        self.threads = threads if threads is not None else (os.cpu_count() or 1)
        self._rng = np.random.default_rng(check_seed(seed))
        self.last_stats: dict[str, Any] | None = None

    def act(self, env: Any) -> dict[str, int]:
        base = env.unwrapped
        seed = int(self._rng.integers(2**63))
        actions, self.last_stats = base._core.plan_mcts(
            self.iterations, self.time_limit, self.c, self.threads, seed, depth=self.depth
        )
        return {a: actions[base.possible_agents.index(a)] for a in base.agents}
