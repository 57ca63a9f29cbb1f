"""Recording episodes, writing their videos, and replaying them.

A run directory holds everything needed to see an episode again without
planning it again: ``run.json`` (how the env was made and its seed),
``episode.npz`` (the joint actions, and per step the robot poses, detection
counts and CPR). Because the engine is deterministic, replaying the actions
on a new env of the same seed reproduces every frame; :func:`replay` checks
that the poses agree.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

VIDEO_KINDS = ("gif", "mp4", "none")


class Recorder:
    """Collects an episode of a :class:`robocover.CoverageEnv` as it runs."""

    def __init__(self, env: Any, frames: bool = True) -> None:
        self.env = env.unwrapped
        self.keep_frames = frames
        self.frames: list[np.ndarray] = []
        self.actions: list[list[int]] = []
        self.poses: list[np.ndarray] = []
        self.counts: list[np.ndarray] = []
        self.cpr: list[float] = []
        self._snapshot()

    def _snapshot(self) -> None:
        core = self.env._core
        if self.keep_frames:
            self.frames.append(core.render_rgb())
        self.poses.append(core.poses())
        self.counts.append(core.counts())
        self.cpr.append(core.cpr)

    def step(self, actions: dict[str, int]) -> None:
        """Records a joint action the env has just executed."""
        self.actions.append([int(actions[a]) for a in self.env.possible_agents])
        self._snapshot()

    def save(self, out: Path, meta: dict[str, Any]) -> dict[str, Path]:
        """Writes ``run.json`` and ``episode.npz`` into ``out``."""
        out.mkdir(parents=True, exist_ok=True)
        m = self.env.map
        np.savez_compressed(
            out / "episode.npz",
            actions=np.asarray(self.actions, np.int16).reshape(
                len(self.actions), len(self.env.possible_agents)
            ),
            poses=np.stack(self.poses),
            counts=np.stack(self.counts),
            cpr=np.asarray(self.cpr),
            coverable=self.env.coverable(),
            grid=m.grid,
            resolution=m.resolution,
            origin=np.asarray(m.origin),
        )
        (out / "run.json").write_text(json.dumps(meta, indent=2) + "\n")
        return {"episode": out / "episode.npz", "run": out / "run.json"}


def write_video(frames: Sequence[np.ndarray], path: Path, fps: float) -> Path:
    """Writes frames as a GIF, or as an MP4 where imageio-ffmpeg is installed."""
    import imageio.v3 as iio

    if path.suffix == ".mp4":
        iio.imwrite(path, np.stack(frames), fps=fps, codec="libx264", plugin="FFMPEG")
    else:
        iio.imwrite(path, np.stack(frames), duration=1000.0 / fps, loop=0)
    return path


def mp4_available() -> bool:
    try:
        import imageio_ffmpeg  # noqa: F401
    except ImportError:
        return False
    return True


def replay(run_dir: Path) -> Recorder:
    """Re-runs a recorded episode from its actions; raises if it diverges."""
    from .parallel import parallel_env

    meta = json.loads((run_dir / "run.json").read_text())
    episode = np.load(run_dir / "episode.npz")
    env = parallel_env(**meta["env"])
    env.reset(seed=meta["seed"])
    rec = Recorder(env)

    def check(t: int) -> None:
        same = (
            np.array_equal(rec.poses[t], episode["poses"][t])
            and np.array_equal(rec.counts[t], episode["counts"][t])
            and rec.cpr[t] == episode["cpr"][t]
        )
        if not same:
            raise RuntimeError(f"{run_dir}: the replay diverged from the recording at step {t}")

    check(0)
    for t, joint in enumerate(episode["actions"], start=1):
        if not env.agents:
            raise RuntimeError(
                f"{run_dir}: the replayed episode ended at step {t - 1}, before the recording did"
            )
        actions = dict(zip(env.possible_agents, map(int, joint)))
        env.step(actions)
        rec.step(actions)
        check(t)
    return rec
