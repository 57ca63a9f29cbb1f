"""Maps: loading them from files and accepting them in any form a user has.

A map is an occupancy grid (uint8, rows x cols, row 0 = lowest y; 0 free,
1 occupied, 255 unknown) with a resolution in metres per cell and an origin
(x, y, yaw) for its lower-left corner.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from . import _core
from .errors import MapError
from .movingai import load_movingai

Map = _core.Map

MapLike = str | os.PathLike | np.ndarray | Map

_CELL_VALUES = (0, 1, 255)


def check_map_size(rows: int, cols: int) -> None:
    """Refuses a grid of more cells than the engine takes (as the engine's
    own check words it) before anything of that size is made; Python ints,
    so a size past 64 bits is refused too."""
    if rows * cols > _core.MAX_MAP_CELLS:
        raise MapError(
            f"map grid of {rows} x {cols} cells is larger than the {_core.MAX_MAP_CELLS}-cell limit"
        )


def grid_from_array(array: object) -> np.ndarray:
    """Checks a 2-D array of 0/1/255 values and returns it as C-contiguous uint8."""
    a = np.asarray(array)
    if a.dtype == object or a.dtype.kind not in "biuf":
        raise MapError(f"map array must hold numbers (0, 1, 255), got dtype {a.dtype}")
    if a.ndim != 2:
        raise MapError(f"map array must be 2-D (rows, cols), got shape {a.shape}")
    if a.size == 0:
        raise MapError(f"map array is empty (shape {a.shape})")
    # Before any check that makes arrays of the grid's size.
    check_map_size(*a.shape)
    if a.dtype.kind == "f":
        if np.isnan(a).any():
            raise MapError(
                "map array contains NaN; cells must be 0 (free), 1 (occupied) or 255 (unknown)"
            )
        if not np.isfinite(a).all():
            raise MapError("map array contains infinite values")
    bad = ~np.isin(a, _CELL_VALUES)
    if bad.any():
        r, c = np.argwhere(bad)[0]
        raise MapError(
            f"map cell (row {r}, col {c}) has value {a[r, c].item()!r}; "
            "expected 0 (free), 1 (occupied) or 255 (unknown)"
        )
    return np.ascontiguousarray(a, dtype=np.uint8)


def load_map(
    path: str | os.PathLike,
    *,
    resolution: float | None = None,
    origin: tuple[float, float, float] = (0.0, 0.0, 0.0),
    negate: bool = False,
    occupied_thresh: float = 0.65,
    free_thresh: float = 0.196,
) -> Map:
    """Loads a map from a ROS map_server YAML file, a PNG/PGM image, a .npy
    array or a MovingAI ``.map`` grid.

    For a YAML file the image, resolution, origin and thresholds come from the
    file, and ``resolution`` (if given) coarsens the map to that resolution, a
    whole multiple of the file's: fine 0.05 m scans need that before the LiDAR
    tables fit in memory. For a PNG/PGM image or a .npy grid (row 0 = lowest
    y), which carry no resolution, ``resolution`` (default 0.5 m) is their
    cell size, and the other keywords (map_server's defaults) say how pixels
    become cells. A MovingAI ``.map`` file (see :mod:`robocover.movingai`)
    also takes ``resolution`` (default 0.5 m) as its cell size and
    ``origin``.
    """
    p = Path(path)
    # A fifo or a device would block or never end; a folder is no map.
    if p.exists() and not p.is_file():
        raise MapError(f"{p}: not a regular file")
    suffix = p.suffix.lower()
    if suffix in (".yaml", ".yml"):
        m = _core.load_ros_yaml(p)
        return m if resolution is None else m.coarsen(resolution)
    if suffix in (".png", ".pgm"):
        return _core.load_image(
            p,
            resolution=0.5 if resolution is None else resolution,
            origin=origin,
            negate=negate,
            occupied_thresh=occupied_thresh,
            free_thresh=free_thresh,
        )
    if suffix == ".npy":
        if not p.exists():
            raise FileNotFoundError(f"{p}: no such file")
        try:
            grid = grid_from_array(_read_npy(p))
        except MapError as err:
            raise MapError(f"{p}: {err}") from None
        return Map(grid, 0.5 if resolution is None else resolution, origin)
    if suffix == ".map":
        if not p.exists():
            raise FileNotFoundError(f"{p}: no such file")
        return load_movingai(p, 0.5 if resolution is None else resolution, origin)
    raise MapError(
        f"{p}: unknown map file type {suffix!r}; expected .yaml, .yml, .png, .pgm, .npy or .map"
    )


def _read_npy(p: Path) -> np.ndarray:
    """The array a .npy file holds, mapped rather than read, so that a
    header claiming a huge shape is refused before any memory is spent."""
    try:
        loaded = np.load(p, allow_pickle=False, mmap_mode="r")
    except (ValueError, OSError, EOFError) as e:
        raise MapError(f"{p}: not a readable .npy grid ({e})") from None
    if not isinstance(loaded, np.ndarray):
        loaded.close()  # an .npz archive under another name
        raise MapError(f"{p}: not a readable .npy grid (an .npz archive)")
    return loaded


def as_map(value: MapLike | None) -> Map | None:
    """Accepts a path, a 2-D array of 0/1/255 or a Map (None passes through)."""
    if value is None or isinstance(value, Map):
        return value
    if isinstance(value, (str, os.PathLike)):
        return load_map(value)
    if isinstance(value, (np.ndarray, list, tuple)):
        # Map checks a uint8 grid itself and sends other arrays through
        # grid_from_array.
        return Map(value, 0.5, (0.0, 0.0, 0.0))
    raise MapError(
        f"map must be a path, a 2-D array of 0/1/255 or a robocover.Map, got {type(value).__name__}"
    )
