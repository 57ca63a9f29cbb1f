//! Leaf values of Monte Carlo Tree Search (Browne et al. 2012, "A Survey
//! of Monte Carlo Tree Search Methods"): a short, discounted rollout of
//! the light policy from each new node.

use super::config::MctsConfig;
use crate::error::Result;
use crate::rng::Rng;
use crate::world::World;

/// What values are measured from: the root's CPR and shared sweeps.
pub(super) struct RootValue {
    pub(super) cpr: f64,
    pub(super) shared: u32,
    pub(super) coverable: f64,
}

impl RootValue {
    pub(super) fn of(world: &World) -> RootValue {
        RootValue {
            cpr: world.cpr(),
            shared: world.shared_sweeps(),
            coverable: world.coverage().n_coverable().max(1) as f64,
        }
    }

    /// CPR gained from the root to the end of a rollout from `leaf`, less
    /// the overlap penalty. The penalty never takes the value below zero:
    /// crossing a teammate's swept cells to reach what is left must not
    /// look worse than standing still, or a late team would park.
    pub(super) fn value(&self, leaf: World, cfg: &MctsConfig, rng: &mut Rng) -> Result<f64> {
        let cpr = leaf.cpr();
        let (gain, end) = rollout(leaf, cfg, rng)?;
        let overlap = cfg.overlap_weight * end.shared_sweeps().saturating_sub(self.shared) as f64
            / self.coverable;
        let covered = cpr - self.cpr + gain;
        Ok((covered - overlap).max(0.0_f64.min(covered)))
    }
}

/// Discounted CPR gain of a few steps of the light policy from `world`,
/// and the world it ends in.
pub(super) fn rollout(mut world: World, cfg: &MctsConfig, rng: &mut Rng) -> Result<(f64, World)> {
    if cfg.depth == 0 || world.done() {
        return Ok((0.0, world));
    }
    let set = world.config().action_set;
    let (mut total, mut weight) = (0.0, cfg.discount);
    let mut actions = Vec::with_capacity(world.n_robots());
    for t in 0..cfg.depth {
        actions.clear();
        for r in world.rankings() {
            if r.n_feasible == 0 {
                actions.push(r.best(set));
                continue;
            }
            // The rollout draws among the three best, in proportion to score.
            let n = r.n_ranked(set).min(3);
            let scores: Vec<f64> = (0..n)
                // Guided scores can dip below zero (the give-way penalty).
                .map(|k| (r.scores[r.order[k] as usize] as f64).max(0.0) + 1e-3)
                .collect();
            let mut pick = rng.next_f64() * scores.iter().sum::<f64>();
            let mut k = n - 1;
            for (j, s) in scores.iter().enumerate() {
                if pick < *s {
                    k = j;
                    break;
                }
                pick -= s;
            }
            actions.push(r.action_at(set, k));
        }
        let before = world.cpr();
        if t + 1 == cfg.depth {
            world.step_last(&actions)?;
        } else {
            world.step(&actions)?;
        }
        total += weight * (world.cpr() - before);
        weight *= cfg.discount;
        if world.done() {
            break;
        }
    }
    Ok((total, world))
}
