//! `CoreEnv`: one episode source, stepped from Python.

use numpy::{PyArray1, PyArray2, PyArray3, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict, PyList};
use robocover_core::episode::env::{Env, EnvSpec};
use robocover_core::grid::bits::GridBits;
use robocover_core::obs::encoding::{self, obs_len};
use robocover_core::obs::metrics::Metrics;
use robocover_core::threads::Pool;
use robocover_core::world::ranking::ACTION_FEATURES;
use robocover_core::{render, Error};

use crate::args;
use crate::config::{self, ObsMode};
use crate::errors::{exclusive, shared, to_py, watched, OrRaise};
use crate::map::PyMap;

/// Observations (N, obs_len) float32 and action masks (N, actions) int8.
type Observed<'py> = (Bound<'py, PyArray2<f32>>, Bound<'py, PyArray2<i8>>);

/// A preview's sub-step states and executed commands.
type Previewed<'py> = (Bound<'py, PyArray3<f64>>, Bound<'py, PyArray3<f64>>);

/// An uncovered component: (cells, cx, cy, angle, (row0, col0, row1, col1)).
type ComponentRow = (u32, f64, f64, f64, (usize, usize, usize, usize));

/// What `step` returns: the new observations and masks, the team reward
/// and its terms, and how the episode stands.
#[pyclass(frozen, get_all, module = "robocover._core")]
pub struct StepResult {
    /// (N, obs_len) float32, robot i's observation (ego-first) in row i.
    observations: Py<PyArray2<f32>>,
    /// (N, actions) int8, 1 where the action is legal next step.
    masks: Py<PyArray2<i8>>,
    /// The team reward: the sum of the three terms below.
    reward: f64,
    reward_coverage: f64,
    reward_time: f64,
    reward_contact: f64,
    /// Robot pairs that came into contact this step.
    contacts: u32,
    /// Per robot, whether its action was masked and ran as hold.
    masked: Vec<bool>,
    terminated: bool,
    truncated: bool,
    /// CPR after the step.
    cpr: f64,
}

/// The engine of one environment: scenario or map, robots, counts.
#[pyclass(module = "robocover._core")]
pub struct CoreEnv {
    env: Env,
    actions: Vec<usize>,
    obs_mode: ObsMode,
    render_scale: usize,
}

impl CoreEnv {
    pub(crate) fn world(&self) -> &robocover_core::World {
        self.env.world()
    }
}

/// Runs `f` on the env and writes fresh observation and mask arrays from
/// the world it leaves, all with the GIL released.
fn run_then_observe<'py, T: Send>(
    py: Python<'py>,
    env: &mut Env,
    f: impl FnOnce(&mut Env) -> robocover_core::Result<T> + Send,
) -> PyResult<(T, Observed<'py>)> {
    let (n, a) = (env.n_robots(), env.world().config().action_set.size());
    let obs = PyArray2::<f32>::zeros(py, [n, obs_len(n)], false);
    let masks = PyArray2::<i8>::zeros(py, [n, a], false);
    let out = {
        let (mut o, mut m) = (obs.try_readwrite()?, masks.try_readwrite()?);
        let (os, ms) = (o.as_slice_mut()?, m.as_slice_mut()?);
        py.detach(|| {
            let out = f(env)?;
            encoding::observations(env.world(), os);
            env.world().masks(ms);
            Ok(out)
        })
        .or_raise(py)?
    };
    Ok((out, (obs, masks)))
}

/// A bitmap as a new bool array of its (rows, cols).
fn bool_grid<'py>(py: Python<'py>, bits: &GridBits) -> PyResult<Bound<'py, PyArray2<bool>>> {
    PyArray1::from_vec(py, bits.to_bools()).reshape([bits.rows(), bits.cols()])
}

#[pymethods]
impl CoreEnv {
    #[new]
    #[pyo3(signature = (scenario=None, map=None, n_robots=None, starts=None, seed=0, render_scale=8, **config))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        #[pyo3(from_py_with = args::scenario)] scenario: Option<String>,
        map: Option<PyRef<'_, PyMap>>,
        #[pyo3(from_py_with = args::n_robots)] n_robots: Option<usize>,
        starts: Option<Vec<(f64, f64, f64)>>,
        #[pyo3(from_py_with = args::seed)] seed: u64,
        #[pyo3(from_py_with = args::render_scale)] render_scale: usize,
        config: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Self> {
        let parsed = config::parse(py, config)?;
        let spec = env_spec(scenario, map, n_robots, starts, parsed.max_cycles);
        let cfg = parsed.cfg;
        let env = watched(py, None, || Env::new(spec, cfg, seed))?;
        Ok(CoreEnv {
            actions: Vec::with_capacity(env.n_robots()),
            env,
            obs_mode: parsed.obs_mode,
            render_scale,
        })
    }

    /// Starts a new episode; returns (observations, action masks).
    #[pyo3(signature = (seed=None))]
    fn reset<'py>(
        slf: &Bound<'_, Self>,
        py: Python<'py>,
        #[pyo3(from_py_with = args::optional_seed)] seed: Option<u64>,
    ) -> PyResult<Observed<'py>> {
        let mut this = exclusive(slf)?;
        let ((), observed) = run_then_observe(py, &mut this.env, |env| env.reset(seed))?;
        Ok(observed)
    }

    /// The env's whole state as bytes: random stream, episode counter,
    /// counts, poses, everything a step reads.
    fn get_state<'py>(slf: &Bound<'_, Self>, py: Python<'py>) -> PyResult<Bound<'py, PyBytes>> {
        let this = shared(slf)?;
        Ok(PyBytes::new(py, &this.env.snapshot()))
    }

    /// Takes a state `get_state` gave (from an env built with the same
    /// arguments); returns (observations, masks) there. Bad bytes raise
    /// ValueError and leave the env as it was.
    fn set_state<'py>(
        slf: &Bound<'_, Self>,
        py: Python<'py>,
        state: &[u8],
    ) -> PyResult<Observed<'py>> {
        let mut this = exclusive(slf)?;
        let ((), observed) = run_then_observe(py, &mut this.env, |env| env.restore(state))?;
        Ok(observed)
    }

    /// Executes one joint action, one integer per robot.
    fn step(
        slf: &Bound<'_, Self>,
        py: Python<'_>,
        actions: Vec<Bound<'_, PyAny>>,
    ) -> PyResult<StepResult> {
        let mut this = exclusive(slf)?;
        let this = &mut *this;
        let size = this.env.world().config().action_set.size();
        this.actions.clear();
        for (i, a) in actions.iter().enumerate() {
            let action = match args::int::<usize>(a) {
                args::Int::Fits(x) => x,
                // Negative and huge actions are past the space as much as
                // those the engine refuses, and get its message.
                args::Int::OutsideType => {
                    return Err(to_py(
                        py,
                        Error::Action(format!(
                            "robot_{i}: action {} is outside Discrete({size})",
                            args::shown(a)
                        )),
                    ))
                }
                args::Int::NotAnInteger => {
                    return Err(to_py(
                        py,
                        Error::Action(format!(
                            "robot_{i}: action must be an integer in [0, {size}), got {} ({})",
                            args::shown(a),
                            a.get_type().name()?
                        )),
                    ))
                }
            };
            this.actions.push(action);
        }
        let acts = &this.actions;
        let (info, (observations, masks)) =
            run_then_observe(py, &mut this.env, |env| env.world_mut().step(acts))?;
        let n = this.env.n_robots();
        Ok(StepResult {
            observations: observations.unbind(),
            masks: masks.unbind(),
            reward: info.reward,
            reward_coverage: info.reward_coverage,
            reward_time: info.reward_time,
            reward_contact: info.reward_contact,
            contacts: info.contacts,
            masked: (0..n).map(|i| info.masked >> i & 1 == 1).collect(),
            terminated: info.terminated,
            truncated: info.truncated,
            cpr: this.env.world().cpr(),
        })
    }

    /// The state vector, robot 0 first.
    fn state<'py>(slf: &Bound<'_, Self>, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f32>>> {
        let this = shared(slf)?;
        let w = this.env.world();
        let mut out = vec![0f32; obs_len(w.n_robots())];
        encoding::state(w, &mut out);
        Ok(PyArray1::from_vec(py, out))
    }

    /// Detection counts, uint8, map shape.
    fn counts<'py>(slf: &Bound<'_, Self>, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<u8>>> {
        let this = shared(slf)?;
        let w = this.env.world();
        let m = &w.model().map;
        PyArray1::from_slice(py, w.coverage().counts()).reshape([m.rows(), m.cols()])
    }

    /// Coverable cells, bool, map shape.
    fn coverable<'py>(
        slf: &Bound<'_, Self>,
        py: Python<'py>,
    ) -> PyResult<Bound<'py, PyArray2<bool>>> {
        let this = shared(slf)?;
        let w = this.env.world();
        bool_grid(py, w.coverage().coverable())
    }

    /// The sensor: "lidar" or "footprint".
    #[getter]
    fn sensor_kind(slf: &Bound<'_, Self>) -> PyResult<&'static str> {
        Ok(match shared(slf)?.env.world().config().sensor {
            robocover_core::SensorKind::Lidar => "lidar",
            robocover_core::SensorKind::Footprint => "footprint",
        })
    }

    /// Coverable cells not yet seen k times, bool, map shape.
    fn uncovered<'py>(
        slf: &Bound<'_, Self>,
        py: Python<'py>,
    ) -> PyResult<Bound<'py, PyArray2<bool>>> {
        let this = shared(slf)?;
        let w = this.env.world();
        bool_grid(py, w.coverage().uncovered())
    }

    /// How many times the env has been reset since it was built.
    #[getter]
    fn episodes(slf: &Bound<'_, Self>) -> PyResult<u64> {
        Ok(shared(slf)?.env.episodes())
    }

    /// Each robot's cell, as a row-major index into the map.
    fn robot_cells(slf: &Bound<'_, Self>) -> PyResult<Vec<usize>> {
        let this = shared(slf)?;
        let w = this.env.world();
        let m = &w.model().map;
        Ok(w.robots()
            .iter()
            .map(|s| m.cell_of(s.x, s.y).map_or(0, |(r, c)| r * m.cols() + c))
            .collect())
    }

    /// Cells the robots can reach, bool, map shape.
    fn reachable<'py>(
        slf: &Bound<'_, Self>,
        py: Python<'py>,
    ) -> PyResult<Bound<'py, PyArray2<bool>>> {
        let this = shared(slf)?;
        let w = this.env.world();
        bool_grid(py, w.reachable())
    }

    /// For each robot, the action that best steers it toward its target
    /// cell (a row-major index, or None for its best-ranked action).
    fn steer(
        &self,
        py: Python<'_>,
        targets: Vec<Option<Bound<'_, PyAny>>>,
    ) -> PyResult<Vec<usize>> {
        let cells = self.env.world().model().map.cells();
        let targets: Vec<Option<usize>> = targets
            .iter()
            .map(|t| {
                t.as_ref()
                    .map(|v| args::integer("target cell", v, 0, cells - 1).map_err(Error::Action))
                    .transpose()
            })
            .collect::<Result<_, _>>()
            .or_raise(py)?;
        self.env.world().steer(&targets).or_raise(py)
    }

    /// (N, 5) float64: x, y, theta, v, omega.
    fn poses<'py>(slf: &Bound<'_, Self>, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let this = shared(slf)?;
        let robots = this.env.world().robots();
        let arr = PyArray2::<f64>::zeros(py, [robots.len(), 5], false);
        {
            let mut rw = arr.try_readwrite()?;
            for (row, s) in rw.as_slice_mut()?.chunks_exact_mut(5).zip(robots) {
                row.copy_from_slice(&[s.x, s.y, s.theta, s.v, s.omega]);
            }
        }
        Ok(arr)
    }

    /// Uncovered components as (cells, cx, cy, angle, (row0, col0, row1, col1)).
    fn components(slf: &Bound<'_, Self>) -> PyResult<Vec<ComponentRow>> {
        let this = shared(slf)?;
        let components = this.env.world().components();
        Ok(components
            .iter()
            .map(|c| (c.cells, c.cx, c.cy, c.angle, c.bbox))
            .collect())
    }

    /// The metrics of the episode so far.
    fn metrics<'py>(slf: &Bound<'_, Self>, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let this = shared(slf)?;
        metrics_dict(py, &Metrics::of(this.env.world()))
    }

    /// Each robot's most useful legal action in this env's action set (the
    /// greedy policy's choice): 0 in `top3`, the best-ranked feasible
    /// candidate in `raw`, hold where nothing is feasible.
    fn best_actions(slf: &Bound<'_, Self>) -> PyResult<Vec<usize>> {
        Ok(shared(slf)?.env.world().best_actions())
    }

    /// Every robot's features of each action, (N, actions, 5) float32 in
    /// [0, 1]: speed, turn rate, uncovered cells in view at the end, path
    /// length, heading change (zeros for masked actions).
    fn action_features<'py>(
        slf: &Bound<'_, Self>,
        py: Python<'py>,
    ) -> PyResult<Bound<'py, PyArray3<f32>>> {
        let this = shared(slf)?;
        let world = this.env.world();
        let (n, a) = (world.n_robots(), world.config().action_set.size());
        let out = PyArray3::<f32>::zeros(py, [n, a, ACTION_FEATURES], false);
        {
            let mut rw = out.try_readwrite()?;
            let slice = rw.as_slice_mut()?;
            py.detach(|| world.action_features(slice));
        }
        Ok(out)
    }

    /// Replays joint actions on a copy of the world: returns every robot's
    /// state after each sub-step, (N, steps * substeps, 5) float64 (x, y,
    /// theta unwrapped along the line, v, omega), and the executed
    /// commands, (N, steps, 2) float64. The env itself does not move.
    fn preview<'py>(
        slf: &Bound<'_, Self>,
        py: Python<'py>,
        line: Vec<Vec<i64>>,
    ) -> PyResult<Previewed<'py>> {
        let this = shared(slf)?;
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
        let p = this.env.world().preview(&line).or_raise(py)?;
        let (n, s) = (p.states.len(), this.env.world().config().substeps);
        let states: Vec<f64> = p.states.concat().concat();
        let commands: Vec<f64> = p.commands.concat().concat();
        Ok((
            PyArray1::from_vec(py, states).reshape([n, p.steps * s, 5])?,
            PyArray1::from_vec(py, commands).reshape([n, p.steps, 2])?,
        ))
    }

    /// An RGB frame, (height, width, 3) uint8, `render_scale` pixels per
    /// cell.
    fn render_rgb<'py>(
        slf: &Bound<'_, Self>,
        py: Python<'py>,
    ) -> PyResult<Bound<'py, PyArray3<u8>>> {
        let this = shared(slf)?;
        let (world, scale) = (this.env.world(), this.render_scale);
        let frame = py.detach(|| render::rgb(world, scale)).or_raise(py)?;
        PyArray1::from_vec(py, frame.pixels).reshape([frame.height, frame.width, 3])
    }

    fn render_ansi(slf: &Bound<'_, Self>) -> PyResult<String> {
        let this = shared(slf)?;
        Ok(render::ansi(this.env.world()))
    }

    #[getter]
    fn map(slf: &Bound<'_, Self>) -> PyResult<PyMap> {
        Ok(PyMap {
            inner: shared(slf)?.env.model().map.clone(),
        })
    }

    #[getter]
    fn n_robots(slf: &Bound<'_, Self>) -> PyResult<usize> {
        Ok(shared(slf)?.env.n_robots())
    }

    #[getter]
    fn obs_len(slf: &Bound<'_, Self>) -> PyResult<usize> {
        let this = shared(slf)?;
        Ok(obs_len(this.env.n_robots()))
    }

    #[getter]
    fn n_actions(slf: &Bound<'_, Self>) -> PyResult<usize> {
        Ok(shared(slf)?.env.world().config().action_set.size())
    }

    #[getter]
    fn max_cycles(slf: &Bound<'_, Self>) -> PyResult<u32> {
        Ok(shared(slf)?.env.world().config().max_cycles)
    }

    #[setter]
    fn set_max_cycles(
        slf: &Bound<'_, Self>,
        py: Python<'_>,
        value: &Bound<'_, PyAny>,
    ) -> PyResult<()> {
        let mut this = exclusive(slf)?;
        let v = args::integer("max_cycles", value, 1, u32::MAX)
            .map_err(Error::Config)
            .or_raise(py)?;
        this.env.set_max_cycles(v).or_raise(py)
    }

    /// "vector" or "dict": how the Python env hands out observations.
    #[getter]
    fn obs_mode(slf: &Bound<'_, Self>) -> PyResult<&'static str> {
        Ok(shared(slf)?.obs_mode.name())
    }

    /// Seconds one step lasts.
    #[getter]
    fn dt(slf: &Bound<'_, Self>) -> PyResult<f64> {
        Ok(shared(slf)?.env.world().config().dt)
    }

    /// The LiDAR's range, metres (the `sensor_range` key).
    #[getter]
    fn sensor_range(slf: &Bound<'_, Self>) -> PyResult<f64> {
        Ok(shared(slf)?.env.world().config().sensor_range)
    }

    /// The LiDAR's field of view, degrees (the `fov_deg` key).
    #[getter]
    fn fov_deg(slf: &Bound<'_, Self>) -> PyResult<f64> {
        Ok(shared(slf)?.env.world().config().fov_deg)
    }

    #[getter]
    fn steps(slf: &Bound<'_, Self>) -> PyResult<u32> {
        Ok(shared(slf)?.env.world().steps())
    }

    #[getter]
    fn done(slf: &Bound<'_, Self>) -> PyResult<bool> {
        Ok(shared(slf)?.env.world().done())
    }

    #[getter]
    fn cpr(slf: &Bound<'_, Self>) -> PyResult<f64> {
        Ok(shared(slf)?.env.world().cpr())
    }
}

/// Metrics as a Python dict, the same keys everywhere.
pub fn metrics_dict<'py>(
    py: Python<'py>,
    m: &robocover_core::obs::metrics::Metrics,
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

/// A pool of `threads` threads (checked by [`args::threads`]) that starts
/// again in a forked child, started here once so that a failure is a
/// ConfigError now.
pub fn thread_pool(py: Python<'_>, threads: usize) -> PyResult<Pool> {
    let pool = Pool::new(threads);
    pool.get().or_raise(py)?;
    Ok(pool)
}
