//! Property-based fuzzing of what the engine reads from outside: map files
//! (PGM, PNG, ROS YAML), configurations, and steps with any action. Each
//! property holds for every input: no panic, and whatever is accepted
//! keeps the engine's invariants.
//!
//! CI runs a few hundred cases per property; a longer run:
//! `PROPTEST_CASES=20000 cargo test --release --test fuzz`.

use std::path::PathBuf;

use proptest::prelude::*;
use robocover_core::config::{ActionSet, Config, SensorKind};
use robocover_core::episode::env::{Env, EnvSpec};
use robocover_core::grid::map::{Map, FREE, OCCUPIED};
use robocover_core::grid::mapio::{self, ImageParams};
use robocover_core::obs::encoding::{obs_len, observations};

/// A file in this test's own temporary folder.
fn scratch(name: &str, bytes: &[u8]) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("robocover-fuzz-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(name);
    std::fs::write(&path, bytes).unwrap();
    path
}

/// Bytes that start like an image often enough to reach the decoders.
fn image_bytes() -> impl Strategy<Value = Vec<u8>> {
    let head = prop_oneof![
        Just(b"P5\n".to_vec()),
        Just(b"P2\n".to_vec()),
        Just(b"P5\n4 3\n255\n".to_vec()),
        Just(b"P2\n2 2\n9\n".to_vec()),
        Just(b"\x89PNG\r\n\x1a\n".to_vec()),
        Just(Vec::new()),
    ];
    (head, prop::collection::vec(any::<u8>(), 0..300)).prop_map(|(mut h, tail)| {
        h.extend(tail);
        h
    })
}

/// Numbers at and past the edges of every domain.
fn edgy() -> impl Strategy<Value = f64> {
    prop_oneof![
        Just(f64::NAN),
        Just(f64::INFINITY),
        Just(f64::NEG_INFINITY),
        Just(-1.0),
        Just(0.0),
        Just(1e-300),
        Just(1e300),
        Just(2f64.powi(64)),
        0.001f64..50.0,
    ]
}

/// A small map with walls round it and random obstacles inside.
fn small_map() -> impl Strategy<Value = Map> {
    (
        4usize..14,
        4usize..14,
        prop::collection::vec(0u8..10, 14 * 14),
    )
        .prop_map(|(r, c, cells)| {
            let mut g = vec![FREE; r * c];
            for i in 0..r {
                for j in 0..c {
                    let edge = i == 0 || j == 0 || i == r - 1 || j == c - 1;
                    if edge || cells[i * 14 + j] == 0 {
                        g[i * c + j] = OCCUPIED;
                    }
                }
            }
            // A free centre, so that most maps take a robot.
            g[(r / 2) * c + c / 2] = FREE;
            Map::new(r, c, g, 0.5, [0.0; 3]).unwrap()
        })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    #[test]
    fn image_loaders_never_panic(bytes in image_bytes(), negate: bool) {
        let path = scratch("map.img", &bytes);
        let params = ImageParams { negate, ..ImageParams::default() };
        if let Ok(map) = mapio::load_image(&path, &params) {
            prop_assert_eq!(map.grid().len(), map.rows() * map.cols());
        }
    }

    #[test]
    fn yaml_loader_never_panics(
        keys in prop::collection::vec(
            prop_oneof![
                Just("image: map.pgm"), Just("image: /dev/null"), Just("image: ../x.png"),
                Just("resolution: 0.05"), Just("resolution: -1"), Just("resolution: .nan"),
                Just("origin: [0, 0, 0]"), Just("origin: [1e400, 0]"), Just("origin: x"),
                Just("negate: 1"), Just("negate: maybe"), Just("occupied_thresh: 2"),
                Just("free_thresh: 0.9"), Just("mode: raw"), Just("mode: scale"),
                Just("[unbalanced"), Just("a: &x 1"), Just("b: *x"), Just("- list"),
            ],
            0..8,
        ),
        image in image_bytes(),
    ) {
        scratch("map.pgm", &image);
        let path = scratch("map.yaml", keys.join("\n").as_bytes());
        if let Ok(map) = mapio::load_ros_yaml(&path) {
            prop_assert!(map.resolution() > 0.0);
        }
    }

    #[test]
    fn any_configuration_builds_or_is_refused(
        range in edgy(), fov in edgy(), radius in edgy(), v_max in edgy(),
        omega in edgy(), dt in edgy(), decel in edgy(), target in edgy(),
        k in any::<u8>(), footprint: bool, raw: bool,
    ) {
        let mut cfg = Config {
            sensor: if footprint { SensorKind::Footprint } else { SensorKind::Lidar },
            sensor_range: range,
            fov_deg: fov,
            k,
            target,
            dt,
            action_set: if raw { ActionSet::Raw } else { ActionSet::Top3 },
            ..Config::default()
        };
        cfg.robot.radius = radius;
        cfg.robot.v_max = v_max;
        cfg.robot.omega_max = omega;
        cfg.robot.decel = decel;
        let spec = EnvSpec { scenario: Some("open".into()), n_robots: Some(2), ..EnvSpec::default() };
        if let Ok(mut env) = Env::new(spec, cfg, 0) {
            let actions = env.world().best_actions();
            env.world_mut().step(&actions).unwrap();
            prop_assert!((0.0..=1.0).contains(&env.world().cpr()));
        }
    }

    #[test]
    fn any_actions_keep_the_invariants(
        map in small_map(),
        n in 1usize..4,
        footprint: bool,
        raw: bool,
        actions in prop::collection::vec(prop_oneof![0usize..16, any::<usize>()], 60),
        seed: u64,
    ) {
        let cfg = Config {
            sensor: if footprint { SensorKind::Footprint } else { SensorKind::Lidar },
            k: if footprint { 1 } else { 2 },
            action_set: if raw { ActionSet::Raw } else { ActionSet::Top3 },
            ..Config::default()
        };
        let spec = EnvSpec { map: Some(map), n_robots: Some(n), ..EnvSpec::default() };
        let Ok(mut env) = Env::new(spec, cfg, seed) else {
            // Too small a map for the team is refused, never a panic.
            return Ok(());
        };
        let size = env.world().config().action_set.size();
        let mut obs = vec![0f32; n * obs_len(n)];
        let mut masks = vec![0i8; n * size];
        for joint in actions.chunks(n).take(20) {
            if env.world().done() || joint.len() < n {
                break;
            }
            let counts = env.world().coverage().counts().to_vec();
            let before = env.world().cpr();
            let result = env.world_mut().step(joint);
            if joint.iter().any(|&a| a >= size) {
                prop_assert!(result.is_err());
                prop_assert_eq!(env.world().coverage().counts(), &counts[..]);
                continue;
            }
            prop_assert!(result.is_ok());
            let after = env.world().coverage().counts();
            prop_assert!(after.iter().zip(&counts).all(|(a, b)| a >= b), "counts never fall");
            prop_assert!(env.world().cpr() >= before && env.world().cpr() <= 1.0);
            observations(env.world(), &mut obs);
            prop_assert!(obs.iter().all(|x| x.is_finite()));
            env.world().masks(&mut masks);
            for robot in masks.chunks(size) {
                prop_assert!(robot.iter().all(|&m| m == 0 || m == 1));
                prop_assert!(robot.contains(&1), "some action is always legal");
            }
        }
    }
}
