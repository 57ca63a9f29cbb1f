//! The search tree of Monte Carlo Tree Search (Kocsis & Szepesvári 2006,
//! "Bandit based Monte-Carlo Planning"): nodes holding worlds, selection
//! by the rules of `selection`, expansion, backup, and re-rooting between
//! decisions.

use super::config::{MctsConfig, TreeMode, MAX_JOINT};
use super::joint::Legal;
use super::rollout::RootValue;
use super::selection::{argmax, joint_prior, priors, puct, Decoupled, NONE};
use crate::error::Result;
use crate::rng::Rng;
use crate::world::World;

/// A node's outgoing edges.
pub(super) enum Edges {
    /// Children by joint index (NONE until expanded) and their prior.
    Joint { children: Vec<u32>, prior: Vec<f64> },
    /// The robots' statistics; children by pick.
    Decoupled {
        stats: Decoupled,
        children: Vec<(Vec<u8>, u32)>,
    },
    /// A finished or terminal world.
    Leaf,
}

pub(super) struct Node {
    pub(super) world: World,
    pub(super) legal: Legal,
    pub(super) edges: Edges,
    pub(super) parent: u32,
    /// Picks (legal-list indices per robot) that led here from the parent.
    pub(super) via: Vec<u8>,
    pub(super) visits: u32,
    pub(super) value: f64,
    pub(super) depth: u32,
}

pub(super) struct Tree {
    pub(super) nodes: Vec<Node>,
    pub(super) lo: f64,
    pub(super) hi: f64,
}

pub(super) fn make_node(
    world: World,
    parent: u32,
    via: Vec<u8>,
    depth: u32,
    cfg: &MctsConfig,
) -> Node {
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
            prior: joint_prior(&legal, &priors(&world, &legal), n),
        }
    } else {
        Edges::Decoupled {
            stats: Decoupled::new(priors(&world, &legal)),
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
    pub(super) fn new(root: &World, cfg: &MctsConfig) -> Tree {
        Tree {
            nodes: vec![make_node(root.clone(), NONE, vec![], 0, cfg)],
            lo: f64::INFINITY,
            hi: f64::NEG_INFINITY,
        }
    }

    pub(super) fn norm(&self, value: f64) -> f64 {
        if self.hi > self.lo {
            (value - self.lo) / (self.hi - self.lo)
        } else {
            0.5
        }
    }

    pub(super) fn terminal(&self, cfg: &MctsConfig, i: usize) -> bool {
        let n = &self.nodes[i];
        matches!(n.edges, Edges::Leaf)
            || (n.world.cpr() >= cfg.terminal_cpr && n.visits >= cfg.terminal_visits)
    }

    /// Either an existing child to descend into, or picks to expand.
    pub(super) fn choose(
        &self,
        cfg: &MctsConfig,
        i: usize,
        rng: &mut Rng,
    ) -> std::result::Result<usize, Vec<u8>> {
        let node = &self.nodes[i];
        match &node.edges {
            Edges::Joint { children, prior } => {
                // Unexpanded children count at the node's own mean (first
                // play urgency), so the prior decides which to try first.
                let fpu = self.norm(node.value / node.visits.max(1) as f64);
                let j = argmax(
                    children.iter().zip(prior).map(|(&ch, &p)| {
                        let (v, q) = match ch {
                            NONE => (0, fpu),
                            _ => {
                                let c = &self.nodes[ch as usize];
                                (c.visits, self.norm(c.value / c.visits as f64))
                            }
                        };
                        puct(cfg.c, q, p, node.visits, v)
                    }),
                    rng,
                );
                match children[j] {
                    NONE => Err(node.legal.decode(j)),
                    ch => Ok(ch as usize),
                }
            }
            Edges::Decoupled { stats, children } => {
                let picks = stats.select(rng);
                match children.iter().find(|(p, _)| *p == picks) {
                    Some(&(_, ch)) => Ok(ch as usize),
                    None => Err(picks),
                }
            }
            Edges::Leaf => unreachable!("terminal nodes are not chosen from"),
        }
    }

    pub(super) fn expand(&mut self, cfg: &MctsConfig, i: usize, picks: Vec<u8>) -> Result<usize> {
        let actions = self.nodes[i].legal.actions(&picks);
        let mut world = self.nodes[i].world.clone();
        world.step(&actions)?;
        let child = self.nodes.len() as u32;
        let depth = self.nodes[i].depth + 1;
        let encoded = self.nodes[i].legal.encode(&picks);
        match &mut self.nodes[i].edges {
            Edges::Joint { children, .. } => children[encoded] = child,
            Edges::Decoupled { children, .. } => children.push((picks.clone(), child)),
            Edges::Leaf => unreachable!("terminal nodes are not expanded"),
        }
        self.nodes
            .push(make_node(world, i as u32, picks, depth, cfg));
        Ok(child as usize)
    }

    pub(super) fn iterate(
        &mut self,
        cfg: &MctsConfig,
        rng: &mut Rng,
        root: &RootValue,
    ) -> Result<()> {
        let mut i = 0;
        while !self.terminal(cfg, i) {
            match self.choose(cfg, i, rng) {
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
        let normalised = self.norm(value);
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
                stats.backup(&via, value, normalised);
            }
            self.nodes[at].via = via;
            at = parent as usize;
        }
        Ok(())
    }

    /// The most visited line below the root's child for `picks`.
    pub(super) fn line_after(&self, picks: &[u8]) -> Vec<Vec<usize>> {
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
                        .arms
                        .iter()
                        .map(|s| {
                            (0..s.len())
                                .max_by(|&a, &b| s[a].visits.cmp(&s[b].visits).then(b.cmp(&a)))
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
    pub(super) fn child(&self, i: usize, picks: &[u8]) -> Option<usize> {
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
    pub(super) fn reroot(mut self, actions: &[usize], world: &World) -> Option<Tree> {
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
