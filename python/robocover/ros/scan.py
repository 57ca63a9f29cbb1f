"""Simulated LiDAR scans: ranges ray-cast through the map's occupancy grid.

Each beam is traced cell by cell (Amanatides-Woo), all beams of all robots
at once with numpy, and stops at the first occupied or unknown cell it
enters, the rule by which the engine's line of sight is blocked; where a beam
passes exactly through a cell corner, both cells beside the corner block it,
as in the engine. The range is the exact distance to the face of that cell.
Outside the map counts as unknown. A 10-robot scan of 271 beams takes about
a millisecond, so a Rust version would buy nothing that matters at the rates
robocover publishes.
"""

from __future__ import annotations

import math

import numpy as np

#: Degrees between beams (about: the field of view is split evenly).
BEAM_SPACING_DEG = 1.0


def beam_angles(fov_deg: float) -> np.ndarray:
    """Beam angles relative to the heading, from -fov/2 to +fov/2."""
    beams = max(2, round(fov_deg / BEAM_SPACING_DEG) + 1)
    half = math.radians(fov_deg) / 2
    return np.linspace(-half, half, beams)


def ranges(
    blocked: np.ndarray,
    resolution: float,
    origin: tuple[float, float],
    poses: np.ndarray,
    angles: np.ndarray,
    range_max: float,
) -> np.ndarray:
    """(N, beams) float32 ranges in metres from each pose (x, y, theta, ...)
    along each beam angle; +inf where nothing is hit within ``range_max``
    (REP 117). ``blocked``: bool grid, row 0 = lowest y."""
    rows, cols = blocked.shape
    n, b = len(poses), len(angles)
    # Grid units: one cell = 1.
    px = np.repeat((poses[:, 0] - origin[0]) / resolution, b)
    py = np.repeat((poses[:, 1] - origin[1]) / resolution, b)
    a = (poses[:, 2:3] + angles[None, :]).ravel()
    dx, dy = np.cos(a), np.sin(a)
    limit = range_max / resolution
    ix, iy = np.floor(px).astype(np.int64), np.floor(py).astype(np.int64)
    sx, sy = np.where(dx > 0, 1, -1), np.where(dy > 0, 1, -1)
    with np.errstate(divide="ignore", invalid="ignore"):
        tdx = np.where(dx != 0, np.abs(1 / dx), np.inf)
        tdy = np.where(dy != 0, np.abs(1 / dy), np.inf)
        tx = np.where(dx != 0, (ix + (sx > 0) - px) / dx, np.inf)
        ty = np.where(dy != 0, (iy + (sy > 0) - py) / dy, np.inf)

    def solid(r: np.ndarray, c: np.ndarray) -> np.ndarray:
        inside = (r >= 0) & (r < rows) & (c >= 0) & (c < cols)
        out = ~inside
        out[inside] = blocked[r[inside], c[inside]]
        return out

    hit = np.full(n * b, np.inf)
    hit[solid(iy, ix)] = 0.0
    live = np.isinf(hit)
    # Each pass enters one more cell; a beam crosses at most this many.
    for _ in range(2 * math.ceil(limit) + 4):
        idx = np.flatnonzero(live)
        if idx.size == 0:
            break
        txi, tyi = tx[idx], ty[idx]
        t = np.minimum(txi, tyi)
        far = t > limit
        live[idx[far]] = False
        step_x, step_y = txi <= tyi, tyi <= txi
        nx = ix[idx] + np.where(step_x, sx[idx], 0)
        ny = iy[idx] + np.where(step_y, sy[idx], 0)
        stop = solid(ny, nx)
        corner = step_x & step_y
        if corner.any():
            # Through a corner: the two cells beside it block the beam too.
            side = solid(iy[idx], nx) | solid(ny, ix[idx])
            stop |= corner & side
        stop &= ~far
        hit[idx[stop]] = t[stop]
        live[idx[stop]] = False
        ix[idx], iy[idx] = nx, ny
        tx[idx] = txi + np.where(step_x, tdx[idx], 0)
        ty[idx] = tyi + np.where(step_y, tdy[idx], 0)
    return (hit * resolution).astype(np.float32).reshape(n, b)
