//! Batched stepping rate (step time only) and a checksum of all outputs:
//! `cargo run --release --example vector -- [envs] [threads] [steps]`.

use std::time::Instant;

// The allocator the Python extension ships with.
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

use robocover_core::config::Config;
use robocover_core::episode::env::EnvSpec;
use robocover_core::episode::vector::{Outputs, VectorEnv};
use robocover_core::rng::Rng;

fn main() {
    let arg = |i: usize, d: usize| {
        std::env::args()
            .nth(i)
            .and_then(|s| s.parse().ok())
            .unwrap_or(d)
    };
    let (envs, threads, steps) = (arg(1, 1024), arg(2, 1), arg(3, 100));
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("pool");
    let spec = EnvSpec {
        scenario: Some("warehouse".into()),
        ..EnvSpec::default()
    };
    let mut v = pool
        .install(|| VectorEnv::new(spec, Config::default(), envs, 0))
        .expect("vector env");
    let (n, l, a) = (v.n_robots(), v.obs_len(), v.n_actions());
    let mut obs = vec![0f32; envs * n * l];
    let mut masks = vec![0i8; envs * n * a];
    let (mut r, mut te, mut tr) = (
        vec![0f32; envs * n],
        vec![false; envs * n],
        vec![false; envs * n],
    );
    let mut rng = Rng::new(1);
    let mut acts = vec![0usize; envs * n];
    // A checksum of everything the steps wrote: optimisations must not change it.
    let mut sum = 0u64;
    let mut secs = 0.0;
    for _ in 0..steps {
        for (i, act) in acts.iter_mut().enumerate() {
            let legal = masks[i * a..(i + 1) * a]
                .iter()
                .filter(|&&m| m == 1)
                .count()
                .max(1);
            *act = rng.below(legal);
        }
        let out = Outputs {
            obs: &mut obs,
            masks: &mut masks,
            rewards: &mut r,
            terminated: &mut te,
            truncated: &mut tr,
        };
        let t = Instant::now();
        pool.install(|| v.step(&acts, out)).expect("step");
        secs += t.elapsed().as_secs_f64();
        sum = obs
            .iter()
            .map(|x| x.to_bits() as u64)
            .chain(r.iter().map(|x| x.to_bits() as u64))
            .chain(masks.iter().map(|&m| m as u64))
            .fold(sum, |h, x| (h ^ x).wrapping_mul(0x100000001b3));
    }
    // What the outputs leave out: the sweeps behind overlap_max.
    let mut sweeps = 0u64;
    for i in 0..envs {
        let w = v.env(i).world();
        sweeps = w
            .swept()
            .iter()
            .map(|s| s.count() as u64)
            .chain([w.shared_sweeps() as u64])
            .fold(sweeps, |h, x| (h ^ x).wrapping_mul(0x100000001b3));
    }
    println!(
        "{envs} envs, {threads} threads: {:.0} env-steps/s (checksum {sum:016x}, sweeps {sweeps:016x})",
        (envs * steps) as f64 / secs
    );
}
