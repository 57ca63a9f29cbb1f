//! `CoreVectorEnv`: many envs stepped in the engine, writing into arrays
//! numpy allocated once.

use numpy::ndarray::{Dimension, Ix2, Ix3, Ix4};
use numpy::{
    Element, PyArray, PyArray1, PyArray2, PyArray3, PyArray4, PyArrayMethods, PyReadonlyArray2,
};
use pyo3::exceptions::PyKeyboardInterrupt;
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict};
use robocover_core::episode::vector::{Outputs, VectorEnv};
use robocover_core::obs::metrics::Metrics;
use robocover_core::threads::Pool;
use robocover_core::world::ranking::ACTION_FEATURES;
use robocover_core::{Error, Result};

use crate::args;
use crate::config::{self, ObsMode};
use crate::env::{env_spec, thread_pool};
use crate::errors::{exclusive, shared, to_py, watched, OrRaise};
use crate::map::PyMap;

/// Observations (num_envs, N, obs_len) and masks (num_envs, N, actions).
type Observed<'py> = (Bound<'py, PyArray3<f32>>, Bound<'py, PyArray3<i8>>);

/// Observations, masks, rewards, terminations and truncations.
type Stepped<'py> = (
    Bound<'py, PyArray3<f32>>,
    Bound<'py, PyArray3<i8>>,
    Bound<'py, PyArray2<f32>>,
    Bound<'py, PyArray2<bool>>,
    Bound<'py, PyArray2<bool>>,
);

type Buffers = (
    Py<PyArray3<f32>>,
    Py<PyArray3<i8>>,
    Py<PyArray2<f32>>,
    Py<PyArray2<bool>>,
    Py<PyArray2<bool>>,
);

/// A writable borrow of one of the env's buffers, or a ValueError when
/// Python code has made it read-only or holds it borrowed.
fn writable<'py, T: numpy::Element, D: numpy::ndarray::Dimension>(
    py: Python<'py>,
    arr: &Bound<'py, numpy::PyArray<T, D>>,
) -> PyResult<numpy::PyReadwriteArray<'py, T, D>> {
    arr.try_readwrite().map_err(|e| {
        to_py(
            py,
            Error::Config(format!("the env's output arrays must stay writable and unborrowed ({e}); copy them to keep or change them")),
        )
    })
}

/// A batch of environments; `step` and `reset` overwrite the same arrays.
#[pyclass(module = "robocover._core")]
pub struct CoreVectorEnv {
    inner: VectorEnv,
    pool: Pool,
    /// Calls run in the calling thread, unwatched, rather than watched on
    /// `pool` (see [`run`]).
    direct: bool,
    buffers: Buffers,
    actions: Vec<usize>,
    /// False until the first reset: the buffers hold no observation yet.
    reset_once: bool,
}

/// A zeroed array made by numpy, so that an allocation that fails is a
/// MemoryError (rust-numpy's constructors panic on it).
fn zeros<'py, T: Element, D: Dimension>(
    py: Python<'py>,
    shape: impl IntoPyObject<'py>,
) -> PyResult<Bound<'py, PyArray<T, D>>> {
    let array = py
        .import("numpy")?
        .call_method1("zeros", (shape, numpy::dtype::<T>(py)))?;
    Ok(array.cast_into::<PyArray<T, D>>()?)
}

/// Batches below this many envs finish in a few milliseconds: with one
/// thread they run in the calling thread, unwatched (Ctrl-C is handled as
/// they return), which saves handing each call to a pool thread.
const WATCH_ENVS: usize = 64;

/// Runs `f` with the GIL released: in the calling thread when `direct`,
/// and watched for Ctrl-C on `pool` otherwise.
fn run<R: Send>(
    py: Python<'_>,
    pool: &Pool,
    direct: bool,
    f: impl FnOnce() -> Result<R> + Send,
) -> PyResult<R> {
    if direct {
        py.detach(f).or_raise(py)
    } else {
        watched(py, Some(pool), f)
    }
}

impl CoreVectorEnv {
    /// Passes on a batch call's result; an interrupted call left some envs
    /// stepped or reset and others not, so the batch needs a reset.
    fn settle<R>(&mut self, py: Python<'_>, result: PyResult<R>) -> PyResult<R> {
        if result
            .as_ref()
            .is_err_and(|e| e.is_instance_of::<PyKeyboardInterrupt>(py))
        {
            self.reset_once = false;
        }
        result
    }
}

#[pymethods]
impl CoreVectorEnv {
    #[new]
    #[pyo3(signature = (num_envs, scenario=None, map=None, n_robots=None, starts=None, seed=0, threads=1, **config))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        #[pyo3(from_py_with = args::num_envs)] num_envs: usize,
        #[pyo3(from_py_with = args::scenario)] scenario: Option<String>,
        map: Option<PyRef<'_, PyMap>>,
        #[pyo3(from_py_with = args::n_robots)] n_robots: Option<usize>,
        starts: Option<Vec<(f64, f64, f64)>>,
        #[pyo3(from_py_with = args::seed)] seed: u64,
        #[pyo3(from_py_with = args::threads)] threads: usize,
        config: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Self> {
        let parsed = config::parse(py, config)?;
        if parsed.obs_mode != ObsMode::Vector {
            return Err(to_py(
                py,
                Error::Config("vector envs put masks in infos; obs_mode must be \"vector\"".into()),
            ));
        }
        let (cfg, max_cycles) = (parsed.cfg, parsed.max_cycles);
        let spec = env_spec(scenario, map, n_robots, starts, max_cycles);
        let pool = thread_pool(py, threads)?;
        let mut inner = watched(py, Some(&pool), || {
            VectorEnv::new(spec, cfg, num_envs, seed)
        })?;
        // One thread steps a small batch in order in the calling thread,
        // unless resets build maps, whose tables are built on the pool.
        inner.set_parallel(threads > 1);
        let direct = threads == 1 && !inner.builds_maps() && inner.num_envs() < WATCH_ENVS;
        let (e, n, l, a) = (
            inner.num_envs(),
            inner.n_robots(),
            inner.obs_len(),
            inner.n_actions(),
        );
        let buffers = (
            zeros::<f32, Ix3>(py, (e, n, l))?.unbind(),
            zeros::<i8, Ix3>(py, (e, n, a))?.unbind(),
            zeros::<f32, Ix2>(py, (e, n))?.unbind(),
            zeros::<bool, Ix2>(py, (e, n))?.unbind(),
            zeros::<bool, Ix2>(py, (e, n))?.unbind(),
        );
        Ok(CoreVectorEnv {
            reset_once: false,
            actions: Vec::with_capacity(e * n),
            inner,
            pool,
            direct,
            buffers,
        })
    }

    /// Resets every env, with seeds derived from `seed` or one per env
    /// (a sequence); returns (observations, masks), the env's buffers.
    #[pyo3(signature = (seed=None))]
    fn reset<'py>(
        slf: &Bound<'_, Self>,
        py: Python<'py>,
        seed: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Observed<'py>> {
        let seed = seed.map_or(Ok(args::Seeds::Keep), args::seeds)?;
        let mut this = exclusive(slf)?;
        let this = &mut *this;
        let (obs, masks) = (
            this.buffers.0.bind(py).clone(),
            this.buffers.1.bind(py).clone(),
        );
        {
            let (mut o, mut m) = (writable(py, &obs)?, writable(py, &masks)?);
            let (os, ms) = (o.as_slice_mut()?, m.as_slice_mut()?);
            let (inner, pool, direct) = (&mut this.inner, &this.pool, this.direct);
            let done = run(py, pool, direct, || match &seed {
                args::Seeds::Keep => inner.reset(None, os, ms),
                args::Seeds::Derive(s) => inner.reset(Some(*s), os, ms),
                args::Seeds::Each(each) => inner.reset_each(each, os, ms),
            });
            this.settle(py, done)?;
        }
        this.reset_once = true;
        Ok((obs, masks))
    }

    /// Every env's state as bytes (see `CoreEnv.get_state`).
    fn get_state<'py>(slf: &Bound<'_, Self>, py: Python<'py>) -> PyResult<Bound<'py, PyBytes>> {
        let this = shared(slf)?;
        Ok(PyBytes::new(py, &this.inner.snapshot()))
    }

    /// Takes a state `get_state` gave; `started` says whether the vector it
    /// came from had been reset (steps are refused until then).
    fn set_state(
        slf: &Bound<'_, Self>,
        py: Python<'_>,
        state: &[u8],
        started: bool,
    ) -> PyResult<()> {
        let mut this = exclusive(slf)?;
        this.inner.restore(state).or_raise(py)?;
        this.reset_once = started;
        Ok(())
    }

    /// True once the vector has been reset.
    #[getter]
    fn started(slf: &Bound<'_, Self>) -> PyResult<bool> {
        Ok(shared(slf)?.reset_once)
    }

    /// Steps every env with an int64 (num_envs, N) action array; returns
    /// (observations, masks, rewards, terminations, truncations).
    fn step<'py>(
        slf: &Bound<'_, Self>,
        py: Python<'py>,
        actions: PyReadonlyArray2<'py, i64>,
    ) -> PyResult<Stepped<'py>> {
        let mut this = exclusive(slf)?;
        let this = &mut *this;
        if !this.reset_once {
            return Err(to_py(
                py,
                Error::Action("call reset() before the first step()".into()),
            ));
        }
        let (e, n) = (this.inner.num_envs(), this.inner.n_robots());
        let view = actions.as_array();
        if view.dim() != (e, n) {
            return Err(to_py(
                py,
                Error::Action(format!(
                    "actions must have shape ({e}, {n}) (num_envs, robots), got {:?}",
                    view.dim()
                )),
            ));
        }
        this.actions.clear();
        for (i, &a) in view.iter().enumerate() {
            if a < 0 {
                return Err(to_py(
                    py,
                    Error::Action(format!(
                        "env {} robot_{}: action {a} is negative",
                        i / n,
                        i % n
                    )),
                ));
            }
            this.actions.push(a as usize);
        }
        let b = &this.buffers;
        let (obs, masks, rew, term, trunc) = (
            b.0.bind(py).clone(),
            b.1.bind(py).clone(),
            b.2.bind(py).clone(),
            b.3.bind(py).clone(),
            b.4.bind(py).clone(),
        );
        {
            let (mut o, mut m, mut r, mut te, mut tr) = (
                writable(py, &obs)?,
                writable(py, &masks)?,
                writable(py, &rew)?,
                writable(py, &term)?,
                writable(py, &trunc)?,
            );
            let out = Outputs {
                obs: o.as_slice_mut()?,
                masks: m.as_slice_mut()?,
                rewards: r.as_slice_mut()?,
                terminated: te.as_slice_mut()?,
                truncated: tr.as_slice_mut()?,
            };
            let (inner, pool, acts) = (&mut this.inner, &this.pool, &this.actions);
            let stepped = run(py, pool, this.direct, || inner.step(acts, out));
            this.settle(py, stepped)?;
        }
        Ok((obs, masks, rew, term, trunc))
    }

    /// Resets the envs that ended at the last step now; returns which, as
    /// a (num_envs,) bool array. Their rows of the buffers are rewritten.
    fn reset_finished<'py>(
        slf: &Bound<'_, Self>,
        py: Python<'py>,
    ) -> PyResult<Bound<'py, PyArray1<bool>>> {
        let mut this = exclusive(slf)?;
        let this = &mut *this;
        let (obs, masks) = (
            this.buffers.0.bind(py).clone(),
            this.buffers.1.bind(py).clone(),
        );
        let (mut o, mut m) = (writable(py, &obs)?, writable(py, &masks)?);
        let (os, ms) = (o.as_slice_mut()?, m.as_slice_mut()?);
        let (inner, pool, direct) = (&mut this.inner, &this.pool, this.direct);
        let was = run(py, pool, direct, || inner.reset_finished(os, ms));
        let was = this.settle(py, was)?;
        Ok(PyArray1::from_vec(py, was))
    }

    #[getter]
    fn num_envs(slf: &Bound<'_, Self>) -> PyResult<usize> {
        Ok(shared(slf)?.inner.num_envs())
    }

    #[getter]
    fn n_robots(slf: &Bound<'_, Self>) -> PyResult<usize> {
        Ok(shared(slf)?.inner.n_robots())
    }

    #[getter]
    fn obs_len(slf: &Bound<'_, Self>) -> PyResult<usize> {
        Ok(shared(slf)?.inner.obs_len())
    }

    #[getter]
    fn n_actions(slf: &Bound<'_, Self>) -> PyResult<usize> {
        Ok(shared(slf)?.inner.n_actions())
    }

    /// The seed each env was last seeded with.
    #[getter]
    fn seeds(slf: &Bound<'_, Self>) -> PyResult<Vec<u64>> {
        Ok(shared(slf)?.inner.seeds().to_vec())
    }

    /// Approximate bytes of one env's own state (shared tables excluded).
    #[getter]
    fn bytes_per_env(slf: &Bound<'_, Self>) -> PyResult<usize> {
        Ok(shared(slf)?.inner.bytes_per_env())
    }

    /// Every env's action features, a new (num_envs, N, actions, 5)
    /// float32 array (see `CoreEnv.action_features`).
    fn action_features<'py>(
        slf: &Bound<'_, Self>,
        py: Python<'py>,
    ) -> PyResult<Bound<'py, PyArray4<f32>>> {
        let this = shared(slf)?;
        let (e, n, a) = (
            this.inner.num_envs(),
            this.inner.n_robots(),
            this.inner.n_actions(),
        );
        let out = zeros::<f32, Ix4>(py, (e, n, a, ACTION_FEATURES))?;
        {
            let mut rw = out.try_readwrite()?;
            let slice = rw.as_slice_mut()?;
            let (inner, pool, direct) = (&this.inner, &this.pool, this.direct);
            run(py, pool, direct, || inner.action_features(slice))?;
        }
        Ok(out)
    }

    /// Metrics of env `i`'s episode so far.
    fn metrics<'py>(
        slf: &Bound<'_, Self>,
        py: Python<'py>,
        i: &Bound<'_, PyAny>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let this = shared(slf)?;
        let last = this.inner.num_envs() - 1;
        let i = args::integer("env index", i, 0, last)
            .map_err(Error::Config)
            .or_raise(py)?;
        crate::env::metrics_dict(py, &Metrics::of(this.inner.env(i).world()))
    }
}
