//! Steps a world with random legal actions and prints steps/s.
//! `cargo run --release --example steps -- [steps] [scenario]` (the
//! warehouse unless given); also a profiling target.

use std::time::Instant;

use robocover_core::config::Config;
use robocover_core::episode::env::{Env, EnvSpec};
use robocover_core::rng::Rng;

// The allocator the Python extension ships with.
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn main() {
    let steps: usize = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(200_000);
    let scenario = std::env::args()
        .nth(2)
        .unwrap_or_else(|| "warehouse".into());
    let spec = EnvSpec {
        scenario: Some(scenario.clone()),
        ..EnvSpec::default()
    };
    let mut env = Env::new(spec, Config::default(), 1).expect("a built-in scenario");
    let mut rng = Rng::new(2);
    let mut actions = Vec::new();
    let mut episodes = 1u64;
    let t = Instant::now();
    for _ in 0..steps {
        if env.world().done() {
            episodes += 1;
            env.reset(Some(episodes)).expect("reset");
        }
        env.world().random_actions(&mut rng, &mut actions);
        env.world_mut().step(&actions).expect("legal actions");
    }
    let secs = t.elapsed().as_secs_f64();
    println!(
        "{scenario}: {steps} steps, {episodes} episodes in {secs:.3} s: {:.0} steps/s",
        steps as f64 / secs
    );
}
