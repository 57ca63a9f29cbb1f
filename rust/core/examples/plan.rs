//! Plans an episode with MCTS and prints decision latency and the memory
//! the trees hold.
//! `cargo run --release --example plan -- [iterations] [threads] [steps] [robots] [reuse] [memory_mb] [scenario] [sensor] [action_set] [finish_check]`
//! (`memory_mb` `-` for the default budget; scenario warehouse, sensor
//! lidar and action set top3 unless given, footprint with k = 1); also a
//! profiling target.

use std::alloc::{GlobalAlloc, Layout};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use robocover_core::config::{ActionSet, Config, SensorKind};
use robocover_core::episode::env::{Env, EnvSpec};
use robocover_core::mcts::{MctsConfig, Planner};
use robocover_core::obs::metrics::Metrics;

/// The allocator the Python extension ships with, counting live bytes and
/// their peak so that tree memory is measured, not estimated.
struct Counting;

static LIVE: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let now = LIVE.fetch_add(layout.size(), Ordering::Relaxed) + layout.size();
        PEAK.fetch_max(now, Ordering::Relaxed);
        unsafe { mimalloc::MiMalloc.alloc(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        LIVE.fetch_sub(layout.size(), Ordering::Relaxed);
        unsafe { mimalloc::MiMalloc.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn main() {
    let arg = |i: usize, d: u64| {
        std::env::args()
            .nth(i)
            .and_then(|s| s.parse().ok())
            .unwrap_or(d)
    };
    let (iterations, threads, steps) =
        (arg(1, 1200) as u32, arg(2, 1) as usize, arg(3, 60) as usize);
    let (robots, reuse) = (arg(4, 3) as usize, arg(5, 0) == 1);
    let memory_mb = std::env::args().nth(6).and_then(|s| s.parse().ok());
    let scenario = std::env::args()
        .nth(7)
        .unwrap_or_else(|| "warehouse".into());
    let mut cfg = match std::env::args().nth(8).as_deref() {
        None | Some("lidar") => Config::default(),
        Some("footprint") => Config {
            sensor: SensorKind::Footprint,
            k: 1,
            ..Config::default()
        },
        Some(other) => {
            eprintln!("sensor must be lidar or footprint, got {other:?}");
            std::process::exit(2);
        }
    };
    cfg.action_set = match std::env::args().nth(9).as_deref() {
        None | Some("top3") => ActionSet::Top3,
        Some("raw") => ActionSet::Raw,
        Some(other) => {
            eprintln!("action set must be top3 or raw, got {other:?}");
            std::process::exit(2);
        }
    };
    let spec = EnvSpec {
        scenario: Some(scenario.clone()),
        n_robots: Some(robots),
        ..EnvSpec::default()
    };
    let mut env = Env::new(spec, cfg, 0).unwrap_or_else(|e| {
        eprintln!("{e}");
        std::process::exit(2);
    });
    let mut planner = Planner::new(MctsConfig {
        iterations,
        time_limit: None,
        reuse,
        memory_mb,
        finish_check: arg(10, 1) == 1,
        ..MctsConfig::default()
    })
    .expect("valid config");
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("pool");
    // A first decision, not counted, allocates what lives on without trees
    // (thread-local scratch, lazily built tables); the peak counts from what
    // the process holds after it, its trees dropped.
    pool.install(|| planner.plan(env.world())).expect("search");
    planner.clear();
    let treeless = LIVE.load(Ordering::Relaxed);
    let (mut ms, mut peak_mb) = (Vec::new(), 0f64);
    // A checksum of every decision's actions and search counts: without a
    // time limit it must not change under an optimisation.
    let mut h = 0xcbf29ce484222325u64;
    let mut mix = |x: u64| h = (h ^ x).wrapping_mul(0x100000001b3);
    for _ in 0..steps {
        if env.world().done() {
            break;
        }
        PEAK.store(LIVE.load(Ordering::Relaxed), Ordering::Relaxed);
        let t = Instant::now();
        let d = pool.install(|| planner.plan(env.world())).expect("search");
        ms.push(t.elapsed().as_secs_f64() * 1e3);
        peak_mb = peak_mb.max(PEAK.load(Ordering::Relaxed).saturating_sub(treeless) as f64 / 1e6);
        d.actions.iter().for_each(|&a| mix(a as u64));
        mix(u64::from(d.iterations) << 32 | d.nodes as u64);
        mix(d.expected_gain.to_bits());
        env.world_mut().step(&d.actions).expect("step");
    }
    ms.sort_by(f64::total_cmp);
    let pct = |p: f64| ms[((ms.len() - 1) as f64 * p).round() as usize];
    let m = Metrics::of(env.world());
    println!(
        "{scenario}, {robots} robots, {} actions, {iterations} iterations, {threads} threads, reuse \
         {reuse}, memory_mb {memory_mb:?}: {} decisions, \
         p50 {:.1} ms, p99 {:.1} ms, peak {:.1} MB; cpr {:.3} after {} steps, overlap_max {:.3}, \
         decisions {h:016x}",
        format!("{:?}", env.world().config().action_set).to_lowercase(),
        ms.len(),
        pct(0.5),
        pct(0.99),
        peak_mb,
        m.cpr,
        m.steps,
        m.overlap_max
    );
}
