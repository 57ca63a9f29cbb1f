"""An episode as a stream of timestamped messages at a fixed rate.

The engine moves in steps of ``dt`` (1 s) made of sub-steps; ROS consumers
want samples at a rate of their own (2 Hz by default). :class:`Stream`
follows an env step by step: before each step it previews the joint action
on a copy of the world (the same step, so the very sub-step states the step
will go through), then steps, and emits every sample whose time falls in the
step: robot states interpolated between the sub-steps around it (exact at
sub-step times, so at 2 Hz with 10 sub-steps every sample is a real
sub-step state, and every sample at a step boundary is the engine's state
then, bit for bit in float32). Detection counts and metrics change when a
step ends, so a sample inside a step carries those of the step's start.

Stamps are simulated time: ``start_ns`` plus the time since the episode
began. The same stream feeds a bag, the live server and the rclpy node.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

from ..errors import ConfigError
from ..plan import reference
from .messages import PLAN_STRIDE, Encoder, Message, topic_types

#: What a stream hands its output: the stamp of a group of messages (ns)
#: and the messages, all stamped then.
Emit = Callable[[int, list[Message]], None]

MAX_RATE_HZ = 1000.0


def period_ns(rate: float) -> int:
    """Nanoseconds between samples at ``rate`` Hz (checked: (0, 1000])."""
    if not isinstance(rate, (int, float)) or not 0 < rate <= MAX_RATE_HZ:
        raise ConfigError(f"rate must be in (0, {MAX_RATE_HZ:g}] Hz, got {rate!r}")
    return round(1e9 / rate)


def check_start(start: float) -> int:
    """A start time in seconds as ns (checked: finite, >= 0, in ROS time's range)."""
    if not isinstance(start, (int, float)) or not math.isfinite(start) or not 0 <= start < 2**31:
        raise ConfigError(f"start time must be seconds in [0, 2^31), got {start!r}")
    return round(start * 1e9)


def plans(policy: Any) -> bool:
    """Whether ``policy`` makes plans (MCTS), so that a stream of its
    episodes has ``/robot_i/plan`` topics."""
    from ..policies import MCTSPolicy

    return isinstance(policy, MCTSPolicy)


class Stream:
    """Samples one episode of ``env`` at ``rate`` Hz into ``emit``.

    Call :meth:`begin` right after ``env.reset`` and :meth:`step` in place
    of ``env.step``. With ``plans`` each step's plan line (if given) becomes
    ``/robot_i/plan`` messages at the step's start.
    """

    def __init__(
        self,
        env: Any,
        emit: Emit,
        rate: float = 2.0,
        start_ns: int = 0,
        plans: bool = False,
    ) -> None:
        self.env = env
        self.base = env.unwrapped
        self.core = self.base._core
        self.emit = emit
        self.period = period_ns(rate)
        self.start_ns = int(start_ns)
        self.dt_ns = round(self.core.dt * 1e9)
        self.plans = plans
        self.topics = topic_types(list(self.base.possible_agents), plans)
        self.encoder: Encoder | None = None
        self._next = 0
        self._before: tuple[np.ndarray, np.ndarray, dict[str, Any]] | None = None

    @property
    def end_ns(self) -> int:
        """The stamp of the episode's last instant so far."""
        return self.start_ns + self.core.steps * self.dt_ns

    def _state(self) -> tuple[np.ndarray, np.ndarray, dict[str, Any]]:
        return self.core.poses(), self.core.counts(), self.core.metrics()

    def begin(self) -> None:
        """Emits the map and the first sample, at the episode's start."""
        # Built now: a procedural scenario draws its map at reset.
        self.encoder = Encoder(
            self.core.map,
            list(self.base.possible_agents),
            self.core.sensor_range,
            self.core.fov_deg,
            self.period / 1e9,
            self.plans,
        )
        self._before = self._state()
        self._next = 0
        self.emit(self.start_ns, [self.encoder.occupancy(self.start_ns)])
        self._sample_at(0, *self._before)

    def _sample_at(self, t: int, poses: np.ndarray, counts: np.ndarray, metrics: dict) -> None:
        assert self.encoder is not None
        ns = self.start_ns + t
        self.emit(ns, self.encoder.sample(ns, poses, counts, metrics))
        self._next += 1

    def step(self, actions: dict[str, int], line: list[list[int]] | None = None) -> None:
        """Steps the env with ``actions`` and emits what happened meanwhile."""
        if self._before is None or self.encoder is None:
            raise RuntimeError("Stream.step before Stream.begin")
        t0 = self.core.steps * self.dt_ns
        if self.plans and line:
            ref = reference(self.env, line, t0 / 1e9, PLAN_STRIDE)
            self.emit(self.start_ns + t0, self.encoder.plan(self.start_ns + t0, ref))
        joint = [int(actions[a]) for a in self.base.possible_agents]
        states, _ = self.core.preview([joint])
        self.env.step(actions)
        before, after = self._before, self._state()
        t1 = self.core.steps * self.dt_ns
        s = states.shape[1]
        # Knots at the step's start, after each sub-step, and the step's end
        # as the engine reports it; headings unwrapped to interpolate.
        knots = np.concatenate([before[0][:, None], states[:, :-1], after[0][:, None]], axis=1)
        knots[:, :, 2] = np.unwrap(knots[:, :, 2], axis=1)
        while self._next * self.period <= t1:
            t = self._next * self.period
            if t == t1:
                self._sample_at(t, *after)
                continue
            u = (t - t0) * s / (t1 - t0)
            k = int(u)
            poses = knots[:, k] + (u - k) * (knots[:, k + 1] - knots[:, k])
            theta = poses[:, 2]
            poses[:, 2] = np.where(
                np.abs(theta) > np.pi, (theta + np.pi) % (2 * np.pi) - np.pi, theta
            )
            self._sample_at(t, poses, before[1], before[2])
        self._before = after
