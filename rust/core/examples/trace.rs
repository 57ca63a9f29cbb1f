//! Prints one greedy episode step by step: `-- scenario n sensor seed`.
use robocover_core::config::{Config, SensorKind};
use robocover_core::episode::env::{Env, EnvSpec};

fn main() {
    let a: Vec<String> = std::env::args().skip(1).collect();
    let sensor = if a[2] == "footprint" {
        SensorKind::Footprint
    } else {
        SensorKind::Lidar
    };
    let cfg = Config {
        sensor,
        k: if sensor == SensorKind::Lidar { 2 } else { 1 },
        ..Config::default()
    };
    let spec = EnvSpec {
        scenario: Some(a[0].clone()),
        n_robots: Some(a[1].parse().unwrap()),
        max_cycles: a.get(4).map(|s| s.parse().unwrap()),
        ..EnvSpec::default()
    };
    let seed = a[3].parse().unwrap();
    let mut env = Env::new(spec, cfg, seed).unwrap();
    env.reset(Some(seed)).unwrap();
    while !env.world().done() {
        let w = env.world();
        let acts = w.best_actions();
        let mut line = format!("{:3} cpr {:.3} |", w.steps(), w.cpr());
        for (i, r) in w.robots().iter().enumerate() {
            let rk = &w.rankings()[i];
            let c = rk.order[0];
            line += &format!(
                " ({:5.2},{:5.2},{:5.2}) c{:<2} s{:.2} nf{} |",
                r.x, r.y, r.theta, c, rk.scores[c as usize], rk.n_feasible
            );
        }
        println!("{line}");
        env.world_mut().step(&acts).unwrap();
    }
    println!("end cpr {:.3}", env.world().cpr());
}
