//! `robocover._core`: the Python face of robocover-core.
//!
//! Thin by design: argument conversion, numpy arrays written in place,
//! the GIL released around long calls, and every core error mapped to a
//! Python exception in one place ([`errors`]).

mod args;
mod config;
mod env;
mod errors;
mod map;
mod planner;
mod vector;

use pyo3::prelude::*;

// The engine allocates small scratch buffers on every step from every
// thread; glibc's allocator serialises them (a batched step ran 1.3x
// faster on two threads instead of 2x), mimalloc does not. Its 2.x line
// (the crate's `v2` feature): mimalloc 3.3 crashes a thread's first
// allocation once the thread that loaded the extension has ended
// (microsoft/mimalloc#1287, #1356; tests/test_threads.py), and was no
// faster here.
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

/// Steps a world `steps` times with random legal actions, entirely in the
/// engine (episodes reset as they end), and returns steps per second: the
/// engine's own rate, without Python in the loop.
#[pyfunction]
#[pyo3(signature = (steps, scenario="warehouse", n_robots=3, seed=0))]
fn bench_world_steps(
    py: Python<'_>,
    steps: usize,
    scenario: &str,
    n_robots: usize,
    seed: u64,
) -> PyResult<f64> {
    use robocover_core::episode::env::{Env, EnvSpec};
    let spec = EnvSpec {
        scenario: Some(scenario.into()),
        n_robots: Some(n_robots),
        ..EnvSpec::default()
    };
    let mut env = errors::watched(py, None, || {
        Env::new(spec, robocover_core::Config::default(), seed)
    })?;
    errors::watched(py, None, || env.random_play_rate(steps, seed))
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<map::PyMap>()?;
    m.add_class::<env::CoreEnv>()?;
    m.add_class::<env::StepResult>()?;
    m.add_class::<planner::CorePlanner>()?;
    m.add_class::<vector::CoreVectorEnv>()?;
    m.add_function(wrap_pyfunction!(map::load_image, m)?)?;
    m.add_function(wrap_pyfunction!(map::load_ros_yaml, m)?)?;
    m.add_function(wrap_pyfunction!(map::scenario_names, m)?)?;
    m.add_function(wrap_pyfunction!(map::scenario_info, m)?)?;
    m.add_function(wrap_pyfunction!(config::config_keys, m)?)?;
    m.add_function(wrap_pyfunction!(bench_world_steps, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("MAX_MAP_CELLS", robocover_core::grid::map::MAX_CELLS)?;
    let colours: Vec<(u8, u8, u8)> = (0..9)
        .map(|i| {
            let c = robocover_core::render::robot_colour(i);
            (c[0], c[1], c[2])
        })
        .collect();
    m.add("ROBOT_COLOURS", colours)?;
    let key: Vec<(&str, (u8, u8, u8))> = robocover_core::render::CELL_KEY
        .iter()
        .map(|&(name, c)| (name, (c[0], c[1], c[2])))
        .collect();
    m.add("CELL_COLOURS", key)?;
    m.add(
        "MIN_COMPONENT_AREA",
        robocover_core::world::components::MIN_COMPONENT_AREA,
    )?;
    Ok(())
}
