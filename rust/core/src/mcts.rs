//! Monte Carlo Tree Search over joint actions: the reference planner.
//!
//! Each node holds the world after its joint action. An iteration selects
//! down the tree by UCT, expands one untried joint action, rolls out a few
//! steps with a light policy, and backs the discounted CPR gain up the
//! path. Values are min-max normalised over the tree before UCT, so the
//! exploration constant keeps its meaning whatever the scale of the gains.
//!
//! Root parallelism: `trees` independent trees, each with its share of the
//! iterations and its own seed, are searched over the thread pool and their
//! root visit counts summed. The trees do not depend on the thread count,
//! so with an iteration budget the decision is identical for any number of
//! threads.

use std::time::Instant;

use rayon::prelude::*;

use crate::error::{Error, Result};
use crate::rng::Rng;
use crate::world::World;

#[derive(Clone, Debug, PartialEq)]
pub struct MctsConfig {
    pub iterations: u32,
    /// Seconds; the search stops at the first iteration past it.
    pub time_limit: f64,
    /// UCT exploration constant on normalised values.
    pub c: f64,
    /// Root-parallel trees (fixed, so results do not depend on threads).
    pub trees: usize,
    pub seed: u64,
    /// Rollout steps after the expanded node.
    pub depth: u32,
    pub discount: f64,
    /// A node at this CPR with this many visits is not expanded further.
    pub terminal_cpr: f64,
    pub terminal_visits: u32,
}

impl Default for MctsConfig {
    fn default() -> Self {
        MctsConfig {
            iterations: 1200,
            time_limit: 0.75,
            c: std::f64::consts::SQRT_2,
            trees: 2,
            seed: 0,
            depth: 2,
            discount: 0.9,
            terminal_cpr: 0.95,
            terminal_visits: 50,
        }
    }
}

impl MctsConfig {
    pub fn validate(&self) -> Result<()> {
        if self.iterations == 0 {
            return Err(Error::Config("iterations must be >= 1".into()));
        }
        if !(self.time_limit.is_finite() && self.time_limit > 0.0) {
            return Err(Error::Config(format!(
                "time_limit must be a finite number > 0, got {}",
                self.time_limit
            )));
        }
        if !(self.c.is_finite() && self.c >= 0.0) {
            return Err(Error::Config(format!(
                "c must be a finite number >= 0, got {}",
                self.c
            )));
        }
        if self.trees == 0 {
            return Err(Error::Config("trees must be >= 1".into()));
        }
        if !(self.discount.is_finite() && (0.0..=1.0).contains(&self.discount)) {
            return Err(Error::Config(format!(
                "discount must be in [0, 1], got {}",
                self.discount
            )));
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
    /// Visits of each joint action at the root, summed over trees.
    pub root_visits: Vec<u32>,
    /// Mean backed-up value of the chosen joint action (discounted CPR gain).
    pub expected_gain: f64,
    pub seconds: f64,
}

const NONE: u32 = u32::MAX;

struct Node {
    world: World,
    parent: u32,
    children: Vec<u32>,
    untried: u32,
    visits: u32,
    value: f64,
    depth: u32,
}

/// The legal action indices of every robot, and the joint actions they span.
struct JointSpace {
    legal: Vec<Vec<usize>>,
    size: usize,
}

impl JointSpace {
    fn of(world: &World) -> JointSpace {
        let a = world.config().action_set.size();
        let mut mask = vec![0i8; world.n_robots() * a];
        world.masks(&mut mask);
        let legal: Vec<Vec<usize>> = mask
            .chunks(a)
            .map(|m| (0..a).filter(|&i| m[i] == 1).collect())
            .collect();
        let size = legal.iter().map(|l| l.len()).product();
        JointSpace { legal, size }
    }

    /// Mixed-radix decoding of joint action `j`, robot 0 fastest.
    fn actions(&self, mut j: usize) -> Vec<usize> {
        self.legal
            .iter()
            .map(|l| {
                let a = l[j % l.len()];
                j /= l.len();
                a
            })
            .collect()
    }
}

struct Tree {
    nodes: Vec<Node>,
    spaces: Vec<JointSpace>,
    lo: f64,
    hi: f64,
}

impl Tree {
    fn new(root: &World) -> Tree {
        let space = JointSpace::of(root);
        Tree {
            nodes: vec![Node {
                world: root.clone(),
                parent: NONE,
                children: vec![NONE; space.size],
                untried: 0,
                visits: 0,
                value: 0.0,
                depth: 0,
            }],
            spaces: vec![space],
            lo: f64::INFINITY,
            hi: f64::NEG_INFINITY,
        }
    }

    fn terminal(&self, cfg: &MctsConfig, i: usize) -> bool {
        let n = &self.nodes[i];
        n.world.done() || (n.world.cpr() >= cfg.terminal_cpr && n.visits >= cfg.terminal_visits)
    }

    /// UCT child of node `i`; every child exists.
    fn select(&self, cfg: &MctsConfig, i: usize) -> usize {
        let node = &self.nodes[i];
        let ln_n = (node.visits.max(1) as f64).ln();
        let span = if self.hi > self.lo {
            self.hi - self.lo
        } else {
            1.0
        };
        let mut best = (f64::NEG_INFINITY, 0usize);
        for &c in &node.children {
            let ch = &self.nodes[c as usize];
            let q = (ch.value / ch.visits as f64 - self.lo) / span;
            let u = q + cfg.c * (ln_n / ch.visits as f64).sqrt();
            if u > best.0 {
                best = (u, c as usize);
            }
        }
        best.1
    }

    fn iterate(&mut self, cfg: &MctsConfig, rng: &mut Rng, root_cpr: f64) -> Result<()> {
        let mut i = 0;
        loop {
            if self.terminal(cfg, i) {
                break;
            }
            let untried = self.nodes[i].untried as usize;
            if untried < self.spaces[i].size {
                self.nodes[i].untried += 1;
                let actions = self.spaces[i].actions(untried);
                let mut world = self.nodes[i].world.clone();
                world.step(&actions)?;
                let space = if world.done() {
                    JointSpace {
                        legal: vec![],
                        size: 0,
                    }
                } else {
                    JointSpace::of(&world)
                };
                let child = self.nodes.len();
                self.nodes.push(Node {
                    world,
                    parent: i as u32,
                    children: vec![NONE; space.size],
                    untried: 0,
                    visits: 0,
                    value: 0.0,
                    depth: self.nodes[i].depth + 1,
                });
                self.spaces.push(space);
                self.nodes[i].children[untried] = child as u32;
                i = child;
                break;
            }
            i = self.select(cfg, i);
        }
        let value = self.nodes[i].world.cpr() - root_cpr + rollout(&self.nodes[i].world, cfg, rng)?;
        self.lo = self.lo.min(value);
        self.hi = self.hi.max(value);
        let mut at = i as u32;
        while at != NONE {
            let n = &mut self.nodes[at as usize];
            n.visits += 1;
            n.value += value;
            at = n.parent;
        }
        Ok(())
    }
}

/// Discounted CPR gain of a few steps of the light policy: each robot picks
/// among its ranked actions with probability proportional to their scores.
fn rollout(start: &World, cfg: &MctsConfig, rng: &mut Rng) -> Result<f64> {
    if cfg.depth == 0 || start.done() {
        return Ok(0.0);
    }
    let mut world = start.clone();
    let (mut total, mut weight) = (0.0, cfg.discount);
    let mut actions = Vec::with_capacity(world.n_robots());
    for _ in 0..cfg.depth {
        actions.clear();
        for r in world.rankings() {
            let n = (r.n_feasible as usize).clamp(1, 3);
            let scores: Vec<f64> = (0..n)
                .map(|k| r.scores[r.order[k] as usize] as f64 + 1e-3)
                .collect();
            let mut pick = rng.next_f64() * scores.iter().sum::<f64>();
            let mut a = n - 1;
            for (k, s) in scores.iter().enumerate() {
                if pick < *s {
                    a = k;
                    break;
                }
                pick -= s;
            }
            actions.push(a);
        }
        let before = world.cpr();
        world.step(&actions)?;
        total += weight * (world.cpr() - before);
        weight *= cfg.discount;
        if world.done() {
            break;
        }
    }
    Ok(total)
}

/// Searches from `world` and returns the most visited joint action.
pub fn search(world: &World, cfg: &MctsConfig) -> Result<Decision> {
    cfg.validate()?;
    if world.done() {
        return Err(Error::Action("the episode is over; nothing to plan".into()));
    }
    let start = Instant::now();
    let root_cpr = world.cpr();
    let per_tree: Vec<u32> = (0..cfg.trees)
        .map(|k| {
            cfg.iterations / cfg.trees as u32
                + ((k as u32) < cfg.iterations % cfg.trees as u32) as u32
        })
        .collect();
    let trees: Vec<Result<(Tree, u32)>> = (0..cfg.trees)
        .into_par_iter()
        .map(|k| {
            let mut tree = Tree::new(world);
            let mut rng = Rng::new(Rng::derive(cfg.seed, k as u64));
            let mut done = 0;
            while done < per_tree[k] && start.elapsed().as_secs_f64() < cfg.time_limit {
                tree.iterate(cfg, &mut rng, root_cpr)?;
                done += 1;
            }
            Ok((tree, done))
        })
        .collect();
    let space = JointSpace::of(world);
    let mut visits = vec![0u32; space.size];
    let mut values = vec![0f64; space.size];
    let (mut iterations, mut nodes, mut max_depth) = (0, 0, 0);
    for t in trees {
        let (tree, done) = t?;
        iterations += done;
        nodes += tree.nodes.len();
        max_depth = max_depth.max(tree.nodes.iter().map(|n| n.depth).max().unwrap_or(0));
        for (j, &c) in tree.nodes[0].children.iter().enumerate() {
            if c != NONE {
                visits[j] += tree.nodes[c as usize].visits;
                values[j] += tree.nodes[c as usize].value;
            }
        }
    }
    // Most visits; ties go to the lower joint index (the better-ranked actions).
    let best = (0..space.size)
        .max_by(|&a, &b| visits[a].cmp(&visits[b]).then(b.cmp(&a)))
        .unwrap_or(0);
    Ok(Decision {
        actions: space.actions(best),
        iterations,
        nodes,
        max_depth,
        expected_gain: if visits[best] > 0 {
            values[best] / visits[best] as f64
        } else {
            0.0
        },
        root_visits: visits,
        seconds: start.elapsed().as_secs_f64(),
    })
}
