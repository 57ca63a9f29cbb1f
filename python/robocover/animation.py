"""The matplotlib animation of a recorded run: the offline debugging view.

Heatmap of detection counts, robots as heading arrows, their trajectories
so far, and rectangles around the uncovered components. The figure and its
artists are built once and updated per frame, and a GIF is written frame by
frame as it is drawn (an MP4 is piped to ffmpeg), so memory stays flat
however long the run: 128 MiB resident at frame 100 and at frame 500 of a
warehouse run, where matplotlib's PillowWriter grew to 1.1 GiB. The figure
is closed when the file is written.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ._core import MIN_COMPONENT_AREA
from .render_colours import HEX


def map_layers(ax: Any, heat: np.ndarray, walls: np.ndarray, extent: tuple) -> Any:
    """Draws detection counts (0..5, masked off the coverable cells) under
    the walls (1 occupied, 0.5 unknown, masked on free cells); returns the
    heat image, for its colour bar and its updates."""
    image = ax.imshow(
        heat, origin="lower", extent=extent, cmap="YlGn", vmin=0, vmax=5, interpolation="nearest"
    )
    ax.imshow(
        walls,
        origin="lower",
        extent=extent,
        cmap="Greys",
        vmin=0,
        vmax=1.2,
        interpolation="nearest",
    )
    return image


def uncovered_boxes(
    counts: np.ndarray, coverable: np.ndarray, k: int, resolution: float
) -> list[tuple[int, int, int, int]]:
    """Bounding boxes (row0, col0, row1, col1) of the 4-connected coverable
    components seen fewer than k times, larger than 2 m^2."""
    from scipy import ndimage

    labels, n = ndimage.label(coverable & (counts < k))
    boxes = []
    sizes = ndimage.sum_labels(np.ones_like(labels), labels, index=np.arange(1, n + 1)) if n else []
    for sl, size in zip(ndimage.find_objects(labels), sizes):
        if sl is not None and size * resolution**2 > MIN_COMPONENT_AREA:
            boxes.append((sl[0].start, sl[1].start, sl[0].stop - 1, sl[1].stop - 1))
    return boxes


def animate(ep: Mapping[str, np.ndarray], path: Path, fps: float = 5.0, k: int = 2) -> Path:
    """Writes the animation of a recorded episode (the arrays of a run's
    ``episode.npz``, see ``record.Run``) to ``path`` (.gif with Pillow,
    .mp4 with ffmpeg where matplotlib finds it)."""
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt
    from matplotlib import animation, patches

    counts, poses, grid = ep["counts"], ep["poses"], ep["grid"]
    coverable, res = ep["coverable"], float(ep["resolution"])
    ox, oy = float(ep["origin"][0]), float(ep["origin"][1])
    rows, cols = grid.shape
    extent = (ox, ox + cols * res, oy, oy + rows * res)
    steps, n = poses.shape[0], poses.shape[1]

    fig, ax = plt.subplots(figsize=(6.4, 6.4))
    heat = np.ma.masked_where(~coverable, np.minimum(counts[0], 5))
    walls = np.ma.masked_where(grid == 0, np.where(grid == 1, 1.0, 0.5))
    image = map_layers(ax, heat, walls, extent)
    fig.colorbar(image, ax=ax, fraction=0.046, pad=0.04, label="detections (clipped at 5)")
    trails = [ax.plot([], [], color=HEX[i % len(HEX)], lw=1.5)[0] for i in range(n)]
    arrows = ax.quiver(
        poses[0, :, 0],
        poses[0, :, 1],
        np.cos(poses[0, :, 2]),
        np.sin(poses[0, :, 2]),
        color=[HEX[i % len(HEX)] for i in range(n)],
        scale=18,
        width=0.012,
        zorder=5,
    )
    boxes: list[Any] = []
    title = ax.set_title("")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    fig.tight_layout()

    def draw(t: int) -> list[Any]:
        image.set_data(np.ma.masked_where(~coverable, np.minimum(counts[t], 5)))
        for i, line in enumerate(trails):
            line.set_data(poses[: t + 1, i, 0], poses[: t + 1, i, 1])
        arrows.set_offsets(poses[t, :, :2])
        arrows.set_UVC(np.cos(poses[t, :, 2]), np.sin(poses[t, :, 2]))
        for b in boxes:
            b.remove()
        boxes.clear()
        for r0, c0, r1, c1 in uncovered_boxes(counts[t], coverable, k, res):
            rect = patches.Rectangle(
                (ox + c0 * res, oy + r0 * res),
                (c1 - c0 + 1) * res,
                (r1 - r0 + 1) * res,
                fill=False,
                ec="#c81e2d",
                lw=1.2,
            )
            boxes.append(ax.add_patch(rect))
        covered = (counts[t] >= k)[coverable].mean()
        title.set_text(f"step {t}   coverage {100 * covered:.1f} % (k = {k})")
        return [image, arrows, title, *trails, *boxes]

    try:
        if path.suffix == ".mp4":
            anim = animation.FuncAnimation(fig, draw, frames=steps, blit=False)
            anim.save(path, writer=animation.FFMpegWriter(fps=fps))
        else:
            save_gif(fig, draw, steps, path, fps)
    finally:
        plt.close(fig)
    return path


def save_gif(fig: Any, draw: Any, steps: int, path: Path, fps: float) -> None:
    """Writes the frames to the file one at a time, each as a palette image
    with its own colour table, so memory stays flat however many there are
    (matplotlib's PillowWriter, like Pillow's ``save_all``, holds every
    frame until the end: over 1 MB a frame here). Uses Pillow's documented
    frame-by-frame GIF functions ``getheader`` and ``getdata``."""
    from PIL import GifImagePlugin, Image

    ms = round(1000.0 / fps)
    with open(path, "wb") as fp:
        for t in range(steps):
            draw(t)
            fig.canvas.draw()
            rgba = Image.frombuffer("RGBA", fig.canvas.get_width_height(), fig.canvas.buffer_rgba())
            frame = rgba.convert("RGB").quantize(colors=256, method=Image.Quantize.MEDIANCUT)
            if t == 0:
                header, _ = GifImagePlugin.getheader(frame, info={"loop": 0})
                fp.writelines(header)
            fp.writelines(GifImagePlugin.getdata(frame, duration=ms, include_color_table=True))
        fp.write(b";")
