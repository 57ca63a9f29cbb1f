"""The PettingZoo environment: one agent per robot, all acting at once."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv
from pettingzoo.utils.conversions import parallel_to_aec, parallel_to_aec_wrapper

from .env_base import RENDER_MODES, EnvBase, step_terms
from .errors import ActionError
from .maps import MapLike


class CoverageEnv(EnvBase, ParallelEnv):
    """Multi-robot area coverage: N differential-drive robots with LiDARs
    must see every coverable cell of a map at least k times.

    ==================== =====================================================
    Agents               ``robot_0`` ... ``robot_{N-1}`` (N = ``n_robots``,
                         1 to 64; scenario default 3)
    Action space         ``Discrete(3)``: the robot's three best-scored
                         feasible candidate trajectories for the next second
                         (``Discrete(15)``, every candidate, with
                         ``action_set="raw"``)
    Observation space    ``Box(0, 1, (256 + 5N + 15,), float32)``; 286 for
                         N = 3. With ``obs_mode="dict"``:
                         ``{"observation": Box, "action_mask": Box(0, 1,
                         (3,), int8)}``
    State space          the same Box, robot 0 first (``state()``)
    Reward               team reward, the same for every agent:
                         ``100 * (CPR_t - CPR_{t-1}) - 0.1 - 1.0 * contacts``
                         (weights ``reward_coverage``, ``time_penalty``,
                         ``contact_penalty``)
    Termination          CPR >= ``target`` (default 1.0): every agent
    Truncation           ``max_cycles`` steps (scenario default): every agent
    Render modes         ``ansi`` (text), ``rgb_array`` (frames drawn in the
                         engine, ``render_scale`` = 8 pixels per cell),
                         ``human`` (matplotlib window)
    Import               ``robocover.parallel_env(...)``
    ==================== =====================================================

    **Observation** (per agent, float32, every entry in [0, 1]):

    ================ ==========================================================
    slice            content
    ================ ==========================================================
    ``0:256``        16 x 16 coverage heatmap over the map, row-major from the
                     lower-left block: mean over the block's coverable cells of
                     ``min(count, 5) / 5``; 1.0 for a block without coverable
                     cells
    ``256:256+5N``   robot poses, this agent's first, the others in index
                     order: ``(x - ox) / width``, ``(y - oy) / height``,
                     ``theta mod 2pi / 2pi``, ``v / v_max``,
                     ``(omega + omega_max) / (2 omega_max)``
    last 15          up to 5 uncovered components (4-connected coverable
                     cells seen fewer than k times, area > 2 m^2), largest
                     first: centroid x and y over the map size, major-axis
                     angle mod pi / pi; zeros where absent
    ================ ==========================================================

    **Actions.** Each robot has 15 candidates (five forward speeds, five
    turn rates in place with 7 = hold, five arcs). A candidate is feasible
    when it stays on the map and clear of obstacles at every sub-step, is
    reachable within the acceleration limits and, with ``comm_range`` set,
    ends within radio reach of a teammate. Feasible candidates are scored by
    the not-yet-covered cells visible from their end pose per unit cost and
    sorted; action i is the i-th best (with ``action_set="raw"``, action i
    is candidate i). ``infos[agent]["action_mask"]`` (int8, 1 = legal) marks
    the legal ones; in ``top3`` action 0 is always legal (hold when nothing
    is feasible), with ``action_set="raw"`` hold (candidate 7) is. A masked action runs as hold and sets
    ``infos[agent]["masked_action"]``; an index outside the space, an
    unknown agent or a non-integer action raises ``ActionError`` (a
    ``ValueError``).

    **Info** per agent: ``action_mask``, ``masked_action``,
    ``reward_coverage``, ``reward_time``, ``reward_contact``, ``contacts``
    (robot pairs in contact this step), ``cpr``.

    **Arguments.** ``scenario`` (see ``robocover.scenarios()``), ``n_robots``,
    ``render_mode`` (``"ansi"``), ``max_cycles``, ``map`` (a path to a ROS
    YAML, PNG/PGM or .npy file, a 2-D array of 0/1/255, or a
    ``robocover.Map``; replaces the scenario's map), ``starts`` (``[(x, y,
    theta), ...]`` in metres; otherwise drawn in the scenario's start zone
    at every reset) and engine keys: ``sensor`` ("lidar" | "footprint"),
    ``sensor_range`` (10.0 m), ``fov_deg`` (270), ``k`` (2), ``target``
    (1.0), ``robot_radius`` (0.25 m), ``v_max`` (0.7), ``omega_max`` (0.8),
    ``accel_table``, ``decel``, ``alpha``, ``dt`` (1.0 s), ``substeps``
    (10), ``comm_range`` (None), ``comm_wall_loss_db``, ``obs_mode``
    ("vector" | "dict"), ``action_set`` ("top3" | "raw"),
    ``reward_coverage``, ``time_penalty``, ``contact_penalty``,
    ``cost_length``, ``cost_turn``.
    """

    metadata = {
        "name": "robocover_coverage_v0",
        "render_modes": RENDER_MODES,
        "is_parallelizable": True,
        "render_fps": 5,
    }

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
        n = self._core.n_robots
        self.possible_agents = [f"robot_{i}" for i in range(n)]
        self.agents: list[str] = []
        self._index = {a: i for i, a in enumerate(self.possible_agents)}
        length, n_actions = self._core.obs_len, self._core.n_actions

        def obs_space() -> spaces.Space:
            vector = spaces.Box(0.0, 1.0, (length,), np.float32)
            if self.obs_mode == "vector":
                return vector
            return spaces.Dict({"observation": vector, "action_mask": spaces.Box(0, 1, (n_actions,), np.int8)})

        self.observation_spaces = {a: obs_space() for a in self.possible_agents}
        self.action_spaces = {a: spaces.Discrete(n_actions) for a in self.possible_agents}
        self.state_space = spaces.Box(0.0, 1.0, (length,), np.float32)

    def observation_space(self, agent: str) -> spaces.Space:
        return self.observation_spaces[agent]

    def action_space(self, agent: str) -> spaces.Space:
        return self.action_spaces[agent]

    @property
    def max_cycles(self) -> int:
        return self._core.max_cycles

    @max_cycles.setter
    def max_cycles(self, value: int) -> None:
        self._core.max_cycles = value

    def reset(self, seed: int | None = None, options: dict | None = None):
        obs, masks = self._core.reset(seed)
        self.agents = self.possible_agents[:]
        self._masks = masks
        cpr = self._core.cpr
        infos = {
            a: {"action_mask": masks[i], "masked_action": False, "contacts": 0, "cpr": cpr}
            for i, a in enumerate(self.agents)
        }
        return self._observations(obs, masks), infos

    def step(self, actions: dict[str, Any]):
        if not self.agents:
            raise ActionError("the episode is over (every agent is done); call reset()")
        step = self._core.step(self._joint_action(actions))
        masks = self._masks = step.masks
        agents = self.agents
        observations = self._observations(step.observations, masks)
        rewards = dict.fromkeys(agents, step.reward)
        terminations = dict.fromkeys(agents, step.terminated)
        truncations = dict.fromkeys(agents, step.truncated)
        masked, terms = step.masked, step_terms(step)
        infos = {
            a: {"action_mask": masks[i], "masked_action": masked[i], **terms}
            for i, a in enumerate(agents)
        }
        if step.terminated or step.truncated:
            self.agents = []
        return observations, rewards, terminations, truncations, infos

    def _joint_action(self, actions: dict[str, Any]) -> list[Any]:
        """One action per agent, in agent order; the engine checks each."""
        if not isinstance(actions, dict):
            raise ActionError(
                f"actions must be a dict {{agent: int}}, got {type(actions).__name__}"
            )
        try:
            joint = [actions[a] for a in self.agents]
        except KeyError:
            missing = [a for a in self.agents if a not in actions]
            raise ActionError(
                f"no action for {missing}; expected one per agent in env.agents"
            ) from None
        if len(actions) != len(joint):
            unknown = [a for a in actions if a not in self._index]
            raise ActionError(
                f"unknown agents {unknown}; expected names among {self.possible_agents}"
            )
        return joint

    def _observations(self, obs: np.ndarray, masks: np.ndarray) -> dict[str, Any]:
        if self.obs_mode == "vector":
            return {a: obs[i] for i, a in enumerate(self.agents)}
        return {a: {"observation": obs[i], "action_mask": masks[i]} for i, a in enumerate(self.agents)}

    def state(self) -> np.ndarray:
        return self._core.state()



def parallel_env(
    scenario: str = "warehouse",
    n_robots: int | None = None,
    render_mode: str | None = None,
    max_cycles: int | None = None,
    map: MapLike | None = None,
    starts: Sequence[Sequence[float]] | None = None,
    **config: Any,
) -> CoverageEnv:
    """The coverage environment as a PettingZoo ``ParallelEnv`` (see :class:`CoverageEnv`)."""
    return CoverageEnv(scenario, n_robots, render_mode, max_cycles, map, starts, **config)


def raw_env(**kwargs: Any) -> parallel_to_aec_wrapper:
    """The AEC version without PettingZoo's order-enforcing wrapper."""
    return parallel_to_aec_wrapper(parallel_env(**kwargs))


def env(**kwargs: Any):
    """The AEC version: robots act one after another, the step runs when all have."""
    return parallel_to_aec(parallel_env(**kwargs))
