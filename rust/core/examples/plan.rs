//! Plans a warehouse episode with MCTS and prints decision latency.
//! `cargo run --release --example plan -- [iterations] [threads] [steps]`;
//! also a profiling target.

use std::time::Instant;

use robocover_core::config::Config;
use robocover_core::episode::env::{Env, EnvSpec};
use robocover_core::mcts::{search, MctsConfig};
use robocover_core::obs::metrics::Metrics;

// The allocator the Python extension ships with.
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn main() {
    let arg = |i: usize, d: u64| {
        std::env::args()
            .nth(i)
            .and_then(|s| s.parse().ok())
            .unwrap_or(d)
    };
    let (iterations, threads, steps) =
        (arg(1, 1200) as u32, arg(2, 1) as usize, arg(3, 60) as usize);
    let spec = EnvSpec {
        scenario: Some("warehouse".into()),
        ..EnvSpec::default()
    };
    let mut env = Env::new(spec, Config::default(), 0).expect("warehouse builds");
    let cfg = MctsConfig {
        iterations,
        time_limit: None,
        ..MctsConfig::default()
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("pool");
    let mut ms = Vec::new();
    for _ in 0..steps {
        if env.world().done() {
            break;
        }
        let t = Instant::now();
        let d = pool.install(|| search(env.world(), &cfg)).expect("search");
        ms.push(t.elapsed().as_secs_f64() * 1e3);
        env.world_mut().step(&d.actions).expect("step");
    }
    ms.sort_by(f64::total_cmp);
    let pct = |p: f64| ms[((ms.len() - 1) as f64 * p).round() as usize];
    let m = Metrics::of(env.world());
    println!(
        "{iterations} iterations, {threads} threads: {} decisions, p50 {:.1} ms, p99 {:.1} ms; cpr {:.3} after {} steps, overlap_max {:.3}",
        ms.len(),
        pct(0.5),
        pct(0.99),
        m.cpr,
        m.steps,
        m.overlap_max
    );
}
