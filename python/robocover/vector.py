"""Batched environments stepped in the engine, for training at scale.

* :class:`VectorEnv`: ``num_envs`` coverage worlds, every robot an agent:
  observations ``(num_envs, N, 256 + 5N + 15)``, action masks
  ``(num_envs, N, 3)``, rewards, terminations and truncations
  ``(num_envs, N)``.
* :class:`CoverageVectorEnv`: the same as a ``gymnasium.vector.VectorEnv``
  for centralised control (``gymnasium.make_vec("robocover/Coverage-v0",
  num_envs=..., vectorization_mode="vector_entry_point")``).
* :class:`RobotVecEnv`: every robot of every env as one row (``num_envs * N``
  rows), the Stable-Baselines3 ``VecEnv`` interface, for parameter-sharing
  trainers.

The step runs in the engine over ``threads`` threads with the GIL released,
and writes into arrays numpy allocated once: the arrays a step returns are
overwritten by the next step or reset (copy what you keep). Env i is seeded
``env_seeds[i]``, derived from the vector's seed, and behaves exactly like
``robocover.parallel_env(...)`` reset with that seed. An env whose episode
ended resets at its next step, which ignores its actions and returns its
first observation with reward 0 (``metadata["autoreset_mode"]`` is
``NEXT_STEP``).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode

from . import _core, convert
from .env_base import ACTION_FEATURES
from .errors import ActionError
from .maps import MapLike, as_map


class _Batch:
    """The engine's batch of envs behind every vector class, and the one
    constructor they share; each class adds its spaces in ``_setup``."""

    _core: _core.CoreVectorEnv

    def __init__(
        self,
        num_envs: int = 1,
        scenario: str = "warehouse",
        n_robots: int | None = None,
        seed: int | None = None,
        threads: int | None = None,
        max_cycles: int | None = None,
        map: MapLike | None = None,
        starts: Sequence[Sequence[float]] | None = None,
        **config: Any,
    ) -> None:
        map = as_map(map)
        # What a copy is built from before it takes this batch's state.
        self._args = dict(
            num_envs=num_envs,
            scenario=scenario,
            n_robots=n_robots,
            seed=seed,
            threads=threads,
            max_cycles=max_cycles,
            map=map,
            starts=starts,
            **config,
        )
        # Gymnasium's make_vec passes a render_mode; the batch draws nothing.
        self.render_mode = config.pop("render_mode", None)
        self._info_features = convert.flag("action_features", config.pop("action_features", False))
        self._core = _core.CoreVectorEnv(
            num_envs,
            scenario=scenario,
            map=map,
            n_robots=n_robots,
            starts=convert.starts(starts),
            seed=convert.fresh_seed() if seed is None else seed,
            threads=(os.cpu_count() or 1) if threads is None else threads,
            max_cycles=max_cycles,
            **config,
        )
        self._setup()

    def _setup(self) -> None:
        raise NotImplementedError

    def _with_features(self, infos: dict[str, Any]) -> dict[str, Any]:
        """`infos` with every robot's action features, when asked for:
        (num_envs, N, actions, 5) float32, see the env card."""
        if self._info_features:
            infos["action_features"] = self._core.action_features()
        return infos

    def get_state(self) -> bytes:
        """Every env's whole state as bytes; ``set_state`` on a batch built
        with the same arguments continues from it step for step."""
        return self._core.get_state()

    def set_state(self, state: bytes) -> None:
        """Takes a state ``get_state`` gave; bad bytes raise ValueError and
        leave the batch as it was."""
        self._core.set_state(state, True)

    #: Attributes besides the engine's state that a copy keeps (the arrays
    #: copied: the engine's own buffers are overwritten by every step).
    _PICKLED: tuple[str, ...] = ("_masks",)

    def __getstate__(self) -> dict[str, Any]:
        extra = {
            k: np.copy(v) if isinstance(v, np.ndarray) else v
            for k, v in self.__dict__.items()
            if k in self._PICKLED
        }
        return {
            "args": self._args,
            "state": self._core.get_state(),
            "started": self._core.started,
            "extra": extra,
        }

    def __setstate__(self, saved: dict[str, Any]) -> None:
        _Batch.__init__(self, **saved["args"])
        self._core.set_state(saved["state"], saved["started"])
        self.__dict__.update(saved["extra"])


class VectorEnv(_Batch):
    """``num_envs`` coverage envs with one agent per robot (see the module)."""

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP}

    def _setup(self) -> None:
        e, n = self._core.num_envs, self._core.n_robots
        length, a = self._core.obs_len, self._core.n_actions
        self.num_envs, self.n_robots = e, n
        self.single_observation_space = spaces.Box(0.0, 1.0, (length,), np.float32)
        self.single_action_space = spaces.Discrete(a)
        self.observation_space = spaces.Box(0.0, 1.0, (e, n, length), np.float32)
        self.action_space = spaces.MultiDiscrete(np.full((e, n), a))
        self._masks = np.ones((e, n, a), np.int8)

    @property
    def env_seeds(self) -> list[int]:
        """The seed env i was last reset with (derived from the vector's seed)."""
        return self._core.seeds

    def reset(self, seed: int | Sequence[int] | None = None, options: dict | None = None):
        """Resets every env: with seeds derived from ``seed``, with one seed
        per env (env i then starts as a lone env reset with ``seed[i]``), or,
        with None, each continuing its own stream."""
        obs, masks = self._core.reset(seed)
        self._masks = masks
        return obs, self._with_features({"action_mask": masks})

    def step(self, actions: Any):
        acts = convert.int_array(actions, (self.num_envs, self.n_robots))
        obs, masks, rewards, terminated, truncated = self._core.step(acts)
        self._masks = masks
        return obs, rewards, terminated, truncated, self._with_features({"action_mask": masks})

    def action_masks(self) -> np.ndarray:
        return self._masks

    def metrics(self, i: int) -> dict[str, Any]:
        """The metrics of env i's current episode."""
        return self._core.metrics(i)

    def close(self) -> None:
        pass


class CoverageVectorEnv(_Batch, gymnasium.vector.VectorEnv):
    """Centralised control of ``num_envs`` envs: observation = each env's
    state (robot 0 first), action = one index per robot."""

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP}

    def _setup(self) -> None:
        e, n = self._core.num_envs, self._core.n_robots
        length, a = self._core.obs_len, self._core.n_actions
        self.num_envs, self.n_robots = e, n
        self.single_observation_space = spaces.Box(0.0, 1.0, (length,), np.float32)
        self.single_action_space = spaces.MultiDiscrete([a] * n)
        self.observation_space = gymnasium.vector.utils.batch_space(
            self.single_observation_space, e
        )
        self.action_space = gymnasium.vector.utils.batch_space(self.single_action_space, e)

    def reset(self, *, seed: int | Sequence[int] | None = None, options: dict | None = None):
        obs, masks = self._core.reset(seed)
        # Robot 0's observation is the state: its pose block leads either way.
        return obs[:, 0, :], self._with_features({"action_mask": masks})

    def step(self, actions: Any):
        acts = convert.int_array(actions, (self.num_envs, self.n_robots))
        obs, masks, rewards, terminated, truncated = self._core.step(acts)
        return (
            obs[:, 0, :],
            rewards[:, 0].astype(np.float64),
            terminated[:, 0],
            truncated[:, 0],
            self._with_features({"action_mask": masks}),
        )


class RobotVecEnv(_Batch):
    """Every robot of every env as one row: the Stable-Baselines3 ``VecEnv``
    interface (``num_envs`` = envs x robots), with same-step resets and
    ``infos[i]["terminal_observation"]`` as SB3 expects. Actions are the
    robots' indices; masked ones run as hold. ``action_masks()`` gives each
    row's legal actions, as sb3-contrib's ``MaskablePPO`` reads them."""

    _PICKLED = ("_masks", "_seed", "_actions")

    def _setup(self) -> None:
        self.envs, self.n_robots = self._core.num_envs, self._core.n_robots
        self.num_envs = self.envs * self.n_robots
        self.observation_space = spaces.Box(0.0, 1.0, (self._core.obs_len,), np.float32)
        self.action_space = spaces.Discrete(self._core.n_actions)
        self._actions: np.ndarray | None = None
        self._seed: int | None = None
        self._masks = np.ones((self.envs, self.n_robots, self._core.n_actions), np.int8)

    def reset(self) -> np.ndarray:
        obs, self._masks = self._core.reset(self._seed)
        self._seed = None
        return obs.reshape(self.num_envs, -1).copy()

    def action_masks(self) -> np.ndarray:
        """Each row's legal actions, ``(num_envs, n_actions)`` bool."""
        return self._masks.reshape(self.num_envs, -1).astype(bool)

    def step_async(self, actions: np.ndarray) -> None:
        a, shape = np.asarray(actions), (self.envs, self.n_robots)
        if a.size != self.num_envs:
            raise ActionError(
                f"actions must hold one index per row, shape ({self.num_envs},), "
                f"got shape {a.shape}"
            )
        self._actions = convert.int_array(a.reshape(shape), shape)

    def step_wait(self):
        obs, self._masks, rewards, terminated, truncated = self._core.step(self._actions)
        done = (terminated | truncated).reshape(-1)
        flat = obs.reshape(self.num_envs, -1)
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        if done.any():
            for i in np.flatnonzero(done):
                infos[i]["terminal_observation"] = flat[i].copy()
                infos[i]["TimeLimit.truncated"] = bool(
                    truncated.reshape(-1)[i] and not terminated.reshape(-1)[i]
                )
            self._core.reset_finished()
        if self._info_features:
            # After the resets: each row's actions from the observation it gets.
            rows = self._core.action_features().reshape(self.num_envs, -1, ACTION_FEATURES)
            for i, f in enumerate(rows):
                infos[i]["action_features"] = f
        return flat.copy(), rewards.reshape(-1).copy(), done, infos

    def step(self, actions: np.ndarray):
        self.step_async(actions)
        return self.step_wait()

    def close(self) -> None:
        pass

    def seed(self, seed: int | None = None) -> list[None]:
        """Seeds the next reset (as SB3 does: seed, then reset)."""
        self._seed = seed
        return [None] * self.num_envs

    def get_attr(self, name: str, indices: Any = None) -> list[Any]:
        return [getattr(self, name)] * len(self._indices(indices))

    def set_attr(self, name: str, value: Any, indices: Any = None) -> None:
        setattr(self, name, value)

    def env_method(self, name: str, *args: Any, indices: Any = None, **kwargs: Any) -> list[Any]:
        if name == "action_masks":
            # Each row's own mask, as a VecEnv of one env per row would give.
            masks = self.action_masks()
            return [masks[i] for i in self._indices(indices)]
        return [getattr(self, name)(*args, **kwargs)] * len(self._indices(indices))

    def env_is_wrapped(self, wrapper_class: type, indices: Any = None) -> list[bool]:
        return [False] * len(self._indices(indices))

    def _indices(self, indices: Any) -> list[int]:
        if indices is None:
            return list(range(self.num_envs))
        return [indices] if isinstance(indices, int) else list(indices)
