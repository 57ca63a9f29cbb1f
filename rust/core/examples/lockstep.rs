//! Whether decoupled robots choose for themselves: over whole episodes,
//! the fraction of decoupled decisions in which every robot has the same
//! root visits per action (an upper bound on identical statistics), and in
//! which every robot picks the same action index; with the time per
//! searched decision.
//! `cargo run --release --example lockstep -- [seeds] [sizes] [scenarios]`

use robocover_core::config::Config;
use robocover_core::episode::env::{Env, EnvSpec};
use robocover_core::mcts::{MctsConfig, Planner};

#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn main() {
    let mut args = std::env::args().skip(1);
    let seeds: u64 = args.next().and_then(|s| s.parse().ok()).unwrap_or(3);
    let sizes: Vec<usize> = args
        .next()
        .map(|s| s.split(',').filter_map(|n| n.parse().ok()).collect())
        .unwrap_or_else(|| vec![8]);
    let scenarios: Vec<String> = args
        .next()
        .map(|s| s.split(',').map(String::from).collect())
        .unwrap_or_else(|| vec!["warehouse".into(), "office".into()]);
    println!("scenario    N  searched  decoupled  same-visits  same-index  ms/decision  steps");
    for scenario in &scenarios {
        for &n in &sizes {
            let (mut searched, mut decoupled, mut same_visits, mut same_index) = (0, 0, 0, 0);
            let (mut seconds, mut steps) = (0.0, 0);
            for seed in 0..seeds {
                let spec = EnvSpec {
                    scenario: Some(scenario.clone()),
                    n_robots: Some(n),
                    ..EnvSpec::default()
                };
                let mut env = Env::new(spec, Config::default(), seed).expect("env");
                env.reset(Some(seed)).expect("reset");
                let mut planner = Planner::new(MctsConfig {
                    time_limit: None,
                    seed,
                    ..MctsConfig::default()
                })
                .expect("planner");
                let size = env.world().config().action_set.size();
                let mut mask = vec![0i8; n * size];
                while !env.world().done() {
                    let d = planner.plan(env.world()).expect("plan");
                    if d.iterations > 0 {
                        searched += 1;
                        seconds += d.seconds;
                    }
                    if d.phase == "decoupled" {
                        decoupled += 1;
                        env.world().masks(&mut mask);
                        let mut rows = Vec::with_capacity(n);
                        let mut at = 0;
                        for m in mask.chunks(size) {
                            let len = m.iter().filter(|&&x| x == 1).count();
                            rows.push(&d.root_visits[at..at + len]);
                            at += len;
                        }
                        same_visits += usize::from(rows.iter().all(|r| *r == rows[0]));
                        same_index += usize::from(d.actions.iter().all(|&a| a == d.actions[0]));
                    }
                    env.world_mut().step(&d.actions).expect("step");
                }
                steps += env.world().steps();
            }
            let frac = |k: usize| k as f64 / decoupled.max(1) as f64;
            println!(
                "{:<10} {:>2}  {:>8}  {:>9}  {:>11.3}  {:>10.3}  {:>11.1}  {:.1}",
                scenario,
                n,
                searched,
                decoupled,
                frac(same_visits),
                frac(same_index),
                1e3 * seconds / searched.max(1) as f64,
                steps as f64 / seeds as f64
            );
        }
    }
}
