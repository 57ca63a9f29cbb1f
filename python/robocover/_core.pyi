"""Type stubs of the compiled engine, ``robocover._core``."""

from os import PathLike
from typing import Any

import numpy as np
import numpy.typing as npt

__version__: str
ROBOT_COLOURS: list[tuple[int, int, int]]
MIN_COMPONENT_AREA: float

class Map:
    """An occupancy grid: 0 free, 1 occupied, 255 unknown; row 0 = lowest y."""

    def __init__(
        self,
        grid: npt.NDArray[np.uint8],
        resolution: float = 0.5,
        origin: tuple[float, float, float] = (0.0, 0.0, 0.0),
    ) -> None: ...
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
    def __eq__(self, other: object) -> bool: ...

def load_image(
    path: str | PathLike[str],
    resolution: float = 0.5,
    origin: tuple[float, float, float] = (0.0, 0.0, 0.0),
    negate: bool = False,
    occupied_thresh: float = 0.65,
    free_thresh: float = 0.196,
) -> Map: ...
def load_ros_yaml(path: str | PathLike[str]) -> Map: ...
def scenario_names() -> list[str]: ...
def scenario_info(name: str) -> dict[str, Any]: ...
def config_keys() -> list[str]: ...

StepResult = tuple[
    npt.NDArray[np.float32],
    npt.NDArray[np.int8],
    tuple[float, float, float, float],
    int,
    int,
    bool,
    bool,
]

class CoreEnv:
    """One episode source: scenario or map, robots, counts."""

    def __init__(
        self,
        scenario: str | None = None,
        map: Map | None = None,
        n_robots: int | None = None,
        starts: list[tuple[float, float, float]] | None = None,
        seed: int = 0,
        **config: Any,
    ) -> None: ...
    def reset(self, seed: int | None = None) -> tuple[npt.NDArray[np.float32], npt.NDArray[np.int8]]: ...
    def step(self, actions: list[int]) -> StepResult:
        """(observations, masks, (reward, coverage, time, contact terms),
        contacts, masked-robot bits, terminated, truncated)."""
    def state(self) -> npt.NDArray[np.float32]: ...
    def counts(self) -> npt.NDArray[np.uint8]: ...
    def coverable(self) -> npt.NDArray[np.bool_]: ...
    def poses(self) -> npt.NDArray[np.float64]: ...
    def components(self) -> list[tuple[int, float, float, float, tuple[int, int, int, int]]]: ...
    def metrics(self) -> dict[str, Any]: ...
    def best_actions(self) -> list[int]:
        """Each robot's most useful legal action (what the greedy policy plays)."""
    def preview(self, line: list[list[int]]) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        """Replays joint actions on a copy: ((N, steps*substeps, 5) states,
        (N, steps, 2) executed (v, omega))."""
    def render_ansi(self) -> str: ...
    def render_rgb(self, scale: int = 8) -> npt.NDArray[np.uint8]: ...
    @property
    def map(self) -> Map: ...
    @property
    def dt(self) -> float: ...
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

class CorePlanner:
    """The MCTS planner; its trees carry over between decisions."""

    def __init__(
        self,
        iterations: int = 1200,
        time_limit: float | None = 0.75,
        c: float = 1.4142135623730951,
        threads: int = 1,
        trees: int = 2,
        depth: int = 2,
        mode: str = "auto",
        overlap_weight: float = 10.0,
        reuse: bool = True,
        replan_components: int | None = 5,
        cleanup_cpr: float | None = 0.95,
        terminal_cpr: float = 0.95,
        terminal_visits: int = 50,
        joint_limit: int = 81,
    ) -> None: ...
    def plan(self, env: CoreEnv, seed: int) -> tuple[list[int], dict[str, Any]]: ...
    def clear(self) -> None: ...

def bench_world_steps(steps: int, scenario: str = "warehouse", n_robots: int = 3, seed: int = 0) -> float:
    """Steps per second of the engine alone, random legal actions."""

class CoreVectorEnv:
    """A batch of environments; step and reset overwrite the same arrays."""

    def __init__(
        self,
        num_envs: int,
        scenario: str | None = None,
        map: Map | None = None,
        n_robots: int | None = None,
        starts: list[tuple[float, float, float]] | None = None,
        seed: int = 0,
        threads: int = 1,
        **config: Any,
    ) -> None: ...
    def reset(self, seed: int | None = None) -> tuple[npt.NDArray[np.float32], npt.NDArray[np.int8]]: ...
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
