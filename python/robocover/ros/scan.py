"""Simulated LiDAR scans: the beams of a ``sensor_msgs/LaserScan``.

The ranges come from the engine (``Map.scan``): each beam is traced cell by
cell and stops at the first occupied or unknown cell it enters, the rule by
which the engine's line of sight is blocked (where a beam passes exactly
through a cell corner, both cells beside the corner block it, as in the
engine). The range is the exact distance to the face of that cell; outside
the map counts as unknown.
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
