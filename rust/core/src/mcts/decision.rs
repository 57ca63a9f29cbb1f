//! Decisions: root-parallel MCTS (Chaslot, Winands & van den Herik 2008,
//! "Parallel Monte-Carlo Tree Search"), the planner that keeps its trees,
//! the clean-up phase and the final choice: the most visited ("robust")
//! child, robot by robot in decoupled trees.

use std::time::Instant;

use rayon::prelude::*;

use super::config::{Decision, MctsConfig};
use super::rollout::RootValue;
use super::selection::NONE;
use super::tree::{Edges, Node, Tree};
use crate::error::{Error, Result};
use crate::rng::Rng;
use crate::world::World;

/// A planner that keeps its trees from one decision to the next.
pub struct Planner {
    pub(super) cfg: MctsConfig,
    pub(super) trees: Vec<Tree>,
    pub(super) last: Option<Vec<usize>>,
    /// The episode's best CPR so far and the step it was reached at.
    pub(super) best: Option<(f64, u32)>,
}

/// Steps without a CPR gain after which the planner hands the decision to
/// the guidance until coverage grows again: a safety net for searches
/// whose statistics lock every robot onto a move that leads nowhere.
const STALL_STEPS: u32 = 10;

impl Planner {
    pub fn new(cfg: MctsConfig) -> Result<Planner> {
        cfg.validate()?;
        Ok(Planner {
            cfg,
            trees: Vec::new(),
            last: None,
            best: None,
        })
    }

    pub fn config(&self) -> &MctsConfig {
        &self.cfg
    }

    /// Sets the seed of the next decision's rollouts.
    pub fn set_seed(&mut self, seed: u64) {
        self.cfg.seed = seed;
    }

    /// Forgets the trees (for a new episode).
    pub fn clear(&mut self) {
        self.trees.clear();
        self.last = None;
        self.best = None;
    }

    /// True when coverage has not grown for `STALL_STEPS` steps of this
    /// episode (a world at an earlier step or lower CPR starts a new one).
    fn stalled(&mut self, world: &World) -> bool {
        let (cpr, steps) = (world.cpr(), world.steps());
        match self.best {
            Some((best, at)) if steps >= at && cpr <= best => steps - at >= STALL_STEPS,
            _ => {
                self.best = Some((cpr, steps));
                false
            }
        }
    }

    /// Decides the next joint action for `world`.
    pub fn plan(&mut self, world: &World) -> Result<Decision> {
        let cfg = self.cfg.clone();
        if world.done() {
            return Err(Error::Action("the episode is over; nothing to plan".into()));
        }
        let start = Instant::now();
        if self.stalled(world) {
            self.trees.clear();
            self.last = None;
            return Ok(Decision {
                phase: "unstick",
                ..cleanup(world, start)
            });
        }
        if cfg.cleanup_cpr.is_some_and(|c| world.cpr() >= c) {
            self.clear();
            return Ok(cleanup(world, start));
        }
        let replan = cfg
            .replan_components
            .is_some_and(|limit| world.components().len() > limit);
        let old = std::mem::take(&mut self.trees);
        let mut trees: Vec<Tree> = match (&self.last, cfg.reuse && !replan) {
            (Some(last), true) if old.len() == cfg.trees => old
                .into_iter()
                .map(|t| {
                    t.reroot(last, world)
                        .unwrap_or_else(|| Tree::new(world, &cfg))
                })
                .collect(),
            _ => (0..cfg.trees).map(|_| Tree::new(world, &cfg)).collect(),
        };
        let reused = trees.iter().map(|t| t.nodes.len() - 1).sum();
        let root = RootValue::of(world);
        let (its, count) = (cfg.iterations as usize, cfg.trees);
        let per_tree: Vec<u32> = (0..count)
            .map(|k| (its / count + usize::from(k < its % count)) as u32)
            .collect();
        // With fewer threads than trees, trees run in turns: each gets its
        // share of the time limit, measured from its own start.
        let done: Vec<Result<u32>> = crate::threads::install(|| {
            let turns = count.div_ceil(rayon::current_num_threads().max(1));
            let budget = cfg.time_limit.map(|t| t / turns as f64);
            trees
                .par_iter_mut()
                .enumerate()
                .map(|(k, tree)| {
                    let mut rng = Rng::new(Rng::derive(cfg.seed, k as u64));
                    let began = Instant::now();
                    let mut n = 0;
                    while n < per_tree[k]
                        && budget.is_none_or(|t| began.elapsed().as_secs_f64() < t)
                    {
                        tree.iterate(&cfg, &mut rng, &root)?;
                        n += 1;
                    }
                    Ok(n)
                })
                .collect()
        })?;
        let mut iterations = 0;
        for d in done {
            iterations += d?;
        }
        let decision = decide(&trees, world, iterations, reused, start);
        self.last = Some(decision.actions.clone());
        self.trees = trees;
        Ok(decision)
    }
}

/// Each robot's best-ranked action, unsearched.
pub(super) fn cleanup(world: &World, start: Instant) -> Decision {
    Decision {
        actions: world.best_actions(),
        iterations: 0,
        nodes: 0,
        max_depth: 0,
        root_visits: vec![],
        expected_gain: 0.0,
        seconds: start.elapsed().as_secs_f64(),
        phase: "cleanup",
        reused: 0,
        tree_bytes: 0,
        line: vec![],
    }
}

/// How much higher (as a fraction) the search must value a move over the
/// guidance's before it departs from it. Measured on six seeds each of the
/// warehouse, office and maze (3 robots): 0 let the office lose to greedy
/// (180 against 162 steps), 0.1 gave 149, 0.3 gave 159 but slowed the maze.
const GUIDANCE_MARGIN: f64 = 0.1;

/// Sums the trees' root statistics and picks the most visited action
/// (ties: the higher mean value, then the lower index).
pub(super) fn decide(
    trees: &[Tree],
    world: &World,
    iterations: u32,
    reused: usize,
    start: Instant,
) -> Decision {
    let root = &trees[0].nodes[0];
    let legal = &root.legal;
    let mean = |value: f64, visits: u32| (visits > 0).then(|| value / visits as f64);
    let argmax = |visits: &[u32], values: &[f64]| {
        let m = |k: usize| mean(values[k], visits[k]).unwrap_or(f64::NEG_INFINITY);
        (0..visits.len())
            .max_by(|&a, &b| {
                visits[a]
                    .cmp(&visits[b])
                    .then(m(a).total_cmp(&m(b)))
                    .then(b.cmp(&a))
            })
            .unwrap_or(0)
    };
    // The guidance's own choice, as picks into each robot's legal actions:
    // the search departs from it only for a line it values clearly higher
    // (by GUIDANCE_MARGIN), so that where lines look alike, or differ by
    // less than the noise of a few dozen rollouts, the planner follows the
    // guidance instead of drifting.
    let greedy: Vec<u8> = world
        .best_actions()
        .iter()
        .zip(&legal.0)
        .map(|(&a, l)| l.iter().position(|&x| x as usize == a).unwrap_or(0) as u8)
        .collect();
    let (picks, root_visits, expected_gain, phase) = match &root.edges {
        Edges::Joint { children, .. } => {
            let mut visits = vec![0u32; children.len()];
            let mut values = vec![0f64; children.len()];
            for t in trees {
                if let Edges::Joint { children, .. } = &t.nodes[0].edges {
                    for (j, &c) in children.iter().enumerate() {
                        if c != NONE {
                            visits[j] += t.nodes[c as usize].visits;
                            values[j] += t.nodes[c as usize].value;
                        }
                    }
                }
            }
            let mut best = argmax(&visits, &values);
            // Robot by robot, the guidance's move wherever the joint line
            // is valued no more than GUIDANCE_MARGIN above the line with it
            // swapped in: a robot whose move changes nothing the search can
            // see (far from anything uncovered) keeps following the
            // guidance instead of idling.
            let mut picks = legal.decode(best);
            for robot in 0..picks.len() {
                let mut swapped = picks.clone();
                swapped[robot] = greedy[robot];
                let j = legal.encode(&swapped);
                if let (Some(m), Some(ms)) =
                    (mean(values[best], visits[best]), mean(values[j], visits[j]))
                {
                    if m <= ms + GUIDANCE_MARGIN * ms.abs() {
                        (best, picks) = (j, swapped);
                    }
                }
            }
            let gain = mean(values[best], visits[best]).unwrap_or(0.0);
            (picks, visits, gain, "joint")
        }
        Edges::Decoupled { stats, .. } => {
            let robots = stats.arms.len();
            let searches: Vec<_> = trees
                .iter()
                .filter_map(|t| match &t.nodes[0].edges {
                    Edges::Decoupled { stats, .. } => Some(stats),
                    _ => None,
                })
                .collect();
            let mut flat = Vec::new();
            for robot in 0..robots {
                for k in 0..stats.arms[robot].len() {
                    flat.push(searches.iter().map(|s| s.arms[robot][k].visits).sum());
                }
            }
            // Robot by robot, each given the moves already chosen for the
            // robots before it, so the team settles on one coordinated
            // line rather than on each robot's average over its teammates.
            let mut picks: Vec<u8> = Vec::with_capacity(robots);
            let mut gain = 0.0;
            for (robot, &g) in greedy.iter().enumerate() {
                let n = stats.arms[robot].len();
                let (mut visits, mut values) = (vec![0u32; n], vec![0f64; n]);
                for s in &searches {
                    for (k, (v, val)) in s.turn(&picks).into_iter().flatten().enumerate() {
                        visits[k] += v;
                        values[k] += val;
                    }
                }
                let mut best = argmax(&visits, &values);
                let g = g as usize;
                if let (Some(m), Some(mg)) =
                    (mean(values[best], visits[best]), mean(values[g], visits[g]))
                {
                    if m <= mg + GUIDANCE_MARGIN * mg.abs() {
                        best = g;
                    }
                }
                if let Some(m) = mean(values[best], visits[best]) {
                    gain = m;
                }
                picks.push(best as u8);
            }
            (picks, flat, gain, "decoupled")
        }
        Edges::Leaf => (vec![0; world.n_robots()], vec![], 0.0, "joint"),
    };
    let actions = if picks.len() == world.n_robots() {
        legal.actions(&picks)
    } else {
        vec![0; world.n_robots()]
    };
    let mut line = vec![actions.clone()];
    line.extend(trees[0].line_after(&picks));
    Decision {
        line,
        actions,
        iterations,
        nodes: trees.iter().map(|t| t.nodes.len()).sum(),
        max_depth: trees
            .iter()
            .flat_map(|t| t.nodes.iter().map(|n| n.depth))
            .max()
            .unwrap_or(0),
        root_visits,
        expected_gain,
        seconds: start.elapsed().as_secs_f64(),
        phase,
        reused,
        tree_bytes: trees
            .iter()
            .flat_map(|t| t.nodes.iter())
            .map(|n| n.world.own_bytes() + std::mem::size_of::<Node>())
            .sum(),
    }
}

/// One decision from scratch (no reuse).
pub fn search(world: &World, cfg: &MctsConfig) -> Result<Decision> {
    Planner::new(MctsConfig {
        reuse: false,
        ..cfg.clone()
    })?
    .plan(world)
}
