//! Joint actions of the team as one multi-agent MDP (Boutilier 1996,
//! "Planning, learning and coordination in multiagent decision
//! processes"): mixed-radix numbers over every robot's legal actions.

use crate::world::World;

/// The legal action indices of every robot.
#[derive(Clone, Debug)]
pub(super) struct Legal(pub(super) Vec<Vec<u8>>);

impl Legal {
    pub(super) fn of(world: &World) -> Legal {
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
    pub(super) fn joint_size(&self, limit: usize) -> Option<usize> {
        self.0.iter().try_fold(1usize, |acc, l| {
            acc.checked_mul(l.len()).filter(|&n| n <= limit)
        })
    }

    /// Mixed-radix decoding of joint index `j`, robot 0 fastest.
    pub(super) fn decode(&self, mut j: usize) -> Vec<u8> {
        self.0
            .iter()
            .map(|l| {
                let k = (j % l.len()) as u8;
                j /= l.len();
                k
            })
            .collect()
    }

    pub(super) fn encode(&self, picks: &[u8]) -> usize {
        picks
            .iter()
            .zip(&self.0)
            .rev()
            .fold(0, |acc, (&k, l)| acc * l.len() + k as usize)
    }

    /// Action indices of a pick (indices into each robot's legal list).
    pub(super) fn actions(&self, picks: &[u8]) -> Vec<usize> {
        picks
            .iter()
            .zip(&self.0)
            .map(|(&k, l)| l[k as usize] as usize)
            .collect()
    }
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
}
