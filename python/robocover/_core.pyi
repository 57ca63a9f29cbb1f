"""Type stubs of the compiled engine, ``robocover._core``."""

from collections.abc import Sequence
from os import PathLike
from typing import Any, final

import numpy as np
import numpy.typing as npt
from typing_extensions import Self

# Every class is a pyo3 class: built by __new__, and final.

__all__ = [
    "Map",
    "CoreEnv",
    "StepResult",
    "CorePlanner",
    "CoreVectorEnv",
    "load_image",
    "load_ros_yaml",
    "scenario_names",
    "scenario_info",
    "config_keys",
    "bench_world_steps",
    "__version__",
    "MAX_MAP_CELLS",
    "ROBOT_COLOURS",
    "CELL_COLOURS",
    "MIN_COMPONENT_AREA",
]

__version__: str
MAX_MAP_CELLS: int
ROBOT_COLOURS: list[tuple[int, int, int]]
CELL_COLOURS: list[tuple[str, tuple[int, int, int]]]
MIN_COMPONENT_AREA: float

@final
class Map:
    """An occupancy grid: 0 free, 1 occupied, 255 unknown; row 0 = lowest y."""

    def __new__(
        cls,
        grid: npt.NDArray[np.uint8],
        resolution: float = 0.5,
        origin: tuple[float, float, float] = (0.0, 0.0, 0.0),
    ) -> Self: ...
    @property
    def grid(self) -> npt.NDArray[np.uint8]: ...
    @property
    def resolution(self) -> float: ...
    @property
    def origin(self) -> tuple[float, float, float]: ...
    @property
    def shape(self) -> tuple[int, int]: ...
    @property
    def width(self) -> float: ...
    @property
    def height(self) -> float: ...
    def coarsen(self, resolution: float) -> Map: ...
    def scan(
        self, poses: npt.NDArray[np.float64], angles: npt.NDArray[np.float64], range_max: float
    ) -> npt.NDArray[np.float32]:
        """LiDAR ranges (m, poses x beams) from each pose's x, y, theta along
        each beam angle relative to its heading; inf where nothing blocks
        within ``range_max``."""
    def __reduce__(
        self,
    ) -> tuple[type[Map], tuple[npt.NDArray[np.uint8], float, tuple[float, float, float]]]: ...
    def __eq__(self, other: object, /) -> bool: ...

def load_image(
    path: str | PathLike[str],
    *,
    resolution: float,
    origin: tuple[float, float, float],
    negate: bool,
    occupied_thresh: float,
    free_thresh: float,
) -> Map:
    """A PGM or PNG occupancy image, read with map_server's trinary rule."""

def load_ros_yaml(path: str | PathLike[str]) -> Map: ...
def scenario_names() -> list[str]: ...
def scenario_info(name: str) -> dict[str, Any]: ...
def config_keys() -> list[str]: ...

# The module checks the domain of every value it takes and raises the
# robocover error naming it (ConfigError, StartError, ActionError: all
# ValueErrors). Integer arguments and config keys may be any Python object:
# a wrong type, or an integer too large for the Rust type, is that error
# too. Other arguments must have the annotated types (the Python package
# converts user input to them).

@final
class StepResult:
    """What ``CoreEnv.step`` returns (read-only)."""

    @property
    def observations(self) -> npt.NDArray[np.float32]:
        """(N, obs_len): robot i's observation (its pose block first) in row i."""
    @property
    def masks(self) -> npt.NDArray[np.int8]:
        """(N, n_actions): 1 where an action is legal at the next step."""
    @property
    def reward(self) -> float:
        """The team reward: the sum of the three terms."""
    @property
    def reward_coverage(self) -> float: ...
    @property
    def reward_time(self) -> float: ...
    @property
    def reward_contact(self) -> float: ...
    @property
    def contacts(self) -> int:
        """Robot pairs that came into contact this step."""
    @property
    def masked(self) -> list[bool]:
        """Per robot: its action was masked and ran as hold."""
    @property
    def terminated(self) -> bool: ...
    @property
    def truncated(self) -> bool: ...
    @property
    def cpr(self) -> float:
        """CPR after the step."""

@final
class CoreEnv:
    """One episode source: scenario or map, robots, counts."""

    def __new__(
        cls,
        scenario: str | None = None,
        map: Map | None = None,
        n_robots: int | None = None,
        starts: list[tuple[float, float, float]] | None = None,
        seed: int = 0,
        render_scale: int = 8,
        **config: Any,
    ) -> Self:
        """``config``: the keys of ``config_keys()``; ``render_scale``:
        pixels per cell of ``render_rgb``, in [1, 64]."""
    def reset(
        self, seed: int | None = None
    ) -> tuple[npt.NDArray[np.float32], npt.NDArray[np.int8]]:
        """Starts a new episode; returns (observations, masks)."""
    def get_state(self) -> bytes: ...
    def set_state(self, state: bytes) -> tuple[npt.NDArray[np.float32], npt.NDArray[np.int8]]: ...
    def step(self, actions: list[int]) -> StepResult:
        """Executes one joint action, one integer per robot."""
    def state(self) -> npt.NDArray[np.float32]: ...
    def counts(self) -> npt.NDArray[np.uint8]: ...
    def coverable(self) -> npt.NDArray[np.bool_]: ...
    @property
    def sensor_kind(self) -> str: ...
    def uncovered(self) -> npt.NDArray[np.bool_]: ...
    @property
    def episodes(self) -> int: ...
    def robot_cells(self) -> list[int]: ...
    def reachable(self) -> npt.NDArray[np.bool_]: ...
    def steer(self, targets: list[int | None]) -> list[int]:
        """Each robot's action that best steers it toward its target cell."""
    def poses(self) -> npt.NDArray[np.float64]: ...
    def components(self) -> list[tuple[int, float, float, float, tuple[int, int, int, int]]]: ...
    def metrics(self) -> dict[str, Any]: ...
    def action_features(self) -> npt.NDArray[np.float32]:
        """(N, actions, 5) float32: speed, turn rate, gain, path, turn."""
    def best_actions(self) -> list[int]:
        """Each robot's most useful legal action (what the greedy policy plays)."""
    def preview(
        self, line: list[list[int]]
    ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        """Replays joint actions on a copy: ((N, steps*substeps, 5) states,
        (N, steps, 2) executed (v, omega))."""
    def render_ansi(self) -> str: ...
    def render_rgb(self) -> npt.NDArray[np.uint8]:
        """An (H, W, 3) frame, ``render_scale`` pixels per cell."""
    @property
    def map(self) -> Map: ...
    @property
    def obs_mode(self) -> str:
        """ "vector" or "dict" (the ``obs_mode`` key)."""
    @property
    def dt(self) -> float: ...
    @property
    def sensor_range(self) -> float:
        """The LiDAR's range, metres."""
    @property
    def fov_deg(self) -> float:
        """The LiDAR's field of view, degrees."""
    @property
    def n_robots(self) -> int: ...
    @property
    def obs_len(self) -> int: ...
    @property
    def n_actions(self) -> int: ...
    @property
    def max_cycles(self) -> int: ...
    @max_cycles.setter
    def max_cycles(self, value: int) -> None: ...
    @property
    def steps(self) -> int: ...
    @property
    def done(self) -> bool: ...
    @property
    def cpr(self) -> float: ...

@final
class CorePlanner:
    """The MCTS planner; its trees carry over between decisions."""

    def __new__(
        cls,
        *,
        iterations: int,
        time_limit: float | None,
        c: float,
        threads: int,
        depth: int,
        mode: str,
        overlap_weight: float,
        reuse: bool,
        replan_components: int | None,
        cleanup_cpr: float | None,
        finish_check: bool,
        memory_mb: float | None,
    ) -> Self:
        """``MCTSPolicy`` holds the defaults. Domains: iterations [1, 2**32),
        time_limit > 0 or None, c >= 0, threads [1, 1024], depth [0, 1000],
        mode "auto" | "joint" | "decoupled", overlap_weight >= 0,
        replan_components >= 0 or None, cleanup_cpr [0, 1] or None,
        memory_mb > 0 or None."""
    def plan(self, env: CoreEnv, seed: int) -> tuple[list[int], dict[str, Any]]: ...
    def clear(self) -> None: ...

def bench_world_steps(
    steps: int, scenario: str = "warehouse", n_robots: int = 3, seed: int = 0
) -> float:
    """Steps per second of the engine alone, random legal actions."""

@final
class CoreVectorEnv:
    """A batch of environments; step and reset overwrite the same arrays."""

    def __new__(
        cls,
        num_envs: int,
        scenario: str | None = None,
        map: Map | None = None,
        n_robots: int | None = None,
        starts: list[tuple[float, float, float]] | None = None,
        seed: int = 0,
        threads: int = 1,
        **config: Any,
    ) -> Self: ...
    def reset(
        self, seed: int | Sequence[int] | None = None
    ) -> tuple[npt.NDArray[np.float32], npt.NDArray[np.int8]]: ...
    def step(
        self, actions: npt.NDArray[np.int64]
    ) -> tuple[
        npt.NDArray[np.float32],
        npt.NDArray[np.int8],
        npt.NDArray[np.float32],
        npt.NDArray[np.bool_],
        npt.NDArray[np.bool_],
    ]: ...
    def reset_finished(self) -> npt.NDArray[np.bool_]: ...
    def get_state(self) -> bytes: ...
    def set_state(self, state: bytes, started: bool) -> None: ...
    def action_features(self) -> npt.NDArray[np.float32]:
        """(num_envs, N, actions, 5) float32 (see CoreEnv.action_features)."""
    @property
    def started(self) -> bool: ...
    def metrics(self, i: int) -> dict[str, Any]: ...
    @property
    def num_envs(self) -> int: ...
    @property
    def n_robots(self) -> int: ...
    @property
    def obs_len(self) -> int: ...
    @property
    def n_actions(self) -> int: ...
    @property
    def seeds(self) -> list[int]: ...
    @property
    def bytes_per_env(self) -> int: ...
