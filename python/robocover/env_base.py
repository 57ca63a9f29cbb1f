"""The engine behind every environment class: building it with the argument
checks they share, and the views of the world they all offer."""

from __future__ import annotations

import numbers
from typing import Any, Sequence

import gymnasium
import numpy as np

from . import _core
from .errors import ConfigError, StartError
from .maps import MapLike, as_map

OBS_MODES = ("vector", "dict")
RENDER_MODES = ["ansi", "rgb_array", "human"]
# Matplotlib backends that draw into files, never into a window.
HEADLESS_BACKENDS = ("agg", "pdf", "ps", "svg", "cairo", "template", "module://matplotlib_inline")

_SEED_LIMIT = 2**64


def check_seed(seed: Any) -> int | None:
    """A seed is None or an integer in [0, 2**64)."""
    if seed is None:
        return None
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral):
        raise ConfigError(f"seed must be an integer or None, got {seed!r}")
    if not 0 <= int(seed) < _SEED_LIMIT:
        raise ConfigError(f"seed must be in [0, 2**64), got {seed}")
    return int(seed)


def fresh_seed() -> int:
    """A seed from the operating system, for envs nobody seeded."""
    return int(np.random.SeedSequence().generate_state(1, np.uint64)[0])


def check_starts(starts: Sequence[Sequence[float]] | None) -> list[tuple[float, float, float]] | None:
    if starts is None:
        return None
    try:
        poses = [tuple(float(v) for v in pose) for pose in starts]
    except (TypeError, ValueError):
        raise StartError(f"starts must be a list of (x, y, theta) in metres and radians, got {starts!r}") from None
    for i, pose in enumerate(poses):
        if len(pose) != 3:
            raise StartError(f"start {i} must be (x, y, theta), got {starts[i]!r}")
    if not poses:
        raise StartError("starts must hold at least one (x, y, theta) pose")
    return poses  # type: ignore[return-value]


def make_core(
    scenario: str | None,
    n_robots: int | None,
    map: MapLike | None,
    starts: Sequence[Sequence[float]] | None,
    max_cycles: int | None,
    config: dict[str, Any],
) -> _core.CoreEnv:
    """The engine for the given arguments; ``config`` holds only engine keys."""
    if scenario is not None and not isinstance(scenario, str):
        raise ConfigError(f"scenario must be a name (one of {', '.join(_core.scenario_names())}), got {scenario!r}")
    if n_robots is not None and (isinstance(n_robots, bool) or not isinstance(n_robots, numbers.Integral)):
        raise StartError(f"n_robots must be an integer, got {n_robots!r}")
    if max_cycles is not None and (isinstance(max_cycles, bool) or not isinstance(max_cycles, numbers.Integral)):
        raise ConfigError(f"max_cycles must be an integer or None, got {max_cycles!r}")
    return _core.CoreEnv(
        scenario=scenario,
        map=as_map(map),
        n_robots=None if n_robots is None else int(n_robots),
        starts=check_starts(starts),
        seed=fresh_seed(),
        max_cycles=None if max_cycles is None else int(max_cycles),
        **config,
    )


def split_obs_mode(config: dict[str, Any]) -> str:
    """Removes and checks the Python-side ``obs_mode`` key."""
    mode = config.pop("obs_mode", "vector")
    if mode not in OBS_MODES:
        raise ConfigError(f"obs_mode must be one of {OBS_MODES}, got {mode!r}")
    return mode


class WorldView:
    """Builds the engine of an env and shows what it knows; the env classes
    add their own spaces, reset and step."""

    render_mode: str | None
    obs_mode: str
    _core: _core.CoreEnv
    _masks: np.ndarray

    def _build(
        self,
        scenario: str | None,
        n_robots: int | None,
        render_mode: str | None,
        max_cycles: int | None,
        map: MapLike | None,
        starts: Sequence[Sequence[float]] | None,
        config: dict[str, Any],
    ) -> None:
        if render_mode is not None and render_mode not in RENDER_MODES:
            raise ConfigError(f"render_mode must be None or one of {RENDER_MODES}, got {render_mode!r}")
        self.render_mode = render_mode
        self.render_scale = config.pop("render_scale", 8)
        if isinstance(self.render_scale, bool) or not isinstance(self.render_scale, numbers.Integral) or not 1 <= self.render_scale <= 64:
            raise ConfigError(f"render_scale must be an integer in [1, 64] pixels per cell, got {self.render_scale!r}")
        self._window = None
        self.obs_mode = split_obs_mode(config)
        self._core = make_core(scenario, n_robots, map, starts, max_cycles, config)
        self._masks = np.ones((self._core.n_robots, self._core.n_actions), np.int8)

    def render(self) -> str | np.ndarray | None:
        """``ansi``: the map as text; ``rgb_array``: an (H, W, 3) uint8 frame
        (``render_scale`` pixels per cell, drawn in the engine); ``human``:
        the same frame in a matplotlib window."""
        if self.render_mode is None:
            gymnasium.logger.warn("render() called without a render_mode; pass render_mode='rgb_array' or 'ansi'")
            return None
        if self.render_mode == "ansi":
            return self._core.render_ansi()
        frame = self._core.render_rgb(self.render_scale)
        if self.render_mode == "rgb_array":
            return frame
        self._show(frame)
        return None

    def _show(self, frame: np.ndarray) -> None:
        import matplotlib
        import matplotlib.pyplot as plt

        if self._window is None:
            fig, ax = plt.subplots(figsize=(6, 6))
            ax.set_axis_off()
            self._window = (fig, ax.imshow(frame))
        fig, image = self._window
        image.set_data(frame)
        fig.canvas.draw_idle()
        # A window needs the event loop; headless backends only draw.
        if not matplotlib.get_backend().lower().startswith(HEADLESS_BACKENDS):
            plt.pause(1.0 / self.metadata.get("render_fps", 5))

    def close(self) -> None:
        if self._window is not None:
            import matplotlib.pyplot as plt

            plt.close(self._window[0])
            self._window = None

    def metrics(self) -> dict[str, Any]:
        """The metrics of the episode so far (see the README's metric list)."""
        return self._core.metrics()

    def counts(self) -> np.ndarray:
        """Detection counts, uint8, map shape (row 0 = lowest y)."""
        return self._core.counts()

    def coverable(self) -> np.ndarray:
        """Coverable cells, bool, map shape."""
        return self._core.coverable()

    def poses(self) -> np.ndarray:
        """(N, 5) float64: x, y, theta, v, omega of every robot."""
        return self._core.poses()

    def action_masks(self) -> np.ndarray:
        """(N, actions) int8: the current legal actions, robot 0 first."""
        return self._masks

    @property
    def map(self) -> _core.Map:
        return self._core.map

    @property
    def dt(self) -> float:
        """Seconds one step lasts."""
        return self._core.dt
