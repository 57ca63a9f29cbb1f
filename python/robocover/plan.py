"""Plans robots can execute: timestamped trajectories, smoothed for a
controller, and a tracking simulation that shows what smoothing buys.

A planner decides one step at a time, but it also knows the line of joint
actions it expects to follow. :func:`make_plan` replays that line in the
engine and returns, for every robot, the planned poses from one common start
time (every robot's segment k starts at ``start_time + k * step``, so a
controller whose clock jitters by a few hundred milliseconds still executes
the same step), and the same poses resampled at 50 Hz through cubic splines
with the speeds that follow from them.

Sending the raw plan to a motor controller means a step change of command
at every second: a robot at 0.5 m/s told to turn in place. :meth:`Plan.tracking`
simulates a differential-drive robot (first-order motor response) driven by a
PID tracker along the plan, once with the raw per-step commands and once with
the smoothed reference, and reports tracking error and peak accelerations.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

RATE_HZ = 50.0


@dataclass(frozen=True)
class Tracking:
    """How a simulated robot followed one robot's plan."""

    rms_error: float  # m, position error over the run
    max_error: float  # m
    peak_accel: float  # m/s^2, largest |dv/dt| of the robot
    peak_alpha: float  # rad/s^2, largest |domega/dt| of the robot


@dataclass(frozen=True)
class Gains:
    """PID tracker and motor model of :meth:`Plan.tracking`."""

    kx: float = 1.5  # along-track proportional, 1/s
    ki: float = 0.2  # along-track integral, 1/s^2
    kd: float = 0.05  # along-track derivative
    ky: float = 4.0  # cross-track, rad/m^2 (scaled by speed)
    ktheta: float = 3.0  # heading, 1/s
    tau: float = 0.1  # s, motor time constant
    v_max: float = 0.7
    omega_max: float = 0.8


@dataclass(frozen=True)
class Plan:
    """A timestamped plan for every robot.

    Arrays are robot-major (robot 0 first). ``knots`` are the planned states
    after each sub-step with the start pose first, at ``knot_times``;
    ``poses`` and ``velocities`` the smoothed reference at 50 Hz, at
    ``times``. Headings are unwrapped along the plan.
    """

    agents: list[str]
    start_time: float
    step: float
    actions: list[dict[str, int]]
    knot_times: np.ndarray  # (K + 1,)
    knots: np.ndarray  # (N, K + 1, 3): x, y, theta
    commands: np.ndarray  # (N, steps, 2): v, omega each step runs at
    start_velocity: np.ndarray  # (N, 2): v, omega at start_time
    times: np.ndarray  # (M,) at 50 Hz
    poses: np.ndarray  # (N, M, 3): x, y, theta
    velocities: np.ndarray  # (N, M, 2): v, omega
    stats: dict[str, Any] = field(default_factory=dict)

    @property
    def duration(self) -> float:
        return self.step * len(self.actions)

    def segment_starts(self) -> np.ndarray:
        """Start time of every planned step, shared by all robots."""
        return self.start_time + self.step * np.arange(len(self.actions))

    def tracking(self, smoothed: bool = True, gains: Gains = Gains()) -> list[Tracking]:
        """Simulates each robot following the plan (smoothed reference, or
        the raw per-step commands) and reports how it went."""
        out = []
        for i in range(len(self.agents)):
            if smoothed:
                ref_pose, ref_vel = self.poses[i], self.velocities[i]
            else:
                ref_pose = _linear(self.knot_times, self.knots[i], self.times)
                steps = np.minimum(
                    ((self.times - self.start_time) / self.step).astype(int), len(self.actions) - 1
                )
                ref_vel = self.commands[i][steps]
            out.append(
                _track(
                    self.times, ref_pose, ref_vel, self.knots[i, 0], self.start_velocity[i], gains
                )
            )
        return out


def make_plan(
    env: Any,
    line: Sequence[Sequence[int]],
    start_time: float | None = None,
    stats: dict | None = None,
) -> Plan:
    """The plan of following joint actions ``line`` from the env's state."""
    fit = _Fit(env, line, start_time)
    poses = fit.spline(fit.times).transpose(1, 0, 2)
    d = fit.spline(fit.times, 1).transpose(1, 0, 2)
    heading = poses[:, :, 2]
    velocities = np.stack(
        [d[:, :, 0] * np.cos(heading) + d[:, :, 1] * np.sin(heading), d[:, :, 2]], axis=2
    )
    agents = list(env.unwrapped.possible_agents)
    actions = [dict(zip(agents, map(int, joint))) for joint in line[: fit.commands.shape[1]]]
    return Plan(
        agents,
        fit.start,
        env.unwrapped.dt,
        actions,
        fit.knot_times,
        fit.knots,
        fit.commands,
        fit.now[:, 3:5].copy(),
        fit.times,
        poses,
        velocities,
        dict(stats or {}),
    )


@dataclass(frozen=True)
class Reference:
    """Poses of a plan's smoothed reference (N, M, 3) and their times (M,):
    :func:`reference`."""

    start_time: float
    times: np.ndarray
    poses: np.ndarray


def reference(
    env: Any,
    line: Sequence[Sequence[int]],
    start_time: float | None = None,
    stride: int = 1,
) -> Reference:
    """The smoothed reference of following ``line``, every ``stride``-th
    50 Hz sample: :func:`make_plan`'s ``times[::stride]`` and ``poses[:,
    ::stride]`` bit for bit (a spline is evaluated point by point), without
    the rest of the plan, for what draws it."""
    fit = _Fit(env, line, start_time)
    times = fit.times[::stride]
    return Reference(fit.start, times, fit.spline(times).transpose(1, 0, 2))


class _Fit:
    """The spline through the states of following ``line`` from the env's
    state, and the times of its 50 Hz samples."""

    def __init__(self, env: Any, line: Sequence[Sequence[int]], start_time: float | None) -> None:
        base = env.unwrapped
        core = base._core
        dt = base.dt
        if not line or not base.agents:
            raise ValueError("a plan needs at least one joint action from a running episode")
        states, self.commands = core.preview([list(map(int, joint)) for joint in line])
        n, k, _ = states.shape
        steps = self.commands.shape[1]
        self.start = core.steps * dt if start_time is None else float(start_time)
        self.now = now = core.poses()
        self.knots = np.concatenate([now[:, None, :3], states[:, :, :3]], axis=1)
        self.knot_times = self.start + np.arange(k + 1) * (dt * steps / k)
        self.times = self.start + np.arange(int(round(steps * dt * RATE_HZ)) + 1) / RATE_HZ
        # One spline for every robot (knots along axis 0, robots and x, y,
        # theta behind it). It leaves at each robot's present velocity and
        # ends at rest curvature, so the reference joins what the robot is
        # doing now.
        v0, w0, th0 = now[:, 3], now[:, 4], now[:, 2]
        leave = np.stack([v0 * np.cos(th0), v0 * np.sin(th0), w0], axis=1)
        # Imported here: scipy.interpolate takes half a second to import,
        # which every `import robocover` would pay for the plans' sake.
        from scipy.interpolate import make_interp_spline

        self.spline = make_interp_spline(
            self.knot_times,
            self.knots.transpose(1, 0, 2),
            k=3,
            axis=0,
            bc_type=([(1, leave)], [(2, np.zeros((n, 3)))]),
        )


def _linear(t: np.ndarray, values: np.ndarray, at: np.ndarray) -> np.ndarray:
    return np.stack([np.interp(at, t, values[:, j]) for j in range(values.shape[1])], axis=1)


def _track(
    times: np.ndarray,
    ref_pose: np.ndarray,
    ref_vel: np.ndarray,
    start: np.ndarray,
    velocity: np.ndarray,
    g: Gains,
) -> Tracking:
    dt = 1.0 / RATE_HZ
    x, y, th = (float(v) for v in start)
    v, w = (float(u) for u in velocity)
    integral = previous = 0.0
    errors, accels, alphas = [], [0.0], [0.0]
    for k in range(len(times)):
        xr, yr, thr = ref_pose[k]
        vr, wr = ref_vel[k]
        dx, dy = xr - x, yr - y
        ex = np.cos(th) * dx + np.sin(th) * dy
        ey = -np.sin(th) * dx + np.cos(th) * dy
        eth = np.arctan2(np.sin(thr - th), np.cos(thr - th))
        integral += ex * dt
        deriv = (ex - previous) / dt if k else 0.0
        previous = ex
        v_cmd = vr * np.cos(eth) + g.kx * ex + g.ki * integral + g.kd * deriv
        w_cmd = wr + vr * g.ky * ey + g.ktheta * np.sin(eth)
        v_cmd = float(np.clip(v_cmd, -g.v_max, g.v_max))
        w_cmd = float(np.clip(w_cmd, -g.omega_max, g.omega_max))
        v_new = v + (v_cmd - v) * dt / g.tau
        w_new = w + (w_cmd - w) * dt / g.tau
        if k:
            accels.append(abs(v_new - v) / dt)
            alphas.append(abs(w_new - w) / dt)
        v, w = v_new, w_new
        x += v * np.cos(th) * dt
        y += v * np.sin(th) * dt
        th += w * dt
        errors.append(np.hypot(dx, dy))
    e = np.asarray(errors)
    return Tracking(
        float(np.sqrt(np.mean(e**2))), float(e.max()), float(max(accels)), float(max(alphas))
    )
