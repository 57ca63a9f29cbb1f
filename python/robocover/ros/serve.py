"""A live run over the Foxglove WebSocket protocol (``foxglove-sdk``).

Every topic of the message layer becomes a channel with ``cdr`` encoding
and its ``ros2msg`` schema, so Foxglove decodes and draws them as it would a
ROS 2 system's. The SDK's server runs in its own threads (Rust), buffers
per client and drops a client that goes away without harming the others.
``/map`` is sent once per episode; a client that subscribes to it later is
sent it again, as a latched ROS topic would be.
"""

from __future__ import annotations

import threading
from pathlib import Path
from typing import Any

from ..errors import RobocoverError
from . import require
from .messages import Message, definition

#: The layout file shipped beside this module (see the README).
LAYOUT = Path(__file__).with_name("foxglove_layout.json")
DEFAULT_PORT = 8765


class _Listener:
    """The SDK's ServerListener callbacks (called from the server's threads)
    that matter here: a new subscriber to /map is sent the map again."""

    def __init__(self, resend_map: threading.Event) -> None:
        self.resend_map = resend_map

    def on_subscribe(self, client: Any, channel: Any) -> None:
        if channel.topic == "/map":
            self.resend_map.set()

    def on_unsubscribe(self, client: Any, channel: Any) -> None:
        pass


class LiveServer:
    """A Foxglove WebSocket server on ``host``:``port`` (0: any free port)
    offering ``topics`` ({topic: type}). The channels exist before the
    server accepts anyone (a channel created while a client connects can be
    advertised to it before the server lets it subscribe)."""

    def __init__(
        self, topics: dict[str, str], host: str = "127.0.0.1", port: int = DEFAULT_PORT
    ) -> None:
        foxglove = require("foxglove")
        self._context = foxglove.Context()
        self._channels: dict[str, Any] = {}
        for topic, typename in topics.items():
            schema = foxglove.Schema(
                name=typename, encoding="ros2msg", data=definition(typename).encode()
            )
            self._channels[topic] = foxglove.Channel(
                topic, schema=schema, message_encoding="cdr", context=self._context
            )
        self._map: Message | None = None
        self._resend_map = threading.Event()
        try:
            self._server = foxglove.start_server(
                name="robocover",
                host=host,
                port=port,
                context=self._context,
                server_listener=_Listener(self._resend_map),
            )
        except RuntimeError as err:
            reason = str(err).removeprefix("FoxgloveError: ")
            raise RobocoverError(f"cannot serve on {host}:{port}: {reason}") from None
        self.host = host
        self.port = self._server.port

    @property
    def url(self) -> str:
        return f"ws://{self.host}:{self.port}"

    def publish(self, messages: list[Message]) -> None:
        if self._resend_map.is_set() and self._map is not None:
            self._resend_map.clear()
            self._log(self._map)
        for m in messages:
            if m.topic == "/map":
                self._map = m
            self._log(m)

    def _log(self, m: Message) -> None:
        self._channels[m.topic].log(m.data, log_time=m.stamp_ns)

    def stop(self) -> None:
        self._server.stop()
