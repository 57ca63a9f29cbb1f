"""Diagnostic videos drawn from a bag's messages alone.

Nothing is replayed in the engine: every frame is what the bag says at one
``/coverage/robot_states`` stamp, decoded by ``mcap-ros2-support`` from the
schemas the bag carries: the detection counts of ``/coverage/counts`` over
the walls of ``/map``, each robot's pose and heading, the end points of its
``/robot_i/scan``, its latest ``/robot_i/plan``, and the ROS stamp and CPR
(``/coverage/metrics``) written on the frame. So a video shows what a ROS
consumer of the bag would see.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..animation import map_layers, save_gif
from ..errors import RobocoverError
from ..files import publish_file, temporary_beside
from ..render_colours import HEX
from . import require
from .bag import open_reader

REQUIRED = ("/map", "/coverage/robot_states", "/coverage/counts")


@dataclass
class Frame:
    """What the bag holds for one instant."""

    stamp_ns: int
    states: np.ndarray  # (N, 5)
    counts: np.ndarray | None = None
    cpr: float | None = None
    scans: dict[int, Any] = field(default_factory=dict)  # robot: its LaserScan
    plans: dict[int, np.ndarray] = field(default_factory=dict)  # robot: (M, 2)


@dataclass
class Bag:
    """The decoded content of a robocover bag that the video needs."""

    grid: np.ndarray  # OccupancyGrid values: 0 free, 100 occupied, -1 unknown
    resolution: float
    origin: tuple[float, float]
    frames: list[Frame]


def _robot(topic: str) -> int:
    return int(topic.split("/")[1].removeprefix("robot_"))


def read_bag(path: str | os.PathLike[str]) -> Bag:
    """Decodes the topics a video needs; one-line errors for a bag that is
    truncated, foreign or without them."""
    decoder = require("mcap_ros2.decoder")
    exceptions = require("mcap.exceptions")
    f, reader = open_reader(path)
    with f:
        topics = {c.topic for c in reader.get_summary().channels.values()}
        missing = [t for t in REQUIRED if t not in topics]
        if missing:
            raise RobocoverError(f"{path}: not a robocover bag (no {', '.join(missing)} topic)")
        reader = require("mcap.reader").make_reader(f, decoder_factories=[decoder.DecoderFactory()])
        grid = None
        frames: dict[int, Frame] = {}
        pending: dict[int, list[tuple[str, Any]]] = {}
        plans: dict[int, np.ndarray] = {}
        try:
            for _, channel, message, msg in reader.iter_decoded_messages(log_time_order=True):
                topic, ns = channel.topic, message.log_time
                if topic == "/map" and grid is None:
                    info = msg.info
                    grid = np.asarray(msg.data, np.int8).reshape(info.height, info.width)
                    resolution = float(info.resolution)
                    origin = (info.origin.position.x, info.origin.position.y)
                elif topic.endswith("/plan"):
                    plans[_robot(topic)] = np.array(
                        [(p.pose.position.x, p.pose.position.y) for p in msg.poses]
                    )
                elif topic == "/coverage/robot_states":
                    states = np.asarray(msg.data, np.float64).reshape(-1, 5)
                    frame = frames[ns] = Frame(ns, states, plans=dict(plans))
                    for item in pending.pop(ns, []):
                        _apply(frame, *item)
                elif (item := _item(topic, msg)) is not None:
                    # Messages of one stamp come in any order: file them
                    # under their frame, or keep them until it is read.
                    if ns in frames:
                        _apply(frames[ns], *item)
                    else:
                        pending.setdefault(ns, []).append(item)
        except (exceptions.McapError, EOFError, ValueError, KeyError) as err:
            raise RobocoverError(f"{path}: unreadable bag ({err})") from None
    if grid is None or not frames:
        raise RobocoverError(f"{path}: the bag holds no map or no robot states")
    return Bag(grid, resolution, origin, [frames[k] for k in sorted(frames)])


def _item(topic: str, msg: Any) -> tuple[str, Any] | None:
    """What a sample topic adds to its frame, or None for other topics."""
    if topic == "/coverage/counts":
        return "counts", np.asarray(msg.data, np.int8).reshape(msg.info.height, msg.info.width)
    if topic == "/coverage/metrics":
        values = {kv.key: kv.value for kv in msg.status[0].values}
        return "cpr", float(values["cpr"])
    if topic.endswith("/scan"):
        return "scan", (_robot(topic), msg)
    return None


def _apply(frame: Frame, key: str, content: Any) -> None:
    if key == "scan":
        frame.scans[content[0]] = content[1]
    else:
        setattr(frame, key, content)


def scan_points(scan: Any, pose: np.ndarray) -> np.ndarray:
    """A LaserScan's returns (finite ranges) as map points from ``pose``."""
    r = np.asarray(scan.ranges, np.float64)
    a = scan.angle_min + scan.angle_increment * np.arange(len(r)) + pose[2]
    hit = np.isfinite(r)
    return np.stack([pose[0] + r[hit] * np.cos(a[hit]), pose[1] + r[hit] * np.sin(a[hit])], axis=1)


def render_bag(path: str | os.PathLike[str], out: Path, fps: float) -> tuple[Path, int]:
    """Draws the bag at ``path`` into ``out`` (.gif, or .mp4 with
    imageio-ffmpeg), one frame per robot-state stamp; written beside
    ``out`` and renamed into place when complete. Returns (out, frames)."""
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    bag = read_bag(path)
    figure, draw = _figure(bag)
    fd, tmp = temporary_beside(out)
    os.close(fd)
    try:
        if out.suffix == ".mp4":
            _save_mp4(figure, draw, len(bag.frames), tmp, fps)
        else:
            save_gif(figure, draw, len(bag.frames), tmp, fps)
        publish_file(tmp, out)
    finally:
        plt.close(figure)
        tmp.unlink(missing_ok=True)
    return out, len(bag.frames)


def _figure(bag: Bag) -> tuple[Any, Any]:
    import matplotlib.pyplot as plt

    rows, cols = bag.grid.shape
    res, (ox, oy) = bag.resolution, bag.origin
    extent = (ox, ox + cols * res, oy, oy + rows * res)
    fig, ax = plt.subplots(figsize=(6.4, 6.4))
    free = bag.grid == 0
    first = bag.frames[0]
    walls = np.ma.masked_where(free, np.where(bag.grid == 100, 1.0, 0.5))
    heat = map_layers(ax, np.ma.masked_where(~free, np.zeros_like(bag.grid)), walls, extent)
    fig.colorbar(
        heat, ax=ax, fraction=0.046, pad=0.04, label="detections (/coverage/counts, clipped at 5)"
    )
    n = len(first.states)
    colour = [HEX[i % len(HEX)] for i in range(n)]
    scans = [ax.plot([], [], ".", ms=2.5, color=colour[i], alpha=0.6)[0] for i in range(n)]
    plans = [ax.plot([], [], "--", lw=1.2, color=colour[i])[0] for i in range(n)]
    arrows = ax.quiver(
        first.states[:, 0],
        first.states[:, 1],
        np.cos(first.states[:, 2]),
        np.sin(first.states[:, 2]),
        color=colour,
        scale=18,
        width=0.012,
        zorder=5,
    )
    title = ax.set_title("", fontsize=10, family="monospace")
    ax.set_xlim(extent[0], extent[1])
    ax.set_ylim(extent[2], extent[3])
    ax.set_xlabel("x (m), frame map")
    ax.set_ylabel("y (m)")
    fig.tight_layout()
    start = bag.frames[0].stamp_ns
    counts = np.zeros_like(bag.grid)

    def draw(t: int) -> list[Any]:
        nonlocal counts
        f = bag.frames[t]
        if f.counts is not None:
            counts = f.counts
        heat.set_data(np.ma.masked_where(~free, np.minimum(counts, 5)))
        for i in range(n):
            pts = scan_points(f.scans[i], f.states[i]) if i in f.scans else np.zeros((0, 2))
            scans[i].set_data(pts[:, 0], pts[:, 1])
            path = f.plans.get(i, np.zeros((0, 2)))
            plans[i].set_data(path[:, 0], path[:, 1])
        arrows.set_offsets(f.states[:, :2])
        arrows.set_UVC(np.cos(f.states[:, 2]), np.sin(f.states[:, 2]))
        sec, nsec = divmod(f.stamp_ns, 1_000_000_000)
        cpr = "" if f.cpr is None else f"   CPR {100 * f.cpr:5.1f} %"
        title.set_text(f"stamp {sec}.{nsec:09d}   t = {(f.stamp_ns - start) / 1e9:7.2f} s{cpr}")
        return [heat, arrows, title, *scans, *plans]

    return fig, draw


def _save_mp4(fig: Any, draw: Any, frames: int, path: Path, fps: float) -> None:
    """Streams the frames to ffmpeg (imageio-ffmpeg) one at a time."""
    import imageio.v2 as imageio

    with imageio.get_writer(
        path, format="FFMPEG", fps=fps, codec="libx264", macro_block_size=1
    ) as w:
        for t in range(frames):
            draw(t)
            fig.canvas.draw()
            w.append_data(np.asarray(fig.canvas.buffer_rgba())[:, :, :3])
