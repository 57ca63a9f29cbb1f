"""ROS 2 bags in MCAP storage, written with the ``mcap`` library.

What ``ros2 bag info`` and Foxglove expect of one: the ``ros2`` profile,
``cdr`` messages, one schema per type in ``ros2msg`` encoding holding the
full concatenated message definition, a channel per topic carrying its
``offered_qos_profiles`` (in the YAML form rosbag2 reads back; ``/map``
offered transient-local, as map_server does, so a ``ros2 bag play`` latches
it), and the ``rosbag2`` metadata record naming the ROS distribution. The
summary (statistics, chunk and message indexes) is what ``ros2 bag info``
reads.

A bag is written to a temporary file beside its target and renamed into
place only when it is complete, so a run that fails or is interrupted leaves
no bag that looks whole.

A recorded run replays into the bag that a stream of the run would have
written (:func:`record_run`). ``robocover run --bag`` writes its bag that
way, from its saved run folder, in a process of its own
(:class:`BagInBackground`) while the run draws its video and summary.
"""

from __future__ import annotations

import os
import subprocess
import sys
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from types import TracebackType
from typing import Any

from .. import _core
from ..errors import RobocoverError
from ..files import publish_file, temporary_beside
from ..record import Run
from . import require
from .messages import DISTRO, Message, definition
from .timeline import Stream

_writer = require("mcap.writer")
_rosbag2_meta = require("rosbags.rosbag2.metadata")
_interfaces = require("rosbags.interfaces")

#: Topics whose publisher is latched (transient local, depth 1).
LATCHED = frozenset({"/map"})


def offered_qos(topic: str) -> str:
    """The offered QoS of a topic as rosbag2 stores it in the channel."""
    return _qos_yaml(topic in LATCHED)


@cache
def _qos_yaml(latched: bool) -> str:
    i = _interfaces
    never = i.QosTime(sec=0, nsec=0)
    qos = i.Qos(
        history=i.QosHistory.KEEP_LAST,
        depth=1 if latched else 10,
        reliability=i.QosReliability.RELIABLE,
        durability=i.QosDurability.TRANSIENT_LOCAL if latched else i.QosDurability.VOLATILE,
        deadline=never,
        lifespan=never,
        liveliness=i.QosLiveliness.AUTOMATIC,
        liveliness_lease_duration=never,
        avoid_ros_namespace_conventions=False,
    )
    return _rosbag2_meta.dump_qos_v8([qos])


class BagWriter:
    """Writes messages on ``topics`` ({topic: type}) into an MCAP bag at ``path``.

    Use as a context manager: leaving it normally renames the finished bag
    into place; leaving it by an exception removes the partial file.
    """

    def __init__(self, path: str | os.PathLike[str], topics: dict[str, str]) -> None:
        self.path = Path(path)
        fd, self._tmp = temporary_beside(self.path)
        self._file = os.fdopen(fd, "wb")
        try:
            self._start(topics)
        except BaseException:
            # Ctrl-C or a stop meanwhile too: the partial file goes.
            self.abort()
            raise

    def _start(self, topics: dict[str, str]) -> None:
        self._writer = _writer.Writer(self._file)
        self._writer.start(profile="ros2", library=f"robocover {_core.__version__}")
        schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        for topic, typename in topics.items():
            if typename not in schemas:
                schemas[typename] = self._writer.register_schema(
                    name=typename, encoding="ros2msg", data=definition(typename).encode()
                )
            self._channels[topic] = self._writer.register_channel(
                topic=topic,
                message_encoding="cdr",
                schema_id=schemas[typename],
                metadata={"offered_qos_profiles": offered_qos(topic)},
            )
        self._writer.add_metadata("rosbag2", {"ROS_DISTRO": DISTRO})
        self._sequence = dict.fromkeys(topics, 0)
        self.messages = 0

    def write(self, stamp_ns: int, messages: list[Message]) -> None:
        """Adds messages (an :data:`~robocover.ros.timeline.Emit` target)."""
        for m in messages:
            self._writer.add_message(
                channel_id=self._channels[m.topic],
                log_time=m.stamp_ns,
                data=m.data,
                publish_time=m.stamp_ns,
                sequence=self._sequence[m.topic],
            )
            self._sequence[m.topic] += 1
        self.messages += len(messages)

    def close(self) -> Path:
        """Finishes the bag and moves it into place."""
        try:
            self._writer.finish()
            self._file.close()
            publish_file(self._tmp, self.path)
        except BaseException:
            self.abort()
            raise
        return self.path

    def abort(self) -> None:
        """Drops the partial bag."""
        self._file.close()
        self._tmp.unlink(missing_ok=True)

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(
        self,
        kind: type[BaseException] | None,
        err: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if kind is None:
            self.close()
        else:
            self.abort()


@dataclass(frozen=True)
class Recorded:
    """What :func:`record_run` wrote."""

    steps: int
    messages: int
    topics: int
    plans: bool


def record_run(run_dir: Path, bag: Path, rate: float, start_ns: int) -> Recorded:
    """Replays the run recorded in ``run_dir`` into a bag at ``bag``, sampled
    at ``rate`` Hz from ``start_ns``; each step is checked against the
    recording, and MCTS plans are rebuilt from the recorded lines."""
    run = Run(run_dir)
    env = run.env()
    stream = Stream(env, print, rate, start_ns, plans=run.lines is not None)
    with BagWriter(bag, stream.topics) as writer:
        stream.emit = writer.write
        stream.begin()
        run.check(env, 0)
        for t, actions in run.joint_actions(env):
            stream.step(actions, run.lines[t - 1] if run.lines else None)
            run.check(env, t)
    return Recorded(len(run.actions), writer.messages, len(stream.topics), run.lines is not None)


def check_writable(path: Path) -> None:
    """Fails now, with one line, where a bag could not be written later."""
    fd, tmp = temporary_beside(path)
    os.close(fd)
    tmp.unlink()


class BagInBackground:
    """``robocover record`` of a saved run, in a process of its own, so that
    the bag is written on another core while this one goes on.

    The process has a session of its own: a Ctrl-C reaches this process
    alone, which stops the writer on leaving the context by an exception;
    a stopped writer unwinds and removes its partial bag, as every
    robocover command does on SIGTERM. Use as a context manager around
    what the caller does meanwhile, then :meth:`result`.
    """

    def __init__(self, run_dir: Path, bag: Path, rate: float, start_time: float) -> None:
        self.bag = Path(bag)
        self.process = subprocess.Popen(
            [sys.executable, "-m", "robocover.cli", "record", str(run_dir), str(bag)]
            + ["--rate", repr(float(rate)), "--start-time", repr(float(start_time))],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
            start_new_session=True,
        )

    def result(self) -> int:
        """Waits for the bag and returns its message count; raises the
        writer's one-line error as a :class:`RobocoverError`."""
        _, err = self.process.communicate()
        if self.process.returncode != 0:
            said = [line for line in err.splitlines() if line.strip()]
            raise RobocoverError(
                said[-1].removeprefix("robocover: error: ")
                if said
                else f"writing {self.bag} stopped (exit code {self.process.returncode})"
            )
        f, reader = open_reader(self.bag)
        with f:
            return reader.get_summary().statistics.message_count

    def __enter__(self) -> BagInBackground:
        return self

    def __exit__(
        self,
        kind: type[BaseException] | None,
        err: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if self.process.poll() is None:
            self.process.terminate()
            self.process.communicate()


def open_reader(path: str | os.PathLike[str]) -> tuple[Any, Any]:
    """An MCAP reader of a robocover bag (file and reader), its summary
    checked: raises one-line errors for a missing, truncated or foreign file."""
    reader_mod = require("mcap.reader")
    exceptions = require("mcap.exceptions")
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such bag file")
    f = open(path, "rb")
    try:
        reader = reader_mod.make_reader(f)
        header = reader.get_header()
        summary = reader.get_summary()
    except (exceptions.McapError, EOFError, ValueError, OSError) as err:
        f.close()
        raise RobocoverError(f"{path}: not a complete MCAP file ({err})") from None
    if summary is None:
        f.close()
        raise RobocoverError(f"{path}: not a complete MCAP file (no summary)")
    if header.profile != "ros2":
        f.close()
        raise RobocoverError(f"{path}: not a ROS 2 bag (MCAP profile {header.profile!r})")
    return f, reader
