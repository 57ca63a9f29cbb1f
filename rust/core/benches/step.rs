//! World step throughput on `warehouse` with 3 robots and random legal
//! actions, one core. Episodes that end are reset from a fresh seed, so the
//! figure includes resets as a training loop sees them.

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use robocover_core::config::Config;
use robocover_core::episode::env::{Env, EnvSpec};
use robocover_core::obs::encoding::{obs_len, observations};
use robocover_core::rng::Rng;

// The allocator the Python extension ships with.
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn random_actions(env: &Env, rng: &mut Rng, out: &mut Vec<usize>) {
    env.world().random_actions(rng, out);
}

fn bench_step(c: &mut Criterion) {
    let spec = EnvSpec {
        scenario: Some("warehouse".into()),
        ..EnvSpec::default()
    };
    let mut env = Env::new(spec, Config::default(), 1).unwrap();
    let mut rng = Rng::new(2);
    let mut actions = Vec::new();
    let mut obs = vec![0f32; 3 * obs_len(3)];
    let mut episode = 1;
    let mut group = c.benchmark_group("warehouse_3_robots");
    group.throughput(Throughput::Elements(1));
    group.bench_function("world_step", |b| {
        b.iter(|| {
            if env.world().done() {
                episode += 1;
                env.reset(Some(episode)).unwrap();
            }
            random_actions(&env, &mut rng, &mut actions);
            env.world_mut().step(&actions).unwrap()
        })
    });
    group.bench_function("world_step_and_observe", |b| {
        b.iter(|| {
            if env.world().done() {
                episode += 1;
                env.reset(Some(episode)).unwrap();
            }
            random_actions(&env, &mut rng, &mut actions);
            let info = env.world_mut().step(&actions).unwrap();
            observations(env.world(), &mut obs);
            info
        })
    });
    group.bench_function("world_clone", |b| b.iter(|| env.world().clone()));
    group.finish();
}

criterion_group!(benches, bench_step);
criterion_main!(benches);
