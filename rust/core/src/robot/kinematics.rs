//! Differential-drive motion: the robot state and the integration of one
//! commanded step.
//!
//! A step commands (v, omega) for `dt` seconds. Over each of the
//! `substeps` sub-steps the wheel speeds ramp toward the command within the
//! acceleration limits, then the robot moves along the exact arc of that
//! sub-step's (v, omega). The linear limit comes from the speed-dependent
//! table at the step's starting speed and holds for the whole step. A
//! command is kinematically feasible when the limits let the robot reach it
//! within the step; then it is reached by the last sub-step.

use nalgebra::{UnitComplex, Vector2};

use crate::config::RobotParams;
use crate::grid::angle::wrap_pi;

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct State {
    pub x: f64,
    pub y: f64,
    /// Heading, radians; wrapped to (-pi, pi] between steps, unwrapped
    /// along the sub-steps of one step.
    pub theta: f64,
    pub v: f64,
    pub omega: f64,
}

impl State {
    pub fn at_rest(x: f64, y: f64, theta: f64) -> State {
        State {
            x,
            y,
            theta,
            v: 0.0,
            omega: 0.0,
        }
    }

    pub fn position(&self) -> Vector2<f64> {
        Vector2::new(self.x, self.y)
    }
}

#[inline]
fn approach(from: f64, to: f64, max_change: f64) -> f64 {
    // The tolerance lets a ramp of n equal increments land exactly on its
    // command despite rounding.
    if (to - from).abs() <= max_change + 1e-12 {
        to
    } else if to > from {
        (from + max_change).min(to)
    } else {
        (from - max_change).max(to)
    }
}

/// A rotation by a small angle, by its Taylor series where that is exact to
/// the last bit (|a| < 0.05), so that the hot loop calls no sin/cos.
#[inline]
fn small_rotation(a: f64) -> UnitComplex<f64> {
    if a.abs() < 0.05 {
        let a2 = a * a;
        let cos = 1.0 - a2 / 2.0 * (1.0 - a2 / 12.0 * (1.0 - a2 / 30.0));
        let sin = a * (1.0 - a2 / 6.0 * (1.0 - a2 / 20.0 * (1.0 - a2 / 42.0)));
        UnitComplex::from_cos_sin_unchecked(cos, sin)
    } else {
        UnitComplex::new(a)
    }
}

/// sin(a) / a, finite at a = 0.
#[inline]
fn sinc(a: f64) -> f64 {
    if a.abs() < 0.05 {
        let a2 = a * a;
        1.0 - a2 / 6.0 * (1.0 - a2 / 20.0 * (1.0 - a2 / 42.0))
    } else {
        a.sin() / a
    }
}

/// True when the limits let `state` reach the command within `dt`.
pub fn reachable(state: &State, v_cmd: f64, omega_cmd: f64, p: &RobotParams, dt: f64) -> bool {
    let eps = 1e-9;
    let dv = v_cmd - state.v;
    let v_ok = if dv >= 0.0 {
        dv <= p.accel_at(state.v) * dt + eps
    } else {
        -dv <= p.decel * dt + eps
    };
    v_ok && (omega_cmd - state.omega).abs() <= p.alpha * dt + eps
}

/// Integrates one step from `start` under command (v_cmd, omega_cmd),
/// writing the state after each sub-step into `out` (cleared first).
pub fn simulate(
    start: &State,
    v_cmd: f64,
    omega_cmd: f64,
    p: &RobotParams,
    dt: f64,
    substeps: usize,
    out: &mut Vec<State>,
) {
    out.clear();
    let h = dt / substeps as f64;
    let (mut v, mut omega, mut theta) = (start.v, start.omega, start.theta);
    let mut pos = start.position();
    let mut heading = UnitComplex::new(start.theta);
    let limit = if v_cmd > v { p.accel_at(v) } else { p.decel };
    for _ in 0..substeps {
        v = approach(v, v_cmd, limit * h);
        omega = approach(omega, omega_cmd, p.alpha * h);
        // Exact arc: the chord leaves at the half-turn angle.
        let half = omega * h / 2.0;
        let turn = small_rotation(half);
        heading = turn * heading;
        let chord = v * h * sinc(half);
        pos += Vector2::new(heading.cos_angle(), heading.sin_angle()) * chord;
        heading = turn * heading;
        theta += 2.0 * half;
        out.push(State {
            x: pos.x,
            y: pos.y,
            theta,
            v,
            omega,
        });
    }
}

/// The state a step ends in, heading wrapped to (-pi, pi].
pub fn settle(s: &State) -> State {
    State {
        theta: wrap_pi(s.theta),
        ..*s
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Config;
    use crate::rng::Rng;

    const P: fn() -> RobotParams = RobotParams::default;

    #[test]
    fn straight_line_from_cruise() {
        let s = State {
            v: 0.5,
            ..State::at_rest(1.0, 2.0, 0.0)
        };
        let mut out = vec![];
        simulate(&s, 0.5, 0.0, &P(), 1.0, 10, &mut out);
        let end = out.last().unwrap();
        assert!((end.x - 1.5).abs() < 1e-12 && (end.y - 2.0).abs() < 1e-12);
        assert_eq!(out.len(), 10);
    }

    #[test]
    fn arc_matches_closed_form() {
        let (v, w) = (0.5, 0.4);
        let s = State {
            v,
            omega: w,
            ..State::at_rest(0.0, 0.0, 0.3)
        };
        let mut out = vec![];
        simulate(&s, v, w, &P(), 1.0, 10, &mut out);
        let e = out.last().unwrap();
        let (x, y) = (
            (v / w) * ((0.3 + w).sin() - 0.3f64.sin()),
            -(v / w) * ((0.3 + w).cos() - 0.3f64.cos()),
        );
        assert!(
            (e.x - x).abs() < 1e-12 && (e.y - y).abs() < 1e-12,
            "{e:?} vs ({x}, {y})"
        );
        assert!((e.theta - 0.7).abs() < 1e-12);
    }

    #[test]
    fn ramps_within_limits() {
        let s = State::at_rest(0.0, 0.0, 0.0);
        let mut out = vec![];
        simulate(&s, 0.7, 0.0, &P(), 1.0, 10, &mut out);
        let mut prev = 0.0;
        for st in &out {
            assert!(st.v - prev <= P().accel_at(0.0) * 0.1 + 1e-12);
            prev = st.v;
        }
        assert!(reachable(&s, 0.7, 0.0, &P(), 1.0));
        assert_eq!(out.last().unwrap().v, 0.7);
        // At 0.3 m/s the limit is about 0.57 m/s^2: +0.4 m/s fits in 1 s, not in 0.5 s.
        let cruise = State { v: 0.3, ..s };
        assert!(reachable(&cruise, 0.7, 0.0, &P(), 1.0));
        assert!(!reachable(&cruise, 0.7, 0.0, &P(), 0.5));
        assert!(reachable(&s, 0.5, 0.0, &P(), 1.0));
        assert!(!reachable(&State { omega: 0.8, ..s }, 0.0, -0.8, &P(), 1.0));
        assert!(reachable(&State { v: 0.7, ..s }, 0.0, 0.0, &P(), 1.0));
    }

    /// Every sub-step a table places lies in the box `bounds` gives, from
    /// starts near the origin to starts far past any map's (where a fixed
    /// margin would be rounded away).
    #[test]
    fn placed_sub_steps_stay_in_their_bounds() {
        let cfg = Config::default();
        let commands: Vec<_> = [0.0, 0.2, 0.5]
            .iter()
            .flat_map(|&v| [-1.0, -0.4, 0.0, 0.4, 1.0].map(|w| (v, w)))
            .collect();
        let table = MotionTable::new(&commands, &cfg.robot, cfg.dt, cfg.substeps);
        let (mut rng, mut traj) = (Rng::new(3), Vec::new());
        let rows = table.commands.len();
        for far in [1.0, 1e3, 1e6, 1e7, 1e8] {
            for _ in 0..300 {
                let (x, y) = (rng.uniform(-far, far), rng.uniform(-far, far));
                let start = StartFrame::new(&State::at_rest(x, y, rng.uniform(-4.0, 4.0)));
                for from in 0..rows {
                    for cand in 0..rows {
                        let [bx, by, hx, hy] = table.bounds(&start, from, cand);
                        table.trajectory(&start, from, cand, &mut traj);
                        // Near each other, so the differences are exact.
                        let inside = traj
                            .iter()
                            .all(|p| (p.x - bx).abs() <= hx && (p.y - by).abs() <= hy);
                        assert!(inside, "start ({x}, {y}), row {from}, candidate {cand}");
                    }
                }
            }
        }
    }
}

/// Every candidate's trajectory from every velocity a robot can start a
/// step with, in the robot's own frame, integrated once per configuration.
///
/// A trajectory depends on the start pose only through a rotation and a
/// translation, and a robot starts each step either at rest or at the
/// command of the step before (feasible commands are reached exactly), so
/// a table indexed by (start command, candidate) replaces nearly all
/// integration on the hot path. Robots whose velocity is in no row are
/// integrated directly.
#[derive(Clone, Debug)]
pub struct MotionTable {
    commands: Vec<(f64, f64)>,
    substeps: usize,
    /// [from][cand][substep]: (dx, dy, dtheta, v, omega) in the start frame.
    poses: Vec<[f64; 5]>,
    /// [from][cand]: path length, metres.
    lengths: Vec<f64>,
    /// [from][cand]: the box the sub-step positions stay in, as its centre
    /// and half-widths (cx, cy, hx, hy) in the start frame.
    extents: Vec<[f64; 4]>,
    /// [from]: bit cand set when the limits let a robot at that velocity
    /// reach candidate cand's command ([`reachable`]).
    reachable: Vec<u64>,
}

impl MotionTable {
    pub fn new(commands: &[(f64, f64)], p: &RobotParams, dt: f64, substeps: usize) -> MotionTable {
        let n = commands.len();
        let mut poses = Vec::with_capacity(n * n * substeps);
        let mut lengths = Vec::with_capacity(n * n);
        let mut extents = Vec::with_capacity(n * n);
        let mut traj = Vec::with_capacity(substeps);
        debug_assert!(n <= 64, "reachable sets are u64 bit masks");
        let mut reach = Vec::with_capacity(n);
        for &(v0, w0) in commands {
            let start = State {
                v: v0,
                omega: w0,
                ..State::at_rest(0.0, 0.0, 0.0)
            };
            reach.push(
                commands
                    .iter()
                    .enumerate()
                    .filter(|&(_, &(v, w))| reachable(&start, v, w, p, dt))
                    .fold(0u64, |m, (c, _)| m | 1 << c),
            );
            for &(v, w) in commands {
                simulate(&start, v, w, p, dt, substeps, &mut traj);
                let mut length = 0.0;
                let mut prev = (0.0, 0.0);
                for s in &traj {
                    length += (s.x - prev.0).hypot(s.y - prev.1);
                    prev = (s.x, s.y);
                    poses.push([s.x, s.y, s.theta, s.v, s.omega]);
                }
                lengths.push(length);
                let span = |of: fn(&State) -> f64| {
                    let lo = traj.iter().map(of).fold(f64::INFINITY, f64::min);
                    let hi = traj.iter().map(of).fold(f64::NEG_INFINITY, f64::max);
                    ((lo + hi) / 2.0, (hi - lo) / 2.0)
                };
                let ((cx, hx), (cy, hy)) = (span(|s| s.x), span(|s| s.y));
                extents.push([cx, cy, hx, hy]);
            }
        }
        MotionTable {
            commands: commands.to_vec(),
            substeps,
            poses,
            lengths,
            extents,
            reachable: reach,
        }
    }

    /// A box, in the world, that every sub-step position of candidate
    /// `cand` from `start` (whose velocity is row `from`) lies in: its
    /// centre and half-widths (x, y, hx, hy). The start frame's box turned
    /// by the start heading, widened by far more than placing a pose
    /// rounds off.
    pub fn bounds(&self, start: &StartFrame, from: usize, cand: usize) -> [f64; 4] {
        let [cx, cy, hx, hy] = self.extents[from * self.commands.len() + cand];
        let (c, s) = (start.cos.abs(), start.sin.abs());
        // A few roundings at the size of the coordinates involved, here and
        // in the cell arithmetic after (with a metre's worth of ulps).
        let size = start.x.abs() + start.y.abs() + cx.abs() + cy.abs() + hx + hy + 1.0;
        let rounding = 64.0 * f64::EPSILON * size;
        [
            start.x + start.cos * cx - start.sin * cy,
            start.y + start.sin * cx + start.cos * cy,
            c * hx + s * hy + rounding,
            s * hx + c * hy + rounding,
        ]
    }

    /// The candidates reachable from row `from`, as bits.
    pub fn reachable_from(&self, from: usize) -> u64 {
        self.reachable[from]
    }

    /// The row of a robot's current velocity, if it has one.
    pub fn row_of(&self, s: &State) -> Option<usize> {
        self.commands
            .iter()
            .position(|&(v, w)| v == s.v && w == s.omega)
    }

    /// Path length of candidate `cand` from row `from`.
    pub fn length(&self, from: usize, cand: usize) -> f64 {
        self.lengths[from * self.commands.len() + cand]
    }

    /// Writes candidate `cand`'s sub-step states from `start` (whose
    /// velocity is row `from`) into `out`.
    pub fn trajectory(&self, start: &StartFrame, from: usize, cand: usize, out: &mut Vec<State>) {
        out.clear();
        let base = (from * self.commands.len() + cand) * self.substeps;
        out.extend(
            self.poses[base..base + self.substeps]
                .iter()
                .map(|p| start.place(p)),
        );
    }

    /// The state after the last sub-step of candidate `cand` from `start`.
    pub fn end(&self, start: &StartFrame, from: usize, cand: usize) -> State {
        start.place(&self.poses[(from * self.commands.len() + cand + 1) * self.substeps - 1])
    }
}

/// A start pose with its heading's sine and cosine, to place table
/// trajectories in the world.
#[derive(Clone, Copy, Debug)]
pub struct StartFrame {
    x: f64,
    y: f64,
    theta: f64,
    sin: f64,
    cos: f64,
}

impl StartFrame {
    pub fn new(s: &State) -> StartFrame {
        let (sin, cos) = s.theta.sin_cos();
        StartFrame {
            x: s.x,
            y: s.y,
            theta: s.theta,
            sin,
            cos,
        }
    }

    #[inline]
    fn place(&self, p: &[f64; 5]) -> State {
        State {
            x: self.x + self.cos * p[0] - self.sin * p[1],
            y: self.y + self.sin * p[0] + self.cos * p[1],
            theta: self.theta + p[2],
            v: p[3],
            omega: p[4],
        }
    }
}
