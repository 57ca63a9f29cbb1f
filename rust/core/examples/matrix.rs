//! Greedy play (every robot on its best action) or MCTS over every
//! scenario, team size and sensor: how many episodes reach the target, and
//! in how many steps.
//! `cargo run --release --example matrix -- [seeds] [cap] [scenario|all] [greedy|mcts] [sizes]`;
//! a cap of 0 keeps each episode's default length, sizes is a comma list.

use rayon::prelude::*;

use robocover_core::config::{Config, SensorKind};
use robocover_core::episode::env::{Env, EnvSpec};
use robocover_core::mcts::{MctsConfig, Planner};
use robocover_core::obs::metrics::Metrics;

#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

struct Run {
    seed: u64,
    full: bool,
    steps: u32,
    cpr: f64,
    longest: f64,
    lb1: f64,
}

fn play(scenario: &str, n: usize, sensor: SensorKind, seed: u64, cap: u32, mcts: bool) -> Run {
    let cfg = Config {
        sensor,
        k: if sensor == SensorKind::Lidar { 2 } else { 1 },
        ..Config::default()
    };
    let spec = EnvSpec {
        scenario: Some(scenario.into()),
        n_robots: Some(n),
        max_cycles: (cap > 0).then_some(cap),
        ..EnvSpec::default()
    };
    let mut env = Env::new(spec, cfg, seed).expect("env");
    env.reset(Some(seed)).expect("reset");
    let mut planner = mcts.then(|| {
        Planner::new(MctsConfig {
            time_limit: None,
            seed,
            ..MctsConfig::default()
        })
        .expect("planner")
    });
    while !env.world().done() {
        let acts = match &mut planner {
            Some(p) => p.plan(env.world()).expect("plan").actions,
            None => env.world().best_actions(),
        };
        env.world_mut().step(&acts).expect("step");
    }
    let m = Metrics::of(env.world());
    let res = env.world().model().map.resolution();
    Run {
        seed,
        full: m.steps_to_full.is_some(),
        steps: m.steps,
        cpr: m.cpr,
        longest: m.path_length.iter().copied().fold(0.0, f64::max),
        lb1: m.coverable_cells as f64 * res / n as f64,
    }
}

fn main() {
    let mut args = std::env::args().skip(1);
    let seeds: u64 = args.next().and_then(|s| s.parse().ok()).unwrap_or(3);
    let cap: u32 = args.next().and_then(|s| s.parse().ok()).unwrap_or(0);
    let only: Option<String> = args.next().filter(|s| s != "all");
    let mcts = args.next().is_some_and(|p| p == "mcts");
    let sizes: Vec<usize> = args
        .next()
        .map(|s| s.split(',').filter_map(|n| n.parse().ok()).collect())
        .unwrap_or_else(|| vec![1, 2, 3, 5, 8, 16]);
    let mut cells = vec![];
    for sensor in [SensorKind::Lidar, SensorKind::Footprint] {
        for scenario in ["warehouse", "open", "maze", "office", "random"] {
            if only.as_deref().is_some_and(|o| o != scenario) {
                continue;
            }
            for &n in &sizes {
                cells.push((scenario, n, sensor));
            }
        }
    }
    let t = std::time::Instant::now();
    let rows: Vec<_> = cells
        .par_iter()
        .map(|&(scenario, n, sensor)| {
            let runs: Vec<Run> = (0..seeds)
                .map(|s| play(scenario, n, sensor, s, cap, mcts))
                .collect();
            (scenario, n, sensor, runs)
        })
        .collect();
    let mut total = (0, 0);
    println!("sensor     scenario    N  full  steps(mean/max)  min cpr  longest/LB1");
    for (scenario, n, sensor, runs) in rows {
        let full = runs.iter().filter(|r| r.full).count();
        total.0 += full;
        total.1 += runs.len();
        let mean = runs.iter().map(|r| r.steps as f64).sum::<f64>() / runs.len() as f64;
        let max = runs.iter().map(|r| r.steps).max().unwrap_or(0);
        let min_cpr = runs.iter().map(|r| r.cpr).fold(1.0, f64::min);
        let ratio = runs.iter().map(|r| r.longest / r.lb1).sum::<f64>() / runs.len() as f64;
        let stalled: Vec<String> = runs
            .iter()
            .filter(|r| !r.full)
            .map(|r| format!("{}:{:.3}", r.seed, r.cpr))
            .collect();
        println!(
            "{:<10} {:<10} {:>2}  {:>2}/{:<2} {:>7.1} / {:<5}  {:>6.3}  {:>6.2}  {}",
            format!("{sensor:?}"),
            scenario,
            n,
            full,
            runs.len(),
            mean,
            max,
            min_cpr,
            ratio,
            stalled.join(" ")
        );
    }
    println!(
        "{} of {} runs complete ({:.1} s)",
        total.0,
        total.1,
        t.elapsed().as_secs_f64()
    );
}
