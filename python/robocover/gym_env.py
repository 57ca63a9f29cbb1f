"""The Gymnasium environment: one controller drives the whole team."""

from __future__ import annotations

from typing import Any, Sequence

import gymnasium
import numpy as np
from gymnasium import spaces

from .errors import ActionError
from .maps import MapLike
from .world import RENDER_MODES, WorldView, check_seed


class CoverageGymEnv(WorldView, gymnasium.Env):
    """Centralised multi-robot coverage (``gymnasium.make("robocover/Coverage-v0")``).

    The same world as :class:`robocover.parallel.CoverageEnv`, seen by one
    controller: the observation is the state (``Box(0, 1, (256 + 5N + 15,),
    float32)``, robot 0 first), the action is ``MultiDiscrete([3] * N)``
    (one candidate index per robot), the reward is the team reward, and
    ``info["action_mask"]`` is an ``(N, 3)`` int8 array. ``obs_mode="dict"``
    puts the mask into the observation as ``{"observation", "action_mask"}``.
    Arguments and engine keys are those of ``robocover.parallel_env``.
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
                {"observation": vector, "action_mask": spaces.Box(0, 1, (n, n_actions), np.int8)}
            )
        self.action_space = spaces.MultiDiscrete([n_actions] * n)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        _, masks = self._core.reset(check_seed(seed))
        self._masks = masks
        return self._observation(masks), {"action_mask": masks, "cpr": self._core.cpr}

    def step(self, action: Any):
        joint = np.asarray(action)
        if joint.shape != (self.n_robots,) or joint.dtype.kind not in "iu":
            raise ActionError(
                f"action must be {self.n_robots} integers (one per robot), "
                f"got {action!r} with shape {joint.shape} and dtype {joint.dtype}"
            )
        try:
            step = self._core.step(joint.tolist())
        except OverflowError:
            raise ActionError(f"action {joint.tolist()} holds values outside the action space") from None
        _, masks, (reward, r_cov, r_time, r_contact), contacts, masked, terminated, truncated = step
        self._masks = masks
        info = {
            "action_mask": masks,
            "masked_action": np.array([bool(masked >> i & 1) for i in range(self.n_robots)]),
            "reward_coverage": r_cov,
            "reward_time": r_time,
            "reward_contact": r_contact,
            "contacts": contacts,
            "cpr": self._core.cpr,
        }
        return self._observation(masks), reward, terminated, truncated, info

    def _observation(self, masks: np.ndarray) -> Any:
        state = self._core.state()
        if self.obs_mode == "vector":
            return state
        return {"observation": state, "action_mask": masks}
