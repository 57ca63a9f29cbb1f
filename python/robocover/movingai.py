"""Grid maps in the MovingAI benchmark format (``.map``).

A file is a four-line header and then the rows, top row first::

    type octile
    height 3
    width 4
    map
    @@@@
    @..@
    @@@@

Terrain: ``.`` and ``G`` are free ground; ``S`` (swamp) is passable and is
read as free; ``@`` and ``O`` (out of bounds), ``T`` (trees) and ``W``
(water, which ground robots cannot cross) are read as occupied. Lines may
end in CRLF; blank lines after the last row are ignored.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

import numpy as np

from . import _core
from .errors import MapError

FREE_TERRAIN = frozenset(".GS")
BLOCKED_TERRAIN = frozenset("@OTW")
#: Header plus the largest grid the engine takes, one byte a cell and a
#: line ending each row: anything larger cannot be a map it would load.
MAX_BYTES = (1 << 20) + 2 * _core.MAX_MAP_CELLS


def load_movingai(
    path: str | os.PathLike,
    resolution: float = 0.5,
    origin: tuple[float, float, float] = (0.0, 0.0, 0.0),
) -> _core.Map:
    """The map in a MovingAI ``.map`` file, ``resolution`` metres per cell,
    its lower-left corner at ``origin``. A malformed file raises
    :class:`robocover.MapError` naming the file and line."""
    p = Path(path)
    text = _read(p)
    lines = text.split("\n")
    if lines[-1] == "":
        # The newline that ends the last line starts no line of its own.
        lines.pop()

    def fail(line: int, message: str) -> MapError:
        return MapError(f"{p} line {line}: {message}")

    header = [line.rstrip("\r") for line in lines[:4]]
    if len(header) < 4:
        raise fail(len(header) + 1, "the file ends inside the header (type, height, width, map)")
    if header[0].split() != ["type", "octile"]:
        raise fail(1, f"expected 'type octile', got {header[0]!r}")
    rows = _dimension(header[1], "height", lambda m: fail(2, m))
    cols = _dimension(header[2], "width", lambda m: fail(3, m))
    if header[3].strip() != "map":
        raise fail(4, f"expected 'map', got {header[3]!r}")
    from .maps import check_map_size

    try:
        check_map_size(rows, cols)
    except MapError as err:
        raise fail(2, str(err)) from None
    body = [line.rstrip("\r") for line in lines[4:]]
    while body and not body[-1].strip():
        body.pop()
    if len(body) != rows:
        raise fail(
            5 + min(len(body), rows), f"expected {rows} rows (height {rows}), got {len(body)}"
        )
    grid = np.empty((rows, cols), dtype=np.uint8)
    for i, row in enumerate(body):
        if len(row) != cols:
            raise fail(5 + i, f"expected {cols} characters (width {cols}), got {len(row)}")
        chars = np.frombuffer(row.encode("ascii", "replace"), dtype=np.uint8)
        free = np.isin(chars, _CODES_FREE)
        blocked = np.isin(chars, _CODES_BLOCKED)
        bad = ~(free | blocked)
        if bad.any():
            col = int(np.flatnonzero(bad)[0])
            raise fail(
                5 + i,
                f"column {col + 1}: unknown terrain {row[col]!r}; expected one of "
                f"{''.join(sorted(FREE_TERRAIN))} (free) or {''.join(sorted(BLOCKED_TERRAIN))} "
                "(blocked)",
            )
        # The file's first row is the top of the map; row 0 is the lowest y.
        grid[rows - 1 - i] = np.where(free, 0, 1)
    return _core.Map(grid, resolution, origin)


_CODES_FREE = np.frombuffer("".join(sorted(FREE_TERRAIN)).encode(), dtype=np.uint8)
_CODES_BLOCKED = np.frombuffer("".join(sorted(BLOCKED_TERRAIN)).encode(), dtype=np.uint8)


def _dimension(line: str, name: str, fail) -> int:
    words = line.split()
    if len(words) != 2 or words[0] != name:
        raise fail(f"expected '{name} N', got {line!r}")
    try:
        value = int(words[1])
    except ValueError:
        raise fail(f"{name} must be a whole number, got {words[1]!r}") from None
    if value < 1:
        raise fail(f"{name} must be at least 1, got {value}")
    return value


def _read(p: Path) -> str:
    """The file's text. Map files come from others: only a regular file of
    plausible size is opened (a pipe would block, a device never end)."""
    info = p.stat()
    if not stat.S_ISREG(info.st_mode):
        raise MapError(f"{p}: not a regular file (a directory, device or pipe)")
    if info.st_size > MAX_BYTES:
        raise MapError(f"{p}: larger than {MAX_BYTES >> 20} MiB, too large for a map")
    with open(p, "rb") as f:
        data = f.read(MAX_BYTES + 1)
    try:
        return data.decode("ascii")
    except UnicodeDecodeError as err:
        line = data[: err.start].count(b"\n") + 1
        raise MapError(f"{p} line {line}: not ASCII text (byte {data[err.start]:#x})") from None
