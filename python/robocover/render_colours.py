"""The robot colours of the engine's frames, for figures that match them."""

from ._core import ROBOT_COLOURS

HEX = ["#{:02x}{:02x}{:02x}".format(*c) for c in ROBOT_COLOURS]

__all__ = ["HEX", "ROBOT_COLOURS"]
