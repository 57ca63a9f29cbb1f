//! Selection rules. Joint nodes: PUCT with the rankings as prior (Rosin
//! 2011, "Multi-armed bandits with episode context"; Silver et al. 2017,
//! "Mastering the game of Go without human knowledge"). Decoupled nodes:
//! every robot draws its action by regret matching, as in simultaneous-move
//! MCTS (Lanctot, Lisý & Winands 2013, "Monte Carlo Tree Search in
//! Simultaneous Move Games with Applications to Goofspiel"; Hart &
//! Mas-Colell 2000). Each robot's regrets compare what it got with what
//! its other actions would have got against the same teammates, so its
//! statistics follow its own contribution and identical robots drift
//! apart instead of moving in lock-step, which deterministic per-robot UCB
//! did: with equal statistics every robot took the same index, and the
//! shared team value kept their statistics equal.

use super::joint::Legal;
use crate::rng::Rng;
use crate::world::World;

/// An absent child or trie entry.
pub(super) const NONE: u32 = u32::MAX;

/// Each robot's prior over its legal actions: ranking scores, normalised.
/// A small weight falling with rank keeps the order of candidates that
/// score nothing (no uncovered cell in view), so the guidance's best move
/// still leads the prior when every score is zero.
pub(super) fn priors(world: &World, legal: &Legal) -> Vec<Vec<f64>> {
    let set = world.config().action_set;
    world
        .rankings()
        .iter()
        .zip(&legal.0)
        .map(|(r, l)| {
            let ranked = &r.order[..r.n_feasible as usize];
            let raw: Vec<f64> = l
                .iter()
                .map(|&a| {
                    let score = r
                        .candidate(set, a as usize)
                        .map_or(0.0, |c| (r.scores[c] as f64).max(0.0));
                    let rank = (0..r.n_ranked(set))
                        .position(|k| r.action_at(set, k) == a as usize)
                        .unwrap_or(ranked.len());
                    score + 1e-3 / (1 + rank) as f64
                })
                .collect();
            let total: f64 = raw.iter().sum();
            raw.iter().map(|p| p / total).collect()
        })
        .collect()
}

/// The joint prior: the product of the robots' priors, by joint index.
pub(super) fn joint_prior(legal: &Legal, priors: &[Vec<f64>], size: usize) -> Vec<f64> {
    (0..size)
        .map(|j| {
            legal
                .decode(j)
                .iter()
                .zip(priors)
                .map(|(&k, p)| p[k as usize])
                .product()
        })
        .collect()
}

/// PUCT: a normalised mean plus an exploration bonus in proportion to the
/// prior. `parent_visits` is at least one so that at a fresh node the
/// prior alone orders the choices.
pub(super) fn puct(c: f64, q: f64, prior: f64, parent_visits: u32, visits: u32) -> f64 {
    q + c * prior * (parent_visits.max(1) as f64).sqrt() / (1 + visits) as f64
}

/// Index of the largest score, ties drawn uniformly from `rng`: a fixed
/// tie rule sends every robot (or every joint search) to the same index.
pub(super) fn argmax(scores: impl Iterator<Item = f64>, rng: &mut Rng) -> usize {
    let (mut best, mut at, mut ties) = (f64::NEG_INFINITY, 0, 0);
    for (k, s) in scores.enumerate() {
        if s > best {
            (best, at, ties) = (s, k, 1);
        } else if s == best {
            ties += 1;
            if rng.below(ties) == 0 {
                at = k;
            }
        }
    }
    at
}

/// One robot's statistics for one of its actions at a decoupled node.
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct Arm {
    pub(super) visits: u32,
    pub(super) value: f64,
    pub(super) regret: f64,
}

/// A robot's turn given the picks of the robots before it.
pub(super) struct Turn {
    visits: u32,
    value: f64,
    next: Vec<u32>,
}

impl Turn {
    fn new(actions: usize) -> Turn {
        Turn {
            visits: 0,
            value: 0.0,
            next: vec![NONE; actions],
        }
    }
}

/// Exploration mixed into the regret-matching strategy, so that no action
/// is starved of the samples its regret estimate needs.
const GAMMA: f64 = 0.1;

/// A decoupled node's statistics.
pub(super) struct Decoupled {
    /// Per robot per legal action.
    pub(super) arms: Vec<Vec<Arm>>,
    /// The sampled joint actions as a trie, robot by robot, for a final
    /// choice that keeps the robots' moves consistent with each other.
    turns: Vec<Turn>,
    priors: Vec<Vec<f64>>,
}

impl Decoupled {
    pub(super) fn new(priors: Vec<Vec<f64>>) -> Decoupled {
        Decoupled {
            arms: priors
                .iter()
                .map(|p| vec![Arm::default(); p.len()])
                .collect(),
            turns: Vec::new(),
            priors,
        }
    }

    /// Heap bytes of these statistics.
    pub(super) fn bytes(&self) -> usize {
        use std::mem::size_of;
        let arms: usize = self
            .arms
            .iter()
            .map(|a| size_of::<Vec<Arm>>() + a.capacity() * size_of::<Arm>())
            .sum();
        let priors: usize = self
            .priors
            .iter()
            .map(|p| size_of::<Vec<f64>>() + p.capacity() * 8)
            .sum();
        let turns: usize = self.turns.iter().map(|t| t.next.capacity() * 4).sum();
        arms + priors + self.turns.capacity() * size_of::<Turn>() + turns
    }

    /// Regret matching, mixed with uniform exploration. Before any regret
    /// is positive it plays the prior, so a fresh node starts on the
    /// guidance's ranking rather than uniformly.
    fn strategy(&self, robot: usize) -> Vec<f64> {
        let arms = &self.arms[robot];
        let k = arms.len() as f64;
        let positive: f64 = arms.iter().map(|a| a.regret.max(0.0)).sum();
        (0..arms.len())
            .map(|j| {
                let s = if positive > 0.0 {
                    arms[j].regret.max(0.0) / positive
                } else {
                    self.priors[robot][j]
                };
                (1.0 - GAMMA) * s + GAMMA / k
            })
            .collect()
    }

    /// Every robot's pick, drawn from its own strategy.
    pub(super) fn select(&self, rng: &mut Rng) -> Vec<u8> {
        (0..self.arms.len())
            .map(|r| {
                let s = self.strategy(r);
                let mut x = rng.next_f64();
                let mut k = s.len() - 1;
                for (j, p) in s.iter().enumerate() {
                    if x < *p {
                        k = j;
                        break;
                    }
                    x -= p;
                }
                k as u8
            })
            .collect()
    }

    /// Visits and summed values of each action of robot `prefix.len()`,
    /// given the picks of the robots before it; None when that prefix was
    /// never searched.
    pub(super) fn turn(&self, prefix: &[u8]) -> Option<Vec<(u32, f64)>> {
        self.turns.first()?;
        let mut at = 0;
        for &k in prefix {
            match self.turns[at].next[k as usize] {
                NONE => return None,
                n => at = n as usize,
            }
        }
        Some(
            self.turns[at]
                .next
                .iter()
                .map(|&n| match n {
                    NONE => (0, 0.0),
                    n => (self.turns[n as usize].visits, self.turns[n as usize].value),
                })
                .collect(),
        )
    }

    /// Adds a backed-up value (raw, and normalised for the regrets). The
    /// regret update is the sampled one: the value of the action taken,
    /// divided by the probability it had, stands for that action, zero
    /// for the others, and each is compared with the value obtained.
    pub(super) fn backup(&mut self, picks: &[u8], value: f64, normalised: f64) {
        for (robot, &k) in picks.iter().enumerate() {
            let s = self.strategy(robot);
            let arms = &mut self.arms[robot];
            for (j, arm) in arms.iter_mut().enumerate() {
                let sampled = if j == k as usize {
                    normalised / s[j]
                } else {
                    0.0
                };
                arm.regret += sampled - normalised;
            }
            arms[k as usize].visits += 1;
            arms[k as usize].value += value;
        }
        if self.turns.is_empty() {
            self.turns.push(Turn::new(self.priors[0].len()));
        }
        let mut at = 0;
        for (robot, &k) in picks.iter().enumerate() {
            self.turns[at].visits += 1;
            self.turns[at].value += value;
            if self.turns[at].next[k as usize] == NONE {
                let n = self.priors.get(robot + 1).map_or(0, |p| p.len());
                self.turns[at].next[k as usize] = self.turns.len() as u32;
                self.turns.push(Turn::new(n));
            }
            at = self.turns[at].next[k as usize] as usize;
        }
        self.turns[at].visits += 1;
        self.turns[at].value += value;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn puct_trades_mean_against_prior_and_visits() {
        // Equal means and priors: the less visited action has the larger bound.
        assert!(puct(1.4, 0.5, 0.3, 10, 2) > puct(1.4, 0.5, 0.3, 10, 8));
        // Equal visits and means: the larger prior wins.
        assert!(puct(1.4, 0.5, 0.6, 10, 3) > puct(1.4, 0.5, 0.2, 10, 3));
        // c = 0 is pure exploitation.
        assert!(puct(0.0, 0.6, 0.0, 10, 9) > puct(0.0, 0.5, 1.0, 10, 0));
    }

    #[test]
    fn ties_are_drawn_from_the_generator() {
        let mut rng = Rng::new(7);
        let mut seen = [0; 3];
        for _ in 0..300 {
            seen[argmax([1.0, 0.5, 1.0].into_iter(), &mut rng)] += 1;
        }
        assert_eq!(seen[1], 0, "only the largest scores are drawn");
        assert!(seen[0] > 100 && seen[2] > 100, "{seen:?}");
    }
}
