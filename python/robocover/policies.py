"""Built-in policies. Each has ``act(env) -> {agent: action}`` for a
:class:`robocover.parallel.CoverageEnv` (or anything whose ``unwrapped`` is
one)."""

from __future__ import annotations

from typing import Any

import numpy as np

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
