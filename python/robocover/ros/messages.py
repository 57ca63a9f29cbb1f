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


@cache
def typestore() -> Any:
    """The standard message definitions of :data:`DISTRO`, loaded on first
    use: a command that only checks its arguments never pays for them."""
    return _typesys.get_typestore(_typesys.Stores.ROS2_HUMBLE)


@cache
def _msg(typename: str) -> Any:
    return typestore().types[typename]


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
    return typestore().generate_msgdef(typename, ros_version=2)[0]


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
    stamp = _msg("builtin_interfaces/msg/Time")(sec=0, nanosec=0)
    _restamp(stamp, ns)
    return stamp


def _restamp(stamp: Any, ns: int) -> None:
    """Sets a builtin_interfaces/Time to ``ns`` nanoseconds."""
    stamp.sec, stamp.nanosec = divmod(ns, 1_000_000_000)


def _header(ns: int, frame: str) -> Any:
    return _msg("std_msgs/msg/Header")(stamp=_time(ns), frame_id=frame)


def _pose(x: float = 0.0, y: float = 0.0, yaw: float = 0.0) -> Any:
    pose = _msg("geometry_msgs/msg/Pose")(
        position=_msg("geometry_msgs/msg/Point")(x=0.0, y=0.0, z=0.0),
        orientation=_msg("geometry_msgs/msg/Quaternion")(x=0.0, y=0.0, z=0.0, w=1.0),
    )
    _place(pose, float(x), float(y), float(yaw))
    return pose


def _place(pose: Any, x: float, y: float, yaw: float) -> None:
    """Refills a planar pose from plain floats."""
    pose.position.x, pose.position.y = x, y
    pose.orientation.z, pose.orientation.w = math.sin(yaw / 2), math.cos(yaw / 2)


def _zero_vector() -> Any:
    return _msg("geometry_msgs/msg/Vector3")(x=0.0, y=0.0, z=0.0)


class Encoder:
    """Makes the messages of one world: its map, robots and sensor.

    ``agents`` name the robots (their topics and frames); ``scan_time`` is
    the period of the scans (s). ``plans`` adds a ``/robot_i/plan`` topic per
    robot to :attr:`topics`. It refills the same message objects at every
    call, so one thread at a time uses it.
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
        self._origin = _pose(*map.origin)
        self._make_sample()
        # A plan's poses, refilled in the same way: one header per instant,
        # shared by the team, and per robot a PoseStamped per instant.
        self._plan_heads: list[Any] = []
        self._plan_poses: list[list[Any]] = [[] for _ in self.agents]

    def _serialise(self, topic: str, ns: int, msg: Any) -> Message:
        return Message(topic, ns, bytes(typestore().serialize_cdr(msg, self.topics[topic])))

    def _grid(self, head: Any, data: np.ndarray | None) -> Any:
        m = self.map
        rows, cols = m.shape
        info = _msg("nav_msgs/msg/MapMetaData")(
            map_load_time=head.stamp,
            resolution=float(m.resolution),
            width=cols,
            height=rows,
            origin=self._origin,
        )
        return _msg("nav_msgs/msg/OccupancyGrid")(header=head, info=info, data=data)

    def occupancy(self, ns: int) -> Message:
        """``/map``: free 0, occupied 100, unknown -1, as map_server publishes."""
        return self._serialise("/map", ns, self._grid(_header(ns, FRAME), self._occupancy))

    def _make_sample(self) -> None:
        """Makes the messages of a sample once, for :meth:`sample` to refill:
        serialising reads a message at once and nothing keeps it, and
        refilling its changing fields costs a tenth of making it anew. Every
        header of a sample shares one stamp, :attr:`_stamp`."""
        self._stamp = _time(0)
        head = _msg("std_msgs/msg/Header")(stamp=self._stamp, frame_id=FRAME)
        rows, cols = self.map.shape
        self._heatmap = _msg("sensor_msgs/msg/Image")(
            header=head,
            height=rows,
            width=cols,
            encoding="mono8",
            is_bigendian=0,
            step=cols,
            data=None,
        )
        self._counts = self._grid(head, None)
        n = len(self.agents)
        dim = _msg("std_msgs/msg/MultiArrayDimension")
        layout = _msg("std_msgs/msg/MultiArrayLayout")(
            dim=[
                dim(label="robots", size=n, stride=5 * n),
                dim(label="x,y,theta,v,omega", size=5, stride=5),
            ],
            data_offset=0,
        )
        self._states = _msg("std_msgs/msg/Float32MultiArray")(layout=layout, data=None)
        status = _msg("diagnostic_msgs/msg/DiagnosticStatus")
        kv = _msg("diagnostic_msgs/msg/KeyValue")
        self._status = status(
            level=status.OK,
            name="robocover: coverage",
            message="",
            hardware_id="robocover",
            values=[kv(key=k, value="") for k in METRIC_KEYS],
        )
        self._diagnostics = _msg("diagnostic_msgs/msg/DiagnosticArray")(
            header=_msg("std_msgs/msg/Header")(stamp=self._stamp, frame_id=""),
            status=[self._status],
        )
        frames = [f"{agent}/base_link" for agent in self.agents]
        # A robot's odometry and its /tf transform share the orientation.
        self._odometry = [
            _msg("nav_msgs/msg/Odometry")(
                header=head,
                child_frame_id=frame,
                pose=_msg("geometry_msgs/msg/PoseWithCovariance")(
                    pose=_pose(), covariance=_NO_COVARIANCE
                ),
                twist=_msg("geometry_msgs/msg/TwistWithCovariance")(
                    twist=_msg("geometry_msgs/msg/Twist")(
                        linear=_zero_vector(), angular=_zero_vector()
                    ),
                    covariance=_NO_COVARIANCE,
                ),
            )
            for frame in frames
        ]
        self._tf = _msg("tf2_msgs/msg/TFMessage")(
            transforms=[
                _msg("geometry_msgs/msg/TransformStamped")(
                    header=head,
                    child_frame_id=frame,
                    transform=_msg("geometry_msgs/msg/Transform")(
                        translation=_zero_vector(), rotation=odom.pose.pose.orientation
                    ),
                )
                for frame, odom in zip(frames, self._odometry)
            ]
        )
        a = self.angles
        self._scans = [
            _msg("sensor_msgs/msg/LaserScan")(
                header=_msg("std_msgs/msg/Header")(stamp=self._stamp, frame_id=frame),
                angle_min=float(a[0]),
                angle_max=float(a[-1]),
                angle_increment=float(a[1] - a[0]),
                time_increment=0.0,
                scan_time=self.scan_time,
                range_min=0.0,
                range_max=self.sensor_range,
                ranges=None,
                intensities=np.zeros(0, np.float32),
            )
            for frame in frames
        ]

    def sample(
        self, ns: int, poses: np.ndarray, counts: np.ndarray, metrics: dict[str, Any]
    ) -> list[Message]:
        """Every per-sample topic at one instant: the robots (N, 5: x, y,
        theta, v, omega), the detection counts and the metrics then."""
        _restamp(self._stamp, ns)
        # Image rows run top down: the highest y first, so north is up.
        scaled = np.minimum(counts, HEAT_CAP).astype(np.uint16) * 255 // HEAT_CAP
        self._heatmap.data = np.ascontiguousarray(scaled[::-1], dtype=np.uint8).ravel()
        self._counts.data = np.minimum(counts, COUNT_CAP).astype(np.int8).ravel()
        poses = np.asarray(poses, np.float64)
        self._states.data = poses.astype(np.float32).ravel()
        self._status.message = f"CPR {100 * metrics['cpr']:.1f} %"
        for kv in self._status.values:
            # repr gives back the very float (float(value) == metric).
            kv.value = repr(metrics[kv.key])
        for odom, stamped, (x, y, theta, v, omega) in zip(
            self._odometry, self._tf.transforms, poses.tolist()
        ):
            _place(odom.pose.pose, x, y, theta)
            translation = stamped.transform.translation
            translation.x, translation.y = x, y
            odom.twist.twist.linear.x, odom.twist.twist.angular.z = v, omega
        ranges = self.map.scan(poses, self.angles, self.sensor_range)
        out = [
            self._serialise("/coverage/heatmap", ns, self._heatmap),
            self._serialise("/coverage/counts", ns, self._counts),
            self._serialise("/coverage/robot_states", ns, self._states),
            self._serialise("/coverage/metrics", ns, self._diagnostics),
            self._serialise("/tf", ns, self._tf),
        ]
        for agent, odom, scan, r in zip(self.agents, self._odometry, self._scans, ranges):
            scan.ranges = r
            out.append(self._serialise(f"/{agent}/odom", ns, odom))
            out.append(self._serialise(f"/{agent}/scan", ns, scan))
        return out

    def plan(self, ns: int, reference: Any) -> list[Message]:
        """``/robot_i/plan``: each robot's smoothed reference as a
        nav_msgs/Path whose poses carry their own times; ``reference`` is a
        :class:`~robocover.plan.Reference` whose times are seconds from the
        episode start, ``ns`` the stamp of its start. A stream publishes
        every :data:`PLAN_STRIDE`-th 50 Hz sample (5 Hz: the path a viewer
        draws, at a tenth of the cost)."""
        base = ns - round(reference.start_time * 1e9)
        times = reference.times.tolist()
        while len(self._plan_heads) < len(times):
            head = _header(0, FRAME)
            self._plan_heads.append(head)
            for pool in self._plan_poses:
                pool.append(_msg("geometry_msgs/msg/PoseStamped")(header=head, pose=_pose()))
        for head, t in zip(self._plan_heads, times):
            _restamp(head.stamp, base + round(t * 1e9))
        out = []
        # Plain floats (tolist): a Path carries dozens of poses per robot.
        for agent, pool, robot in zip(self.agents, self._plan_poses, reference.poses.tolist()):
            for stamped, (x, y, yaw) in zip(pool, robot):
                _place(stamped.pose, x, y, yaw)
            path = _msg("nav_msgs/msg/Path")(header=_header(ns, FRAME), poses=pool[: len(times)])
            out.append(self._serialise(f"/{agent}/plan", ns, path))
        return out
