//! The completion check: before the planner departs from the guidance, it
//! plays the guidance out to the end of the episode from both moves and
//! keeps the search's move only if that finishes no later. This is the
//! fortified rollout algorithm (Bertsekas, Tsitsiklis & Wu 1997, "Rollout
//! Algorithms for Combinatorial Optimization") with the guidance as its
//! base policy: the move the planner plays always starts a line whose
//! guided finish is at least as early as the one it had before, so an
//! episode played by the planner never takes more steps to its target
//! than the guidance alone would from the same start. Steps are
//! deterministic, so one playout per move is exact.

use std::cmp::Ordering;
use std::time::{Duration, Instant};

use rayon::prelude::*;

use super::config::Decision;
use crate::error::Result;
use crate::world::World;

/// How an episode ends when `first` is played and then the guidance: the
/// step at which it reached its target (None if it ran out of steps), the
/// CPR it ended at, and the CPR summed over its steps.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Finish {
    pub steps: Option<u32>,
    pub cpr: f64,
    pub cpr_sum: f64,
}

impl Finish {
    /// Sooner is better; an episode that runs out of steps is worse than any
    /// that reaches the target, and among those more CPR is better. Lines
    /// that end alike are told apart by how fast they covered on the way
    /// (the summed CPR): with a whole team, a single robot's move seldom
    /// changes the step at which the last cell is seen.
    pub fn cmp_sooner(&self, other: &Finish) -> Ordering {
        let steps = |f: &Finish| f.steps.unwrap_or(u32::MAX);
        steps(self)
            .cmp(&steps(other))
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
    let mut finish = guided.finish;
    if decision.actions != guided.actions {
        let searched = fits(1)
            .then(|| play_out(world, &decision.actions))
            .transpose()?;
        match searched {
            Some(f) if f.cmp_sooner(&guided.finish).is_le() => finish = f,
            _ => {
                decision.actions = guided.actions;
                decision.line = vec![decision.actions.clone()];
                decision.choice = "guidance";
            }
        }
    }
    let (actions, refined) = refine(world, decision.actions.clone(), finish, fits)?;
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
            if f.cmp_sooner(&finish).is_lt() {
                (best, finish) = (joint, f);
            }
        }
    }
    Ok((best, finish))
}
