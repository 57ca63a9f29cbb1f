"""ROS 2 bags: what robocover writes, read back by two independent readers
(the mcap reader with mcap-ros2-support's decoder, and rosbags), against
the engine's own arrays."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import robocover
from robocover.plan import make_plan, reference
from robocover.policies import plan_line

# Without the ros extra (pip install ".[ros]") these tests skip; CI installs it.
for extra in ("rosbags", "mcap", "mcap_ros2", "foxglove"):
    pytest.importorskip(extra, reason='needs the ros extra: pip install ".[ros]"')

from mcap.reader import make_reader  # noqa: E402
from mcap_ros2.decoder import DecoderFactory  # noqa: E402
from robocover.ros.bag import BagWriter  # noqa: E402
from robocover.ros.messages import METRIC_KEYS, PLAN_STRIDE, definition  # noqa: E402
from robocover.ros.timeline import Stream  # noqa: E402
from rosbags.rosbag2 import Reader  # noqa: E402
from rosbags.typesys import Stores, get_typestore  # noqa: E402

START_NS = 1_700_000_000_250_000_000  # a stamp with a fraction of a second
STEPS = 5
RATE = 2.0
SAMPLE_TOPICS = ("/coverage/heatmap", "/coverage/counts", "/coverage/robot_states")


def wrap(theta: np.ndarray) -> np.ndarray:
    return np.where(np.abs(theta) > np.pi, (theta + np.pi) % (2 * np.pi) - np.pi, theta)


def write_episode(path: Path, rate: float = RATE, policy=None, steps: int = STEPS) -> dict:
    """Writes an episode as a bag and returns what the engine said meanwhile:
    per step boundary the poses, counts and metrics, per step the sub-step
    states."""
    env = robocover.parallel_env(n_robots=3, max_cycles=steps)
    env.reset(seed=3)
    core = env.unwrapped._core
    policy = policy or robocover.MCTSPolicy(iterations=60, time_limit=None, seed=1)
    truth = {"poses": [core.poses()], "counts": [core.counts()], "metrics": [core.metrics()]}
    truth["substeps"], truth["plans"] = [], []
    stream = Stream(env, print, rate, START_NS, plans=True)
    with BagWriter(path, stream.topics) as bag:
        stream.emit = bag.write
        stream.begin()
        while env.agents:
            actions = policy.act(env)
            joint = [actions[a] for a in env.possible_agents]
            truth["substeps"].append(core.preview([joint])[0])
            line = plan_line(policy)
            truth["plans"].append(make_plan(env, line) if line else None)
            stream.step(actions, line)
            truth["poses"].append(core.poses())
            truth["counts"].append(core.counts())
            truth["metrics"].append(core.metrics())
    truth["topics"] = stream.topics
    truth["map"] = core.map
    truth["env"] = env
    return truth


@pytest.fixture(scope="module")
def bag(tmp_path_factory):
    path = tmp_path_factory.mktemp("bag") / "run.mcap"
    truth = write_episode(path)
    return path, truth


def decoded(path: Path) -> dict[str, list]:
    """topic -> [(log_time, publish_time, decoded message)] with the mcap reader."""
    out: dict[str, list] = {}
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _, channel, message, msg in reader.iter_decoded_messages(log_time_order=True):
            out.setdefault(channel.topic, []).append((message.log_time, message.publish_time, msg))
    return out


def stamp(msg) -> int:
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


def test_the_bag_is_a_ros2_mcap_with_full_definitions(bag):
    path, truth = bag
    with open(path, "rb") as f:
        reader = make_reader(f)
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
    assert metadata["rosbag2"] == {"ROS_DISTRO": "humble"}
    channels = {c.topic: c for c in summary.channels.values()}
    assert {t: summary.schemas[c.schema_id].name for t, c in channels.items()} == truth["topics"]
    for channel in channels.values():
        schema = summary.schemas[channel.schema_id]
        assert channel.message_encoding == "cdr"
        assert schema.encoding == "ros2msg"
        assert schema.data.decode() == definition(schema.name)
        assert "offered_qos_profiles" in channel.metadata
    # Full concatenated definitions: every nested type is spelled out.
    image = definition("sensor_msgs/msg/Image")
    assert "MSG: std_msgs/Header" in image and "MSG: builtin_interfaces/Time" in image
    assert "durability: 1" in channels["/map"].metadata["offered_qos_profiles"]
    assert "durability: 2" in channels["/tf"].metadata["offered_qos_profiles"]
    counts = summary.statistics.channel_message_counts
    samples = int(STEPS * RATE) + 1
    for topic, channel in channels.items():
        want = 1 if topic == "/map" else STEPS if topic.endswith("/plan") else samples
        assert counts[channel.id] == want, topic


def test_stamps_are_simulated_time_at_the_rate(bag):
    path, truth = bag
    topics = decoded(path)
    period = round(1e9 / RATE)
    expected = [START_NS + k * period for k in range(int(STEPS * RATE) + 1)]
    for topic, entries in topics.items():
        for log_time, publish_time, msg in entries:
            assert log_time == publish_time
            if hasattr(msg, "header"):
                assert stamp(msg) == log_time, topic
        times = [e[0] for e in entries]
        if topic == "/map":
            assert times == [START_NS]
        elif topic.endswith("/plan"):
            assert times == [START_NS + k * 1_000_000_000 for k in range(STEPS)]
        else:
            assert times == expected, topic
    for _, _, tf in topics["/tf"]:
        assert [t.header.stamp.nanosec for t in tf.transforms] == [
            tf.transforms[0].header.stamp.nanosec
        ] * 3


def test_decoded_values_equal_the_engine_arrays(bag):
    path, truth = bag
    topics = decoded(path)
    per_step = int(RATE)
    for k, (_, _, msg) in enumerate(topics["/coverage/robot_states"]):
        step, within = divmod(k, per_step)
        if within == 0:
            poses, counts, metrics = (
                truth["poses"][step],
                truth["counts"][step],
                truth["metrics"][step],
            )
        else:
            # Half way through a step of 10 sub-steps: the 5th sub-step's state.
            poses = truth["substeps"][step][:, 4].copy()
            poses[:, 2] = wrap(poses[:, 2])
            counts, metrics = truth["counts"][step], truth["metrics"][step]
        assert [(d.label, d.size, d.stride) for d in msg.layout.dim] == [
            ("robots", 3, 15),
            ("x,y,theta,v,omega", 5, 5),
        ]
        np.testing.assert_array_equal(
            np.asarray(msg.data, np.float32), poses.astype(np.float32).ravel()
        )
        heat = topics["/coverage/heatmap"][k][2]
        assert (heat.encoding, heat.height, heat.width, heat.step) == ("mono8", 40, 40, 40)
        image = np.frombuffer(bytes(heat.data), np.uint8).reshape(40, 40)
        np.testing.assert_array_equal(
            image[::-1], np.minimum(counts, 5).astype(np.uint16) * 255 // 5
        )
        grid = topics["/coverage/counts"][k][2]
        np.testing.assert_array_equal(
            np.asarray(grid.data, np.int8).reshape(40, 40), np.minimum(counts, 100)
        )
        status = topics["/coverage/metrics"][k][2].status[0]
        values = {kv.key: kv.value for kv in status.values}
        assert list(values) == list(METRIC_KEYS)
        for key in METRIC_KEYS:
            assert float(values[key]) == metrics[key], key
        for i in range(3):
            odom = topics[f"/robot_{i}/odom"][k][2]
            assert odom.header.frame_id == "map" and odom.child_frame_id == f"robot_{i}/base_link"
            p = odom.pose.pose
            assert (p.position.x, p.position.y) == (float(poses[i, 0]), float(poses[i, 1]))
            assert math.isclose(
                2 * math.atan2(p.orientation.z, p.orientation.w), poses[i, 2], abs_tol=1e-9
            )
            assert (odom.twist.twist.linear.x, odom.twist.twist.angular.z) == (
                poses[i, 3],
                poses[i, 4],
            )
            tf = topics["/tf"][k][2].transforms[i]
            assert tf.child_frame_id == f"robot_{i}/base_link"
            assert tf.transform.translation.x == poses[i, 0]


def test_the_map_is_mapped_as_map_server_does(bag):
    path, truth = bag
    ((_, _, grid),) = decoded(path)["/map"]
    m = truth["map"]
    assert grid.header.frame_id == "map"
    assert (grid.info.width, grid.info.height) == (m.shape[1], m.shape[0])
    assert grid.info.resolution == pytest.approx(m.resolution)
    assert (grid.info.origin.position.x, grid.info.origin.position.y) == m.origin[:2]
    data = np.asarray(grid.data, np.int8).reshape(m.shape)
    for value, ros in ((0, 0), (1, 100), (255, -1)):
        np.testing.assert_array_equal(data[m.grid == value], ros)


def test_scans_end_at_the_first_blocked_cell(bag):
    path, truth = bag
    topics = decoded(path)
    m = truth["map"]
    blocked = m.grid != 0
    res = m.resolution
    checked = 0
    for k, (_, _, states) in enumerate(topics["/coverage/robot_states"]):
        poses = np.asarray(states.data, np.float64).reshape(3, 5)
        for i in range(3):
            scan = topics[f"/robot_{i}/scan"][k][2]
            assert scan.header.frame_id == f"robot_{i}/base_link"
            assert scan.angle_min == pytest.approx(-math.radians(135))
            assert scan.angle_max == pytest.approx(math.radians(135))
            assert scan.range_max == 10.0 and len(scan.ranges) == 271
            r = np.asarray(scan.ranges, np.float64)
            a = scan.angle_min + scan.angle_increment * np.arange(271) + poses[i, 2]
            for dist, ang in zip(r, a):
                d = np.array([math.cos(ang), math.sin(ang)])
                if not math.isfinite(dist):
                    # Nothing within range: the beam's whole length is free.
                    ts = np.linspace(0, 10.0 - 1e-3, 200)
                    pts = poses[i, :2] + ts[:, None] * d
                    cells = np.floor(pts / res).astype(int)
                    assert not blocked[cells[:, 1], cells[:, 0]].any()
                    continue
                before = poses[i, :2] + (dist - 1e-3) * d
                after = poses[i, :2] + (dist + 1e-3) * d
                rb, cb = int(before[1] // res), int(before[0] // res)
                ra, ca = int(after[1] // res), int(after[0] // res)
                assert not blocked[rb, cb]
                outside = not (0 <= ra < m.shape[0] and 0 <= ca < m.shape[1])
                assert outside or blocked[ra, ca]
                checked += 1
    assert checked > 1000


def test_plans_are_the_smoothed_timestamped_plans(bag):
    path, truth = bag
    plans = decoded(path)["/robot_1/plan"]
    first = plans[0][2]
    assert first.header.frame_id == "map" and stamp(first) == START_NS
    stamps = [stamp(p) for p in first.poses]
    # 5 Hz from the decision on: every 10th sample of the 50 Hz smoothed plan.
    assert PLAN_STRIDE == 10
    assert stamps[0] == START_NS and np.all(np.diff(stamps) == 200_000_000)
    assert len(first.poses) >= 6
    start = truth["poses"][0][1]
    p0 = first.poses[0].pose.position
    assert (p0.x, p0.y) == pytest.approx((start[0], start[1]))
    # Every decision's path is the smoothed plan itself, at 5 Hz.
    made = [p for p in truth["plans"] if p is not None]
    assert len(made) == len(plans) > 1
    for (_, _, path), plan in zip(plans, made):
        want = plan.poses[1, ::PLAN_STRIDE]
        got = [(q.pose.position.x, q.pose.position.y, q.pose.orientation.z) for q in path.poses]
        assert np.array(got) == pytest.approx(
            np.column_stack([want[:, :2], np.sin(want[:, 2] / 2)]), abs=1e-9
        )


def test_the_stream_reference_is_the_plan_at_its_stride():
    env = robocover.parallel_env(scenario="office", n_robots=2)
    env.reset(seed=4)
    env.step({a: 1 for a in env.agents})
    line = [[0, 1], [2, 0], [1, 1], [0, 2]]
    plan = make_plan(env, line, start_time=7.25)
    for stride in (1, PLAN_STRIDE, 7):
        ref = reference(env, line, 7.25, stride)
        assert ref.start_time == plan.start_time
        np.testing.assert_array_equal(ref.times, plan.times[::stride])
        np.testing.assert_array_equal(ref.poses, plan.poses[:, ::stride])


def test_rosbags_reads_the_same_topics_counts_stamps_and_values(bag):
    path, truth = bag
    mcap = decoded(path)
    store = get_typestore(Stores.ROS2_HUMBLE)
    with Reader(path) as reader:
        assert {c.topic: c.msgtype for c in reader.connections} == truth["topics"]
        assert {c.topic: c.msgcount for c in reader.connections} == {
            t: len(v) for t, v in mcap.items()
        }
        seen: dict[str, list] = {}
        for connection, timestamp, raw in reader.messages():
            msg = store.deserialize_cdr(raw, connection.msgtype)
            seen.setdefault(connection.topic, []).append((timestamp, msg))
    for topic, entries in seen.items():
        assert [t for t, _ in entries] == [t for t, _, _ in mcap[topic]], topic
    for (_, a), (_, _, b) in zip(seen["/coverage/robot_states"], mcap["/coverage/robot_states"]):
        np.testing.assert_array_equal(a.data, np.asarray(b.data, np.float32))
    for (_, a), (_, _, b) in zip(seen["/robot_2/scan"], mcap["/robot_2/scan"]):
        np.testing.assert_array_equal(a.ranges, np.asarray(b.ranges, np.float32))


def test_every_sample_at_the_substep_rate_is_a_substep_state(tmp_path):
    # 10 Hz with 10 sub-steps: every sample is an engine state, none made up.
    truth = write_episode(
        tmp_path / "fast.mcap", rate=10.0, policy=robocover.GreedyPolicy(), steps=3
    )
    states = decoded(tmp_path / "fast.mcap")["/coverage/robot_states"]
    assert [t for t, _, _ in states] == [START_NS + k * 100_000_000 for k in range(31)]
    for k, (_, _, msg) in enumerate(states[1:], start=1):
        step, sub = divmod(k - 1, 10)
        want = truth["substeps"][step][:, sub].copy()
        want[:, 2] = wrap(want[:, 2])
        if sub == 9:
            want = truth["poses"][step + 1]
        np.testing.assert_array_equal(
            np.asarray(msg.data, np.float32), want.astype(np.float32).ravel()
        )


def test_any_rate_gives_exactly_spaced_samples_between_the_substeps(tmp_path):
    truth = write_episode(tmp_path / "odd.mcap", rate=3.0, policy=robocover.GreedyPolicy(), steps=2)
    states = decoded(tmp_path / "odd.mcap")["/coverage/robot_states"]
    period = round(1e9 / 3)
    assert [t for t, _, _ in states] == [START_NS + k * period for k in range(7)]
    # t = 1/3 s lies between sub-steps 3 and 4 (at 0.3 s and 0.4 s): linear between them.
    sub = truth["substeps"][0]
    x = np.asarray(states[1][2].data, np.float64).reshape(3, 5)[:, 0]
    lo, hi = np.minimum(sub[:, 2, 0], sub[:, 3, 0]), np.maximum(sub[:, 2, 0], sub[:, 3, 0])
    assert np.all((x >= lo - 1e-6) & (x <= hi + 1e-6))
    np.testing.assert_allclose(
        x, sub[:, 2, 0] + (1 / 3 * 10 - 3) * (sub[:, 3, 0] - sub[:, 2, 0]), atol=1e-5
    )


def test_a_failed_write_leaves_no_bag(tmp_path):
    target = tmp_path / "partial.mcap"
    with pytest.raises(RuntimeError, match="interrupted"):
        with BagWriter(target, {"/map": "nav_msgs/msg/OccupancyGrid"}):
            raise RuntimeError("interrupted")
    assert list(tmp_path.iterdir()) == []
