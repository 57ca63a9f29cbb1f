//! Monte Carlo Tree Search over joint actions: the reference planner.
//! Joint nodes select by PUCT (Silver et al. 2017, "Mastering the game of
//! Go without human knowledge"); decoupled nodes by per-robot regret
//! matching (Lanctot, Lisý & Winands 2013, "Monte Carlo Tree Search in
//! Simultaneous Move Games with Applications to Goofspiel").
//!
//! Each node holds the world after the joint action that leads to it. An
//! iteration selects down the tree, expands one new child, rolls out a few
//! steps with a light policy (each robot picks among its ranked actions in
//! proportion to their scores), and backs the value up the path: the CPR
//! gained since the root (rollout steps discounted), less a penalty for
//! cells swept twice by different robots. Values are min-max normalised
//! over the tree before selection, so the exploration constant keeps its
//! meaning whatever the scale of the gains.
//!
//! Two tree shapes. `Joint`: a node has one child per joint action (the
//! product of every robot's legal actions); the rankings' scores, as a
//! product over robots, are the PUCT prior, and the decision is the most
//! visited child (ties: the higher mean). `Decoupled`: every robot draws
//! its own action from its regret-matching strategy at each node; the
//! joint action they make is the child, and the decision goes robot by
//! robot, each most visited action given the ones chosen before it. Joint
//! search is exact but grows as 3^N; decoupled grows linearly, and `Auto`
//! picks it when a node would have more than `joint_limit` children.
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
//!
//! Every decision then passes the completion check (`completion`): the
//! guidance is played out to the episode's end from the guidance's move and
//! from the search's, the search's is kept only if it finishes no later,
//! and robot by robot a teammate-fixed playout may swap in a move that
//! finishes sooner. So a planned episode never takes more steps than the
//! guidance alone would. Among the lines that finish no later than the
//! guidance's, one whose robots' paths overlap by at most 15 % is preferred
//! to a sooner one that overlaps more. Steps are deterministic, so the
//! guidance's line from the world a decision leads to is the decided line
//! one step on: the planner keeps it, and the next decision, asked about
//! that world, starts without a playout. An alternative's playout stops
//! at the step from which it can no longer win.

mod completion;
mod config;
mod decision;
mod joint;
mod rollout;
mod selection;
mod tree;

pub use config::{Decision, MctsConfig, TreeMode, MAX_JOINT, MAX_TREES};
pub use decision::{search, Planner};
