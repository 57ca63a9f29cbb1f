//! `robocover._core`: the Python face of robocover-core.
//!
//! Thin by design: argument conversion, numpy arrays written in place,
//! the GIL released around long calls, and every core error mapped to a
//! Python exception in one place ([`errors`]).

mod config;
mod env;
mod errors;
mod map;
mod planner;

use pyo3::prelude::*;

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<map::PyMap>()?;
    m.add_class::<env::CoreEnv>()?;
    m.add_class::<planner::CorePlanner>()?;
    m.add_function(wrap_pyfunction!(map::load_image, m)?)?;
    m.add_function(wrap_pyfunction!(map::load_ros_yaml, m)?)?;
    m.add_function(wrap_pyfunction!(map::scenario_map, m)?)?;
    m.add_function(wrap_pyfunction!(map::scenario_names, m)?)?;
    m.add_function(wrap_pyfunction!(map::scenario_info, m)?)?;
    m.add_function(wrap_pyfunction!(config::config_keys, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    let colours: Vec<(u8, u8, u8)> = (0..9)
        .map(|i| {
            let c = robocover_core::render::robot_colour(i);
            (c[0], c[1], c[2])
        })
        .collect();
    m.add("ROBOT_COLOURS", colours)?;
    Ok(())
}
