//! `CorePlanner`: the MCTS planner, kept between decisions.

use pyo3::prelude::*;
use pyo3::types::PyDict;
use robocover_core::mcts::{MctsConfig, Planner, TreeMode};
use robocover_core::threads::Pool;
use robocover_core::Error;

use crate::args;
use crate::env::{thread_pool, CoreEnv};
use crate::errors::{exclusive, shared, to_py, watched, OrRaise};

/// An MCTS planner with its own thread pool; its trees carry over between
/// decisions of one episode.
#[pyclass(module = "robocover._core")]
pub struct CorePlanner {
    planner: Planner,
    pool: Pool,
}

#[pymethods]
impl CorePlanner {
    // Every argument is required: `MCTSPolicy` holds the defaults. `threads`
    // sizes the planner's own pool (the trees, and so the decisions, do not
    // depend on it).
    #[new]
    #[pyo3(signature = (
        *, iterations, time_limit, c, threads, depth, mode, overlap_weight, reuse,
        replan_components, cleanup_cpr, finish_check, memory_mb
    ))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        #[pyo3(from_py_with = args::iterations)] iterations: u32,
        time_limit: Option<f64>,
        c: f64,
        #[pyo3(from_py_with = args::threads)] threads: usize,
        #[pyo3(from_py_with = args::depth)] depth: u32,
        mode: &str,
        overlap_weight: f64,
        reuse: bool,
        #[pyo3(from_py_with = args::replan_components)] replan_components: Option<usize>,
        cleanup_cpr: Option<f64>,
        finish_check: bool,
        memory_mb: Option<f64>,
    ) -> PyResult<Self> {
        let mode = args::pick(
            "mode",
            mode,
            &[
                ("auto", TreeMode::Auto),
                ("joint", TreeMode::Joint),
                ("decoupled", TreeMode::Decoupled),
            ],
        )
        .map_err(|m| to_py(py, Error::Config(m)))?;
        let cfg = MctsConfig {
            iterations,
            time_limit,
            c,
            depth,
            overlap_weight,
            mode,
            reuse,
            replan_components,
            cleanup_cpr,
            finish_check,
            memory_mb,
            ..MctsConfig::default()
        };
        let planner = Planner::new(cfg).or_raise(py)?;
        let pool = thread_pool(py, threads)?;
        Ok(CorePlanner { planner, pool })
    }

    /// Plans the next joint action of `env` (the GIL is released while it
    /// searches); returns (actions, stats).
    fn plan<'py>(
        slf: &Bound<'_, Self>,
        py: Python<'py>,
        env: &Bound<'py, CoreEnv>,
        seed: u64,
    ) -> PyResult<(Vec<usize>, Bound<'py, PyDict>)> {
        let mut this = exclusive(slf)?;
        let this = &mut *this;
        this.planner.set_seed(seed);
        let env = shared(env)?;
        let (planner, pool, world) = (&mut this.planner, &this.pool, env.world());
        let d = watched(py, Some(pool), || planner.plan(world));
        if d.is_err() {
            // An interrupted search leaves partial trees.
            planner.clear();
        }
        let d = d?;
        let stats = PyDict::new(py);
        stats.set_item("phase", d.phase)?;
        stats.set_item("iterations", d.iterations)?;
        stats.set_item("wall_ms", d.seconds * 1000.0)?;
        stats.set_item("nodes", d.nodes)?;
        stats.set_item("reused_nodes", d.reused)?;
        stats.set_item("max_depth", d.max_depth)?;
        stats.set_item("root_visits", d.root_visits)?;
        stats.set_item("actions", d.actions.clone())?;
        stats.set_item("expected_gain", d.expected_gain)?;
        stats.set_item("tree_bytes", d.tree_bytes)?;
        stats.set_item("line", d.line.clone())?;
        stats.set_item("finish", d.finish)?;
        stats.set_item("choice", d.choice)?;
        Ok((d.actions, stats))
    }

    /// Forgets the trees (call at a new episode).
    fn clear(slf: &Bound<'_, Self>) -> PyResult<()> {
        exclusive(slf)?.planner.clear();
        Ok(())
    }
}
