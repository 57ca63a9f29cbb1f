//! Snapshots: an env restored from one continues exactly as the original,
//! and bad bytes are refused without touching the env.

use robocover_core::config::{Config, SensorKind};
use robocover_core::episode::env::{Env, EnvSpec};
use robocover_core::episode::vector::{Outputs, VectorEnv};
use robocover_core::obs::metrics::Metrics;
use robocover_core::rng::Rng;
use robocover_core::Error;

fn env(scenario: &str, sensor: SensorKind, seed: u64) -> Env {
    team_env(scenario, sensor, 3, seed)
}

/// An env of `robots` robots, k = 2 for the LiDAR and 1 for the footprint.
fn team_env(scenario: &str, sensor: SensorKind, robots: usize, seed: u64) -> Env {
    let spec = EnvSpec {
        scenario: Some(scenario.into()),
        n_robots: Some(robots),
        ..EnvSpec::default()
    };
    let cfg = Config {
        sensor,
        k: if sensor == SensorKind::Lidar { 2 } else { 1 },
        ..Config::default()
    };
    Env::new(spec, cfg, seed).unwrap()
}

/// Everything an episode shows, as text: metrics, counts and poses.
fn fingerprint(e: &Env) -> String {
    let w = e.world();
    format!(
        "{:?} {:?} {:?} {:?}",
        Metrics::of(w),
        w.coverage().counts(),
        w.robots(),
        w.best_actions()
    )
}

/// Plays `steps` random legal steps (resetting as episodes end) and
/// returns what each step showed.
fn play(e: &mut Env, rng: &mut Rng, steps: usize) -> Vec<String> {
    let mut acts = vec![];
    (0..steps)
        .map(|_| {
            if e.world().done() {
                e.reset(None).unwrap();
            }
            e.world().random_actions(rng, &mut acts);
            let info = e.world_mut().step(&acts).unwrap();
            format!("{info:?} {}", fingerprint(e))
        })
        .collect()
}

#[test]
fn a_restored_env_continues_step_for_step() {
    for (scenario, sensor) in [
        ("warehouse", SensorKind::Lidar),
        ("random", SensorKind::Lidar),
        ("office", SensorKind::Footprint),
    ] {
        let mut original = env(scenario, sensor, 5);
        original.reset(Some(9)).unwrap();
        let mut rng = Rng::new(1);
        play(&mut original, &mut rng, 25);
        let snap = original.snapshot();
        // Another seed and a fresh episode: the snapshot replaces both.
        let mut copy = env(scenario, sensor, 77);
        copy.reset(Some(3)).unwrap();
        copy.restore(&snap).unwrap();
        assert_eq!(fingerprint(&copy), fingerprint(&original), "{scenario}");
        assert_eq!(
            copy.snapshot(),
            snap,
            "{scenario}: a restored env snapshots the same"
        );
        // Past the end of the episode and through resets without a seed,
        // which draw from the restored stream (and, for `random`, new maps).
        let (mut a, mut b) = (rng.clone(), rng);
        assert_eq!(
            play(&mut original, &mut a, 400),
            play(&mut copy, &mut b, 400),
            "{scenario}"
        );
        assert!(original.episodes() > 1);
    }
}

#[test]
fn bad_snapshots_are_refused_and_change_nothing() {
    let mut e = env("warehouse", SensorKind::Lidar, 5);
    let mut rng = Rng::new(2);
    play(&mut e, &mut rng, 10);
    let snap = e.snapshot();
    let before = fingerprint(&e);
    let mut target = env("warehouse", SensorKind::Lidar, 5);
    let fresh = fingerprint(&target);
    for cut in (0..snap.len()).step_by(97).chain([snap.len() - 1]) {
        let err = target.restore(&snap[..cut]).unwrap_err();
        assert!(matches!(err, Error::Snapshot(_)), "cut at {cut}: {err:?}");
        assert_eq!(fingerprint(&target), fresh);
    }
    // Any one altered byte past the version (whose own message is below).
    for at in (10..snap.len()).step_by(13).chain([snap.len() - 1]) {
        let mut altered = snap.clone();
        altered[at] ^= 0x40;
        let msg = target.restore(&altered).unwrap_err().to_string();
        assert!(msg.contains("checksum"), "byte {at}: {msg}");
        assert_eq!(fingerprint(&target), fresh);
    }
    let mut longer = snap.clone();
    longer.push(0);
    assert!(matches!(target.restore(&longer), Err(Error::Snapshot(_))));
    assert!(matches!(
        target.restore(b"not a snapshot at all"),
        Err(Error::Snapshot(_))
    ));
    let mut version = snap.clone();
    version[8] ^= 0xff;
    let msg = target.restore(&version).unwrap_err().to_string();
    assert!(msg.contains("version"), "{msg}");
    // Another team size, sensor or scenario: a clear refusal.
    for other in [
        env("open", SensorKind::Lidar, 5),
        env("warehouse", SensorKind::Footprint, 5),
    ] {
        let mut other = other;
        let msg = other.restore(&snap).unwrap_err().to_string();
        assert!(
            msg.contains("another map, team size or configuration"),
            "{msg}"
        );
    }
    target.restore(&snap).unwrap();
    assert_eq!(fingerprint(&target), before);
}

#[test]
fn a_restored_vector_env_continues_step_for_step() {
    let spec = EnvSpec {
        scenario: Some("random".into()),
        n_robots: Some(2),
        max_cycles: Some(30),
        ..EnvSpec::default()
    };
    let make = |seed| VectorEnv::new(spec.clone(), Config::default(), 3, seed).unwrap();
    let (mut a, mut b) = (make(4), make(8));
    let (n, len, acts) = (a.n_robots(), a.obs_len(), a.n_actions());
    let sizes = (3 * n * len, 3 * n * acts, 3 * n);
    let run = |v: &mut VectorEnv, steps: usize, seed: u64| -> Vec<(Vec<f32>, Vec<f32>)> {
        let mut rng = Rng::new(seed);
        let (mut obs, mut masks) = (vec![0f32; sizes.0], vec![0i8; sizes.1]);
        let (mut rew, mut term, mut trunc) = (
            vec![0f32; sizes.2],
            vec![false; sizes.2],
            vec![false; sizes.2],
        );
        (0..steps)
            .map(|_| {
                // Action 0 is always legal (hold when nothing else is).
                let actions: Vec<usize> = (0..sizes.2).map(|_| rng.below(1)).collect();
                v.step(
                    &actions,
                    Outputs {
                        obs: &mut obs,
                        masks: &mut masks,
                        rewards: &mut rew,
                        terminated: &mut term,
                        truncated: &mut trunc,
                    },
                )
                .unwrap();
                (obs.clone(), rew.clone())
            })
            .collect()
    };
    let (mut obs, mut masks) = (vec![0f32; sizes.0], vec![0i8; sizes.1]);
    a.reset(Some(4), &mut obs, &mut masks).unwrap();
    run(&mut a, 40, 1);
    b.restore(&a.snapshot()).unwrap();
    assert_eq!(b.seeds(), a.seeds());
    assert_eq!(run(&mut a, 50, 2), run(&mut b, 50, 2));
}

/// Every state a step reaches passes the checks a snapshot's reader makes
/// (robots clear of obstacles and within their limits, and so on), on every
/// scenario and both sensors, with teams crowded enough to touch.
#[test]
fn every_reached_state_restores() {
    for scenario in ["warehouse", "open", "maze", "office", "random"] {
        for sensor in [SensorKind::Lidar, SensorKind::Footprint] {
            let mut e = team_env(scenario, sensor, 8, 3);
            let mut copy = team_env(scenario, sensor, 8, 4);
            let (mut rng, mut acts) = (Rng::new(5), vec![]);
            for step in 0..150 {
                if e.world().done() {
                    e.reset(None).unwrap();
                }
                e.world().random_actions(&mut rng, &mut acts);
                e.world_mut().step(&acts).unwrap();
                if let Err(err) = copy.restore(&e.snapshot()) {
                    panic!("{scenario} {sensor:?} step {step}: {err}");
                }
            }
        }
    }
}
