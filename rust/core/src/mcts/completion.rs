//! The completion check: before the planner departs from the guidance, it
//! plays the guidance out to the end of the episode from both moves and
//! keeps the search's move only if that finishes no later. This is the
//! fortified rollout algorithm (Bertsekas, Tsitsiklis & Wu 1997, "Rollout
//! Algorithms for Combinatorial Optimization") with the guidance as its
//! base policy: the move the planner plays always starts a line whose
//! guided finish is at least as early as the one it had before, so an
//! episode played by the planner never takes more steps to its target
//! than the guidance alone would from the same start. Steps are
//! deterministic, so one playout per move is exact. Within that bound the
//! check also keeps the team's paths apart: a line whose final overlap_max
//! is within [`OVERLAP_LIMIT`] beats one that finishes sooner beyond it.

use std::cmp::Ordering;
use std::time::{Duration, Instant};

use rayon::prelude::*;

use super::config::Decision;
use crate::error::Result;
use crate::obs::metrics::overlap_max;
use crate::world::World;

/// How an episode ends when `first` is played and then the guidance: the
/// step at which it reached its target (None if it ran out of steps), the
/// CPR it ended at, and the CPR summed over its steps.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Finish {
    pub steps: Option<u32>,
    /// Whether the line's final overlap_max exceeds [`OVERLAP_LIMIT`].
    pub overlapping: bool,
    pub cpr: f64,
    pub cpr_sum: f64,
}

/// The most two robots' swept paths should share (the mission asks that no
/// two paths overlap by more than 15 %).
pub const OVERLAP_LIMIT: f64 = 0.15;

impl Finish {
    fn steps_or_never(&self) -> u32 {
        self.steps.unwrap_or(u32::MAX)
    }

    /// Whether this line is better than `other`, for a decision whose
    /// guidance line finishes at `bound` (`u32::MAX` if it does not).
    /// Lines that finish, and no later than the guidance's, come first, so
    /// a decision never promises a later finish than the one before it.
    /// Among those, a line whose paths stay within the overlap limit beats
    /// one that does not (where no line can, as with larger teams in the
    /// same aisles, this decides nothing), then sooner is better. Otherwise
    /// more CPR is better, and lines that end alike are told apart by how
    /// fast they covered on the way (the summed CPR): with a whole team, a
    /// single robot's move seldom changes the step at which the last cell
    /// is seen.
    pub fn cmp_better(&self, other: &Finish, bound: u32) -> Ordering {
        let late = |f: &Finish| f.steps.is_none_or(|s| s > bound);
        let overlap = if late(self) || late(other) {
            Ordering::Equal
        } else {
            self.overlapping.cmp(&other.overlapping)
        };
        late(self)
            .cmp(&late(other))
            .then(overlap)
            .then(self.steps_or_never().cmp(&other.steps_or_never()))
            .then(other.cpr.total_cmp(&self.cpr))
            .then(other.cpr_sum.total_cmp(&self.cpr_sum))
    }
}

/// Plays `first` from `world`, then every robot's best-ranked action until
/// the episode ends.
fn play_out(world: &World, first: &[usize]) -> Result<Finish> {
    let mut world = world.clone();
    let mut info = world.step(first)?;
    let mut cpr_sum = world.cpr();
    while !world.done() {
        crate::threads::check_interrupt()?;
        info = world.step(&world.best_actions())?;
        cpr_sum += world.cpr();
    }
    Ok(Finish {
        steps: info.terminated.then_some(world.steps()),
        overlapping: overlap_max(&world) > OVERLAP_LIMIT,
        cpr: world.cpr(),
        cpr_sum,
    })
}

/// The guidance's move and how it finishes, and the time its playout took.
pub struct Guided {
    actions: Vec<usize>,
    finish: Finish,
    pub time: Duration,
}

impl Guided {
    pub fn play(world: &World) -> Result<Guided> {
        let start = Instant::now();
        let actions = world.best_actions();
        let finish = play_out(world, &actions)?;
        Ok(Guided {
            actions,
            finish,
            time: start.elapsed(),
        })
    }
}

/// Checks the search's decision against the guidance's move and refines
/// it robot by robot, as time allows: with a `deadline` a playout is
/// started only when one like the guidance's would end before it.
pub fn check(
    world: &World,
    decision: &mut Decision,
    guided: Guided,
    deadline: Option<Instant>,
) -> Result<()> {
    let fits =
        |playouts: u32| deadline.is_none_or(|d| Instant::now() + guided.time * playouts <= d);
    let bound = guided.finish.steps_or_never();
    let mut finish = guided.finish;
    if decision.actions != guided.actions {
        let searched = fits(1)
            .then(|| play_out(world, &decision.actions))
            .transpose()?;
        match searched {
            Some(f) if f.cmp_better(&guided.finish, bound).is_le() => finish = f,
            _ => {
                decision.actions = guided.actions;
                decision.line = vec![decision.actions.clone()];
                decision.choice = "guidance";
            }
        }
    }
    let (actions, refined) = refine(world, decision.actions.clone(), finish, bound, fits)?;
    if actions != decision.actions {
        decision.actions = actions;
        decision.line = vec![decision.actions.clone()];
        decision.choice = "rollout";
    }
    decision.finish = refined.steps;
    Ok(())
}

/// Improves the joint action `best` (which finishes at `finish`) robot by
/// robot, each with its teammates' actions fixed: robot i's other ranked
/// actions are played out, and the soonest finish replaces the incumbent
/// when it is sooner (the multiagent rollout of Bertsekas 2020,
/// "Multiagent Rollout Algorithms and Reinforcement Learning", whose cost
/// grows with the team size instead of exponentially). A robot's
/// alternatives are played out in parallel, and robots are refined in
/// turn while `fits` says the next robot's rounds of playouts fit.
fn refine(
    world: &World,
    mut best: Vec<usize>,
    mut finish: Finish,
    bound: u32,
    fits: impl Fn(u32) -> bool,
) -> Result<(Vec<usize>, Finish)> {
    let set = world.config().action_set;
    let threads = rayon::current_num_threads().max(1) as u32;
    for (robot, ranking) in world.rankings().iter().enumerate() {
        let tries: Vec<Vec<usize>> = (0..ranking.n_ranked(set).min(3))
            .map(|k| ranking.action_at(set, k))
            .filter(|&a| a != best[robot])
            .map(|a| {
                let mut joint = best.clone();
                joint[robot] = a;
                joint
            })
            .collect();
        if !fits((tries.len() as u32).div_ceil(threads)) {
            break;
        }
        let finishes: Vec<Finish> = crate::threads::install(|| {
            tries
                .par_iter()
                .map(|joint| play_out(world, joint))
                .collect::<Result<_>>()
        })??;
        for (joint, f) in tries.into_iter().zip(finishes) {
            if f.cmp_better(&finish, bound).is_lt() {
                (best, finish) = (joint, f);
            }
        }
    }
    Ok((best, finish))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn line(steps: Option<u32>, overlapping: bool, cpr: f64) -> Finish {
        Finish {
            steps,
            overlapping,
            cpr,
            cpr_sum: 0.0,
        }
    }

    #[test]
    fn lines_within_the_overlap_limit_win_only_within_the_guidance_bound() {
        let bound = 40;
        let apart = line(Some(40), false, 1.0);
        let sooner_shared = line(Some(35), true, 1.0);
        let later_apart = line(Some(41), false, 1.0);
        // Paths within the limit beat a sooner finish that overlaps...
        assert!(apart.cmp_better(&sooner_shared, bound).is_lt());
        // ... but never by finishing after the guidance's line.
        assert!(sooner_shared.cmp_better(&later_apart, bound).is_lt());
        assert!(line(None, false, 0.9)
            .cmp_better(&sooner_shared, bound)
            .is_gt());
        // Where every line overlaps, sooner wins, then more CPR.
        assert!(sooner_shared
            .cmp_better(&line(Some(36), true, 1.0), bound)
            .is_lt());
        assert!(line(None, true, 0.9)
            .cmp_better(&line(None, false, 0.8), u32::MAX)
            .is_lt());
        // A guidance that never finishes bounds nothing, but finishing
        // still comes before the overlap.
        assert!(line(Some(300), true, 1.0)
            .cmp_better(&line(None, false, 0.99), u32::MAX)
            .is_lt());
    }
}
