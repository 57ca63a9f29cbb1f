"""The summary figure of a run: the final coverage map with every robot's
path, and coverage-versus-time curves for every policy in the run."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from .render_colours import CELL_COLOURS, HEX


def summary_figure(
    frame: np.ndarray,
    poses: np.ndarray,
    extent: tuple[float, float, float, float],
    curves: dict[str, list[float]],
    k: int,
    title: str,
    path: Path,
) -> Path:
    """Saves the figure to ``path`` (PNG). ``frame`` is the final rgb frame,
    ``poses`` (T, N, 5) the robots' poses over the episode, ``extent`` the
    map's (x0, x1, y0, y1) in metres, ``curves`` CPR per step by policy."""
    # A bare Figure draws without pyplot: no window, no backend to pick,
    # nothing left open after many runs.
    from matplotlib import rcParams
    from matplotlib.figure import Figure
    from matplotlib.patches import Patch
    from matplotlib.patheffects import withStroke

    fig = Figure(figsize=(12, 6.4))
    ax_map, ax_cpr = fig.subplots(1, 2, gridspec_kw={"width_ratios": [1, 1.15]})
    ax_map.imshow(frame, extent=extent, interpolation="nearest")
    colours = rcParams["axes.prop_cycle"].by_key()["color"]
    for i in range(poses.shape[1]):
        c = HEX[i % len(HEX)]
        ax_map.plot(poses[:, i, 0], poses[:, i, 1], color=c, lw=1.6, label=f"robot {i}")
        ax_map.plot(poses[0, i, 0], poses[0, i, 1], "o", color=c, ms=6, mec="white")
        if poses.shape[1] > len(HEX):
            # Colours repeat past the palette: each start names its robot.
            ax_map.annotate(
                str(i),
                poses[0, i, :2],
                xytext=(3, 3),
                textcoords="offset points",
                fontsize=8,
                color=c,
                path_effects=[withStroke(linewidth=2.5, foreground="white")],
            )
    ax_map.set_xlabel("x (m)")
    ax_map.set_ylabel("y (m)")
    ax_map.set_title("final coverage and paths (o = start)")
    # Two legends on one axes: the robots' kept as an artist, then the cells'.
    if poses.shape[1] <= len(HEX):
        ax_map.add_artist(ax_map.legend(loc="upper right", fontsize=8, framealpha=0.85))
    cells = [
        Patch(facecolor=np.asarray(rgb) / 255, edgecolor="0.7", label=name)
        for name, rgb in CELL_COLOURS
        if not (k == 1 and name.startswith("seen, fewer"))
    ]
    ax_map.legend(
        handles=cells,
        loc="upper center",
        bbox_to_anchor=(0.5, -0.11),
        ncol=3,
        fontsize=7.5,
        frameon=False,
    )
    for j, (name, curve) in enumerate(curves.items()):
        ax_cpr.plot(
            np.arange(len(curve)),
            100 * np.asarray(curve),
            color=colours[j % len(colours)],
            lw=2,
            label=name,
        )
    ax_cpr.axhline(100, color="0.6", lw=0.8, ls="--")
    ax_cpr.set_xlabel("step (s)")
    ax_cpr.set_ylabel(f"coverage at k = {k} (%)")
    ax_cpr.set_ylim(0, 103)
    ax_cpr.grid(alpha=0.3)
    ax_cpr.legend(loc="lower right")
    ax_cpr.set_title("coverage progress ratio over time")
    fig.suptitle(title)
    fig.tight_layout()
    # "tight" keeps the cell legend below the map inside the picture.
    fig.savefig(path, dpi=110, bbox_inches="tight")
    return path


def extent_of(env: Any) -> tuple[float, float, float, float]:
    m = env.unwrapped.map
    ox, oy, _ = m.origin
    return (ox, ox + m.width, oy, oy + m.height)
