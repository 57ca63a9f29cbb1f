//! The fifteen candidate trajectories a robot chooses from each step.
//! scores, and the ranking that turns them into the three actions.
//!
//! Candidates, as (v m/s, omega rad/s) commanded for one step, with the
//! default limits (v_max 0.7, omega_max 0.8; other limits scale them):
//!
//! | index | kind | commands |
//! |---|---|---|
//! | 0-4 | forward | v = 0.3, 0.4, 0.5, 0.6, 0.7; omega = 0 |
//! | 5-9 | turn in place | omega = -0.8, -0.4, 0.0 (7 = hold), 0.4, 0.8; v = 0 |
//! | 10-14 | arc | (0.3, 0.8), (0.3, -0.8), (0.5, 0.4), (0.5, -0.4), (0.6, 0.2) |

use crate::config::{Config, N_CANDIDATES};
use crate::robot::kinematics::{simulate, MotionTable, StartFrame, State};

const NOMINAL_V: f64 = 0.7;
const NOMINAL_OMEGA: f64 = 0.8;
const CANDIDATES: [(f64, f64); N_CANDIDATES] = [
    (0.3, 0.0),
    (0.4, 0.0),
    (0.5, 0.0),
    (0.6, 0.0),
    (0.7, 0.0),
    (0.0, -0.8),
    (0.0, -0.4),
    (0.0, 0.0),
    (0.0, 0.4),
    (0.0, 0.8),
    (0.3, 0.8),
    (0.3, -0.8),
    (0.5, 0.4),
    (0.5, -0.4),
    (0.6, 0.2),
];

/// The (v, omega) command of candidate `i` under the configured limits.
pub fn command(i: usize, cfg: &Config) -> (f64, f64) {
    let (v, w) = CANDIDATES[i];
    (
        v * cfg.robot.v_max / NOMINAL_V,
        w * cfg.robot.omega_max / NOMINAL_OMEGA,
    )
}

/// The table of every candidate's motion under `cfg`.
pub fn motion_table(cfg: &Config) -> MotionTable {
    let commands: Vec<_> = (0..N_CANDIDATES).map(|i| command(i, cfg)).collect();
    MotionTable::new(&commands, &cfg.robot, cfg.dt, cfg.substeps)
}

/// A robot's start state with what placing table trajectories from it
/// needs, worked out once for all its candidates.
pub struct Start {
    pub state: State,
    pub frame: StartFrame,
    /// The motion table row of its velocity, if it has one.
    pub row: Option<usize>,
}

impl Start {
    pub fn new(motions: &MotionTable, state: &State) -> Start {
        Start {
            state: *state,
            frame: StartFrame::new(state),
            row: motions.row_of(state),
        }
    }
}

/// Writes candidate `cand`'s sub-step states from `start` into `traj`.
pub fn trajectory(
    motions: &MotionTable,
    cfg: &Config,
    start: &Start,
    cand: usize,
    traj: &mut Vec<State>,
) {
    match start.row {
        Some(row) => motions.trajectory(&start.frame, row, cand, traj),
        None => {
            let (v, w) = command(cand, cfg);
            simulate(&start.state, v, w, &cfg.robot, cfg.dt, cfg.substeps, traj);
        }
    }
}

/// Metres driven from `start` through the states of `traj`.
pub fn path_length(start: &State, traj: &[State]) -> f64 {
    std::iter::once(start)
        .chain(traj.iter())
        .zip(traj.iter())
        .map(|(a, b)| ((b.x - a.x).powi(2) + (b.y - a.y).powi(2)).sqrt())
        .sum()
}
