//! Many environments stepped together: what RL training runs on.
//!
//! Environment i is seeded with `Rng::derive(seed, i)`, so env i of a
//! vector seeded s is the single env seeded with that derived seed, step
//! for step. All envs share the static tables (map model, motion table,
//! coverable region) of the first. Stepping runs over the rayon pool; the
//! results do not depend on the number of threads. An env whose episode
//! ended is reset at its next step (Gymnasium's next-step autoreset): that
//! step ignores its actions, returns its first observation, reward 0 and
//! no termination.

use rayon::prelude::*;

use crate::bytes::{self, Reader, Writer};
use crate::config::Config;
use crate::episode::env::{Env, EnvSpec};
use crate::error::{Error, Result};
use crate::obs::encoding::{self, obs_len};
use crate::rng::Rng;
use crate::threads;
use crate::world::guidance::Fields;
use crate::world::ranking::ACTION_FEATURES;

/// Output buffers of a batched step, env-major.
pub struct Outputs<'a> {
    /// num_envs x N x obs_len.
    pub obs: &'a mut [f32],
    /// num_envs x N x actions.
    pub masks: &'a mut [i8],
    /// num_envs x N (the team reward, per robot).
    pub rewards: &'a mut [f32],
    /// num_envs x N.
    pub terminated: &'a mut [bool],
    pub truncated: &'a mut [bool],
}

/// Most envs one batch holds.
pub const MAX_ENVS: usize = 1 << 16;
/// Most bytes of state and output buffers one batch may take: three
/// quarters of a 4 GiB address space, so that a batch the check lets
/// through does not then fail to allocate in a job limited to 4 GiB.
pub const MAX_BATCH_BYTES: usize = 3 << 30;

/// The kind byte of a vector snapshot.
const VECTOR_SNAPSHOT: u8 = 2;

#[derive(Clone, Debug)]
pub struct VectorEnv {
    envs: Vec<Env>,
    pending_reset: Vec<bool>,
    seeds: Vec<u64>,
    parallel: bool,
}

/// Runs `f` on every item, over the current rayon pool or in order here.
fn for_each<T: Send>(
    parallel: bool,
    mut items: impl Iterator<Item = T>,
    f: impl Fn(T) -> Result<()> + Sync + Send,
) -> Result<()> {
    let f = |item| {
        threads::check_interrupt()?;
        f(item)
    };
    if parallel {
        let items: Vec<T> = items.collect();
        threads::install(|| items.into_par_iter().try_for_each(f))?
    } else {
        items.try_for_each(f)
    }
}

/// Bytes one env of a batch holds at most: its world, the guidance fields
/// it builds as it goes, and the env itself (shared tables excluded).
fn bytes_per_env(env: &Env) -> usize {
    let world = env.world();
    world.own_bytes()
        + Fields::max_bytes(&world.model().map, world.n_robots())
        + std::mem::size_of::<Env>()
}

impl VectorEnv {
    pub fn new(spec: EnvSpec, cfg: Config, num_envs: usize, seed: u64) -> Result<VectorEnv> {
        if !(1..=MAX_ENVS).contains(&num_envs) {
            return Err(Error::Config(format!(
                "num_envs must be in [1, {MAX_ENVS}], got {num_envs}"
            )));
        }
        let seeds: Vec<u64> = (0..num_envs as u64).map(|i| Rng::derive(seed, i)).collect();
        let first = Env::new(spec, cfg, seeds[0])?;
        // Every env's state and its rows of the output buffers, estimated
        // before anything is allocated for them.
        let n = first.n_robots();
        let rows = n * (4 * obs_len(n) + first.world().config().action_set.size() + 6);
        let per_env = bytes_per_env(&first) + rows;
        if per_env.saturating_mul(num_envs) > MAX_BATCH_BYTES {
            return Err(Error::Config(format!(
                "{num_envs} envs of {n} robots need about {} MiB of state and output buffers \
                 (limit {} MiB); use fewer envs",
                per_env.saturating_mul(num_envs) >> 20,
                MAX_BATCH_BYTES >> 20
            )));
        }
        let mut envs = Vec::new();
        envs.try_reserve_exact(num_envs)
            .map_err(|_| Error::Config(format!("could not allocate {num_envs} envs; use fewer")))?;
        envs.resize(num_envs, first);
        threads::install(|| {
            envs.par_iter_mut()
                .zip(seeds.par_iter())
                .skip(1)
                .try_for_each(|(env, &s)| {
                    threads::check_interrupt()?;
                    env.reset(Some(s))
                })
        })??;
        Ok(VectorEnv {
            pending_reset: vec![false; num_envs],
            envs,
            seeds,
            parallel: true,
        })
    }

    /// Whether steps and resets run over the current rayon pool (the
    /// default) or in the calling thread, which saves the hand-over to a
    /// pool thread: worth it with one thread, where it costs more than a
    /// small batch's step.
    pub fn set_parallel(&mut self, parallel: bool) {
        self.parallel = parallel;
    }

    /// True when resets build new maps (see [`Env::builds_maps`]).
    pub fn builds_maps(&self) -> bool {
        self.envs[0].builds_maps()
    }

    pub fn num_envs(&self) -> usize {
        self.envs.len()
    }

    pub fn n_robots(&self) -> usize {
        self.envs[0].n_robots()
    }

    pub fn n_actions(&self) -> usize {
        self.envs[0].world().config().action_set.size()
    }

    pub fn obs_len(&self) -> usize {
        obs_len(self.n_robots())
    }

    /// The seed each env was last reset with from a vector seed.
    pub fn seeds(&self) -> &[u64] {
        &self.seeds
    }

    /// Every env's state, which env waits for its reset, and the seeds:
    /// `restore` on a vector built with the same arguments continues from
    /// there step for step.
    pub fn snapshot(&self) -> Vec<u8> {
        let mut w = Writer::new(VECTOR_SNAPSHOT, self.fingerprint());
        w.u64s(&self.seeds);
        for (env, &pending) in self.envs.iter().zip(&self.pending_reset) {
            w.bool(pending);
            env.write_state(&mut w);
        }
        w.finish()
    }

    /// Takes the state `snapshot` gave; on bad bytes fails and leaves the
    /// vector as it was.
    pub fn restore(&mut self, bytes: &[u8]) -> Result<()> {
        let mut r = Reader::new(bytes, VECTOR_SNAPSHOT, self.fingerprint())?;
        let seeds = r.u64s()?;
        if seeds.len() != self.envs.len() {
            return Err(Error::Snapshot(
                "the snapshot holds another number of envs".into(),
            ));
        }
        let mut states = Vec::with_capacity(self.envs.len());
        for env in &self.envs {
            states.push((r.bool()?, env.read_state(&mut r)?));
        }
        r.done()?;
        for ((env, pending), (was, state)) in self
            .envs
            .iter_mut()
            .zip(&mut self.pending_reset)
            .zip(states)
        {
            *pending = was;
            env.set_state(state);
        }
        self.seeds = seeds;
        Ok(())
    }

    fn fingerprint(&self) -> u64 {
        let mut key = (self.envs.len() as u64).to_le_bytes().to_vec();
        key.extend_from_slice(&self.envs[0].fingerprint().to_le_bytes());
        bytes::fingerprint(&key)
    }

    pub fn env(&self, i: usize) -> &Env {
        &self.envs[i]
    }

    /// Resets every env (with seeds derived from `seed`, or continuing each
    /// env's stream) and writes the first observations and masks.
    pub fn reset(&mut self, seed: Option<u64>, obs: &mut [f32], masks: &mut [i8]) -> Result<()> {
        if let Some(s) = seed {
            self.seeds = (0..self.envs.len() as u64)
                .map(|i| Rng::derive(s, i))
                .collect();
        }
        self.reset_all(seed.is_some(), obs, masks)
    }

    /// Resets env i with `seeds[i]`, as a lone env reset with that seed.
    pub fn reset_each(&mut self, seeds: &[u64], obs: &mut [f32], masks: &mut [i8]) -> Result<()> {
        if seeds.len() != self.envs.len() {
            return Err(Error::Config(format!(
                "seed must be an integer or one per env ({}), got {} seeds",
                self.envs.len(),
                seeds.len()
            )));
        }
        self.seeds = seeds.to_vec();
        self.reset_all(true, obs, masks)
    }

    fn reset_all(&mut self, reseed: bool, obs: &mut [f32], masks: &mut [i8]) -> Result<()> {
        let (ol, ml) = self.sizes();
        let items = self
            .envs
            .iter_mut()
            .zip(&self.seeds)
            .zip(obs.chunks_mut(ol))
            .zip(masks.chunks_mut(ml));
        for_each(self.parallel, items, |(((env, &s), o), m)| {
            env.reset(reseed.then_some(s))?;
            encoding::observations(env.world(), o);
            env.world().masks(m);
            Ok(())
        })?;
        self.pending_reset.fill(false);
        Ok(())
    }

    fn sizes(&self) -> (usize, usize) {
        let n = self.n_robots();
        (n * self.obs_len(), n * self.n_actions())
    }

    /// Steps every env with its robots' actions (num_envs x N, env-major).
    pub fn step(&mut self, actions: &[usize], out: Outputs) -> Result<()> {
        let (n, a) = (self.n_robots(), self.n_actions());
        if actions.len() != self.envs.len() * n {
            return Err(Error::Action(format!(
                "expected {} actions ({} envs x {n} robots), got {}",
                self.envs.len() * n,
                self.envs.len(),
                actions.len()
            )));
        }
        if let Some(i) = actions.iter().position(|&x| x >= a) {
            return Err(Error::Action(format!(
                "env {} robot_{}: action {} is outside Discrete({a})",
                i / n,
                i % n,
                actions[i]
            )));
        }
        let (ol, ml) = self.sizes();
        let items = self
            .envs
            .iter_mut()
            .zip(self.pending_reset.iter_mut())
            .zip(actions.chunks(n))
            .zip(out.obs.chunks_mut(ol))
            .zip(out.masks.chunks_mut(ml))
            .zip(out.rewards.chunks_mut(n))
            .zip(out.terminated.chunks_mut(n))
            .zip(out.truncated.chunks_mut(n));
        for_each(
            self.parallel,
            items,
            |(((((((env, pending), acts), o), m), r), te), tr)| {
                let (reward, term, trunc) = if *pending {
                    env.reset(None)?;
                    *pending = false;
                    (0.0, false, false)
                } else {
                    let info = env.world_mut().step(acts)?;
                    *pending = info.terminated || info.truncated;
                    (info.reward as f32, info.terminated, info.truncated)
                };
                encoding::observations(env.world(), o);
                env.world().masks(m);
                r.fill(reward);
                te.fill(term);
                tr.fill(trunc);
                Ok(())
            },
        )
    }

    /// Resets the envs whose episode ended at the last step now (rather than
    /// at their next step) and writes their first observations and masks;
    /// returns which envs were reset. For trainers that expect same-step
    /// resets.
    pub fn reset_finished(&mut self, obs: &mut [f32], masks: &mut [i8]) -> Result<Vec<bool>> {
        let (ol, ml) = self.sizes();
        let was = self.pending_reset.clone();
        let items = self
            .envs
            .iter_mut()
            .zip(self.pending_reset.iter_mut())
            .zip(obs.chunks_mut(ol))
            .zip(masks.chunks_mut(ml));
        for_each(self.parallel, items, |(((env, pending), o), m)| {
            if *pending {
                env.reset(None)?;
                *pending = false;
                encoding::observations(env.world(), o);
                env.world().masks(m);
            }
            Ok(())
        })?;
        Ok(was)
    }

    /// Every env's action features, env-major (num_envs x N x actions x
    /// [`ACTION_FEATURES`], see [`World::action_features`]).
    ///
    /// [`World::action_features`]: crate::world::World::action_features
    pub fn action_features(&self, out: &mut [f32]) -> Result<()> {
        let per_env = self.n_robots() * self.n_actions() * ACTION_FEATURES;
        let items = self.envs.iter().zip(out.chunks_mut(per_env.max(1)));
        for_each(self.parallel, items, |(env, o)| {
            env.world().action_features(o);
            Ok(())
        })
    }

    /// Approximate bytes of one env's own state (shared tables excluded).
    pub fn bytes_per_env(&self) -> usize {
        bytes_per_env(&self.envs[0])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec() -> EnvSpec {
        EnvSpec {
            scenario: Some("warehouse".into()),
            max_cycles: Some(20),
            ..EnvSpec::default()
        }
    }

    #[test]
    fn env_i_is_the_single_env_of_its_derived_seed() {
        let mut v = VectorEnv::new(spec(), Config::default(), 3, 9).unwrap();
        let (ol, ml) = (3 * obs_len(3), 9);
        let (mut obs, mut masks) = (vec![0f32; 3 * ol], vec![0i8; 3 * ml]);
        v.reset(Some(9), &mut obs, &mut masks).unwrap();
        let mut single = Env::new(spec(), Config::default(), Rng::derive(9, 2)).unwrap();
        let mut o = vec![0f32; ol];
        encoding::observations(single.world(), &mut o);
        assert_eq!(&obs[2 * ol..], &o[..]);
        let (mut r, mut te, mut tr) = (vec![0f32; 9], vec![false; 9], vec![false; 9]);
        for _ in 0..25 {
            let acts = vec![0usize; 9];
            let out = Outputs {
                obs: &mut obs,
                masks: &mut masks,
                rewards: &mut r,
                terminated: &mut te,
                truncated: &mut tr,
            };
            v.step(&acts, out).unwrap();
            if single.world().done() {
                single.reset(None).unwrap();
            } else {
                single.world_mut().step(&[0, 0, 0]).unwrap();
            }
            encoding::observations(single.world(), &mut o);
            assert_eq!(&obs[2 * ol..], &o[..]);
        }
    }
}
