//! Checksums of observations, rewards, counts, sweeps and overlap over varied
//! worlds: every scenario, a 100-column map at 0.3 m, the footprint sensor,
//! k = 1, 7 and 9. Run it before and after an optimisation
//! (`cargo run --release --example differ`): no line may change.
use robocover_core::config::{Config, SensorKind};
use robocover_core::episode::env::{Env, EnvSpec};
use robocover_core::grid::map::{Map, FREE, OCCUPIED};
use robocover_core::obs::encoding;
use robocover_core::obs::metrics::Metrics;
use robocover_core::rng::Rng;

fn run(label: &str, spec: EnvSpec, cfg: Config, steps: usize) {
    let mut h = 0u64;
    let mut mix = |x: u64| h = (h ^ x).wrapping_mul(0x100000001b3);
    for seed in 0..4u64 {
        let mut env = Env::new(spec.clone(), cfg.clone(), seed).expect("env");
        let mut rng = Rng::new(seed + 11);
        let n = env.n_robots();
        let mut obs = vec![0f32; n * encoding::obs_len(n)];
        let mut masks = vec![0i8; n * 3];
        for _ in 0..steps {
            if env.world().done() {
                env.reset(None).expect("reset");
            }
            env.world().masks(&mut masks);
            let acts: Vec<usize> = (0..n)
                .map(|i| {
                    let legal = masks[i * 3..i * 3 + 3]
                        .iter()
                        .filter(|&&m| m == 1)
                        .count()
                        .max(1);
                    rng.below(legal)
                })
                .collect();
            let info = env.world_mut().step(&acts).expect("step");
            encoding::observations(env.world(), &mut obs);
            obs.iter().for_each(|x| mix(x.to_bits() as u64));
            mix(info.reward.to_bits());
            let w = env.world();
            w.swept().iter().for_each(|s| mix(s.count() as u64));
            mix(w.shared_sweeps() as u64);
            w.coverage().counts().iter().for_each(|&c| mix(c as u64));
            mix(Metrics::of(w).overlap_max.to_bits());
        }
    }
    println!("{label:<28} {h:016x}");
}

fn main() {
    for name in ["warehouse", "open", "maze", "office", "random"] {
        let spec = EnvSpec {
            scenario: Some(name.into()),
            ..EnvSpec::default()
        };
        run(name, spec, Config::default(), 400);
    }
    // 100 x 70 cells at 0.3 m (not a power of two), random boxes.
    let (rows, cols) = (70, 100);
    let mut g = vec![FREE; rows * cols];
    let mut rng = Rng::new(5);
    for _ in 0..40 {
        let (r0, c0) = (rng.below(rows - 4), rng.below(cols - 4));
        for r in r0..r0 + 3 {
            for c in c0..c0 + 3 {
                g[r * cols + c] = OCCUPIED;
            }
        }
    }
    for c in 0..cols {
        g[c] = OCCUPIED;
        g[(rows - 1) * cols + c] = OCCUPIED;
    }
    let map = Map::new(rows, cols, g, 0.3, [-2.0, 1.5, 0.0]).expect("map");
    let wide = EnvSpec {
        map: Some(map),
        n_robots: Some(4),
        ..EnvSpec::default()
    };
    run("wide 100 cols, k=2", wide.clone(), Config::default(), 300);
    run(
        "wide 100 cols, k=7",
        wide.clone(),
        Config {
            k: 7,
            ..Config::default()
        },
        300,
    );
    run(
        "wide footprint, k=1",
        wide,
        Config {
            k: 1,
            sensor: SensorKind::Footprint,
            ..Config::default()
        },
        300,
    );
    let office = EnvSpec {
        scenario: Some("office".into()),
        ..EnvSpec::default()
    };
    run(
        "office k=1",
        office.clone(),
        Config {
            k: 1,
            ..Config::default()
        },
        300,
    );
    run(
        "office k=9",
        office,
        Config {
            k: 9,
            ..Config::default()
        },
        300,
    );
}
