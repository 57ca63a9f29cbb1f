//! Coverage that finishes: the counting rule, the guidance in the cases
//! that used to stall it, and the default episode length.

mod common;
use common::text_map;

use robocover_core::config::{ActionSet, Config, CountRule, SensorKind, HOLD};
use robocover_core::episode::env::{default_max_cycles, Env, EnvSpec};
use robocover_core::grid::map::{Map, FREE, OCCUPIED};
use robocover_core::obs::metrics::Metrics;

/// Plays greedy (every robot on its best action) to the end of the
/// episode and returns the final metrics.
fn greedy(env: &mut Env) -> Metrics {
    while !env.world().done() {
        let acts = env.world().best_actions();
        env.world_mut().step(&acts).unwrap();
    }
    Metrics::of(env.world())
}

fn holding_counts(rule: CountRule) -> (Vec<u8>, Vec<u8>) {
    let cfg = Config {
        action_set: ActionSet::Raw,
        count_rule: rule,
        ..Config::default()
    };
    let mut env = Env::new(EnvSpec::default(), cfg, 4).unwrap();
    let before = env.world().coverage().counts().to_vec();
    for _ in 0..5 {
        env.world_mut().step(&[HOLD; 3]).unwrap();
    }
    (before, env.world().coverage().counts().to_vec())
}

#[test]
fn holding_never_raises_a_count() {
    let (before, after) = holding_counts(CountRule::NewViewpoint);
    assert_eq!(before, after);
    // The old rule counts every step, holding or not.
    let (before, after) = holding_counts(CountRule::EveryStep);
    assert!(after.iter().zip(&before).any(|(a, b)| a > b));
}

#[test]
fn a_cell_counts_again_from_a_new_viewpoint() {
    // One robot in an open room: k = 2 needs two viewpoints, which greedy
    // play alone provides by moving on.
    let rows: Vec<String> = (0..12)
        .map(|r| {
            if r == 0 || r == 11 {
                "#".repeat(12)
            } else {
                format!("#{}#", ".".repeat(10))
            }
        })
        .collect();
    let rows: Vec<&str> = rows.iter().map(String::as_str).collect();
    let spec = EnvSpec {
        map: Some(text_map(&rows)),
        starts: Some(vec![[3.0, 3.0, 0.0]]),
        ..EnvSpec::default()
    };
    let mut env = Env::new(spec, Config::default(), 0).unwrap();
    let m = greedy(&mut env);
    assert_eq!(m.cpr, 1.0, "{m:?}");
    assert!(env.world().coverage().counts().iter().any(|&c| c >= 2));
}

#[test]
fn two_robots_meeting_head_on_in_a_corridor_both_finish() {
    // Two rooms joined by a corridor one navigable cell wide (1.5 m), the
    // robots starting in opposite rooms: with the footprint sensor both
    // must drive through it, and they meet on the way.
    let mut rows = vec!["#".repeat(30)];
    for r in 0..8 {
        let corridor = (3..6).contains(&r);
        let mid = if corridor { "." } else { "#" };
        rows.push(format!(
            "#{}{}{}#",
            ".".repeat(6),
            mid.repeat(16),
            ".".repeat(6)
        ));
    }
    rows.push("#".repeat(30));
    let rows: Vec<&str> = rows.iter().map(String::as_str).collect();
    let cfg = Config {
        sensor: SensorKind::Footprint,
        k: 1,
        ..Config::default()
    };
    let spec = EnvSpec {
        map: Some(text_map(&rows)),
        starts: Some(vec![[2.0, 2.25, 0.0], [13.0, 2.25, std::f64::consts::PI]]),
        ..EnvSpec::default()
    };
    let mut env = Env::new(spec, cfg, 0).unwrap();
    // The closest the two came while both were inside the corridor.
    let mut closest = f64::INFINITY;
    while !env.world().done() {
        let acts = env.world().best_actions();
        env.world_mut().step(&acts).unwrap();
        let r = env.world().robots();
        if r.iter().all(|s| (4.0..11.0).contains(&s.x)) {
            closest = closest.min((r[0].x - r[1].x).hypot(r[0].y - r[1].y));
        }
    }
    let m = Metrics::of(env.world());
    assert_eq!(m.cpr, 1.0, "{m:?}");
    assert!(
        closest < 1.5,
        "the robots never met in the corridor ({closest} m)"
    );
}

#[test]
fn a_thin_strip_along_a_wall_gets_covered() {
    // A room with a niche one cell deep and six long in its north wall:
    // far below the observation's 2 m² component threshold, and seen only
    // from close by.
    let mut rows = vec!["#".repeat(14)];
    rows.push(format!("####{}####", ".".repeat(6)));
    for _ in 0..10 {
        rows.push(format!("#{}#", ".".repeat(12)));
    }
    rows.push("#".repeat(14));
    let rows: Vec<&str> = rows.iter().map(String::as_str).collect();
    let map = text_map(&rows);
    for sensor in [SensorKind::Lidar, SensorKind::Footprint] {
        let cfg = Config {
            sensor,
            k: if sensor == SensorKind::Lidar { 2 } else { 1 },
            ..Config::default()
        };
        let spec = EnvSpec {
            map: Some(map.clone()),
            starts: Some(vec![[1.5, 1.5, 0.0]]),
            ..EnvSpec::default()
        };
        let mut env = Env::new(spec, cfg, 0).unwrap();
        let m = greedy(&mut env);
        assert_eq!(m.cpr, 1.0, "{sensor:?}: {m:?}");
    }
}

#[test]
fn greedy_finishes_every_scenario_within_the_default_length() {
    for scenario in ["warehouse", "open", "maze", "office", "random"] {
        for (sensor, k) in [(SensorKind::Lidar, 2), (SensorKind::Footprint, 1)] {
            for n in [1, 4, 16] {
                let cfg = Config {
                    sensor,
                    k,
                    ..Config::default()
                };
                let spec = EnvSpec {
                    scenario: Some(scenario.into()),
                    n_robots: Some(n),
                    ..EnvSpec::default()
                };
                let mut env = Env::new(spec, cfg, 7).unwrap();
                let m = greedy(&mut env);
                assert_eq!(m.cpr, 1.0, "{scenario} {sensor:?} N={n}: {m:?}");
            }
        }
    }
}

#[test]
fn the_default_length_follows_area_team_and_sensor() {
    let env = |n: usize, sensor: SensorKind, max_cycles: Option<u32>| {
        let cfg = Config {
            sensor,
            k: 1,
            ..Config::default()
        };
        let spec = EnvSpec {
            n_robots: Some(n),
            max_cycles,
            ..EnvSpec::default()
        };
        Env::new(spec, cfg, 0).unwrap()
    };
    let one = env(1, SensorKind::Footprint, None);
    let four = env(4, SensorKind::Footprint, None);
    let lidar = env(1, SensorKind::Lidar, None);
    let cycles = |e: &Env| e.world().config().max_cycles;
    assert_eq!(cycles(&one), default_max_cycles(one.world()));
    assert!(cycles(&one) > cycles(&four) && cycles(&one) > cycles(&lidar));
    // One robot sweeping the warehouse by its footprint drives over 600 m.
    assert!(cycles(&one) as f64 * 0.7 > 600.0, "{}", cycles(&one));
    assert_eq!(cycles(&env(1, SensorKind::Footprint, Some(77))), 77);
}

#[test]
fn a_guided_robot_does_not_hold_short_of_a_wall() {
    // Cells of 0.25 m under a robot of radius 0.3: its next cell lies closer
    // than its shortest forward move, with a wall just beyond.
    let (rows, cols) = (40, 40);
    let mut g = vec![FREE; rows * cols];
    for r in 0..rows {
        for c in 0..cols {
            let border = r == 0 || c == 0 || r == rows - 1 || c == cols - 1;
            if border || ((10..30).contains(&r) && (18..22).contains(&c)) {
                g[r * cols + c] = OCCUPIED;
            }
        }
    }
    let cfg = Config {
        sensor: SensorKind::Footprint,
        k: 1,
        action_set: ActionSet::Raw,
        robot: robocover_core::config::RobotParams {
            radius: 0.3,
            ..Default::default()
        },
        ..Config::default()
    };
    let spec = EnvSpec {
        map: Some(Map::new(rows, cols, g, 0.25, [0.0; 3]).unwrap()),
        starts: Some(vec![[3.98, 4.10, 0.25]]),
        ..EnvSpec::default()
    };
    let mut env = Env::new(spec, cfg, 0).unwrap();
    let target = 16 * cols + 16;
    let mut reached = false;
    for _ in 0..30 {
        let acts = env.world().steer(&[Some(target)]).unwrap();
        env.world_mut().step(&acts).unwrap();
        let s = env.world().robots()[0];
        let map = &env.world().model().map;
        reached |= map.cell_of(s.x, s.y) == Some((target / cols, target % cols));
    }
    assert!(reached, "stopped at {:?}", env.world().robots()[0]);
}
