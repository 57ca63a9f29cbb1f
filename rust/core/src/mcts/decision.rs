//! Decisions: root-parallel MCTS (Chaslot, Winands & van den Herik 2008,
//! "Parallel Monte-Carlo Tree Search"), the planner that keeps its trees,
//! the clean-up phase and the final choice: the most visited ("robust")
//! child, robot by robot in decoupled trees.

use std::time::{Duration, Instant};

use rayon::prelude::*;

use super::completion::{check, Guided, Next};
use super::config::{Decision, MctsConfig};
use super::rollout::RootValue;
use super::selection::NONE;
use super::tree::{Edges, Tree};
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
    /// The world the last decision leads to and the guidance's line from
    /// it, which the completion check has already played (a world's worth
    /// of memory besides the trees, outside `memory_mb`).
    pub(super) next: Option<Next>,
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
            next: None,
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
        self.next = None;
    }

    /// The guidance's line from `world`: the one the last decision's check
    /// played when `world` is the state that decision led to, else played
    /// now.
    fn guided(&mut self, world: &World) -> Result<Guided> {
        match self.next.take() {
            Some(next) if next.world.same_state(world) => Ok(next.guided),
            _ => Guided::play(world),
        }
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
        let deadline = cfg.time_limit.map(|t| start + Duration::from_secs_f64(t));
        if self.stalled(world) {
            self.trees.clear();
            self.last = None;
            return Ok(Decision {
                phase: "unstick",
                ..Decision::cleanup(world, start)
            });
        }
        if cfg.cleanup_cpr.is_some_and(|c| world.cpr() >= c) {
            // Taken before the trees go, as clearing forgets it too.
            let guided = cfg.finish_check.then(|| self.guided(world)).transpose()?;
            self.clear();
            let mut decision = Decision::cleanup(world, start);
            // Playouts near the end are short: the check still refines the
            // guidance's move where a robot's other move finishes sooner.
            if let Some(guided) = guided {
                self.next = check(world, &mut decision, guided, deadline)?;
                decision.seconds = start.elapsed().as_secs_f64();
            }
            return Ok(decision);
        }
        let replan = cfg
            .replan_components
            .is_some_and(|limit| world.components().len() > limit);
        let reuse = cfg.reuse && !replan && self.trees.len() == cfg.trees;
        // Old trees are cut down or emptied before the search grows them
        // again, their node slots kept.
        let mut trees = Vec::with_capacity(cfg.trees);
        for tree in std::mem::take(&mut self.trees).into_iter().take(cfg.trees) {
            trees.push(match &self.last {
                Some(last) if reuse => tree.reroot(&cfg, last, world)?,
                _ => tree.restart(world, &cfg),
            });
        }
        trees.resize_with(cfg.trees, || Tree::new(world, &cfg));
        let reused = trees.iter().map(|t| t.nodes.len() - 1).sum();
        let root = RootValue::of(world);
        // The guidance's line is known before the search (taken over from
        // the last decision, or played out now), so that the search leaves
        // time for the check's playout of its own move, which takes about
        // as long.
        let guided = cfg.finish_check.then(|| self.guided(world)).transpose()?;
        let search_deadline = match (&guided, deadline) {
            (Some(g), Some(d)) => Some(d.checked_sub(g.time).unwrap_or(start)),
            _ => deadline,
        };
        let iterations = grow(&mut trees, &cfg, &root, search_deadline)?;
        let mut decision = decide(&trees, world, iterations, reused, start);
        if let Some(guided) = guided {
            self.next = check(world, &mut decision, guided, deadline)?;
        }
        decision.seconds = start.elapsed().as_secs_f64();
        self.last = Some(decision.actions.clone());
        self.trees = trees;
        Ok(decision)
    }
}

/// Runs the trees' iterations, `cfg.iterations` in all, on the current
/// thread pool; returns how many ran. Each worker takes every w-th tree
/// and gives its trees one iteration each in turn, so that with fewer
/// threads than trees every tree searches until the deadline. The search
/// stops when the next iteration would end past the deadline, by twice
/// the mean of the iterations measured so far (one always runs, so that
/// every decision is searched). Each tree has its own generator, so
/// without a deadline the result does not depend on the threads.
fn grow(
    trees: &mut Vec<Tree>,
    cfg: &MctsConfig,
    root: &RootValue,
    deadline: Option<Instant>,
) -> Result<u32> {
    let (its, count) = (cfg.iterations as usize, trees.len());
    let quota = |k: usize| (its / count + usize::from(k < its % count)) as u32;
    let mut groups: Vec<Vec<(usize, Tree)>> = Vec::new();
    let runs: Vec<Result<u32>> = crate::threads::install(|| {
        let workers = count.min(rayon::current_num_threads().max(1));
        groups = (0..workers).map(|_| Vec::new()).collect();
        for (k, tree) in trees.drain(..).enumerate() {
            groups[k % workers].push((k, tree));
        }
        groups
            .par_iter_mut()
            .map(|group| {
                let mut rngs: Vec<Rng> = group
                    .iter()
                    .map(|(k, _)| Rng::new(Rng::derive(cfg.seed, *k as u64)))
                    .collect();
                let mut done = vec![0u32; group.len()];
                let (mut spent, mut ran) = (Duration::ZERO, 0u32);
                loop {
                    let mut progressed = false;
                    for (j, (k, tree)) in group.iter_mut().enumerate() {
                        if done[j] >= quota(*k) {
                            continue;
                        }
                        let now = Instant::now();
                        if let Some(d) = deadline {
                            if ran > 0 && now + 2 * spent / ran > d {
                                return Ok(ran);
                            }
                        }
                        crate::threads::check_interrupt()?;
                        tree.iterate(cfg, &mut rngs[j], root)?;
                        spent += now.elapsed();
                        (done[j], ran, progressed) = (done[j] + 1, ran + 1, true);
                    }
                    if !progressed {
                        return Ok(ran);
                    }
                }
            })
            .collect()
    })?;
    let mut slots: Vec<Option<Tree>> = (0..count).map(|_| None).collect();
    for (k, tree) in groups.into_iter().flatten() {
        slots[k] = Some(tree);
    }
    trees.extend(slots.into_iter().map(|t| t.expect("every tree comes back")));
    runs.into_iter().sum()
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
    let root = trees[0].body(0);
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
                if let Edges::Joint { children, .. } = &t.body(0).edges {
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
                .filter_map(|t| match &t.body(0).edges {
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
        tree_bytes: super::tree::bytes(trees),
        finish: None,
        choice: "search",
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
