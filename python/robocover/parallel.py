"""The PettingZoo environment: one agent per robot, all acting at once."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv
from pettingzoo.utils.conversions import parallel_to_aec, parallel_to_aec_wrapper

from .env_base import ACTION_FEATURES, RENDER_MODES, EnvBase, reset_terms, step_terms
from .errors import ActionError
from .maps import MapLike


class CoverageEnv(EnvBase, ParallelEnv):
    """Multi-robot area coverage: N differential-drive robots with 270-degree
    LiDARs must see every coverable cell of a map at least `k` times.

    | | |
    |---|---|
    | Import | `robocover.parallel_env(...)`; AEC: `robocover.env(...)`, `robocover.raw_env(...)` |
    | Agents | `robot_0` ... `robot_{N-1}`; N = `n_robots`, 1 to 64 (scenario default 3) |
    | Action space | `Discrete(3)`: the robot's three best-scored feasible candidate trajectories for the next second; `Discrete(15)` (all candidates) with `action_set="raw"` |
    | Observation space | `Box(0, 1, (256 + 5N + 15,), float32)`: 286 for N = 3; with `obs_mode="dict"` `{"observation": Box, "action_mask": Box(0, 1, (n_actions,), int8), "action_features": Box(0, 1, (n_actions, 5), float32)}` |
    | State space | the same Box, robot 0 first (`env.state()`) |
    | Reward | team reward, equal for all agents: `100 * (CPR_t - CPR_{t-1}) - 0.1 - 1.0 * contacts` (weights `reward_coverage`, `time_penalty`, `contact_penalty`); each term is in `infos[agent]` |
    | Termination | CPR reaches `target` (default 1.0): every agent |
    | Truncation | `max_cycles` steps (default: from the task, see below): every agent |
    | Render modes | `rgb_array` (frames drawn in the engine, `render_scale` = 8 px per cell, over 3,000 frames/s on the warehouse), `human` (the same in a matplotlib window), `ansi` (text); `metadata["render_fps"]` = 5 frames a second, one frame per step of 1 s robot time, so `human` playback and saved animations run 5 times faster than the robots |
    | Step | one action lasts `dt` = 1 s, integrated in 10 sub-steps |

    **Observation** (per agent, every entry in [0, 1]):

    | slice | content | normalisation |
    |---|---|---|
    | `0:256` | 16 x 16 coverage heatmap over the map, row-major from the lower-left block | mean over the block's coverable cells of `min(count, 5) / 5`; 1.0 for a block without coverable cells |
    | `256:256+5N` | robot poses, this agent's first, the others in index order | `(x - ox) / width`, `(y - oy) / height`, `theta mod 2pi / 2pi`, `v / v_max`, `(omega + omega_max) / (2 omega_max)` |
    | last 15 | up to 5 uncovered components, largest first: `(cx, cy, angle)` | 4-connected coverable cells with count < k and area > 2 m²; centroid over the map size; major-axis angle (PCA) mod pi, / pi; zeros where absent |

    **Candidates** (per robot, as (v m/s, omega rad/s) for one step; they scale
    with `v_max` / 0.7 and `omega_max` / 0.8):

    | index | kind | commands |
    |---|---|---|
    | 0-4 | forward | v = 0.3, 0.4, 0.5, 0.6, 0.7 |
    | 5-9 | turn in place | omega = -0.8, -0.4, 0 (7 = hold), 0.4, 0.8 |
    | 10-14 | arc | (0.3, 0.8), (0.3, -0.8), (0.5, 0.4), (0.5, -0.4), (0.6, 0.2) |

    A candidate is feasible when the acceleration limits let the robot reach it
    within the step, when at every sub-step it stays on the map, clear of
    occupied and unknown cells and clear of every teammate's current disc, and
    (with `comm_range`) when at every sub-step it is within radio reach of a
    teammate. Candidates are scored by what they would add to the counts of
    not-yet-covered cells (LiDAR: the cells visible from the end pose;
    footprint: the cells the disc sweeps along the whole path) per unit cost,
    `cost = 1 + 0.5 * path / (v_max dt) + 0.25 * |turn| / (omega_max dt)`
    (never zero), then checked for feasibility best first. In `top3` action i
    is the i-th best feasible one; with `action_set="raw"` action i is
    candidate i.

    **Counting.** `reset()` takes a first scan from the start poses; during a
    step each robot adds at most 1 to every cell it saw from any sub-step, and
    only from a new viewpoint (`count_rule="new_viewpoint"`, the default): a
    robot counts a cell again only after it has moved to another cell since
    it last counted it, so `k` means k viewpoints and standing still never
    raises coverage or its reward. Another robot's view always counts.
    `count_rule="every_step"` is the rule of robocover 0.1 (every step that
    sees a cell counts it), kept to reproduce earlier results.

    **Guidance.** When none of a robot's feasible moves would add to a count,
    its coverage scores all tie at zero and say nothing about where to go. The
    uncovered components (every size, the largest N + 1) are then shared out,
    nearest pairs first by travel distance, one robot per component while they
    last. Each robot follows a breadth-first distance field to the cells from
    which its component would count (LiDAR: cells in line of sight of it, other
    than the one the robot has just looked from; footprint: the uncovered cells
    themselves): a move scores how many metres nearer along the field it ends,
    plus a quarter of how well it ends facing the way on. A field whose end
    has stopped paying is computed again. **Standoffs**: a guided robot within
    four radii of a teammate of higher priority pays for every metre inside
    that circle and faces away, so it backs off or steps aside; priority goes
    by robot index, in an order that rotates every 25 steps, so a robot backed
    into a dead end is given way to in its turn. So the best-ranked action
    (action 0 in `top3`) always means "the most useful move", and with it alone
    (the greedy policy) every scenario, team size and sensor reaches 100 %
    (see the README's completion table).

    **Episode length.** Unless `max_cycles` is given, each episode's is three
    times an estimate of the time its team needs: the coverable area swept with
    a swath of 3 m / k (LiDAR) or the robot's diameter / k (footprint) at
    `v_max`, shared by the robots, plus the time to cross the map (width plus
    height) twice at `v_max`.

    **Masks.** `infos[agent]["action_mask"]` (int8, 1 = legal) marks the legal
    actions. In `top3` action 0 is always legal (hold when nothing is feasible);
    with `action_set="raw"` hold (candidate 7) is. A masked action runs as hold
    and sets `infos[agent]["masked_action"]`; an index outside the space, an
    unknown agent or a non-integer raises `robocover.ActionError`, a
    `ValueError` that names the agent and what was expected.

    **Action features.** Which candidate an action index runs changes every
    step (action 0 is the best-ranked move), so each action comes with five
    features in [0, 1], float32: its commanded speed over `v_max`; its turn
    rate as `(omega + omega_max) / (2 omega_max)`; the uncovered cells its end
    cell sees that would count, over 100 (at most 1); its path length over
    one step at `v_max`; its heading change over one step at `omega_max`. A
    masked action's features are 0. Dict observations hold them as
    `"action_features"` `(n_actions, 5)`; `action_features=True` also puts
    them in `infos[agent]["action_features"]` in either mode (they cost about
    a ranking pass per step, so vector observations leave them out unless
    asked); the vector classes take the same argument and give
    `infos["action_features"]` `(num_envs, N, n_actions, 5)` (`RobotVecEnv`:
    each row's `(n_actions, 5)` in its info).

    **Info** per agent: `action_mask`, `masked_action`, `reward_coverage`,
    `reward_time`, `reward_contact`, `contacts` (robot pairs in contact this
    step), `cpr`; `action_features` with `action_features=True`.

    **Arguments**: `scenario` (a name from `robocover.scenarios()`), `n_robots`,
    `render_mode`, `max_cycles`, `map` (a ROS YAML, a PNG/PGM or `.npy` path, a
    2-D array of 0/1/255 or a `robocover.Map`; it replaces the scenario's map),
    `starts` (`[(x, y, theta), ...]` in metres and radians; otherwise drawn in
    the scenario's start zone at every reset), `render_scale` (pixels per cell,
    1 to 64), `action_features` (False; True adds the action features to the
    infos), and the configuration keys:

    | key | default | domain |
    |---|---|---|
    | `sensor` | `"lidar"` | `"lidar"`, or `"footprint"` (the robot's disc, no occlusion) |
    | `sensor_range` | 10.0 m | [0.1, 100] m, at most 127 cells |
    | `fov_deg` | 270 | [1, 360] |
    | `k` | 2 | [1, 254]: the detections a cell needs to count as covered |
    | `count_rule` | `"new_viewpoint"` | `"new_viewpoint"` or `"every_step"` (see Counting) |
    | `target` | 1.0 | (0, 1]: the CPR that ends the episode |
    | `robot_radius` | 0.25 m | [0.01, 10] m |
    | `v_max` | 0.7 m/s | (0, 20] m/s, and `v_max * dt` <= 10 m (clearances are tabulated out to one step's travel) |
    | `omega_max` | 0.8 rad/s | (0, 20] rad/s |
    | `accel_table` | `[(0, 0.7), (0.7, 0.4)]` | 1 to 64 (speed m/s, acceleration limit m/s²) points, speeds in [0, 20] and increasing, limits in (0, 100] |
    | `decel` | 1.0 m/s² | (0, 100] m/s² |
    | `alpha` | 1.2 rad/s² | (0, 100] rad/s² |
    | `dt` | 1.0 s | [0.001, 10] s |
    | `substeps` | 10 | [1, 1000] |
    | `comm_range` | None | None (no radio) or (0, 1000] m |
    | `comm_wall_loss_db` | 3.0 dB | >= 0 per blocked cell on the line; needs `comm_range` |
    | `obs_mode` | `"vector"` | `"vector"` or `"dict"` |
    | `action_set` | `"top3"` | `"top3"` or `"raw"` |
    | `reward_coverage` | 100.0 | any |
    | `time_penalty` | 0.1 | any |
    | `contact_penalty` | 1.0 | any |
    | `cost_length` | 0.5 | >= 0 |
    | `cost_turn` | 0.25 | >= 0 |
    | `max_cycles` | from the task (see Episode length) | [1, 2^32 - 1] |
    | `map_size` | None (20 m) | None, or [10, 100] m: the side of the `random` scenario's square hall, rounded to whole cells; its boxes keep their density and its start strip runs along the bottom wall. Other scenarios and given maps refuse it |

    Every number is finite. A value out of its domain (NaN, negative, unknown
    key, wrong type) raises `robocover.ConfigError`; a malformed map
    `MapError`; bad start poses `StartError`. All are `ValueError`s and
    `robocover.RobocoverError`s.
    """  # noqa: E501 (the card's Markdown table rows)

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

        # Every agent has the same spaces: one object each, shared, since a
        # gymnasium Box takes longer to build than the rest of an env's copy.
        vector = spaces.Box(0.0, 1.0, (length,), np.float32)
        observation: spaces.Space = vector
        if self.obs_mode == "dict":
            observation = spaces.Dict(
                {
                    "observation": vector,
                    "action_mask": spaces.Box(0, 1, (n_actions,), np.int8),
                    "action_features": spaces.Box(
                        0.0, 1.0, (n_actions, ACTION_FEATURES), np.float32
                    ),
                }
            )
        action = spaces.Discrete(n_actions)
        self.observation_spaces = dict.fromkeys(self.possible_agents, observation)
        self.action_spaces = dict.fromkeys(self.possible_agents, action)
        self.state_space = vector

    _PICKLED = ("agents",)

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
        terms = reset_terms(self._core.cpr)
        infos = {
            a: {"action_mask": masks[i], "masked_action": False, **terms}
            for i, a in enumerate(self.agents)
        }
        features = self._features()
        self._add_features(infos, features)
        return self._observations(obs, masks, features), infos

    def step(self, actions: dict[str, Any]):
        if not self.agents:
            if self._core.episodes == 0:
                raise ActionError("call reset() before the first step()")
            raise ActionError("the episode is over (every agent is done); call reset()")
        step = self._core.step(self._joint_action(actions))
        masks = self._masks = step.masks
        agents = self.agents
        features = self._features()
        observations = self._observations(step.observations, masks, features)
        rewards = dict.fromkeys(agents, step.reward)
        terminations = dict.fromkeys(agents, step.terminated)
        truncations = dict.fromkeys(agents, step.truncated)
        masked, terms = step.masked, step_terms(step)
        infos = {
            a: {"action_mask": masks[i], "masked_action": masked[i], **terms}
            for i, a in enumerate(agents)
        }
        self._add_features(infos, features)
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
            unknown = [a for a in actions if a not in self._index]
            named = f" (unknown agents {unknown})" if unknown else ""
            raise ActionError(
                f"no action for {missing}{named}; expected one per agent in env.agents"
            ) from None
        if len(actions) != len(joint):
            unknown = [a for a in actions if a not in self._index]
            raise ActionError(
                f"unknown agents {unknown}; expected names among {self.possible_agents}"
            )
        return joint

    def _observations(
        self, obs: np.ndarray, masks: np.ndarray, features: np.ndarray | None
    ) -> dict[str, Any]:
        if self.obs_mode == "vector":
            return {a: obs[i] for i, a in enumerate(self.agents)}
        assert features is not None
        return {
            a: {"observation": obs[i], "action_mask": masks[i], "action_features": features[i]}
            for i, a in enumerate(self.agents)
        }

    def _add_features(self, infos: dict[str, dict], features: np.ndarray | None) -> None:
        if self._info_features and features is not None:
            for i, a in enumerate(self.agents):
                infos[a]["action_features"] = features[i]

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
