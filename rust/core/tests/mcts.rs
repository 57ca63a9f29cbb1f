//! The planner: budgets, determinism across thread counts, tree shapes,
//! reuse, the clean-up phase, and quality.

mod common;
use common::text_map;

use robocover_core::config::{ActionSet, Config, HOLD};
use robocover_core::episode::env::{Env, EnvSpec};
use robocover_core::mcts::{search, MctsConfig, Planner, TreeMode};
use robocover_core::rng::Rng;
use robocover_core::world::World;

use std::f64::consts::FRAC_PI_2;

fn env(scenario: &str, n: usize, seed: u64) -> Env {
    let spec = EnvSpec {
        scenario: Some(scenario.into()),
        n_robots: Some(n),
        ..EnvSpec::default()
    };
    Env::new(spec, Config::default(), seed).unwrap()
}

fn budget(iterations: u32) -> MctsConfig {
    MctsConfig {
        iterations,
        time_limit: None,
        ..MctsConfig::default()
    }
}

fn on_threads<T: Send>(threads: usize, f: impl FnOnce() -> T + Send) -> T {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
        .install(f)
}

/// Two robots side by side in a long corridor, facing its north wall:
/// the map and the starts are mirror images about x = 10. Seeing 120
/// degrees, each covers one end by turning toward it; turning the same
/// way, both see the same end. The episode is one step long, so the
/// search values exactly that step's coverage.
fn corridor() -> Env {
    corridor_with(9.5, 10.5)
}

/// The corridor with the two robots at x0 and x1, facing up.
fn corridor_with(x0: f64, x1: f64) -> Env {
    let mut rows = vec!["#".repeat(40)];
    rows.extend((0..4).map(|_| format!("#{}#", ".".repeat(38))));
    rows.push("#".repeat(40));
    let rows: Vec<&str> = rows.iter().map(String::as_str).collect();
    let spec = EnvSpec {
        map: Some(text_map(&rows)),
        starts: Some(vec![[x0, 1.5, FRAC_PI_2], [x1, 1.5, FRAC_PI_2]]),
        max_cycles: Some(1),
        ..EnvSpec::default()
    };
    let cfg = Config {
        fov_deg: 120.0,
        k: 1,
        ..Config::default()
    };
    Env::new(spec, cfg, 0).unwrap()
}

fn gain(world: &World, actions: &[usize]) -> f64 {
    let mut w = world.clone();
    w.step(actions).unwrap();
    w.cpr() - world.cpr()
}

#[test]
fn iteration_budget_is_exact_and_the_prior_orders_the_first_tries() {
    let e = env("warehouse", 3, 1);
    let d = search(e.world(), &budget(101)).unwrap();
    assert_eq!((d.iterations, d.phase), (101, "joint"));
    assert_eq!(d.root_visits.len(), 27, "3 robots x 3 actions");
    assert_eq!(d.root_visits.iter().sum::<u32>(), 101);
    // PUCT tries first the joint actions the rankings favour; all robots
    // on their best-ranked action (index 0) is among them.
    assert!(d.root_visits[0] > 0, "{:?}", d.root_visits);
    assert!(d.nodes >= 101 && d.max_depth >= 2);
}

#[test]
fn symmetric_robots_split_up_when_that_covers_more() {
    let e = corridor();
    let w = e.world();
    let same = (0..3).map(|k| gain(w, &[k, k])).fold(0.0, f64::max);
    let best = (0..9).map(|j| gain(w, &[j % 3, j / 3])).fold(0.0, f64::max);
    assert!(best > 1.5 * same, "the premise: {best} against {same}");
    for seed in 0..4 {
        let cfg = MctsConfig {
            mode: TreeMode::Decoupled,
            seed,
            ..budget(400)
        };
        let d = search(w, &cfg).unwrap();
        assert_eq!(d.phase, "decoupled");
        assert_ne!(d.actions[0], d.actions[1], "seed {seed}");
        assert!(gain(w, &d.actions) > same, "seed {seed}: {:?}", d.actions);
    }
}

#[test]
fn selection_ties_follow_the_seed_whatever_the_thread_count() {
    // Mirror images of each other about the corridor's middle, at cell
    // centres (a robot on a cell edge views from the sub-cell on one side
    // of it, which breaks the mirror): robot 0's scores are robot 1's, so
    // joint moves (a, b) and (b, a) tie.
    let e = corridor_with(9.25, 10.75);
    for mode in [TreeMode::Decoupled, TreeMode::Joint] {
        let run = |seed, threads, iterations| {
            let cfg = MctsConfig {
                mode,
                seed,
                ..budget(iterations)
            };
            on_threads(threads, || search(e.world(), &cfg).unwrap())
        };
        let first = run(0, 1, 120);
        let again = run(0, 2, 120);
        assert_eq!(first.actions, again.actions);
        assert_eq!(first.root_visits, again.root_visits);
        // The one-step episode has no rollouts, so the generator drives
        // selection alone: which of two tied joint moves is tried first,
        // which shows while few are tried, and the robots' draws in
        // decoupled nodes. A fixed rule would make every seed search alike.
        let few = if mode == TreeMode::Joint { 3 } else { 120 };
        let base = run(0, 1, few).root_visits;
        assert!(
            (1..8).any(|s| run(s, 1, few).root_visits != base),
            "{mode:?}"
        );
    }
}

#[test]
fn time_limit_stops_the_search() {
    let e = env("warehouse", 3, 1);
    let cfg = MctsConfig {
        iterations: 10_000_000,
        time_limit: Some(0.05),
        ..MctsConfig::default()
    };
    // Ten million iterations would take hours; the clock ends it. How
    // close to the limit it stops is measured in the benchmarks; here only
    // with a margin no loaded machine should reach.
    for threads in [1, 2] {
        let d = on_threads(threads, || search(e.world(), &cfg).unwrap());
        assert!(d.iterations > 0 && d.iterations < 10_000_000);
        assert!(d.seconds < 0.5, "{} s on {threads} threads", d.seconds);
    }
    // More trees than threads take turns within the same deadline.
    let d = on_threads(1, || {
        search(
            e.world(),
            &MctsConfig {
                trees: 4,
                ..cfg.clone()
            },
        )
        .unwrap()
    });
    assert!(d.seconds < 0.5, "{} s with 4 trees", d.seconds);
}

#[test]
fn same_decision_for_any_thread_count_in_both_tree_shapes() {
    for (scenario, n) in [("warehouse", 3), ("open", 8)] {
        let e = env(scenario, n, 3);
        let run = |threads| on_threads(threads, || search(e.world(), &budget(300)).unwrap());
        let (one, two) = (run(1), run(2));
        assert_eq!(one.actions, two.actions);
        assert_eq!(one.root_visits, two.root_visits);
        assert_eq!(one.expected_gain, two.expected_gain);
        assert_eq!(one.phase, if n <= 4 { "joint" } else { "decoupled" });
    }
}

#[test]
fn decoupled_search_scales_to_sixteen_robots() {
    let e = env("warehouse", 16, 2);
    let d = search(e.world(), &budget(200)).unwrap();
    assert_eq!(d.phase, "decoupled");
    assert_eq!(d.actions.len(), 16);
    // Per robot and action, robot-major; every robot's visits add up.
    assert_eq!(d.root_visits.len(), 16 * 3);
    for robot in d.root_visits.chunks(3) {
        assert_eq!(robot.iter().sum::<u32>(), 200);
    }
    // The shape can be forced either way.
    let e = env("warehouse", 2, 2);
    let d = search(
        e.world(),
        &MctsConfig {
            mode: TreeMode::Decoupled,
            ..budget(50)
        },
    )
    .unwrap();
    assert_eq!(d.phase, "decoupled");
    let e = env("warehouse", 5, 2);
    let d = search(
        e.world(),
        &MctsConfig {
            mode: TreeMode::Joint,
            ..budget(50)
        },
    )
    .unwrap();
    assert_eq!((d.phase, d.root_visits.len()), ("joint", 243));
}

#[test]
fn joint_mode_never_allocates_huge_nodes() {
    // 3^10 joint actions exceed MAX_JOINT: searched decoupled even when
    // joint is asked for.
    let e = env("open", 10, 1);
    let d = search(
        e.world(),
        &MctsConfig {
            mode: TreeMode::Joint,
            ..budget(40)
        },
    )
    .unwrap();
    assert_eq!(d.phase, "decoupled");
    assert!(search(
        e.world(),
        &MctsConfig {
            trees: 65,
            ..budget(40)
        }
    )
    .is_err());
}

#[test]
fn raw_action_sets_are_searched_decoupled_with_legal_actions() {
    let spec = EnvSpec {
        scenario: Some("warehouse".into()),
        ..EnvSpec::default()
    };
    let cfg = Config {
        action_set: ActionSet::Raw,
        ..Config::default()
    };
    let mut e = Env::new(spec, cfg, 4).unwrap();
    let mut masks = vec![0i8; 3 * 15];
    for _ in 0..5 {
        let d = search(e.world(), &budget(120)).unwrap();
        assert_eq!(
            d.phase, "decoupled",
            "15^3 joint actions exceed the joint limit"
        );
        e.world().masks(&mut masks);
        for (i, &a) in d.actions.iter().enumerate() {
            assert_eq!(masks[i * 15 + a], 1, "robot {i} got a masked action {a}");
        }
        let info = e.world_mut().step(&d.actions).unwrap();
        assert_eq!(info.masked, 0);
    }
}

#[test]
fn subtrees_are_reused_after_the_planned_step() {
    let mut e = env("warehouse", 3, 5);
    // The completion check may play a move the tree never expanded.
    let mut planner = Planner::new(MctsConfig {
        reuse: true,
        finish_check: false,
        ..budget(300)
    })
    .unwrap();
    let first = planner.plan(e.world()).unwrap();
    assert_eq!(first.reused, 0);
    e.world_mut().step(&first.actions).unwrap();
    let second = planner.plan(e.world()).unwrap();
    assert!(second.reused > 0, "the executed child's subtree is kept");
    assert_eq!(second.iterations, 300, "the budget counts new iterations");
    // A step the planner did not choose leaves nothing to reuse.
    let other: Vec<usize> = second.actions.iter().map(|&a| (a + 1) % 3).collect();
    let legal = e
        .world()
        .rankings()
        .iter()
        .zip(&other)
        .all(|(r, &a)| a < r.n_feasible as usize);
    if legal {
        e.world_mut().step(&other).unwrap();
        assert_eq!(planner.plan(e.world()).unwrap().reused, 0);
    }
    // By default every decision grows a fresh tree.
    let mut e = env("warehouse", 3, 5);
    let mut fresh = Planner::new(budget(300)).unwrap();
    let d = fresh.plan(e.world()).unwrap();
    e.world_mut().step(&d.actions).unwrap();
    assert_eq!(fresh.plan(e.world()).unwrap().reused, 0);
}

#[test]
fn cleanup_phase_takes_the_best_ranked_actions() {
    let e = env("warehouse", 3, 1);
    let cfg = MctsConfig {
        cleanup_cpr: Some(0.0),
        ..budget(100)
    };
    let d = search(e.world(), &cfg).unwrap();
    assert_eq!((d.phase, d.iterations), ("cleanup", 0));
    // The completion check may still swap in a robot's other move.
    match d.choice {
        "guidance" => assert_eq!(d.actions, vec![0, 0, 0]),
        choice => assert_eq!(choice, "rollout"),
    }
    let unchecked = MctsConfig {
        finish_check: false,
        ..cfg
    };
    assert_eq!(
        search(e.world(), &unchecked).unwrap().actions,
        vec![0, 0, 0]
    );
}

#[test]
fn terminal_nodes_stop_growing() {
    // With every node terminal from its first visit, the tree stays at the
    // root's children.
    let e = env("warehouse", 3, 1);
    let cfg = MctsConfig {
        terminal_cpr: 0.0,
        terminal_visits: 1,
        cleanup_cpr: None,
        ..budget(200)
    };
    let d = search(e.world(), &cfg).unwrap();
    assert_eq!(d.max_depth, 1);
}

#[test]
fn bad_budgets_are_refused() {
    let e = env("warehouse", 3, 1);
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
            time_limit: Some(-1.0),
            ..MctsConfig::default()
        },
        MctsConfig {
            trees: 0,
            ..MctsConfig::default()
        },
        MctsConfig {
            cleanup_cpr: Some(2.0),
            ..MctsConfig::default()
        },
    ] {
        assert!(search(e.world(), &cfg).is_err());
    }
}

#[test]
fn planning_finishes_and_keeps_pace_with_random_actions() {
    // Steps to full coverage on the warehouse, summed over four seeds.
    // Under the new-viewpoint rule every ranked action moves a robot
    // somewhere new, so random play among them is no fool: at small budgets
    // the planner is only about level with it (a gap for the team-planning
    // work to close), but it must finish every episode and not fall behind.
    let (mut planned, mut random) = (0, 0);
    for seed in 0..4 {
        let mut e = env("warehouse", 3, seed);
        let mut planner = Planner::new(budget(150)).unwrap();
        while !e.world().done() {
            let d = planner.plan(e.world()).unwrap();
            e.world_mut().step(&d.actions).unwrap();
        }
        assert_eq!(e.world().cpr(), 1.0, "seed {seed}");
        planned += e.world().steps();
        let mut e = env("warehouse", 3, seed);
        let mut rng = Rng::new(seed);
        let mut acts = vec![];
        while !e.world().done() {
            e.world().random_actions(&mut rng, &mut acts);
            e.world_mut().step(&acts).unwrap();
        }
        random += e.world().steps();
    }
    assert!(
        planned * 10 <= random * 11,
        "planned {planned} vs random {random}"
    );
}

#[test]
fn a_stalled_search_hands_over_to_the_guidance() {
    let cfg = Config {
        action_set: ActionSet::Raw,
        ..Config::default()
    };
    let spec = EnvSpec {
        scenario: Some("warehouse".into()),
        ..EnvSpec::default()
    };
    let mut e = Env::new(spec, cfg, 2).unwrap();
    let mut planner = Planner::new(budget(60)).unwrap();
    assert_ne!(planner.plan(e.world()).unwrap().phase, "unstick");
    // Holding never raises a count: ten steps without a gain.
    for _ in 0..10 {
        e.world_mut().step(&[HOLD; 3]).unwrap();
    }
    let d = planner.plan(e.world()).unwrap();
    assert_eq!(d.phase, "unstick");
    assert_eq!(d.actions, e.world().best_actions());
    // Once coverage grows again the search takes over.
    e.world_mut().step(&d.actions).unwrap();
    assert_ne!(planner.plan(e.world()).unwrap().phase, "unstick");
}

/// Plays an episode with the planner and returns its steps, checking that
/// every checked decision's expected finish is no later than the one
/// before (what the completion check promises).
fn planned_steps(e: &mut Env, cfg: MctsConfig) -> u32 {
    let mut planner = Planner::new(cfg).unwrap();
    let mut promised = u32::MAX;
    while !e.world().done() {
        let d = planner.plan(e.world()).unwrap();
        if let Some(f) = d.finish {
            assert!(f <= promised, "finish {f} after promising {promised}");
            promised = f;
        }
        e.world_mut().step(&d.actions).unwrap();
    }
    e.world().steps()
}

fn greedy_steps(e: &mut Env) -> u32 {
    while !e.world().done() {
        let acts = e.world().best_actions();
        e.world_mut().step(&acts).unwrap();
    }
    e.world().steps()
}

#[test]
fn the_planner_never_needs_more_steps_than_the_guidance() {
    // Decoupled search (eight robots) and joint search (three), on a tiny
    // budget where the tree's own moves are often poor.
    for (scenario, n, seed) in [("open", 8, 0), ("office", 3, 0), ("warehouse", 3, 2)] {
        let mut planned = env(scenario, n, seed);
        let steps = planned_steps(&mut planned, budget(20));
        let greedy = greedy_steps(&mut env(scenario, n, seed));
        assert_eq!(planned.world().cpr(), 1.0, "{scenario} {n}");
        assert!(steps <= greedy, "{scenario} {n}: {steps} > {greedy}");
    }
}
