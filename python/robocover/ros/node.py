"""``python -m robocover.ros.node`` (or ``robocover ros``): a live run
published on a ROS 2 graph through rclpy.

The messages are the message layer's CDR bytes, handed to rclpy as they are
(``Publisher.publish`` takes serialised bytes), so the node publishes
exactly what the bags and the Foxglove server carry and is tested with them
without ROS. rclpy is not on PyPI: it comes with a ROS 2 installation.
Without it the command says so in one line and exits with code 2.
"""

from __future__ import annotations

import sys
import threading
from collections.abc import Callable, Sequence
from typing import Any

from ..errors import RobocoverError
from .bag import LATCHED
from .messages import Message


class MissingROS(RobocoverError, ImportError):
    """rclpy (a ROS 2 installation) is not importable."""


def import_rclpy() -> tuple[Any, Any, Callable[[str], Any]]:
    """rclpy, rclpy.qos and rosidl's type lookup, or MissingROS saying how to get them."""
    try:
        import rclpy
        import rclpy.qos
        from rosidl_runtime_py.utilities import get_message
    except ImportError as err:
        raise MissingROS(
            f"robocover ros needs rclpy ({err.name or 'rclpy'} is missing), which comes with "
            "ROS 2, not PyPI: install ROS 2 and `source /opt/ros/<distro>/setup.bash`; "
            "without ROS, `robocover serve` streams the same topics to Foxglove"
        ) from None
    return rclpy, rclpy.qos, get_message


class NodeOutput:
    """An rclpy node with one publisher per topic ({topic: type}),
    publishing serialised messages."""

    def __init__(self, topics: dict[str, str], name: str = "robocover") -> None:
        self.rclpy, self.qos, get_message = import_rclpy()
        self.rclpy.init()
        self.node = self.rclpy.create_node(name)
        self._publishers: dict[str, Any] = {}
        q = self.qos
        for topic, typename in topics.items():
            if topic in LATCHED:
                profile = q.QoSProfile(
                    depth=1,
                    durability=q.DurabilityPolicy.TRANSIENT_LOCAL,
                    reliability=q.ReliabilityPolicy.RELIABLE,
                )
            else:
                profile = q.QoSProfile(depth=10)
            self._publishers[topic] = self.node.create_publisher(
                get_message(typename), topic, profile
            )

    def publish(self, messages: list[Message]) -> None:
        for m in messages:
            self._publishers[m.topic].publish(m.data)

    def close(self) -> None:
        self.node.destroy_node()
        self.rclpy.try_shutdown()


def run(
    make_env: Callable[[], Any],
    policy: Any,
    seed: int,
    episodes: int,
    rate: float,
    speed: float,
    stop: threading.Event | None = None,
) -> int:
    """Publishes episodes live until done or interrupted; returns how many finished."""
    from .live import live_topics, play

    output = NodeOutput(live_topics(make_env, policy))
    try:
        return play(
            make_env,
            policy,
            seed,
            episodes,
            rate,
            speed,
            output.publish,
            stop or threading.Event(),
        )
    finally:
        output.close()


def main(argv: Sequence[str] | None = None) -> int:
    from ..cli import main as cli_main

    return cli_main(["ros", *(sys.argv[1:] if argv is None else argv)])


if __name__ == "__main__":
    sys.exit(main())
