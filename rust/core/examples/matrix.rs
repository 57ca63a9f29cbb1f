//! Greedy play (every robot on its best action) or MCTS over every
//! scenario, team size and sensor: how many episodes reach the target, and
//! in how many steps.
//! `cargo run --release --example matrix -- [seeds] [cap] [scenario|all] [greedy|mcts|both] [sizes] [iterations] [lidar|footprint]`;
//! a cap of 0 keeps each episode's default length, sizes is a comma list.
//! `both` plays each seed with greedy and with MCTS and also reports, per
//! cell, the mean steps of each and the seeds on which MCTS took longer.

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
    overlap: f64,
}

fn play(
    scenario: &str,
    n: usize,
    sensor: SensorKind,
    seed: u64,
    cap: u32,
    mcts: Option<u32>,
) -> Run {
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
    let mut planner = mcts.map(|iterations| {
        Planner::new(MctsConfig {
            iterations,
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
        overlap: m.overlap_max,
    }
}

fn main() {
    let mut args = std::env::args().skip(1);
    let seeds: u64 = args.next().and_then(|s| s.parse().ok()).unwrap_or(3);
    let cap: u32 = args.next().and_then(|s| s.parse().ok()).unwrap_or(0);
    let only: Option<String> = args.next().filter(|s| s != "all");
    let policy = args.next().unwrap_or_else(|| "greedy".into());
    let sizes: Vec<usize> = args
        .next()
        .map(|s| s.split(',').filter_map(|n| n.parse().ok()).collect())
        .unwrap_or_else(|| vec![1, 2, 3, 5, 8, 16]);
    let iterations = args.next().and_then(|s| s.parse().ok()).unwrap_or(1200);
    let mcts = (policy != "greedy").then_some(iterations);
    let both = policy == "both";
    let sensors = match args.next().as_deref() {
        Some("lidar") => vec![SensorKind::Lidar],
        Some("footprint") => vec![SensorKind::Footprint],
        _ => vec![SensorKind::Lidar, SensorKind::Footprint],
    };
    let mut cells = vec![];
    for &sensor in &sensors {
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
            let greedy: Vec<Run> = (0..seeds)
                .filter(|_| both)
                .map(|s| play(scenario, n, sensor, s, cap, None))
                .collect();
            (scenario, n, sensor, runs, greedy)
        })
        .collect();
    let mut total = (0, 0);
    println!(
        "sensor     scenario    N  full  steps(mean/max)  min cpr  longest/LB1  overlap_max(worst)"
    );
    let mut losses = 0;
    for (scenario, n, sensor, runs, greedy) in rows {
        let full = runs.iter().filter(|r| r.full).count();
        total.0 += full;
        total.1 += runs.len();
        let mean = runs.iter().map(|r| r.steps as f64).sum::<f64>() / runs.len() as f64;
        let max = runs.iter().map(|r| r.steps).max().unwrap_or(0);
        let min_cpr = runs.iter().map(|r| r.cpr).fold(1.0, f64::min);
        let ratio = runs.iter().map(|r| r.longest / r.lb1).sum::<f64>() / runs.len() as f64;
        let overlap = runs.iter().map(|r| r.overlap).fold(0.0, f64::max);
        let stalled: Vec<String> = runs
            .iter()
            .filter(|r| !r.full)
            .map(|r| format!("{}:{:.3}", r.seed, r.cpr))
            .collect();
        println!(
            "{:<10} {:<10} {:>2}  {:>2}/{:<2} {:>7.1} / {:<5}  {:>6.3}  {:>6.2}  {:>6.3}  {}",
            format!("{sensor:?}"),
            scenario,
            n,
            full,
            runs.len(),
            mean,
            max,
            min_cpr,
            ratio,
            overlap,
            stalled.join(" ")
        );
        if both {
            let mean_g = greedy.iter().map(|r| r.steps as f64).sum::<f64>() / greedy.len() as f64;
            let lost: Vec<String> = runs
                .iter()
                .zip(&greedy)
                .filter(|(m, g)| (!m.full && g.full) || (m.full == g.full && m.steps > g.steps))
                .map(|(m, g)| format!("{}:{}>{}", m.seed, m.steps, g.steps))
                .collect();
            losses += lost.len();
            println!(
                "{:<24} greedy {:>7.1}  mcts/greedy {:.3}  slower: {}",
                "",
                mean_g,
                mean / mean_g,
                lost.join(" ")
            );
        }
    }
    if both {
        println!("MCTS took longer than greedy in {losses} episodes");
    }
    println!(
        "{} of {} runs complete ({:.1} s)",
        total.0,
        total.1,
        t.elapsed().as_secs_f64()
    );
}
