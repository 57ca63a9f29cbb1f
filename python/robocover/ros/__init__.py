"""ROS 2 messages of a robocover run, without ROS installed.

One message layer (:mod:`robocover.ros.messages`) turns a world, an episode
or a plan into standard ROS 2 messages, CDR-serialised by ``rosbags`` with
the standard message definitions; :mod:`robocover.ros.timeline` samples an
episode at a fixed rate (sub-steps interpolated) and hands the messages to
one of three outputs: an MCAP bag (:mod:`robocover.ros.bag`), a live Foxglove
WebSocket server (:mod:`robocover.ros.serve`) or an rclpy node
(:mod:`robocover.ros.node`). :mod:`robocover.ros.render` draws a diagnostic
video from a bag's messages.

Everything here needs the ``ros`` extra: ``pip install "robocover[ros]"``.
"""

from __future__ import annotations

import importlib
from types import ModuleType

from ..errors import RobocoverError

#: The extra's import names, and the distributions that bring them.
EXTRA = {
    "rosbags": "rosbags",
    "mcap": "mcap",
    "mcap_ros2": "mcap-ros2-support",
    "foxglove": "foxglove-sdk",
}


class MissingExtra(RobocoverError, ImportError):
    """A package of the ``ros`` extra is not installed."""


def require(module: str) -> ModuleType:
    """Imports ``module`` of the ros extra, or raises one line on how to get it."""
    try:
        return importlib.import_module(module)
    except ImportError:
        raise MissingExtra(
            f"robocover.ros needs {EXTRA.get(module, module)} (the ros extra): "
            'pip install "robocover[ros]"'
        ) from None


# The message layer is what every output uses: check for it on import.
require("rosbags")
