//! Monte Carlo Tree Search over joint actions: the reference planner.
//!
//! Each node holds the world after the joint action that leads to it. An
//! iteration selects down the tree by UCT, expands one new child, rolls out
//! a few steps with a light policy (each robot picks among its ranked
//! actions in proportion to their scores), and backs the value up the path:
//! the CPR gained since the root (rollout steps discounted), less a penalty
//! for cells swept twice by different robots. Values are min-max normalised
//! over the tree before UCT, so the exploration constant keeps its meaning
//! whatever the scale of the gains.
//!
//! Two tree shapes. `Joint`: a node has one child per joint action (the
//! product of every robot's legal actions), expanded in index order, best
//! ranked first. `Decoupled`: every robot keeps its own UCB statistics per
//! action at each node and picks by them; the joint action they make is the
//! child. Joint search is exact but grows as 3^N; decoupled grows linearly,
//! and `Auto` picks it when a node would have more than `joint_limit`
//! children.
//!
//! Root parallelism: `trees` independent trees, each with its share of the
//! iterations and its own seed, are searched over the thread pool and their
//! root statistics summed. The trees do not depend on the thread count, so
//! with an iteration budget (no time limit) the decision is identical for
//! any number of threads.
//!
//! A [`Planner`] keeps its trees between decisions: when the world it is
//! asked about is the child its last decision led to, that subtree is kept
//! (tree reuse), unless more than `replan_components` uncovered components
//! remain, when the plan is made afresh (the global re-plan). From
//! `cleanup_cpr` on, the search is skipped and each robot takes its
//! best-ranked action: the world's guidance leads robots to what is left,
//! where a tree of one-second moves would mostly see nothing.

use std::time::Instant;

use rayon::prelude::*;

use crate::error::{Error, Result};
use crate::rng::Rng;
use crate::world::World;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TreeMode {
    Auto,
    Joint,
    Decoupled,
}

#[derive(Clone, Debug, PartialEq)]
pub struct MctsConfig {
    pub iterations: u32,
    /// Seconds; the search stops at the first iteration past it. None for
    /// no limit (decisions then depend only on the seed).
    pub time_limit: Option<f64>,
    /// UCT exploration constant on normalised values.
    pub c: f64,
    /// Root-parallel trees (fixed, so results do not depend on threads).
    pub trees: usize,
    pub seed: u64,
    /// Rollout steps after the expanded node.
    pub depth: u32,
    pub discount: f64,
    /// Value lost per cell swept by a second robot, in covered cells.
    pub overlap_weight: f64,
    /// A node at this CPR with this many visits is not expanded further.
    pub terminal_cpr: f64,
    pub terminal_visits: u32,
    pub mode: TreeMode,
    /// `Auto` searches joint actions up to this many children per node
    /// (never more than [`MAX_JOINT`]).
    pub joint_limit: usize,
    /// Keep the subtree of the executed action between decisions.
    pub reuse: bool,
    /// Re-plan from scratch when more uncovered components remain.
    pub replan_components: Option<usize>,
    /// From this CPR on, robots take their best-ranked action unsearched.
    pub cleanup_cpr: Option<f64>,
}

impl Default for MctsConfig {
    fn default() -> Self {
        MctsConfig {
            iterations: 1200,
            time_limit: Some(0.75),
            c: std::f64::consts::SQRT_2,
            trees: 2,
            seed: 0,
            depth: 2,
            discount: 0.9,
            overlap_weight: 10.0,
            terminal_cpr: 0.95,
            terminal_visits: 50,
            mode: TreeMode::Auto,
            joint_limit: 81,
            reuse: true,
            replan_components: Some(5),
            cleanup_cpr: Some(0.95),
        }
    }
}

impl MctsConfig {
    pub fn validate(&self) -> Result<()> {
        let bad = |m: String| Err(Error::Config(m));
        if self.iterations == 0 {
            return bad("iterations must be >= 1".into());
        }
        if let Some(t) = self.time_limit {
            if !(t.is_finite() && t > 0.0) {
                return bad(format!(
                    "time_limit must be a finite number > 0 or None, got {t}"
                ));
            }
        }
        if !(self.c.is_finite() && self.c >= 0.0) {
            return bad(format!("c must be a finite number >= 0, got {}", self.c));
        }
        if self.trees == 0 || self.trees > MAX_TREES {
            return bad(format!(
                "trees must be in [1, {MAX_TREES}], got {}",
                self.trees
            ));
        }
        if !(self.discount.is_finite() && (0.0..=1.0).contains(&self.discount)) {
            return bad(format!("discount must be in [0, 1], got {}", self.discount));
        }
        if !(self.overlap_weight.is_finite() && self.overlap_weight >= 0.0) {
            return bad(format!(
                "overlap_weight must be a finite number >= 0, got {}",
                self.overlap_weight
            ));
        }
        for (name, v) in [
            ("terminal_cpr", Some(self.terminal_cpr)),
            ("cleanup_cpr", self.cleanup_cpr),
        ] {
            if let Some(v) = v {
                if !(v.is_finite() && (0.0..=1.0).contains(&v)) {
                    return bad(format!("{name} must be in [0, 1], got {v}"));
                }
            }
        }
        if self.joint_limit == 0 {
            return bad("joint_limit must be >= 1".into());
        }
        Ok(())
    }
}

/// What one decision found.
#[derive(Clone, Debug, PartialEq)]
pub struct Decision {
    /// One action index per robot.
    pub actions: Vec<usize>,
    pub iterations: u32,
    pub nodes: usize,
    pub max_depth: u32,
    /// Root visits summed over trees: per joint action (joint trees) or per
    /// robot and action, robot-major (decoupled trees).
    pub root_visits: Vec<u32>,
    /// Mean backed-up value of the chosen action (CPR gain less overlap).
    pub expected_gain: f64,
    pub seconds: f64,
    /// "joint", "decoupled" or "cleanup".
    pub phase: &'static str,
    /// Nodes kept from the previous decision's trees.
    pub reused: usize,
    /// Approximate bytes the trees hold.
    pub tree_bytes: usize,
    /// The most visited line of joint actions from the root (of the first
    /// tree), starting with `actions`.
    pub line: Vec<Vec<usize>>,
}

const NONE: u32 = u32::MAX;
/// Most children a joint node may have; larger joint spaces are searched
/// decoupled whatever the mode asks.
pub const MAX_JOINT: usize = 4096;
/// Most root-parallel trees.
pub const MAX_TREES: usize = 64;

/// The legal action indices of every robot.
#[derive(Clone, Debug)]
struct Legal(Vec<Vec<u8>>);

impl Legal {
    fn of(world: &World) -> Legal {
        let a = world.config().action_set.size();
        let mut mask = vec![0i8; world.n_robots() * a];
        world.masks(&mut mask);
        Legal(
            mask.chunks(a)
                .map(|m| (0..a as u8).filter(|&i| m[i as usize] == 1).collect())
                .collect(),
        )
    }

    /// Number of joint actions, if it fits in `limit`.
    fn joint_size(&self, limit: usize) -> Option<usize> {
        self.0.iter().try_fold(1usize, |acc, l| {
            acc.checked_mul(l.len()).filter(|&n| n <= limit)
        })
    }

    /// Mixed-radix decoding of joint index `j`, robot 0 fastest.
    fn decode(&self, mut j: usize) -> Vec<u8> {
        self.0
            .iter()
            .map(|l| {
                let k = (j % l.len()) as u8;
                j /= l.len();
                k
            })
            .collect()
    }

    fn encode(&self, picks: &[u8]) -> usize {
        picks
            .iter()
            .zip(&self.0)
            .rev()
            .fold(0, |acc, (&k, l)| acc * l.len() + k as usize)
    }

    /// Action indices of a pick (indices into each robot's legal list).
    fn actions(&self, picks: &[u8]) -> Vec<usize> {
        picks
            .iter()
            .zip(&self.0)
            .map(|(&k, l)| l[k as usize] as usize)
            .collect()
    }
}

/// A node's outgoing edges.
enum Edges {
    Joint {
        children: Vec<u32>,
        untried: u32,
    },
    /// Per robot per legal action: (visits, value); children by pick.
    Decoupled {
        stats: Vec<Vec<(u32, f64)>>,
        children: Vec<(Vec<u8>, u32)>,
    },
    /// A finished or terminal world.
    Leaf,
}

struct Node {
    world: World,
    legal: Legal,
    edges: Edges,
    parent: u32,
    /// Picks (legal-list indices per robot) that led here from the parent.
    via: Vec<u8>,
    visits: u32,
    value: f64,
    depth: u32,
}

struct Tree {
    nodes: Vec<Node>,
    lo: f64,
    hi: f64,
}

fn make_node(world: World, parent: u32, via: Vec<u8>, depth: u32, cfg: &MctsConfig) -> Node {
    let legal = if world.done() {
        Legal(vec![])
    } else {
        Legal::of(&world)
    };
    let joint = match cfg.mode {
        TreeMode::Joint => legal.joint_size(MAX_JOINT),
        TreeMode::Decoupled => None,
        TreeMode::Auto => legal.joint_size(cfg.joint_limit.min(MAX_JOINT)),
    };
    let edges = if world.done() {
        Edges::Leaf
    } else if let Some(n) = joint {
        Edges::Joint {
            children: vec![NONE; n],
            untried: 0,
        }
    } else {
        Edges::Decoupled {
            stats: legal.0.iter().map(|l| vec![(0, 0.0); l.len()]).collect(),
            children: Vec::new(),
        }
    };
    Node {
        world,
        legal,
        edges,
        parent,
        via,
        visits: 0,
        value: 0.0,
        depth,
    }
}

impl Tree {
    fn new(root: &World, cfg: &MctsConfig) -> Tree {
        Tree {
            nodes: vec![make_node(root.clone(), NONE, vec![], 0, cfg)],
            lo: f64::INFINITY,
            hi: f64::NEG_INFINITY,
        }
    }

    fn norm(&self, value: f64) -> f64 {
        if self.hi > self.lo {
            (value - self.lo) / (self.hi - self.lo)
        } else {
            0.5
        }
    }

    fn ucb(&self, c: f64, parent_visits: u32, visits: u32, value: f64) -> f64 {
        self.norm(value / visits as f64)
            + c * ((parent_visits.max(1) as f64).ln() / visits as f64).sqrt()
    }

    fn terminal(&self, cfg: &MctsConfig, i: usize) -> bool {
        let n = &self.nodes[i];
        matches!(n.edges, Edges::Leaf)
            || (n.world.cpr() >= cfg.terminal_cpr && n.visits >= cfg.terminal_visits)
    }

    /// Either an existing child to descend into, or picks to expand.
    fn choose(&self, cfg: &MctsConfig, i: usize) -> std::result::Result<usize, Vec<u8>> {
        let node = &self.nodes[i];
        match &node.edges {
            Edges::Joint { children, untried } => {
                if (*untried as usize) < children.len() {
                    return Err(node.legal.decode(*untried as usize));
                }
                let mut best = (f64::NEG_INFINITY, 0usize);
                for &ch in children {
                    let c = &self.nodes[ch as usize];
                    let u = self.ucb(cfg.c, node.visits, c.visits, c.value);
                    if u > best.0 {
                        best = (u, ch as usize);
                    }
                }
                Ok(best.1)
            }
            Edges::Decoupled { stats, children } => {
                let picks: Vec<u8> = stats
                    .iter()
                    .map(|s| {
                        if let Some(k) = s.iter().position(|&(v, _)| v == 0) {
                            return k as u8;
                        }
                        let mut best = (f64::NEG_INFINITY, 0u8);
                        for (k, &(v, val)) in s.iter().enumerate() {
                            let u = self.ucb(cfg.c, node.visits, v, val);
                            if u > best.0 {
                                best = (u, k as u8);
                            }
                        }
                        best.1
                    })
                    .collect();
                match children.iter().find(|(p, _)| *p == picks) {
                    Some(&(_, ch)) => Ok(ch as usize),
                    None => Err(picks),
                }
            }
            Edges::Leaf => unreachable!("terminal nodes are not chosen from"),
        }
    }

    fn expand(&mut self, cfg: &MctsConfig, i: usize, picks: Vec<u8>) -> Result<usize> {
        let actions = self.nodes[i].legal.actions(&picks);
        let mut world = self.nodes[i].world.clone();
        world.step(&actions)?;
        let child = self.nodes.len() as u32;
        let depth = self.nodes[i].depth + 1;
        let encoded = self.nodes[i].legal.encode(&picks);
        match &mut self.nodes[i].edges {
            Edges::Joint { children, untried } => {
                children[encoded] = child;
                *untried += 1;
            }
            Edges::Decoupled { children, .. } => children.push((picks.clone(), child)),
            Edges::Leaf => unreachable!("terminal nodes are not expanded"),
        }
        self.nodes
            .push(make_node(world, i as u32, picks, depth, cfg));
        Ok(child as usize)
    }

    fn iterate(&mut self, cfg: &MctsConfig, rng: &mut Rng, root: &RootValue) -> Result<()> {
        let mut i = 0;
        while !self.terminal(cfg, i) {
            match self.choose(cfg, i) {
                Ok(child) => i = child,
                Err(picks) => {
                    i = self.expand(cfg, i, picks)?;
                    break;
                }
            }
        }
        let value = root.value(&self.nodes[i].world, cfg, rng)?;
        self.lo = self.lo.min(value);
        self.hi = self.hi.max(value);
        let mut at = i;
        loop {
            let parent = self.nodes[at].parent;
            let via = std::mem::take(&mut self.nodes[at].via);
            let node = &mut self.nodes[at];
            node.visits += 1;
            node.value += value;
            if parent == NONE {
                break;
            }
            if let Edges::Decoupled { stats, .. } = &mut self.nodes[parent as usize].edges {
                for (robot, &k) in via.iter().enumerate() {
                    stats[robot][k as usize].0 += 1;
                    stats[robot][k as usize].1 += value;
                }
            }
            self.nodes[at].via = via;
            at = parent as usize;
        }
        Ok(())
    }

    /// The most visited line below the root's child for `picks`.
    fn line_after(&self, picks: &[u8]) -> Vec<Vec<usize>> {
        let mut out = Vec::new();
        let mut at = self.child(0, picks);
        while let Some(i) = at {
            let node = &self.nodes[i];
            let next: Option<Vec<u8>> = match &node.edges {
                Edges::Joint { children, .. } => children
                    .iter()
                    .enumerate()
                    .filter(|(_, &c)| c != NONE)
                    .max_by(|a, b| {
                        self.nodes[*a.1 as usize]
                            .visits
                            .cmp(&self.nodes[*b.1 as usize].visits)
                            .then(b.0.cmp(&a.0))
                    })
                    .map(|(j, _)| node.legal.decode(j)),
                Edges::Decoupled { stats, .. } => Some(
                    stats
                        .iter()
                        .map(|s| {
                            (0..s.len())
                                .max_by(|&a, &b| s[a].0.cmp(&s[b].0).then(b.cmp(&a)))
                                .unwrap_or(0) as u8
                        })
                        .collect(),
                ),
                Edges::Leaf => None,
            };
            let Some(p) = next.filter(|_| node.visits >= 2) else {
                break;
            };
            match self.child(i, &p) {
                Some(c) => {
                    out.push(node.legal.actions(&p));
                    at = Some(c);
                }
                None => break,
            }
        }
        out
    }

    /// The child of node `i` reached by `picks`.
    fn child(&self, i: usize, picks: &[u8]) -> Option<usize> {
        let node = &self.nodes[i];
        let c = match &node.edges {
            Edges::Joint { children, .. } => children[node.legal.encode(picks)],
            Edges::Decoupled { children, .. } => children
                .iter()
                .find(|(p, _)| p == picks)
                .map_or(NONE, |c| c.1),
            Edges::Leaf => NONE,
        };
        (c != NONE).then_some(c as usize)
    }

    /// The subtree under the root's child reached by `actions`, if its world
    /// is `world`.
    fn reroot(mut self, actions: &[usize], world: &World) -> Option<Tree> {
        let root = &self.nodes[0];
        if root.legal.0.len() != actions.len() {
            return None;
        }
        let picks: Option<Vec<u8>> = actions
            .iter()
            .zip(&root.legal.0)
            .map(|(&a, l)| l.iter().position(|&x| x as usize == a).map(|k| k as u8))
            .collect();
        let child = self.child(0, &picks?)?;
        if !self.nodes[child].world.same_state(world) {
            return None;
        }
        // Kept values stay as measured from the old root, so they include
        // the gain of the step just taken: the reused line starts ahead of
        // fresh alternatives. Measuring them from the new root instead made
        // the team re-decide more and cover slower (warehouse seeds 0-9: 71
        // steps to 100 % instead of 65, and worse than random after 30
        // steps in the test below), so the commitment is kept on purpose.
        // Copy the subtree breadth first, renumbering as we go.
        let mut map = vec![NONE; self.nodes.len()];
        let mut order = vec![child];
        map[child] = 0;
        let mut head = 0;
        while head < order.len() {
            let i = order[head];
            head += 1;
            let kids: Vec<u32> = match &self.nodes[i].edges {
                Edges::Joint { children, .. } => {
                    children.iter().copied().filter(|&c| c != NONE).collect()
                }
                Edges::Decoupled { children, .. } => children.iter().map(|c| c.1).collect(),
                Edges::Leaf => vec![],
            };
            for k in kids {
                map[k as usize] = order.len() as u32;
                order.push(k as usize);
            }
        }
        let mut slots: Vec<Option<Node>> = self.nodes.drain(..).map(Some).collect();
        let mut nodes = Vec::with_capacity(order.len());
        for (new, &old) in order.iter().enumerate() {
            let mut n = slots[old].take().expect("each node is copied once");
            n.parent = if new == 0 {
                NONE
            } else {
                map[n.parent as usize]
            };
            n.depth = n.depth.saturating_sub(1);
            match &mut n.edges {
                Edges::Joint { children, .. } => children
                    .iter_mut()
                    .filter(|c| **c != NONE)
                    .for_each(|c| *c = map[*c as usize]),
                Edges::Decoupled { children, .. } => {
                    children.iter_mut().for_each(|c| c.1 = map[c.1 as usize])
                }
                Edges::Leaf => {}
            }
            nodes.push(n);
        }
        Some(Tree {
            nodes,
            lo: self.lo,
            hi: self.hi,
        })
    }
}

/// What values are measured from: the root's CPR and shared sweeps.
struct RootValue {
    cpr: f64,
    shared: u32,
    coverable: f64,
}

impl RootValue {
    fn of(world: &World) -> RootValue {
        RootValue {
            cpr: world.cpr(),
            shared: world.shared_sweeps(),
            coverable: world.coverage().n_coverable().max(1) as f64,
        }
    }

    /// CPR gained from the root to the end of a rollout from `leaf`, less
    /// the overlap penalty.
    fn value(&self, leaf: &World, cfg: &MctsConfig, rng: &mut Rng) -> Result<f64> {
        let (gain, end) = rollout(leaf, cfg, rng)?;
        let shared = end.map_or(leaf.shared_sweeps(), |w| w.shared_sweeps());
        let overlap =
            cfg.overlap_weight * shared.saturating_sub(self.shared) as f64 / self.coverable;
        Ok(leaf.cpr() - self.cpr + gain - overlap)
    }
}

/// Discounted CPR gain of a few steps of the light policy, and the world it
/// ends in (None when no step was taken).
fn rollout(start: &World, cfg: &MctsConfig, rng: &mut Rng) -> Result<(f64, Option<World>)> {
    if cfg.depth == 0 || start.done() {
        return Ok((0.0, None));
    }
    let set = start.config().action_set;
    let mut world = start.clone();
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
                .map(|k| r.scores[r.order[k] as usize] as f64 + 1e-3)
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
    Ok((total, Some(world)))
}

/// A planner that keeps its trees from one decision to the next.
pub struct Planner {
    cfg: MctsConfig,
    trees: Vec<Tree>,
    last: Option<Vec<usize>>,
}

impl Planner {
    pub fn new(cfg: MctsConfig) -> Result<Planner> {
        cfg.validate()?;
        Ok(Planner {
            cfg,
            trees: Vec::new(),
            last: None,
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
    }

    /// Decides the next joint action for `world`.
    pub fn plan(&mut self, world: &World) -> Result<Decision> {
        let cfg = self.cfg.clone();
        if world.done() {
            return Err(Error::Action("the episode is over; nothing to plan".into()));
        }
        let start = Instant::now();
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
        let turns = count.div_ceil(rayon::current_num_threads().max(1));
        let budget = cfg.time_limit.map(|t| t / turns as f64);
        let done: Vec<Result<u32>> = trees
            .par_iter_mut()
            .enumerate()
            .map(|(k, tree)| {
                let mut rng = Rng::new(Rng::derive(cfg.seed, k as u64));
                let began = Instant::now();
                let mut n = 0;
                while n < per_tree[k] && budget.is_none_or(|t| began.elapsed().as_secs_f64() < t) {
                    tree.iterate(&cfg, &mut rng, &root)?;
                    n += 1;
                }
                Ok(n)
            })
            .collect();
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
fn cleanup(world: &World, start: Instant) -> Decision {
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

/// Sums the trees' root statistics and picks the most visited action
/// (ties: the lower index, i.e. the better-ranked action).
fn decide(
    trees: &[Tree],
    world: &World,
    iterations: u32,
    reused: usize,
    start: Instant,
) -> Decision {
    let root = &trees[0].nodes[0];
    let legal = &root.legal;
    let argmax = |visits: &[u32]| {
        (0..visits.len())
            .max_by(|&a, &b| visits[a].cmp(&visits[b]).then(b.cmp(&a)))
            .unwrap_or(0)
    };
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
            let best = argmax(&visits);
            let gain = if visits[best] > 0 {
                values[best] / visits[best] as f64
            } else {
                0.0
            };
            (legal.decode(best), visits, gain, "joint")
        }
        Edges::Decoupled { stats, .. } => {
            let mut picks = Vec::with_capacity(stats.len());
            let mut flat = Vec::new();
            let mut gain = 0.0;
            for robot in 0..stats.len() {
                let mut visits = vec![0u32; stats[robot].len()];
                let mut values = vec![0f64; stats[robot].len()];
                for t in trees {
                    if let Edges::Decoupled { stats, .. } = &t.nodes[0].edges {
                        for (k, &(v, val)) in stats[robot].iter().enumerate() {
                            visits[k] += v;
                            values[k] += val;
                        }
                    }
                }
                let best = argmax(&visits);
                if visits[best] > 0 {
                    gain += values[best] / visits[best] as f64 / stats.len() as f64;
                }
                picks.push(best as u8);
                flat.extend_from_slice(&visits);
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mixed_radix_round_trips() {
        let legal = Legal(vec![vec![0, 1, 2], vec![0, 1], vec![0, 1, 2]]);
        assert_eq!(legal.joint_size(100), Some(18));
        assert_eq!(legal.joint_size(10), None);
        for j in 0..18 {
            assert_eq!(legal.encode(&legal.decode(j)), j);
        }
        assert_eq!(legal.decode(1), vec![1, 0, 0], "robot 0 varies fastest");
        assert_eq!(legal.actions(&[2, 1, 0]), vec![2, 1, 0]);
    }

    #[test]
    fn unvisited_children_first_then_uct() {
        let t = Tree {
            nodes: vec![],
            lo: 0.0,
            hi: 1.0,
        };
        // Equal means: the less visited child has the larger bound.
        assert!(t.ucb(1.414, 10, 2, 1.0) > t.ucb(1.414, 10, 8, 4.0));
        // Equal visits: the better mean wins.
        assert!(t.ucb(1.414, 10, 5, 4.0) > t.ucb(1.414, 10, 5, 1.0));
        // c = 0 is pure exploitation.
        assert!(t.ucb(0.0, 10, 1, 0.9) > t.ucb(0.0, 10, 9, 0.9 * 9.0 - 0.5));
    }
}
