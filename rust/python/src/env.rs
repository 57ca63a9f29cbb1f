//! `CoreEnv`: one episode source, stepped from Python.

use numpy::{PyArray1, PyArray2, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use robocover_core::encoding::{self, obs_len};
use robocover_core::env::{Env, EnvSpec};
use robocover_core::{render, Error};

use crate::config;
use crate::errors::{to_py, OrRaise};
use crate::map::PyMap;

/// A fresh C-contiguous array, filled by `fill` (which sees every element).
fn array2<'py, T: numpy::Element>(
    py: Python<'py>,
    rows: usize,
    cols: usize,
) -> Bound<'py, PyArray2<T>> {
    // Safety: callers write every element before the array is returned.
    unsafe { PyArray2::<T>::new(py, [rows, cols], false) }
}

fn slice_mut<'a, T: numpy::Element>(arr: &'a Bound<'_, PyArray2<T>>) -> &'a mut [T] {
    // Safety: the array was just created here, is contiguous and unshared.
    unsafe { arr.as_slice_mut().expect("fresh arrays are contiguous") }
}

/// What `step` hands back to Python.
type StepOut<'py> = (
    Bound<'py, PyArray2<f32>>,
    Bound<'py, PyArray2<i8>>,
    (f64, f64, f64, f64),
    u32,
    u64,
    bool,
    bool,
);

/// The engine of one environment: scenario or map, robots, counts.
#[pyclass(module = "robocover._core")]
pub struct CoreEnv {
    env: Env,
    actions: Vec<usize>,
}

impl CoreEnv {
    pub(crate) fn world(&self) -> &robocover_core::World {
        self.env.world()
    }

    fn observe<'py>(
        &self,
        py: Python<'py>,
    ) -> (Bound<'py, PyArray2<f32>>, Bound<'py, PyArray2<i8>>) {
        let w = self.env.world();
        let n = w.n_robots();
        let obs = array2::<f32>(py, n, obs_len(n));
        let masks = array2::<i8>(py, n, w.config().action_set.size());
        let (o, m) = (slice_mut(&obs), slice_mut(&masks));
        py.detach(|| {
            encoding::observations(w, o);
            w.masks(m);
        });
        (obs, masks)
    }
}

#[pymethods]
impl CoreEnv {
    #[new]
    #[pyo3(signature = (scenario=None, map=None, n_robots=None, starts=None, seed=0, **config))]
    fn new(
        py: Python<'_>,
        scenario: Option<String>,
        map: Option<PyRef<'_, PyMap>>,
        n_robots: Option<i64>,
        starts: Option<Vec<(f64, f64, f64)>>,
        seed: u64,
        config: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Self> {
        let (cfg, max_cycles) = config::parse(py, config)?;
        let n_robots = match n_robots {
            Some(n) if n < 1 => {
                return Err(to_py(
                    py,
                    Error::Start(format!("n_robots must be >= 1, got {n}")),
                ))
            }
            other => other.map(|n| n as usize),
        };
        let spec = env_spec(scenario, map, n_robots, starts, max_cycles);
        let env = py.detach(|| Env::new(spec, cfg, seed)).or_raise(py)?;
        Ok(CoreEnv {
            actions: Vec::with_capacity(env.n_robots()),
            env,
        })
    }

    /// Starts a new episode; returns (observations, action masks).
    #[pyo3(signature = (seed=None))]
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        seed: Option<u64>,
    ) -> PyResult<(Bound<'py, PyArray2<f32>>, Bound<'py, PyArray2<i8>>)> {
        let env = &mut self.env;
        py.detach(|| env.reset(seed)).or_raise(py)?;
        Ok(self.observe(py))
    }

    /// Executes one joint action. Returns (observations, masks, (reward,
    /// coverage term, time term, contact term), contacts, masked-robot
    /// bits, terminated, truncated).
    fn step<'py>(&mut self, py: Python<'py>, actions: Vec<i64>) -> PyResult<StepOut<'py>> {
        self.actions.clear();
        for (i, &a) in actions.iter().enumerate() {
            if a < 0 {
                let size = self.env.world().config().action_set.size();
                return Err(to_py(
                    py,
                    Error::Action(format!("robot_{i}: action {a} is outside Discrete({size})")),
                ));
            }
            self.actions.push(a as usize);
        }
        let w = self.env.world_mut();
        let n = w.n_robots();
        let obs = array2::<f32>(py, n, obs_len(n));
        let masks = array2::<i8>(py, n, w.config().action_set.size());
        let (o, m) = (slice_mut(&obs), slice_mut(&masks));
        let acts = &self.actions;
        let info = py
            .detach(|| {
                let info = w.step(acts)?;
                encoding::observations(w, o);
                w.masks(m);
                Ok(info)
            })
            .or_raise(py)?;
        Ok((
            obs,
            masks,
            (
                info.reward,
                info.reward_coverage,
                info.reward_time,
                info.reward_contact,
            ),
            info.contacts,
            info.masked,
            info.terminated,
            info.truncated,
        ))
    }

    /// The state vector, robot 0 first.
    fn state<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f32>> {
        let w = self.env.world();
        let mut out = vec![0f32; obs_len(w.n_robots())];
        encoding::state(w, &mut out);
        PyArray1::from_vec(py, out)
    }

    /// Detection counts, uint8, map shape.
    fn counts<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<u8>>> {
        let w = self.env.world();
        let m = &w.model().map;
        PyArray1::from_slice(py, w.coverage().counts()).reshape([m.rows(), m.cols()])
    }

    /// Coverable cells, bool, map shape.
    fn coverable<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<bool>>> {
        let w = self.env.world();
        let m = &w.model().map;
        PyArray1::from_vec(py, w.coverage().coverable().to_bools()).reshape([m.rows(), m.cols()])
    }

    /// (N, 5) float64: x, y, theta, v, omega.
    fn poses<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        let robots = self.env.world().robots();
        let arr = array2::<f64>(py, robots.len(), 5);
        for (row, s) in slice_mut(&arr).chunks_exact_mut(5).zip(robots) {
            row.copy_from_slice(&[s.x, s.y, s.theta, s.v, s.omega]);
        }
        arr
    }

    /// Uncovered components as (cells, cx, cy, angle, (row0, col0, row1, col1)).
    fn components(&self) -> Vec<(u32, f64, f64, f64, (usize, usize, usize, usize))> {
        encoding::components(self.env.world())
            .iter()
            .map(|c| (c.cells, c.cx, c.cy, c.angle, c.bbox))
            .collect()
    }

    /// The metrics of the episode so far.
    fn metrics<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        metrics_dict(py, &self.env.world().metrics())
    }

    /// Each robot's most useful legal action in this env's action set (the
    /// greedy policy's choice): 0 in `top3`, the best-ranked feasible
    /// candidate in `raw`, hold where nothing is feasible.
    fn best_actions(&self) -> Vec<usize> {
        self.env.world().best_actions()
    }

    /// Replays joint actions on a copy of the world: returns every robot's
    /// state after each sub-step, (N, steps * substeps, 5) float64 (x, y,
    /// theta unwrapped along the line, v, omega), and the executed
    /// commands, (N, steps, 2) float64. The env itself does not move.
    fn preview<'py>(
        &self,
        py: Python<'py>,
        line: Vec<Vec<i64>>,
    ) -> PyResult<(
        Bound<'py, numpy::PyArray3<f64>>,
        Bound<'py, numpy::PyArray3<f64>>,
    )> {
        let line: Vec<Vec<usize>> = line
            .iter()
            .map(|joint| {
                joint
                    .iter()
                    .map(|&a| {
                        usize::try_from(a)
                            .map_err(|_| Error::Action(format!("action {a} is negative")))
                    })
                    .collect()
            })
            .collect::<Result<_, _>>()
            .or_raise(py)?;
        let p = self.env.world().preview(&line).or_raise(py)?;
        let (n, s) = (p.states.len(), self.env.world().config().substeps);
        let states: Vec<f64> = p.states.concat().concat();
        let commands: Vec<f64> = p.commands.concat().concat();
        Ok((
            numpy::PyArray1::from_vec(py, states).reshape([n, p.steps * s, 5])?,
            numpy::PyArray1::from_vec(py, commands).reshape([n, p.steps, 2])?,
        ))
    }

    /// An RGB frame, (height, width, 3) uint8, `scale` pixels per cell.
    #[pyo3(signature = (scale=8))]
    fn render_rgb<'py>(
        &self,
        py: Python<'py>,
        scale: usize,
    ) -> PyResult<Bound<'py, numpy::PyArray3<u8>>> {
        if !(1..=64).contains(&scale) {
            return Err(to_py(
                py,
                Error::Config(format!(
                    "scale must be in [1, 64] pixels per cell, got {scale}"
                )),
            ));
        }
        let world = self.env.world();
        let frame = py.detach(|| render::rgb(world, scale)).or_raise(py)?;
        numpy::PyArray1::from_vec(py, frame.pixels).reshape([frame.height, frame.width, 3])
    }

    fn render_ansi(&self) -> String {
        render::ansi(self.env.world())
    }

    #[getter]
    fn map(&self) -> PyMap {
        PyMap {
            inner: self.env.model().map.clone(),
        }
    }

    #[getter]
    fn n_robots(&self) -> usize {
        self.env.n_robots()
    }

    #[getter]
    fn obs_len(&self) -> usize {
        obs_len(self.env.n_robots())
    }

    #[getter]
    fn n_actions(&self) -> usize {
        self.env.world().config().action_set.size()
    }

    #[getter]
    fn max_cycles(&self) -> u32 {
        self.env.world().config().max_cycles
    }

    #[setter]
    fn set_max_cycles(&mut self, py: Python<'_>, value: i64) -> PyResult<()> {
        let v = u32::try_from(value)
            .map_err(|_| {
                Error::Config(format!(
                    "max_cycles must be in [1, {}], got {value}",
                    u32::MAX
                ))
            })
            .or_raise(py)?;
        self.env.world_mut().set_max_cycles(v).or_raise(py)
    }

    /// Seconds one step lasts.
    #[getter]
    fn dt(&self) -> f64 {
        self.env.world().config().dt
    }

    #[getter]
    fn steps(&self) -> u32 {
        self.env.world().steps()
    }

    #[getter]
    fn done(&self) -> bool {
        self.env.world().done()
    }

    #[getter]
    fn cpr(&self) -> f64 {
        self.env.world().cpr()
    }
}

/// Metrics as a Python dict, the same keys everywhere.
pub fn metrics_dict<'py>(
    py: Python<'py>,
    m: &robocover_core::metrics::Metrics,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("cpr", m.cpr)?;
    d.set_item("coverage_k1", m.coverage_k1)?;
    d.set_item("steps_to_full", m.steps_to_full)?;
    d.set_item("overlap_max", m.overlap_max)?;
    d.set_item("path_length", PyList::new(py, &m.path_length)?)?;
    d.set_item("makespan", m.makespan)?;
    d.set_item("contacts", m.contacts)?;
    d.set_item("masked_actions", m.masked_actions)?;
    d.set_item("steps", m.steps)?;
    d.set_item("coverable_cells", m.coverable_cells)?;
    d.set_item("covered_cells", m.covered_cells)?;
    Ok(d)
}

/// What an env is built from, out of the Python arguments.
pub fn env_spec(
    scenario: Option<String>,
    map: Option<PyRef<'_, PyMap>>,
    n_robots: Option<usize>,
    starts: Option<Vec<(f64, f64, f64)>>,
    max_cycles: Option<u32>,
) -> EnvSpec {
    EnvSpec {
        scenario,
        map: map.map(|m| m.inner.clone()),
        n_robots,
        starts: starts.map(|s| s.into_iter().map(|(x, y, t)| [x, y, t]).collect()),
        max_cycles,
    }
}

/// A rayon pool of `threads` threads, or a ConfigError saying why not.
pub fn thread_pool(py: Python<'_>, threads: usize) -> PyResult<rayon::ThreadPool> {
    if threads == 0 {
        return Err(to_py(py, Error::Config("threads must be >= 1".into())));
    }
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| {
            to_py(
                py,
                Error::Config(format!("could not start {threads} threads: {e}")),
            )
        })
}
