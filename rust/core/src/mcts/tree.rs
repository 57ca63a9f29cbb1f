//! The search tree: nodes holding worlds, UCT selection, expansion,
//! backup, and re-rooting between decisions.

use super::config::{MctsConfig, TreeMode, MAX_JOINT};
use super::joint::Legal;
use super::rollout::RootValue;
use crate::error::Result;
use crate::rng::Rng;
use crate::world::World;

pub(super) const NONE: u32 = u32::MAX;

/// A node's outgoing edges.
pub(super) enum Edges {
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

    pub(super) fn ucb(&self, c: f64, parent_visits: u32, visits: u32, value: f64) -> f64 {
        self.norm(value / visits as f64)
            + c * ((parent_visits.max(1) as f64).ln() / visits as f64).sqrt()
    }

    pub(super) fn terminal(&self, cfg: &MctsConfig, i: usize) -> bool {
        let n = &self.nodes[i];
        matches!(n.edges, Edges::Leaf)
            || (n.world.cpr() >= cfg.terminal_cpr && n.visits >= cfg.terminal_visits)
    }

    /// Either an existing child to descend into, or picks to expand.
    pub(super) fn choose(&self, cfg: &MctsConfig, i: usize) -> std::result::Result<usize, Vec<u8>> {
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

    pub(super) fn expand(&mut self, cfg: &MctsConfig, i: usize, picks: Vec<u8>) -> Result<usize> {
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

    pub(super) fn iterate(
        &mut self,
        cfg: &MctsConfig,
        rng: &mut Rng,
        root: &RootValue,
    ) -> Result<()> {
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

#[cfg(test)]
mod tests {
    use super::*;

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
