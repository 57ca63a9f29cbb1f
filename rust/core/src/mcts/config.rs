//! Settings of the PUCT tree search (Silver et al. 2017, "Mastering the
//! game of Go without human knowledge") and what a decision reports.

use std::time::Instant;

use crate::config::ActionSet;
use crate::error::{Error, Result};
use crate::world::World;

/// Most children a joint node may have; larger joint spaces are searched
/// decoupled whatever the mode asks.
pub const MAX_JOINT: usize = 4096;
/// Most root-parallel trees.
pub const MAX_TREES: usize = 64;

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
    /// PUCT exploration constant on normalised values (joint nodes;
    /// decoupled nodes explore through their regret-matching mixture).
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
    /// Play the guidance out to the end before departing from its move, and
    /// refine the move robot by robot by playouts (see `completion`).
    pub finish_check: bool,
    /// Most megabytes of worlds the trees keep (None: 1 plus 1 per robot,
    /// at most [`DEFAULT_MEMORY_CAP_MB`], less [`RAW_STATS_MB`] for two or
    /// more robots on the raw action set).
    /// Past it the least visited nodes' worlds are dropped and replayed
    /// from an ancestor's when the search comes back: decisions stay the
    /// same, they only take longer.
    pub memory_mb: Option<f64>,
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
            reuse: false,
            replan_components: Some(5),
            cleanup_cpr: Some(0.95),
            finish_check: true,
            memory_mb: None,
        }
    }
}

/// The default budget's ceiling, MB of worlds. Beside its worlds a search
/// holds nodes and the worlds it steps (about 1.3 MB with eight robots on
/// the maze), so the ceiling keeps a team of eight within 10 MB; larger
/// teams' trees stay far below it at 1,200 iterations.
pub const DEFAULT_MEMORY_CAP_MB: f64 = 8.0;
/// What the default budget leaves out for a team of two or more robots on
/// the raw action set, MB: their decoupled statistics, 15 arms per robot at
/// every node, take about this much more than `top3`'s at 1,200 iterations
/// (three robots, every scenario and both sensors: 5.3-5.5 MB on the full
/// budget, 4.4-4.6 MB with this cut, for 0.8 % more instructions). The rule
/// goes by team size, standing in for "searched decoupled by default": one
/// robot searches its 15 moves jointly and keeps the full budget.
pub const RAW_STATS_MB: f64 = 1.0;

impl MctsConfig {
    /// Bytes of worlds one of the trees may keep for `robots` robots
    /// choosing from `set`.
    pub fn tree_budget(&self, robots: usize, set: ActionSet) -> usize {
        let mb = self.memory_mb.unwrap_or_else(|| {
            let worlds = (1.0 + robots as f64).min(DEFAULT_MEMORY_CAP_MB);
            match set {
                ActionSet::Raw if robots > 1 => worlds - RAW_STATS_MB,
                _ => worlds,
            }
        });
        (mb * 1e6 / self.trees as f64) as usize
    }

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
        if let Some(m) = self.memory_mb {
            if !(m.is_finite() && m > 0.0) {
                return bad(format!(
                    "memory_mb must be a finite number > 0 or None, got {m}"
                ));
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
    /// "joint", "decoupled", "cleanup" or "unstick".
    pub phase: &'static str,
    /// Nodes kept from the previous decision's trees.
    pub reused: usize,
    /// Bytes the trees hold: nodes, bodies, worlds and their guidance
    /// fields (each shared allocation once).
    pub tree_bytes: usize,
    /// The most visited line of joint actions from the root (of the first
    /// tree), starting with `actions`; `actions` alone when the completion
    /// check kept the guidance's move.
    pub line: Vec<Vec<usize>>,
    /// The step at which the episode reaches its target if `actions` are
    /// played and then the guidance (None: it would not within
    /// `max_cycles`, or the decision was not checked).
    pub finish: Option<u32>,
    /// Whose move `actions` is: "search" (the tree's, which the completion
    /// check found to finish no later than the guidance's), "guidance"
    /// (the guidance's: the tree's finished later, or no search ran) or
    /// "rollout" (a robot-by-robot playout found one that finishes sooner).
    pub choice: &'static str,
}

impl Decision {
    /// Each robot's best-ranked action, unsearched (the clean-up phase's
    /// decision).
    pub fn cleanup(world: &World, start: Instant) -> Decision {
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
            finish: None,
            choice: "guidance",
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_default_budget_grows_with_the_team_up_to_its_ceiling() {
        let cfg = MctsConfig::default();
        let per_tree = |mb: f64| (mb * 1e6 / cfg.trees as f64) as usize;
        let top3 = |n: usize| cfg.tree_budget(n, ActionSet::Top3);
        assert_eq!(top3(3), per_tree(4.0));
        assert_eq!(top3(7), per_tree(8.0));
        assert_eq!(top3(8), per_tree(DEFAULT_MEMORY_CAP_MB));
        assert_eq!(top3(16), per_tree(DEFAULT_MEMORY_CAP_MB));
        let raw = |n: usize| cfg.tree_budget(n, ActionSet::Raw);
        assert_eq!(raw(1), top3(1), "one robot searches jointly");
        assert_eq!(raw(2), per_tree(3.0 - RAW_STATS_MB));
        assert_eq!(raw(3), per_tree(4.0 - RAW_STATS_MB));
        assert_eq!(raw(16), per_tree(DEFAULT_MEMORY_CAP_MB - RAW_STATS_MB));
        let set = MctsConfig {
            memory_mb: Some(30.0),
            ..MctsConfig::default()
        };
        for actions in [ActionSet::Top3, ActionSet::Raw] {
            assert_eq!(
                set.tree_budget(16, actions),
                per_tree(30.0),
                "a set budget is not capped"
            );
        }
    }
}
