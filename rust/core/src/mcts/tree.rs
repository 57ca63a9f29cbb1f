//! The search tree of Monte Carlo Tree Search (Kocsis & Szepesvári 2006,
//! "Bandit based Monte-Carlo Planning"): nodes in one vector, a world kept
//! only at nodes the search comes back to and within a memory budget,
//! selection by the rules of `selection`, expansion, backup, and
//! re-rooting between decisions.

use std::borrow::Cow;
use std::cmp::Reverse;
use std::collections::HashSet;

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

/// What a node needs once the search comes back to it: its world, its
/// legal actions and its edges. Most nodes of a tree are leaves visited
/// once, so a node gets its body on its second visit, its world replayed
/// by one step from its parent's; a tree then holds a world per inner
/// node instead of one per node.
///
/// Worlds are most of a tree's memory. Past its budget a tree drops the
/// worlds of its least visited nodes (the ones the search is least likely
/// to come back to) and replays them from the nearest ancestor's world
/// when it does: steps are deterministic, so the search is the same, only
/// slower.
pub(super) struct Body {
    /// None once dropped for the budget; the root always has its world.
    pub(super) world: Option<World>,
    pub(super) legal: Legal,
    pub(super) edges: Edges,
    /// Bytes the tree's account holds for the world.
    charged: usize,
}

pub(super) struct Node {
    pub(super) body: Option<Box<Body>>,
    /// The world's CPR and end flag, which the terminal test needs.
    pub(super) cpr: f64,
    pub(super) done: bool,
    pub(super) parent: u32,
    /// Picks (legal-list indices per robot) that led here from the parent.
    pub(super) via: Vec<u8>,
    pub(super) visits: u32,
    pub(super) value: f64,
    pub(super) depth: u32,
}

impl Node {
    fn new(world: &World, parent: u32, via: Vec<u8>, depth: u32) -> Node {
        Node {
            body: None,
            cpr: world.cpr(),
            done: world.done(),
            parent,
            via,
            visits: 0,
            value: 0.0,
            depth,
        }
    }

    /// The world this node's body keeps, if it has a body and the budget
    /// left it its world.
    pub(super) fn kept_world(&self) -> Option<&World> {
        self.body.as_deref().and_then(|b| b.world.as_ref())
    }

    /// Heap and inline bytes this node holds.
    pub(super) fn bytes(&self) -> usize {
        std::mem::size_of::<Node>()
            + self.via.capacity()
            + self.body.as_ref().map_or(0, |b| b.bytes())
    }
}

pub(super) struct Tree {
    pub(super) nodes: Vec<Node>,
    pub(super) lo: f64,
    pub(super) hi: f64,
    /// Bytes of the worlds the bodies keep, and the most they may keep.
    held: usize,
    budget: usize,
}

impl Body {
    pub(super) fn new(world: World, cfg: &MctsConfig) -> Body {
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
        Body {
            world: Some(world),
            legal,
            edges,
            charged: 0,
        }
    }

    fn bytes(&self) -> usize {
        use std::mem::size_of;
        let legal: usize = self
            .legal
            .0
            .iter()
            .map(|l| size_of::<Vec<u8>>() + l.capacity())
            .sum();
        let edges = match &self.edges {
            Edges::Joint { children, prior } => children.capacity() * 4 + prior.capacity() * 8,
            Edges::Decoupled { stats, children } => {
                stats.bytes()
                    + children.capacity() * size_of::<(Vec<u8>, u32)>()
                    + children.iter().map(|c| c.0.capacity()).sum::<usize>()
            }
            Edges::Leaf => 0,
        };
        // own_bytes counts the world inline, as the body holds it.
        let world = self
            .world
            .as_ref()
            .map_or(0, |w| w.own_bytes() - size_of::<World>());
        size_of::<Body>() + world + legal + edges
    }
}

impl Tree {
    pub(super) fn new(root: &World, cfg: &MctsConfig) -> Tree {
        Tree {
            nodes: Vec::new(),
            lo: f64::INFINITY,
            hi: f64::NEG_INFINITY,
            held: 0,
            budget: 0,
        }
        .restart(root, cfg)
    }

    /// This tree emptied and started again at `root`, its node slots kept.
    pub(super) fn restart(mut self, root: &World, cfg: &MctsConfig) -> Tree {
        let mut node = Node::new(root, NONE, vec![], 0);
        node.body = Some(Box::new(Body::new(root.clone(), cfg)));
        self.nodes.clear();
        self.nodes.push(node);
        (self.lo, self.hi) = (f64::INFINITY, f64::NEG_INFINITY);
        let budget = cfg.tree_budget(root.n_robots(), root.config().action_set);
        (self.held, self.budget) = (0, budget);
        self
    }

    /// The body of a node that has one (the root, and nodes visited twice).
    pub(super) fn body(&self, i: usize) -> &Body {
        self.nodes[i]
            .body
            .as_deref()
            .expect("the node has its body")
    }

    /// The world of node `i`: kept in its body, or replayed from the
    /// nearest ancestor's that is.
    pub(super) fn world(&self, i: usize) -> Result<Cow<'_, World>> {
        let mut path = Vec::new();
        let mut at = i;
        let base = loop {
            if let Some(w) = self.nodes[at].kept_world() {
                break w;
            }
            path.push(at);
            at = self.nodes[at].parent as usize;
        };
        if path.is_empty() {
            return Ok(Cow::Borrowed(base));
        }
        let mut world = base.clone();
        for &c in path.iter().rev() {
            let parent = self.body(self.nodes[c].parent as usize);
            world.step(&parent.legal.actions(&self.nodes[c].via))?;
        }
        Ok(Cow::Owned(world))
    }

    /// Gives node `i` its body, its world replayed from its parent's (or
    /// the nearest kept ancestor's), dropping others' past the budget.
    fn materialise(&mut self, cfg: &MctsConfig, i: usize) -> Result<()> {
        if self.nodes[i].body.is_some() {
            return Ok(());
        }
        let world = self.world(i)?.into_owned();
        let charged = self.charge(i, &world);
        let mut body = Body::new(world, cfg);
        body.charged = charged;
        self.nodes[i].body = Some(Box::new(body));
        self.held += charged;
        if self.held > self.budget {
            self.shed(i);
        }
        Ok(())
    }

    /// Bytes that keeping `world` at node `i` adds: the world, and the
    /// parts of its guidance fields its nearest kept ancestor's world does
    /// not share.
    fn charge(&self, i: usize, world: &World) -> usize {
        let mut shared = Vec::new();
        let mut at = self.nodes[i].parent;
        while at != NONE {
            if let Some(w) = self.nodes[at as usize].kept_world() {
                w.field_parts(|ptr, _| shared.push(ptr));
                break;
            }
            at = self.nodes[at as usize].parent;
        }
        let mut bytes = world.own_bytes();
        world.field_parts(|ptr, b| {
            if !shared.contains(&ptr) {
                bytes += b;
            }
        });
        bytes
    }

    /// Drops the worlds of the least visited nodes (the deepest first
    /// among equals; never the root's, nor that of `busy`, which the
    /// search is at) until a quarter of the budget is free again, so that
    /// dropping runs once per many new bodies.
    fn shed(&mut self, busy: usize) {
        let mut kept: Vec<usize> = (1..self.nodes.len())
            .filter(|&i| i != busy && self.nodes[i].kept_world().is_some())
            .collect();
        kept.sort_unstable_by_key(|&i| {
            (
                self.nodes[i].visits,
                Reverse(self.nodes[i].depth),
                Reverse(i),
            )
        });
        let goal = self.budget / 4 * 3;
        for i in kept {
            if self.held <= goal {
                break;
            }
            let body = self.nodes[i]
                .body
                .as_deref_mut()
                .expect("kept worlds have bodies");
            body.world = None;
            self.held -= std::mem::take(&mut body.charged);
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
        n.done || (n.cpr >= cfg.terminal_cpr && n.visits >= cfg.terminal_visits)
    }

    /// Either an existing child to descend into, or picks to expand.
    pub(super) fn choose(
        &self,
        cfg: &MctsConfig,
        i: usize,
        rng: &mut Rng,
    ) -> std::result::Result<usize, Vec<u8>> {
        let node = &self.nodes[i];
        let body = self.body(i);
        match &body.edges {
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
                    NONE => Err(body.legal.decode(j)),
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

    /// Adds the child of node `i` reached by `picks`; returns it and its
    /// world, which the caller rolls out from.
    pub(super) fn expand(&mut self, i: usize, picks: Vec<u8>) -> Result<(usize, World)> {
        let mut world = self.world(i)?.into_owned();
        world.step(&self.body(i).legal.actions(&picks))?;
        let child = self.nodes.len() as u32;
        let depth = self.nodes[i].depth + 1;
        let body = self.nodes[i]
            .body
            .as_deref_mut()
            .expect("expanded nodes have bodies");
        let encoded = body.legal.encode(&picks);
        match &mut body.edges {
            Edges::Joint { children, .. } => children[encoded] = child,
            Edges::Decoupled { children, .. } => children.push((picks.clone(), child)),
            Edges::Leaf => unreachable!("terminal nodes are not expanded"),
        }
        self.nodes.push(Node::new(&world, i as u32, picks, depth));
        Ok((child as usize, world))
    }

    pub(super) fn iterate(
        &mut self,
        cfg: &MctsConfig,
        rng: &mut Rng,
        root: &RootValue,
    ) -> Result<()> {
        let mut i = 0;
        let leaf = loop {
            self.materialise(cfg, i)?;
            if self.terminal(cfg, i) {
                break self.world(i)?.into_owned();
            }
            match self.choose(cfg, i, rng) {
                Ok(child) => i = child,
                Err(picks) => {
                    let (child, world) = self.expand(i, picks)?;
                    i = child;
                    break world;
                }
            }
        };
        let value = root.value(leaf, cfg, rng)?;
        self.lo = self.lo.min(value);
        self.hi = self.hi.max(value);
        let normalised = self.norm(value);
        let mut at = i;
        loop {
            let parent = self.nodes[at].parent;
            let node = &mut self.nodes[at];
            node.visits += 1;
            node.value += value;
            if parent == NONE {
                break;
            }
            let via = std::mem::take(&mut self.nodes[at].via);
            if let Some(Body {
                edges: Edges::Decoupled { stats, .. },
                ..
            }) = self.nodes[parent as usize].body.as_deref_mut()
            {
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
            let Some(body) = node.body.as_deref().filter(|_| node.visits >= 2) else {
                break;
            };
            let next: Option<Vec<u8>> = match &body.edges {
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
                    .map(|(j, _)| body.legal.decode(j)),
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
            let Some(p) = next else {
                break;
            };
            match self.child(i, &p) {
                Some(c) => {
                    out.push(body.legal.actions(&p));
                    at = Some(c);
                }
                None => break,
            }
        }
        out
    }

    /// The child of node `i` reached by `picks`.
    pub(super) fn child(&self, i: usize, picks: &[u8]) -> Option<usize> {
        let body = self.nodes[i].body.as_deref()?;
        let c = match &body.edges {
            Edges::Joint { children, .. } => children[body.legal.encode(picks)],
            Edges::Decoupled { children, .. } => children
                .iter()
                .find(|(p, _)| p == picks)
                .map_or(NONE, |c| c.1),
            Edges::Leaf => NONE,
        };
        (c != NONE).then_some(c as usize)
    }

    /// The expanded children of node `i`.
    fn children(&self, i: usize) -> Vec<u32> {
        match self.nodes[i].body.as_deref().map(|b| &b.edges) {
            Some(Edges::Joint { children, .. }) => {
                children.iter().copied().filter(|&c| c != NONE).collect()
            }
            Some(Edges::Decoupled { children, .. }) => children.iter().map(|c| c.1).collect(),
            Some(Edges::Leaf) | None => vec![],
        }
    }

    /// The subtree under the root's child reached by `actions` if its world
    /// is `world`, else this tree restarted at `world`.
    pub(super) fn reroot(
        mut self,
        cfg: &MctsConfig,
        actions: &[usize],
        world: &World,
    ) -> Result<Tree> {
        let root = self.body(0);
        if root.legal.0.len() != actions.len() {
            return Ok(self.restart(world, cfg));
        }
        let picks: Option<Vec<u8>> = actions
            .iter()
            .zip(&root.legal.0)
            .map(|(&a, l)| l.iter().position(|&x| x as usize == a).map(|k| k as u8))
            .collect();
        let Some(child) = picks.and_then(|p| self.child(0, &p)) else {
            return Ok(self.restart(world, cfg));
        };
        self.materialise(cfg, child)?;
        // The new root keeps its world whatever the budget dropped.
        if self.body(child).world.is_none() {
            let kept = self.world(child)?.into_owned();
            let body = self.nodes[child].body.as_deref_mut().expect("materialised");
            body.charged = kept.own_bytes();
            body.world = Some(kept);
        }
        if !self.world(child)?.same_state(world) {
            return Ok(self.restart(world, cfg));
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
            for k in self.children(i) {
                map[k as usize] = order.len() as u32;
                order.push(k as usize);
            }
        }
        // The kept nodes go back into the same vector, so that its slots
        // serve the next decision without a new allocation.
        let mut slots: Vec<Option<Node>> = self.nodes.drain(..).map(Some).collect();
        for (new, &old) in order.iter().enumerate() {
            let mut n = slots[old].take().expect("each node is copied once");
            n.parent = if new == 0 {
                NONE
            } else {
                map[n.parent as usize]
            };
            n.depth = n.depth.saturating_sub(1);
            match n.body.as_deref_mut().map(|b| &mut b.edges) {
                Some(Edges::Joint { children, .. }) => children
                    .iter_mut()
                    .filter(|c| **c != NONE)
                    .for_each(|c| *c = map[*c as usize]),
                Some(Edges::Decoupled { children, .. }) => {
                    children.iter_mut().for_each(|c| c.1 = map[c.1 as usize])
                }
                Some(Edges::Leaf) | None => {}
            }
            self.nodes.push(n);
        }
        self.held = self
            .nodes
            .iter()
            .filter_map(|n| n.body.as_deref())
            .map(|b| b.charged)
            .sum();
        Ok(self)
    }
}

/// Bytes `trees` hold: nodes, bodies and worlds, and the worlds' guidance
/// fields with each shared allocation counted once.
pub(super) fn bytes(trees: &[Tree]) -> usize {
    let mut seen = HashSet::new();
    let mut total = 0;
    for node in trees.iter().flat_map(|t| t.nodes.iter()) {
        total += node.bytes();
        if let Some(w) = node.kept_world() {
            w.field_parts(|ptr, b| {
                if seen.insert(ptr) {
                    total += b;
                }
            });
        }
    }
    total
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Config;
    use crate::episode::env::{Env, EnvSpec};

    fn grown(iterations: usize) -> (Env, MctsConfig, Tree) {
        grown_within(iterations, None)
    }

    fn grown_within(iterations: usize, memory_mb: Option<f64>) -> (Env, MctsConfig, Tree) {
        let spec = EnvSpec {
            scenario: Some("warehouse".into()),
            ..EnvSpec::default()
        };
        let env = Env::new(spec, Config::default(), 4).unwrap();
        let cfg = MctsConfig {
            memory_mb,
            ..MctsConfig::default()
        };
        let mut tree = Tree::new(env.world(), &cfg);
        let (root, mut rng) = (RootValue::of(env.world()), Rng::new(1));
        for _ in 0..iterations {
            tree.iterate(&cfg, &mut rng, &root).unwrap();
        }
        (env, cfg, tree)
    }

    #[test]
    fn worlds_are_kept_only_where_the_search_came_back() {
        let (_, _, tree) = grown(400);
        let mut bodies = 0;
        for (i, n) in tree.nodes.iter().enumerate() {
            assert_eq!(n.body.is_some(), i == 0 || n.visits >= 2, "node {i}");
            bodies += usize::from(n.body.is_some());
        }
        assert!(
            bodies * 3 < tree.nodes.len(),
            "{bodies} bodies in {} nodes",
            tree.nodes.len()
        );
        // A replayed world is the one the expansion stepped to.
        for (i, n) in tree.nodes.iter().enumerate().skip(1) {
            if let Some(kept) = n.kept_world() {
                let parent = tree.body(n.parent as usize);
                let mut world = parent.world.clone().unwrap();
                world.step(&parent.legal.actions(&n.via)).unwrap();
                assert!(world.same_state(kept), "node {i}");
                assert_eq!(world.cpr(), n.cpr);
            }
        }
    }

    #[test]
    fn a_tree_past_its_budget_drops_worlds_and_searches_the_same() {
        let (_, _, roomy) = grown_within(600, Some(1000.0));
        let (_, _, tight) = grown_within(600, Some(0.2));
        let worlds = |t: &Tree| t.nodes.iter().filter(|n| n.kept_world().is_some()).count();
        let (kept, bodies) = (
            worlds(&tight),
            tight.nodes.iter().filter(|n| n.body.is_some()).count(),
        );
        assert_eq!(
            worlds(&roomy),
            bodies,
            "without a tight budget every body keeps its world"
        );
        assert!(kept * 2 < bodies, "{kept} worlds kept of {bodies}");
        assert!(
            tight.held <= tight.budget,
            "{} held of {}",
            tight.held,
            tight.budget
        );
        assert!(bytes(std::slice::from_ref(&tight)) < bytes(std::slice::from_ref(&roomy)));
        // Replayed worlds are the kept ones, so the search took the same turns.
        assert_eq!(roomy.nodes.len(), tight.nodes.len());
        for (i, (a, b)) in roomy.nodes.iter().zip(&tight.nodes).enumerate() {
            assert_eq!(
                (a.visits, a.value, a.parent, &a.via),
                (b.visits, b.value, b.parent, &b.via),
                "node {i}"
            );
            if a.body.is_some() {
                assert!(
                    roomy.world(i).unwrap().same_state(&tight.world(i).unwrap()),
                    "node {i}"
                );
            }
        }
        assert!(tight.body(0).world.is_some(), "the root keeps its world");
    }

    #[test]
    fn rerooting_and_restarting_keep_the_node_slots() {
        let (mut env, cfg, tree) = grown(300);
        let (slots, capacity) = (tree.nodes.as_ptr(), tree.nodes.capacity());
        let picks = tree.body(0).legal.decode(0);
        let actions = tree.body(0).legal.actions(&picks);
        let kept = tree.child(0, &picks).map(|c| tree.nodes[c].visits);
        env.world_mut().step(&actions).unwrap();
        let tree = tree.reroot(&cfg, &actions, env.world()).unwrap();
        assert_eq!(
            (tree.nodes.as_ptr(), tree.nodes.capacity()),
            (slots, capacity)
        );
        assert_eq!(
            Some(tree.nodes[0].visits),
            kept,
            "the played child is the root"
        );
        assert!(tree.nodes[0].body.is_some() && tree.nodes[0].parent == NONE);
        let tree = tree.restart(env.world(), &cfg);
        assert_eq!((tree.nodes.as_ptr(), tree.nodes.len()), (slots, 1));
        assert_eq!(tree.nodes[0].visits, 0);
    }
}
