//! The metrics every part of robocover reports, defined once.

use crate::world::World;

#[derive(Clone, Debug, PartialEq)]
pub struct Metrics {
    /// Covered fraction of coverable cells at level k.
    pub cpr: f64,
    /// Covered fraction at level 1.
    pub coverage_k1: f64,
    /// First step at which CPR reached the target.
    pub steps_to_full: Option<u32>,
    /// Max over robot pairs of |P_i & P_j| / min(|P_i|, |P_j|), P_i the
    /// cells robot i's disc has swept; 0 for one robot.
    pub overlap_max: f64,
    /// Metres driven, per robot.
    pub path_length: Vec<f64>,
    /// Seconds until the target was reached.
    pub makespan: Option<f64>,
    /// Robot-robot contacts (pairs per step).
    pub contacts: u32,
    /// Actions that were masked and ran as hold.
    pub masked_actions: u32,
    pub steps: u32,
    pub coverable_cells: u32,
    pub covered_cells: u32,
}

impl Metrics {
    pub fn of(world: &World) -> Metrics {
        let (contacts, masked_actions, steps_to_full) = world.totals();
        let cov = world.coverage();
        Metrics {
            cpr: cov.cpr(),
            coverage_k1: cov.coverage_k1(),
            steps_to_full,
            overlap_max: overlap_max(world),
            path_length: world.path_lengths().to_vec(),
            makespan: steps_to_full.map(|s| s as f64 * world.config().dt),
            contacts,
            masked_actions,
            steps: world.steps(),
            coverable_cells: cov.n_coverable(),
            covered_cells: cov.n_covered(),
        }
    }
}

/// Max over robot pairs of |P_i & P_j| / min(|P_i|, |P_j|) (see
/// [`Metrics::overlap_max`]).
pub fn overlap_max(world: &World) -> f64 {
    let swept = world.swept();
    let mut worst: f64 = 0.0;
    for i in 0..swept.len() {
        for j in i + 1..swept.len() {
            let smaller = swept[i].count().min(swept[j].count());
            if smaller > 0 {
                worst = worst.max(swept[i].count_and(&swept[j]) as f64 / smaller as f64);
            }
        }
    }
    worst
}
