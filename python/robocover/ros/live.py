"""Live runs for the outputs that stream (the Foxglove server, the rclpy
node): episodes played one after another, their messages handed out at
real time or a multiple of it."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import Any

from ..errors import ConfigError
from ..policies import plan_line
from .messages import Message, topic_types
from .timeline import Stream, period_ns, plans

MAX_SPEED = 1000.0


class Pacer:
    """Holds each message group back until its stamp is due: simulated time
    runs ``speed`` times faster than the wall clock from the first stamp on
    (0: no waiting, as fast as the run goes). A run that falls behind (a
    slow planning step) sends at once and does not catch up by bursting."""

    def __init__(self, speed: float, stop: threading.Event) -> None:
        if not isinstance(speed, (int, float)) or not 0 <= speed <= MAX_SPEED:
            raise ConfigError(f"speed must be in [0, {MAX_SPEED:g}] (0: unpaced), got {speed!r}")
        self.speed = float(speed)
        self.stop = stop
        self._anchor: tuple[float, int] | None = None

    def wait(self, stamp_ns: int) -> None:
        if self.speed == 0:
            return
        now = time.monotonic()
        if self._anchor is None:
            self._anchor = (now, stamp_ns)
        due = self._anchor[0] + (stamp_ns - self._anchor[1]) / 1e9 / self.speed
        if due > now:
            self.stop.wait(due - now)
        else:
            # Late: move the anchor, so the next stamps keep their spacing.
            self._anchor = (now, stamp_ns)


def live_topics(make_env: Callable[[], Any], policy: Any) -> dict[str, str]:
    """The topics (with types) that :func:`play` publishes on, known before
    it starts, so that outputs can offer them before any client arrives."""
    return topic_types(list(make_env().possible_agents), plans(policy))


def play(
    make_env: Callable[[], Any],
    policy: Any,
    seed: int,
    episodes: int,
    rate: float,
    speed: float,
    publish: Callable[[list[Message]], None],
    stop: threading.Event,
    start_ns: int | None = None,
) -> int:
    """Plays ``episodes`` episodes (0: until ``stop`` is set) of seeds
    ``seed``, ``seed + 1``, ..., calling ``publish`` with each message group
    when it is due (on the topics of :func:`live_topics`). Stamps start at
    ``start_ns`` (default: the wall clock now) and keep rising from one
    episode to the next. Returns the number of episodes finished."""
    if not isinstance(episodes, int) or episodes < 0:
        raise ConfigError(f"episodes must be an integer >= 0 (0: no end), got {episodes!r}")
    pacer = Pacer(speed, stop)
    period = period_ns(rate)
    clock = time.time_ns() if start_ns is None else int(start_ns)
    done = 0

    def emit(stamp_ns: int, messages: list[Message]) -> None:
        pacer.wait(stamp_ns)
        if not stop.is_set():
            publish(messages)

    while not stop.is_set() and (episodes == 0 or done < episodes):
        env = make_env()
        env.reset(seed=seed + done)
        stream = Stream(env, emit, rate, clock, plans=plans(policy))
        stream.begin()
        while env.agents and not stop.is_set():
            actions = policy.act(env)
            stream.step(actions, plan_line(policy))
        if stop.is_set():
            break
        done += 1
        clock = stream.end_ns + period
        # A pause between episodes, so a viewer sees the finished one.
        stop.wait(0 if pacer.speed == 0 else min(2.0, 2.0 / pacer.speed))
    return done
