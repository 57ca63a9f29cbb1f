"""The message layer: a robocover world, episode sample or plan as standard
ROS 2 messages, CDR-serialised by ``rosbags`` with the standard message
definitions (its Humble type store; these types are the same in every ROS 2
distribution since). The bag writer, the live server and the rclpy node all
publish what :class:`Encoder` makes, so testing it tests all three.

Frames: ``map`` (the world frame of DESIGN.md: x right, y up, the map's
origin at its lower-left corner) and ``robot_i/base_link`` per robot (x
forward), joined by ``/tf``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cache
from typing import Any

import numpy as np

from . import require
from .scan import beam_angles

_typesys = require("rosbags.typesys")

#: The ROS 2 distribution whose message definitions the bags carry.
DISTRO = "humble"
TYPESTORE = _typesys.get_typestore(_typesys.Stores.ROS2_HUMBLE)
_T: Any = TYPESTORE.types

FRAME = "map"
#: Detection counts at which the heatmap saturates (as in the observation).
HEAT_CAP = 5
#: Largest count an OccupancyGrid cell can hold.
COUNT_CAP = 100
#: Plan poses are published every PLAN_STRIDE-th sample of the 50 Hz plan
#: (5 Hz: 14 cm apart at the top speed of 0.7 m/s).
PLAN_STRIDE = 10
#: Odometry covariances: unknown, as nav2's simulators leave them.
_NO_COVARIANCE = np.zeros(36)
_NO_COVARIANCE.flags.writeable = False
#: The metrics /coverage/metrics carries, in this order.
METRIC_KEYS = (
    "cpr",
    "coverage_k1",
    "overlap_max",
    "contacts",
    "steps",
    "covered_cells",
    "coverable_cells",
)


@dataclass(frozen=True)
class Message:
    """One serialised message: its topic, stamp (ns) and CDR bytes."""

    topic: str
    stamp_ns: int
    data: bytes


@cache
def definition(typename: str) -> str:
    """The full concatenated ``ros2msg`` definition of a type, dependencies
    after it, as rosbag2 writes it into MCAP schemas."""
    return TYPESTORE.generate_msgdef(typename, ros_version=2)[0]


def topic_types(agents: list[str], plans: bool = False) -> dict[str, str]:
    """Every topic robocover publishes for robots ``agents``, with its type;
    ``plans``: with a ``/robot_i/plan`` per robot (MCTS)."""
    topics = {
        "/map": "nav_msgs/msg/OccupancyGrid",
        "/coverage/heatmap": "sensor_msgs/msg/Image",
        "/coverage/counts": "nav_msgs/msg/OccupancyGrid",
        "/coverage/robot_states": "std_msgs/msg/Float32MultiArray",
        "/coverage/metrics": "diagnostic_msgs/msg/DiagnosticArray",
        "/tf": "tf2_msgs/msg/TFMessage",
    }
    for agent in agents:
        topics[f"/{agent}/odom"] = "nav_msgs/msg/Odometry"
        topics[f"/{agent}/scan"] = "sensor_msgs/msg/LaserScan"
        if plans:
            topics[f"/{agent}/plan"] = "nav_msgs/msg/Path"
    return topics


def _time(ns: int) -> Any:
    return _T["builtin_interfaces/msg/Time"](sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def _header(ns: int, frame: str) -> Any:
    return _T["std_msgs/msg/Header"](stamp=_time(ns), frame_id=frame)


def _quaternion(yaw: float) -> Any:
    return _T["geometry_msgs/msg/Quaternion"](
        x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2)
    )


def _pose(x: float, y: float, yaw: float) -> Any:
    point = _T["geometry_msgs/msg/Point"](x=float(x), y=float(y), z=0.0)
    return _T["geometry_msgs/msg/Pose"](position=point, orientation=_quaternion(float(yaw)))


def _vector(x: float = 0.0, y: float = 0.0, z: float = 0.0) -> Any:
    return _T["geometry_msgs/msg/Vector3"](x=float(x), y=float(y), z=float(z))


class Encoder:
    """Makes the messages of one world: its map, robots and sensor.

    ``agents`` name the robots (their topics and frames); ``scan_time`` is
    the period of the scans (s). ``plans`` adds a ``/robot_i/plan`` topic per
    robot to :attr:`topics`.
    """

    def __init__(
        self,
        map: Any,
        agents: list[str],
        sensor_range: float,
        fov_deg: float,
        scan_time: float,
        plans: bool = False,
    ) -> None:
        self.map = map
        self.agents = list(agents)
        self.sensor_range = float(sensor_range)
        self.angles = beam_angles(fov_deg)
        self.scan_time = float(scan_time)
        grid = map.grid
        self._occupancy = np.select([grid == 0, grid == 1], [0, 100], -1).astype(np.int8).ravel()
        self.topics = topic_types(self.agents, plans)

    def _serialise(self, topic: str, ns: int, msg: Any) -> Message:
        return Message(topic, ns, bytes(TYPESTORE.serialize_cdr(msg, self.topics[topic])))

    def _grid(self, head: Any, data: np.ndarray) -> Any:
        m = self.map
        rows, cols = m.shape
        ox, oy, yaw = m.origin
        info = _T["nav_msgs/msg/MapMetaData"](
            map_load_time=head.stamp,
            resolution=float(m.resolution),
            width=cols,
            height=rows,
            origin=_pose(ox, oy, yaw),
        )
        return _T["nav_msgs/msg/OccupancyGrid"](header=head, info=info, data=data)

    def occupancy(self, ns: int) -> Message:
        """``/map``: free 0, occupied 100, unknown -1, as map_server publishes."""
        return self._serialise("/map", ns, self._grid(_header(ns, FRAME), self._occupancy))

    def sample(
        self, ns: int, poses: np.ndarray, counts: np.ndarray, metrics: dict[str, Any]
    ) -> list[Message]:
        """Every per-sample topic at one instant: the robots (N, 5: x, y,
        theta, v, omega), the detection counts and the metrics then."""
        # Messages only read their headers, so the instant's are shared.
        head = _header(ns, FRAME)
        out = [
            self._serialise("/coverage/heatmap", ns, self._heatmap(head, counts)),
            self._serialise(
                "/coverage/counts",
                ns,
                self._grid(head, np.minimum(counts, COUNT_CAP).astype(np.int8).ravel()),
            ),
            self._serialise("/coverage/robot_states", ns, self._states(poses)),
            self._serialise("/coverage/metrics", ns, self._diagnostics(ns, metrics)),
            self._serialise("/tf", ns, self._tf(head, poses)),
        ]
        scans = self.map.scan(np.asarray(poses, np.float64), self.angles, self.sensor_range)
        for i, agent in enumerate(self.agents):
            out.append(self._serialise(f"/{agent}/odom", ns, self._odometry(head, agent, poses[i])))
            out.append(self._serialise(f"/{agent}/scan", ns, self._scan(ns, agent, scans[i])))
        return out

    def plan(self, ns: int, plan: Any) -> list[Message]:
        """``/robot_i/plan``: each robot's smoothed reference as a
        nav_msgs/Path whose poses carry their own times, every
        :data:`PLAN_STRIDE`-th 50 Hz sample (5 Hz: the path a viewer draws,
        at a tenth of the cost); ``plan.times`` are seconds from the episode
        start, ``ns`` is the stamp of its start."""
        base = ns - round(plan.start_time * 1e9)
        # Plain floats (tolist) and the headers made once for the team: a
        # Path carries dozens of poses per robot.
        stamps = plan.times[::PLAN_STRIDE].tolist()
        heads = [_header(base + round(t * 1e9), FRAME) for t in stamps]
        stamped = _T["geometry_msgs/msg/PoseStamped"]
        out = []
        for i, agent in enumerate(self.agents):
            poses = [
                stamped(header=head, pose=_pose(x, y, yaw))
                for head, (x, y, yaw) in zip(heads, plan.poses[i, ::PLAN_STRIDE].tolist())
            ]
            path = _T["nav_msgs/msg/Path"](header=_header(ns, FRAME), poses=poses)
            out.append(self._serialise(f"/{agent}/plan", ns, path))
        return out

    def _heatmap(self, head: Any, counts: np.ndarray) -> Any:
        rows, cols = counts.shape
        # Image rows run top down: the highest y first, so north is up.
        scaled = np.minimum(counts, HEAT_CAP).astype(np.uint16) * 255 // HEAT_CAP
        return _T["sensor_msgs/msg/Image"](
            header=head,
            height=rows,
            width=cols,
            encoding="mono8",
            is_bigendian=0,
            step=cols,
            data=np.ascontiguousarray(scaled[::-1], dtype=np.uint8).ravel(),
        )

    def _states(self, poses: np.ndarray) -> Any:
        n = len(poses)
        dim = _T["std_msgs/msg/MultiArrayDimension"]
        layout = _T["std_msgs/msg/MultiArrayLayout"](
            dim=[
                dim(label="robots", size=n, stride=5 * n),
                dim(label="x,y,theta,v,omega", size=5, stride=5),
            ],
            data_offset=0,
        )
        return _T["std_msgs/msg/Float32MultiArray"](
            layout=layout, data=np.asarray(poses, np.float32).ravel()
        )

    def _diagnostics(self, ns: int, metrics: dict[str, Any]) -> Any:
        kv = _T["diagnostic_msgs/msg/KeyValue"]
        status = _T["diagnostic_msgs/msg/DiagnosticStatus"](
            level=_T["diagnostic_msgs/msg/DiagnosticStatus"].OK,
            name="robocover: coverage",
            message=f"CPR {100 * metrics['cpr']:.1f} %",
            hardware_id="robocover",
            # repr gives back the very float (float(value) == metric).
            values=[kv(key=k, value=repr(metrics[k])) for k in METRIC_KEYS],
        )
        return _T["diagnostic_msgs/msg/DiagnosticArray"](header=_header(ns, ""), status=[status])

    def _tf(self, head: Any, poses: np.ndarray) -> Any:
        stamped = _T["geometry_msgs/msg/TransformStamped"]
        transforms = [
            stamped(
                header=head,
                child_frame_id=f"{agent}/base_link",
                transform=_T["geometry_msgs/msg/Transform"](
                    translation=_vector(p[0], p[1]), rotation=_quaternion(float(p[2]))
                ),
            )
            for agent, p in zip(self.agents, poses)
        ]
        return _T["tf2_msgs/msg/TFMessage"](transforms=transforms)

    def _odometry(self, head: Any, agent: str, p: np.ndarray) -> Any:
        twist = _T["geometry_msgs/msg/Twist"](linear=_vector(p[3]), angular=_vector(z=p[4]))
        return _T["nav_msgs/msg/Odometry"](
            header=head,
            child_frame_id=f"{agent}/base_link",
            pose=_T["geometry_msgs/msg/PoseWithCovariance"](
                pose=_pose(p[0], p[1], p[2]), covariance=_NO_COVARIANCE
            ),
            twist=_T["geometry_msgs/msg/TwistWithCovariance"](
                twist=twist, covariance=_NO_COVARIANCE
            ),
        )

    def _scan(self, ns: int, agent: str, r: np.ndarray) -> Any:
        a = self.angles
        return _T["sensor_msgs/msg/LaserScan"](
            header=_header(ns, f"{agent}/base_link"),
            angle_min=float(a[0]),
            angle_max=float(a[-1]),
            angle_increment=float(a[1] - a[0]),
            time_increment=0.0,
            scan_time=self.scan_time,
            range_min=0.0,
            range_max=self.sensor_range,
            ranges=r,
            intensities=np.zeros(0, np.float32),
        )
