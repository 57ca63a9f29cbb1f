"""The colours of the engine's frames (robots, and what each cell colour
means), for figures that match them."""

from ._core import CELL_COLOURS, ROBOT_COLOURS

HEX = ["#{:02x}{:02x}{:02x}".format(*c) for c in ROBOT_COLOURS]

__all__ = ["CELL_COLOURS", "HEX", "ROBOT_COLOURS"]
