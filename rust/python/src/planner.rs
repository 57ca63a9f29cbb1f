//! `CorePlanner`: the MCTS planner, kept between decisions.

use pyo3::prelude::*;
use pyo3::types::PyDict;
use robocover_core::mcts::{MctsConfig, Planner, TreeMode};
use robocover_core::Error;

use crate::env::{thread_pool, CoreEnv};
use crate::errors::{to_py, OrRaise};

/// An MCTS planner with its own thread pool; its trees carry over between
/// decisions of one episode.
#[pyclass(module = "robocover._core")]
pub struct CorePlanner {
    planner: Planner,
    pool: rayon::ThreadPool,
}

#[pymethods]
impl CorePlanner {
    #[new]
    #[pyo3(signature = (
        iterations=1200, time_limit=Some(0.75), c=std::f64::consts::SQRT_2, threads=1, trees=2,
        depth=2, mode="auto", overlap_weight=10.0, reuse=true, replan_components=Some(5),
        cleanup_cpr=Some(0.95), terminal_cpr=0.95, terminal_visits=50, joint_limit=81
    ))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        iterations: u32,
        time_limit: Option<f64>,
        c: f64,
        threads: usize,
        trees: usize,
        depth: u32,
        mode: &str,
        overlap_weight: f64,
        reuse: bool,
        replan_components: Option<usize>,
        cleanup_cpr: Option<f64>,
        terminal_cpr: f64,
        terminal_visits: u32,
        joint_limit: usize,
    ) -> PyResult<Self> {
        let mode = match mode {
            "auto" => TreeMode::Auto,
            "joint" => TreeMode::Joint,
            "decoupled" => TreeMode::Decoupled,
            other => {
                return Err(to_py(
                    py,
                    Error::Config(format!(
                        "mode must be \"auto\", \"joint\" or \"decoupled\", got {other:?}"
                    )),
                ))
            }
        };
        let cfg = MctsConfig {
            iterations,
            time_limit,
            c,
            trees,
            seed: 0,
            depth,
            overlap_weight,
            terminal_cpr,
            terminal_visits,
            mode,
            joint_limit,
            reuse,
            replan_components,
            cleanup_cpr,
            ..MctsConfig::default()
        };
        let planner = Planner::new(cfg).or_raise(py)?;
        let pool = thread_pool(py, threads)?;
        Ok(CorePlanner { planner, pool })
    }

    /// Plans the next joint action of `env` (the GIL is released while it
    /// searches); returns (actions, stats).
    fn plan<'py>(
        &mut self,
        py: Python<'py>,
        env: PyRef<'py, CoreEnv>,
        seed: u64,
    ) -> PyResult<(Vec<usize>, Bound<'py, PyDict>)> {
        self.planner.set_seed(seed);
        let (planner, pool, world) = (&mut self.planner, &self.pool, env.world());
        let d = py
            .detach(|| pool.install(|| planner.plan(world)))
            .or_raise(py)?;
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
        Ok((d.actions, stats))
    }

    /// Forgets the trees (call at a new episode).
    fn clear(&mut self) {
        self.planner.clear();
    }
}
