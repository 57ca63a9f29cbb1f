//! The one place where core errors become Python exceptions.
//!
//! The classes live in `robocover.errors` (Python), so that each can
//! derive from both `RobocoverError` and `ValueError`; this module only
//! decides which class a core error becomes.

use pyo3::exceptions::{PyFileNotFoundError, PyKeyboardInterrupt, PyOSError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyType;
use pyo3::PyClass;
use robocover_core::threads::{self, Pool};
use robocover_core::Error;

fn class<'py>(py: Python<'py>, name: &str) -> PyResult<Bound<'py, PyType>> {
    Ok(py
        .import("robocover.errors")?
        .getattr(name)?
        .cast_into::<PyType>()?)
}

/// Converts a core error into its Python exception.
pub fn to_py(py: Python<'_>, err: Error) -> PyErr {
    let msg = err.to_string();
    let name = match err {
        Error::Map(_) => "MapError",
        Error::Config(_) => "ConfigError",
        Error::Start(_) => "StartError",
        Error::Action(_) => "ActionError",
        Error::Snapshot(_) => return PyValueError::new_err(msg),
        // Another thread's Ctrl-C stopped this call (this thread's own is
        // raised by `watched` as its handler raised it).
        Error::Interrupted => return PyKeyboardInterrupt::new_err(msg),
        Error::Io {
            not_found: true, ..
        } => return PyFileNotFoundError::new_err(msg),
        Error::Io { .. } => return PyOSError::new_err(msg),
    };
    match class(py, name) {
        Ok(ty) => PyErr::from_type(ty, msg),
        Err(import_failed) => import_failed,
    }
}

/// `?`-friendly conversion of core results.
pub trait OrRaise<T> {
    fn or_raise(self, py: Python<'_>) -> PyResult<T>;
}

impl<T> OrRaise<T> for robocover_core::Result<T> {
    fn or_raise(self, py: Python<'_>) -> PyResult<T> {
        self.map_err(|e| to_py(py, e))
    }
}

/// Runs a long engine call with the GIL released, on `pool` or the
/// engine's own, checking for signals every few milliseconds: Ctrl-C stops
/// it at its next check and raises what the signal handler raised
/// (`KeyboardInterrupt` by default).
pub fn watched<R: Send>(
    py: Python<'_>,
    pool: Option<&Pool>,
    f: impl FnOnce() -> robocover_core::Result<R> + Send,
) -> PyResult<R> {
    let mut raised = None;
    let result = py.detach(|| {
        let stop = || {
            Python::attach(|py| match py.check_signals() {
                Ok(()) => false,
                Err(e) => {
                    raised = Some(e);
                    true
                }
            })
        };
        match pool {
            Some(pool) => pool.watched(f, stop),
            None => threads::watched(f, stop),
        }
    });
    match raised {
        Some(e) => Err(e),
        None => result.or_raise(py),
    }
}

/// The error of a call on an object another thread is using.
fn in_use(py: Python<'_>, name: &str) -> PyErr {
    let msg = format!(
        "this {name} is in use by another thread: an env, vector env or planner must not be \
         used from two threads at once (give each thread its own; copy.deepcopy makes one)"
    );
    match class(py, "ConcurrentUseError") {
        Ok(ty) => PyErr::from_type(ty, msg),
        Err(import_failed) => import_failed,
    }
}

/// `slf` borrowed for a call that changes it; a second thread's call while
/// one runs raises ConcurrentUseError (pyo3's own would say only "Already
/// borrowed").
pub fn exclusive<'py, T: PyClass<Frozen = pyo3::pyclass::boolean_struct::False>>(
    slf: &Bound<'py, T>,
) -> PyResult<PyRefMut<'py, T>> {
    slf.try_borrow_mut().map_err(|_| in_use(slf.py(), T::NAME))
}

/// `obj` borrowed for reading, with the error of [`exclusive`].
pub fn shared<'py, T: PyClass>(obj: &Bound<'py, T>) -> PyResult<PyRef<'py, T>> {
    obj.try_borrow().map_err(|_| in_use(obj.py(), T::NAME))
}
