"""Recording episodes, writing their videos, and replaying them.

A run directory holds everything needed to see an episode again without
planning it again: ``run.json`` (how the env was made and its seed),
``episode.npz`` (the joint actions, and per step the robot poses, detection
counts and CPR; for MCTS runs also the line of joint actions each decision
expected, from which its plan is rebuilt). Because the engine is
deterministic, replaying the actions on a new env of the same seed
reproduces every frame; :func:`replay` checks that the poses agree.

A run folder may come from anyone, so :func:`load_run` checks it before
anything is built from it: ``run.json`` may name only the env settings
``robocover run`` writes, and its map file is not opened (the recorded grid
stands in for it) unless the caller trusts the folder.
"""

from __future__ import annotations

import json
import zipfile
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from . import _core
from .errors import RunError

VIDEO_KINDS = ("gif", "mp4", "none")

#: The env settings ``run.json`` may hold: what ``robocover run`` writes,
#: and the engine's config keys.
RUN_ENV_KEYS = frozenset({"scenario", "n_robots", "map", "max_cycles", *_core.config_keys()})

#: The arrays of ``episode.npz``, with their number of dimensions.
EPISODE_ARRAYS = {
    "actions": 2,
    "poses": 3,
    "counts": 3,
    "cpr": 1,
    "coverable": 2,
    "grid": 2,
    "resolution": 0,
    "origin": 1,
}
#: Arrays only some runs hold: MCTS runs' plan lines.
OPTIONAL_ARRAYS = {"plan_lines": 3}


class Recorder:
    """Collects an episode of a :class:`robocover.CoverageEnv` as it runs."""

    def __init__(self, env: Any, frames: bool = True) -> None:
        self.env = env.unwrapped
        self.keep_frames = frames
        self.frames: list[np.ndarray] = []
        self.actions: list[list[int]] = []
        self.lines: list[list[list[int]] | None] = []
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

    def step(self, actions: dict[str, int], line: list[list[int]] | None = None) -> None:
        """Records a joint action the env has just executed, and the line of
        joint actions the planner expected when it chose it (MCTS)."""
        self.actions.append([int(actions[a]) for a in self.env.possible_agents])
        self.lines.append(line)
        self._snapshot()

    def save(self, out: Path, meta: dict[str, Any]) -> dict[str, Path]:
        """Writes ``run.json`` and ``episode.npz`` into ``out``."""
        out.mkdir(parents=True, exist_ok=True)
        m = self.env.map
        extra = {}
        if any(line for line in self.lines):
            extra["plan_lines"] = pad_lines(self.lines, len(self.env.possible_agents))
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
            **extra,
        )
        (out / "run.json").write_text(json.dumps(meta, indent=2) + "\n")
        return {"episode": out / "episode.npz", "run": out / "run.json"}


def pad_lines(lines: Sequence[list[list[int]] | None], n: int) -> np.ndarray:
    """Lines of joint actions of unequal length as one (steps, longest, n)
    int16 array, padded with -1."""
    longest = max(len(line or ()) for line in lines)
    out = np.full((len(lines), longest, n), -1, np.int16)
    for t, line in enumerate(lines):
        if line:
            out[t, : len(line)] = line
    return out


def unpad_line(padded: np.ndarray) -> list[list[int]]:
    return [list(map(int, joint)) for joint in padded if joint[0] >= 0]


#: Pixels of the caption strip under each video frame (even, as MP4 needs).
CAPTION_PX = 14


def captions(cpr: Sequence[float], k: int) -> list[str]:
    """A video frame's caption for each recorded step: the step and the CPR."""
    return [f"step {t}    CPR {100 * c:.1f} %    (k = {k})" for t, c in enumerate(cpr)]


def captioned(frame: np.ndarray, text: str, font: Any) -> np.ndarray:
    """``frame`` with ``text`` on a white strip below it."""
    from PIL import Image, ImageDraw

    h, w, _ = frame.shape
    out = np.full((h + CAPTION_PX, w, 3), 255, np.uint8)
    out[:h] = frame
    image = Image.fromarray(out)
    ImageDraw.Draw(image).text((4, h + 1), text, fill=(40, 40, 40), font=font)
    return np.asarray(image)


def write_video(
    frames: Sequence[np.ndarray], path: Path, fps: float, labels: Sequence[str] | None = None
) -> Path:
    """Writes frames as a GIF, or as an MP4 where imageio-ffmpeg is installed,
    each with its label (see :func:`captions`) below it."""
    import imageio.v3 as iio
    from PIL import ImageFont

    if labels is not None:
        font = ImageFont.load_default(size=CAPTION_PX - 3)
        frames = [captioned(f, text, font) for f, text in zip(frames, labels, strict=True)]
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


def load_run(run_dir: Path) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """Reads and checks a run folder's ``run.json`` and ``episode.npz``;
    raises RunError naming what is wrong."""
    files = [run_dir / "run.json", run_dir / "episode.npz"]
    if not all(f.is_file() for f in files):
        raise RunError(f"{run_dir}: not a run directory (no run.json and episode.npz)")
    try:
        meta = json.loads(files[0].read_text())
    except (UnicodeDecodeError, json.JSONDecodeError) as err:
        raise RunError(f"{files[0]}: not valid JSON ({err})") from None
    if not isinstance(meta, dict) or not isinstance(meta.get("env"), dict):
        raise RunError(f"{files[0]}: expected an object with an 'env' object")
    unknown = sorted(set(meta["env"]) - RUN_ENV_KEYS)
    if unknown:
        raise RunError(f"{files[0]}: unknown env settings {unknown}")
    seed = meta.get("seed")
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2**64:
        raise RunError(f"{files[0]}: seed must be an integer in [0, 2**64), got {seed!r}")
    if not isinstance(meta["env"].get("map"), (str, type(None))):
        raise RunError(f"{files[0]}: map must be a path or null")
    try:
        with np.load(files[1], allow_pickle=False) as npz:
            names = {**EPISODE_ARRAYS, **OPTIONAL_ARRAYS}
            arrays = {name: npz[name] for name in names if name in npz}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as err:
        raise RunError(f"{files[1]}: not a readable .npz file ({err})") from None
    for name, ndim in EPISODE_ARRAYS.items():
        a = arrays.get(name)
        if a is None or a.ndim != ndim or a.dtype.kind not in "biuf":
            raise RunError(f"{files[1]}: {name!r} missing or not a {ndim}-D numeric array")
    for name, ndim in OPTIONAL_ARRAYS.items():
        a = arrays.get(name)
        if a is not None and (a.ndim != ndim or a.dtype.kind not in "iu"):
            raise RunError(f"{files[1]}: {name!r} is not a {ndim}-D integer array")
    steps = len(arrays["actions"])
    if not len(arrays["poses"]) == len(arrays["counts"]) == len(arrays["cpr"]) == steps + 1:
        raise RunError(f"{files[1]}: poses, counts and cpr must hold one more step than actions")
    if not arrays["counts"].shape[1:] == arrays["grid"].shape == arrays["coverable"].shape:
        raise RunError(f"{files[1]}: counts, grid and coverable must have one shape")
    return meta, arrays


class Run:
    """A recorded run folder, checked on load (see :func:`load_run`): how its
    env was made, and the episode's arrays. The env's map is the recorded
    grid, unless `trust` lets ``run.json``'s map file be loaded instead."""

    def __init__(self, run_dir: Path, trust: bool = False) -> None:
        from .maps import Map

        self.dir = Path(run_dir)
        self.meta, self.episode = load_run(self.dir)
        self.env_args = dict(self.meta["env"])
        if self.env_args.get("map") is not None and not trust:
            self.env_args["map"] = Map(
                self.episode["grid"].astype(np.uint8),
                float(self.episode["resolution"]),
                tuple(float(v) for v in self.episode["origin"]),
            )
        self.seed = self.meta["seed"]
        self.actions = self.episode["actions"]
        lines = self.episode.get("plan_lines")
        self.lines = None if lines is None else [unpad_line(line) for line in lines]

    def env(self) -> Any:
        """A new env of the run's arguments, reset to its seed."""
        from .parallel import parallel_env

        env = parallel_env(**self.env_args)
        env.reset(seed=self.seed)
        return env

    def check(self, env: Any, t: int) -> None:
        """Raises if the env after step ``t`` differs from the recording."""
        core = env.unwrapped._core
        ep = self.episode
        same = (
            np.array_equal(core.poses(), ep["poses"][t])
            and np.array_equal(core.counts(), ep["counts"][t])
            and core.cpr == ep["cpr"][t]
        )
        if not same:
            raise RuntimeError(f"{self.dir}: the replay diverged from the recording at step {t}")

    def joint_actions(self, env: Any) -> Iterator[tuple[int, dict[str, int]]]:
        """Step number and joint action of every recorded step, refusing to
        go on past the end of the replayed episode."""
        for t, joint in enumerate(self.actions, start=1):
            if not env.agents:
                raise RuntimeError(
                    f"{self.dir}: the replayed episode ended at step {t - 1}, "
                    "before the recording did"
                )
            yield t, dict(zip(env.possible_agents, map(int, joint)))


def replay(run: Run) -> Recorder:
    """Re-runs a recorded episode from its actions; raises if it diverges."""
    env = run.env()
    rec = Recorder(env)
    run.check(env, 0)
    for t, actions in run.joint_actions(env):
        env.step(actions)
        rec.step(actions)
        run.check(env, t)
    return rec
