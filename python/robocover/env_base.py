"""The base class of the single-world env classes (PettingZoo and
Gymnasium): building the engine from their shared arguments, rendering, and
the views of the world they all offer."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium
import numpy as np

from . import _core, convert
from .errors import ConfigError
from .maps import MapLike, as_map

RENDER_MODES = ["ansi", "rgb_array", "human"]
# Matplotlib backends that draw into files, never into a window.
HEADLESS_BACKENDS = (
    "agg",
    "pdf",
    "ps",
    "svg",
    "cairo",
    "template",
    "module://matplotlib_inline",
)


#: Features per action (see the env card's Action features).
ACTION_FEATURES = 5


def step_terms(step: _core.StepResult) -> dict[str, Any]:
    """The info entries of a step that every robot shares; the env classes
    put each robot's mask and masked flag (or the team's) before them."""
    return {
        "reward_coverage": step.reward_coverage,
        "reward_time": step.reward_time,
        "reward_contact": step.reward_contact,
        "contacts": step.contacts,
        "cpr": step.cpr,
    }


def reset_terms(cpr: float) -> dict[str, Any]:
    """`step_terms` of a reset, which earns nothing: the same keys and
    types, so that clients that build their info spec from reset (TorchRL)
    accept every step."""
    return {
        "reward_coverage": 0.0,
        "reward_time": 0.0,
        "reward_contact": 0.0,
        "contacts": 0,
        "cpr": cpr,
    }


class EnvBase:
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
            raise ConfigError(
                f"render_mode must be None or one of {RENDER_MODES}, got {render_mode!r}"
            )
        if "seed" in config:
            raise ConfigError("seed is not a constructor argument: pass it to reset(seed=...)")
        features = convert.flag("action_features", config.pop("action_features", False))
        self.render_mode = render_mode
        self._window = None
        map = as_map(map)
        # What a copy is built from before it takes this env's state.
        self._args = dict(
            scenario=scenario,
            n_robots=n_robots,
            render_mode=render_mode,
            max_cycles=max_cycles,
            map=map,
            starts=starts,
            action_features=features,
            **config,
        )
        self._core = _core.CoreEnv(
            scenario=scenario,
            map=map,
            n_robots=n_robots,
            starts=convert.starts(starts),
            seed=convert.fresh_seed(),
            max_cycles=max_cycles,
            **config,
        )
        self.obs_mode = self._core.obs_mode
        self._masks = np.ones((self._core.n_robots, self._core.n_actions), np.int8)
        # Features in the infos when asked for; dict observations always
        # hold them.
        self._info_features = features

    def _features(self) -> np.ndarray | None:
        """Each robot's action features, where observations or infos need them."""
        if self._info_features or self.obs_mode == "dict":
            return self._core.action_features()
        return None

    def get_state(self) -> bytes:
        """The env's whole state as bytes (random stream, episode counter,
        counts, poses, everything a step reads), for search-based agents
        and copies: ``set_state`` on an env built with the same arguments
        continues from it step for step."""
        return self._core.get_state()

    def set_state(self, state: bytes) -> None:
        """Takes a state ``get_state`` gave. Bytes that are truncated, from
        another version or from an env of other arguments raise ValueError
        and leave the env as it was."""
        _, self._masks = self._core.set_state(state)

    def __getstate__(self) -> dict[str, Any]:
        # The engine and any window do not pickle; the arguments and the
        # state bytes rebuild them.
        extra = {k: v for k, v in self.__dict__.items() if k in self._PICKLED}
        return {"args": self._args, "state": self._core.get_state(), "extra": extra}

    def __setstate__(self, saved: dict[str, Any]) -> None:
        self.__init__(**saved["args"])  # type: ignore[misc]
        self.set_state(saved["state"])
        self.__dict__.update(saved["extra"])

    #: Attributes besides the engine's state that a copy keeps.
    _PICKLED: tuple[str, ...] = ()

    def render(self) -> str | np.ndarray | None:
        """``ansi``: the map as text; ``rgb_array``: an (H, W, 3) uint8 frame
        (``render_scale`` pixels per cell, drawn in the engine); ``human``:
        the same frame in a matplotlib window."""
        if self.render_mode is None:
            gymnasium.logger.warn(
                "render() called without a render_mode; pass render_mode='rgb_array' or 'ansi'"
            )
            return None
        if self.render_mode == "ansi":
            return self._core.render_ansi()
        frame = self._core.render_rgb()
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
