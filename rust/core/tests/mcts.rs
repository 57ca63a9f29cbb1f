//! The planner: budgets, determinism across thread counts, and quality.

use robocover_core::config::Config;
use robocover_core::env::{Env, EnvSpec};
use robocover_core::mcts::{search, MctsConfig};
use robocover_core::rng::Rng;

fn warehouse(seed: u64) -> Env {
    let spec = EnvSpec {
        scenario: Some("warehouse".into()),
        ..EnvSpec::default()
    };
    Env::new(spec, Config::default(), seed).unwrap()
}

fn budget(iterations: u32) -> MctsConfig {
    MctsConfig {
        iterations,
        time_limit: 60.0,
        ..MctsConfig::default()
    }
}

#[test]
fn iteration_budget_is_exact_and_visits_add_up() {
    let env = warehouse(1);
    let d = search(env.world(), &budget(101)).unwrap();
    assert_eq!(d.iterations, 101);
    assert_eq!(d.root_visits.iter().sum::<u32>(), 101);
    assert_eq!(d.root_visits.len(), 27, "3 robots x 3 actions");
    // Unvisited children come first: 101 iterations over 2 trees visit every
    // one of the 27 joint actions at each root.
    assert!(d.root_visits.iter().all(|&v| v >= 2));
    assert_eq!(d.actions.len(), 3);
    assert!(d.nodes >= 101 && d.max_depth >= 1);
}

#[test]
fn time_limit_stops_the_search() {
    let env = warehouse(1);
    let cfg = MctsConfig {
        iterations: 10_000_000,
        time_limit: 0.05,
        ..MctsConfig::default()
    };
    let d = search(env.world(), &cfg).unwrap();
    assert!(d.iterations < 10_000_000);
    assert!(d.seconds < 0.05 * 1.5, "{} s", d.seconds);
}

#[test]
fn same_decision_for_any_thread_count() {
    let env = warehouse(3);
    let run = |threads| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| search(env.world(), &budget(300)).unwrap())
    };
    let (one, two) = (run(1), run(2));
    assert_eq!(one.actions, two.actions);
    assert_eq!(one.root_visits, two.root_visits);
    assert_eq!(one.expected_gain, two.expected_gain);
}

#[test]
fn bad_budgets_are_refused() {
    let env = warehouse(1);
    for cfg in [
        MctsConfig {
            iterations: 0,
            ..MctsConfig::default()
        },
        MctsConfig {
            c: f64::NAN,
            ..MctsConfig::default()
        },
        MctsConfig {
            time_limit: -1.0,
            ..MctsConfig::default()
        },
        MctsConfig {
            trees: 0,
            ..MctsConfig::default()
        },
    ] {
        assert!(search(env.world(), &cfg).is_err());
    }
}

#[test]
fn planning_beats_random_actions() {
    let steps = 40;
    let mut planned = 0.0;
    let mut random = 0.0;
    for seed in 0..2 {
        let mut env = warehouse(seed);
        for _ in 0..steps {
            let d = search(env.world(), &budget(150)).unwrap();
            env.world_mut().step(&d.actions).unwrap();
        }
        planned += env.world().cpr();
        let mut env = warehouse(seed);
        let mut rng = Rng::new(seed);
        for _ in 0..steps {
            let acts: Vec<usize> = env
                .world()
                .rankings()
                .iter()
                .map(|r| rng.below((r.n_feasible as usize).clamp(1, 3)))
                .collect();
            env.world_mut().step(&acts).unwrap();
        }
        random += env.world().cpr();
    }
    assert!(
        planned > random + 0.05,
        "planned {planned} vs random {random}"
    );
}
