"""The Gymnasium environment: one controller drives the whole team."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces

from . import convert
from .env_base import ACTION_FEATURES, RENDER_MODES, EnvBase, reset_terms, step_terms
from .maps import MapLike


class CoverageGymEnv(EnvBase, gymnasium.Env):
    """Centralised multi-robot coverage (``gymnasium.make("robocover/Coverage-v0")``).

    The same world as :class:`robocover.CoverageEnv`, whose docstring is the
    env card (arguments, configuration keys, observation, actions, reward),
    seen by one controller: the observation is the state (``Box(0, 1, (256 +
    5N + 15,), float32)``, robot 0 first), the action is
    ``MultiDiscrete([n_actions] * N)`` (one action per robot: 3 in ``top3``,
    15 with ``action_set="raw"``), the reward is the team reward, and
    ``info["action_mask"]`` is an ``(N, n_actions)`` int8 array.
    ``obs_mode="dict"`` puts the mask into the observation as
    ``{"observation", "action_mask"}``.
    """

    metadata = {"render_modes": RENDER_MODES, "render_fps": 5}

    def __init__(
        self,
        scenario: str = "warehouse",
        n_robots: int | None = None,
        render_mode: str | None = None,
        max_cycles: int | None = None,
        map: MapLike | None = None,
        starts: Sequence[Sequence[float]] | None = None,
        **config: Any,
    ) -> None:
        self._build(scenario, n_robots, render_mode, max_cycles, map, starts, config)
        n, length, n_actions = self._core.n_robots, self._core.obs_len, self._core.n_actions
        self.n_robots = n
        vector = spaces.Box(0.0, 1.0, (length,), np.float32)
        if self.obs_mode == "vector":
            self.observation_space = vector
        else:
            self.observation_space = spaces.Dict(
                {
                    "observation": vector,
                    "action_mask": spaces.Box(0, 1, (n, n_actions), np.int8),
                    "action_features": spaces.Box(
                        0.0, 1.0, (n, n_actions, ACTION_FEATURES), np.float32
                    ),
                }
            )
        self.action_space = spaces.MultiDiscrete([n_actions] * n)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        _, masks = self._core.reset(seed)
        self._masks = masks
        info = {
            "action_mask": masks,
            "masked_action": np.zeros(self.n_robots, dtype=bool),
            **reset_terms(self._core.cpr),
        }
        return self._observation(masks, info), info

    def step(self, action: Any):
        joint = convert.int_array(action, (self.n_robots,), what="action (one per robot)")
        step = self._core.step(joint.tolist())
        masks = self._masks = step.masks
        info = {"action_mask": masks, "masked_action": np.array(step.masked), **step_terms(step)}
        return self._observation(masks, info), step.reward, step.terminated, step.truncated, info

    def _observation(self, masks: np.ndarray, info: dict[str, Any]) -> Any:
        """The observation; adds the action features to `info` when asked for."""
        state = self._core.state()
        features = self._features()
        if self._info_features and features is not None:
            info["action_features"] = features
        if self.obs_mode == "vector":
            return state
        return {"observation": state, "action_mask": masks, "action_features": features}
