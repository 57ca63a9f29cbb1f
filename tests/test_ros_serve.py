"""The live Foxglove server, through a loopback client that speaks the
Foxglove WebSocket protocol with the ``websockets`` package: advertise,
subscribe, binary message data, CDR decoded from the advertised schemas."""

from __future__ import annotations

import asyncio
import json
import struct
import threading
import time

import numpy as np
import pytest
import robocover

for extra in ("rosbags", "mcap", "mcap_ros2", "foxglove", "websockets"):
    pytest.importorskip(extra, reason='needs the ros extra: pip install ".[ros]"')

import websockets  # noqa: E402
from mcap.records import Schema  # noqa: E402
from mcap_ros2.decoder import DecoderFactory  # noqa: E402
from robocover.errors import RobocoverError  # noqa: E402
from robocover.ros.live import live_topics, play  # noqa: E402
from robocover.ros.serve import LiveServer  # noqa: E402

# foxglove-sdk's name for the protocol (the successor of foxglove.websocket.v1).
SUBPROTOCOL = "foxglove.sdk.v1"
MESSAGE_DATA = 0x01
N = 3


@pytest.fixture
def live():
    """A server streaming greedy episodes (MCTS for the plans: few
    iterations) at 20x real time until the test ends."""
    policy = robocover.MCTSPolicy(iterations=30, time_limit=None, seed=0)
    make_env = lambda: robocover.parallel_env(n_robots=N, max_cycles=10)  # noqa: E731
    server = LiveServer(live_topics(make_env, policy), port=0)
    stop = threading.Event()
    thread = threading.Thread(
        target=play,
        args=(make_env, policy, 0, 0, 2.0, 20.0, server.publish, stop),
        daemon=True,
    )
    thread.start()
    yield server, thread
    stop.set()
    thread.join(10)
    server.stop()
    assert not thread.is_alive()


async def subscribe_all(ws, wanted: int) -> dict[int, dict]:
    """Subscribes to every channel as it is advertised; returns
    {subscription id: channel} once ``wanted`` channels are subscribed."""
    subs: dict[int, dict] = {}
    while len(subs) < wanted:
        frame = await asyncio.wait_for(ws.recv(), 10)
        if isinstance(frame, str) and json.loads(frame)["op"] == "advertise":
            new = json.loads(frame)["channels"]
            batch = []
            for channel in new:
                sub = len(subs)
                subs[sub] = channel
                batch.append({"id": sub, "channelId": channel["id"]})
            await ws.send(json.dumps({"op": "subscribe", "subscriptions": batch}))
    return subs


async def receive(ws, subs: dict[int, dict], topics: set[str]) -> dict[str, tuple[int, object]]:
    """The first message of each topic: (receive timestamp, decoded)."""
    factory = DecoderFactory()
    decoders = {}
    got: dict[str, tuple[int, object]] = {}
    deadline = time.monotonic() + 30
    while set(got) != topics:
        assert time.monotonic() < deadline, f"nothing received on {sorted(topics - set(got))}"
        frame = await asyncio.wait_for(ws.recv(), 20)
        if isinstance(frame, str):
            continue
        assert frame[0] == MESSAGE_DATA
        sub, timestamp = struct.unpack_from("<IQ", frame, 1)
        channel = subs[sub]
        if channel["topic"] in got or channel["topic"] not in topics:
            continue
        assert channel["encoding"] == "cdr" and channel["schemaEncoding"] == "ros2msg"
        if sub not in decoders:
            schema = Schema(
                id=sub,
                name=channel["schemaName"],
                encoding="ros2msg",
                data=channel["schema"].encode(),
            )
            decoders[sub] = factory.decoder_for("cdr", schema)
        got[channel["topic"]] = (timestamp, decoders[sub](frame[13:]))
    return got


def test_a_client_subscribes_receives_decodes_and_leaves(live):
    server, _ = live
    topics = {
        "/map",
        "/coverage/heatmap",
        "/coverage/counts",
        "/coverage/robot_states",
        "/coverage/metrics",
        "/tf",
    }
    for i in range(N):
        topics |= {f"/robot_{i}/odom", f"/robot_{i}/scan", f"/robot_{i}/plan"}

    async def client():
        async with websockets.connect(
            server.url, subprotocols=[SUBPROTOCOL], close_timeout=1
        ) as ws:
            info = json.loads(await asyncio.wait_for(ws.recv(), 10))
            assert info["op"] == "serverInfo" and info["name"] == "robocover"
            subs = await subscribe_all(ws, len(topics))
            assert {c["topic"] for c in subs.values()} == topics
            got = await receive(ws, subs, topics)
            await ws.send(json.dumps({"op": "unsubscribe", "subscriptionIds": list(subs)}))
        return ws, got

    ws, got = asyncio.run(client())
    # The client closed with a normal close frame and the connection is
    # gone (the SDK's server drops the socket without echoing the frame).
    assert ws.protocol.close_sent.code == 1000
    assert ws.state is websockets.protocol.State.CLOSED
    states = got["/coverage/robot_states"][1]
    assert [d.size for d in states.layout.dim] == [N, 5] and len(states.data) == 5 * N
    assert np.all(np.isfinite(states.data))
    heat = got["/coverage/heatmap"][1]
    assert (heat.encoding, heat.width, heat.height) == ("mono8", 40, 40)
    grid = got["/map"][1]
    assert (grid.info.width, grid.info.height, grid.header.frame_id) == (40, 40, "map")
    assert set(np.unique(grid.data)) <= {0, 100, -1}
    assert len(got["/robot_0/scan"][1].ranges) == 271
    assert got["/robot_2/plan"][1].poses
    cpr = {kv.key: kv.value for kv in got["/coverage/metrics"][1].status[0].values}["cpr"]
    assert 0 < float(cpr) <= 1
    # Message data carries the log time, which is the message's stamp.
    ts, odom = got["/robot_1/odom"]
    assert ts == odom.header.stamp.sec * 1_000_000_000 + odom.header.stamp.nanosec


def test_the_server_survives_a_client_that_vanishes_mid_stream(live):
    server, thread = live

    async def vanish():
        ws = await websockets.connect(server.url, subprotocols=[SUBPROTOCOL], close_timeout=1)
        subs = await subscribe_all(ws, 12)
        await receive(ws, subs, {"/tf"})
        ws.transport.abort()  # no close handshake: the connection just drops

    async def still_served():
        async with websockets.connect(
            server.url, subprotocols=[SUBPROTOCOL], close_timeout=1
        ) as ws:
            subs = await subscribe_all(ws, 12)
            got = await receive(ws, subs, {"/coverage/robot_states", "/tf"})
            # Unsubscribed first: a server busy sending to a subscriber
            # answers a close frame only after websockets' close timeout.
            await ws.send(json.dumps({"op": "unsubscribe", "subscriptionIds": list(subs)}))
            return got

    asyncio.run(vanish())
    got = asyncio.run(still_served())
    assert set(got) == {"/coverage/robot_states", "/tf"}
    assert thread.is_alive()


def test_a_port_in_use_is_one_clear_error():
    topics = {"/map": "nav_msgs/msg/OccupancyGrid"}
    first = LiveServer(topics, port=0)
    try:
        with pytest.raises(
            RobocoverError, match=f"cannot serve on 127.0.0.1:{first.port}: .*in use"
        ):
            LiveServer(topics, port=first.port)
    finally:
        first.stop()
