//! Arguments from Python into checked Rust values.
//!
//! The Python package only puts values into the types the binding takes;
//! the domain of every value (and the type of a scalar, since a Python
//! `bool` is an `int` and any integer may be too large for the Rust type)
//! is checked here or in the engine, so that one message format names the
//! argument and what it takes wherever it comes from.

use pyo3::exceptions::PyOverflowError;
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyString};
use robocover_core::episode::vector::MAX_ENVS;
use robocover_core::world::MAX_ROBOTS;
use robocover_core::Error;

use crate::errors::to_py;

/// `repr(v)`, for messages.
pub fn shown(v: &Bound<'_, PyAny>) -> String {
    v.repr()
        .map(|r| r.to_string())
        .unwrap_or_else(|_| "?".into())
}

/// "`name` must be `expected`, got `v`".
pub fn wrong(name: &str, expected: &str, v: &Bound<'_, PyAny>) -> String {
    format!("{name} must be {expected}, got {}", shown(v))
}

/// What a Python value is as an integer of type `T`.
pub enum Int<T> {
    Fits(T),
    /// An integer, but outside `T` (however large it is).
    OutsideType,
    /// Not an integer: a float, a string, None, or a bool (an `int` in
    /// Python, but never meant as a number here).
    NotAnInteger,
}

/// `v` as an integer of type `T`: 64-bit Python and numpy integers are
/// read exactly, larger ones are outside every `T` the binding uses.
pub fn int<T: TryFrom<i128>>(v: &Bound<'_, PyAny>) -> Int<T> {
    if v.is_instance_of::<PyBool>() {
        return Int::NotAnInteger;
    }
    let wide: i128 = match v.extract::<i64>() {
        Ok(x) => x.into(),
        Err(e) if e.is_instance_of::<PyOverflowError>(v.py()) => match v.extract::<u64>() {
            Ok(x) => x.into(),
            Err(_) => return Int::OutsideType,
        },
        Err(_) => return Int::NotAnInteger,
    };
    T::try_from(wide).map_or(Int::OutsideType, Int::Fits)
}

/// An integer in `[lo, hi]`.
pub fn integer<T>(name: &str, v: &Bound<'_, PyAny>, lo: T, hi: T) -> Result<T, String>
where
    T: Copy + PartialOrd + std::fmt::Display + TryFrom<i128>,
{
    match int(v) {
        Int::Fits(x) if lo <= x && x <= hi => Ok(x),
        Int::NotAnInteger => Err(wrong(name, "an integer", v)),
        _ => Err(wrong(name, &format!("in [{lo}, {hi}]"), v)),
    }
}

/// An integer `>= lo` that fits `T`.
pub fn at_least<T>(name: &str, v: &Bound<'_, PyAny>, lo: T) -> Result<T, String>
where
    T: Copy + PartialOrd + std::fmt::Display + TryFrom<i128>,
{
    match int(v) {
        Int::Fits(x) if lo <= x => Ok(x),
        Int::NotAnInteger => Err(wrong(name, "an integer", v)),
        _ => Err(wrong(name, &format!("an integer >= {lo}"), v)),
    }
}

/// `None` or an integer in `[lo, hi]`.
pub fn optional_integer<T>(
    name: &str,
    v: &Bound<'_, PyAny>,
    lo: T,
    hi: T,
) -> Result<Option<T>, String>
where
    T: Copy + PartialOrd + std::fmt::Display + TryFrom<i128>,
{
    if v.is_none() {
        return Ok(None);
    }
    integer(name, v, lo, hi).map(Some)
}

/// A finite number (an int or a float, not a bool).
pub fn number(name: &str, v: &Bound<'_, PyAny>) -> Result<f64, String> {
    if v.is_instance_of::<PyBool>() {
        return Err(wrong(name, "a number", v));
    }
    let x: f64 = v.extract().map_err(|_| wrong(name, "a number", v))?;
    if !x.is_finite() {
        return Err(format!("{name} must be a finite number, got {x}"));
    }
    Ok(x)
}

/// A string.
pub fn string(name: &str, v: &Bound<'_, PyAny>) -> Result<String, String> {
    v.extract::<String>()
        .map_err(|_| wrong(name, "a string", v))
}

/// The value paired with the name `v` holds, one of `choices`.
pub fn choice<T: Copy>(
    name: &str,
    v: &Bound<'_, PyAny>,
    choices: &[(&str, T)],
) -> Result<T, String> {
    pick(name, &string(name, v)?, choices)
}

/// The value paired with `s`, one of `choices`.
pub fn pick<T: Copy>(name: &str, s: &str, choices: &[(&str, T)]) -> Result<T, String> {
    choices
        .iter()
        .find(|(c, _)| *c == s)
        .map(|&(_, value)| value)
        .ok_or_else(|| {
            let quoted: Vec<String> = choices.iter().map(|(c, _)| format!("{c:?}")).collect();
            format!("{name} must be one of {}, got {s:?}", quoted.join(", "))
        })
}

// `from_py_with` converters of the arguments that have a domain, one per
// argument so that its message names it.

/// The largest thread pool: more threads than any machine has cores only
/// cost stacks.
pub const MAX_THREADS: usize = 1024;
/// The longest rollout: each step of it ranks every robot's moves, so a
/// deeper one only multiplies the cost of a decision; a thousand steps
/// already outlast most default episodes.
pub const MAX_DEPTH: u32 = 1000;
/// Pixels per cell at most: a frame's size grows with its square, and 64
/// already draws the 40-cell warehouse 2,560 pixels wide.
pub const MAX_RENDER_SCALE: usize = 64;

fn raise<'py>(py: Python<'py>, kind: fn(String) -> Error) -> impl FnOnce(String) -> PyErr + 'py {
    move |message| to_py(py, kind(message))
}

pub fn scenario(v: &Bound<'_, PyAny>) -> PyResult<Option<String>> {
    if v.is_none() {
        return Ok(None);
    }
    v.extract::<String>()
        .map(Some)
        .map_err(|_| wrong("scenario", "a scenario name", v))
        .map_err(raise(v.py(), Error::Config))
}

pub fn seed(v: &Bound<'_, PyAny>) -> PyResult<u64> {
    integer("seed", v, 0, u64::MAX).map_err(raise(v.py(), Error::Config))
}

pub fn optional_seed(v: &Bound<'_, PyAny>) -> PyResult<Option<u64>> {
    optional_integer("seed", v, 0, u64::MAX).map_err(raise(v.py(), Error::Config))
}

/// A batch's reset seeds: none, one to derive every env's from, or one per
/// env (a list, tuple or integer array, as gymnasium's vector envs take).
pub enum Seeds {
    Keep,
    Derive(u64),
    Each(Vec<u64>),
}

pub fn seeds(v: &Bound<'_, PyAny>) -> PyResult<Seeds> {
    if v.is_none() {
        return Ok(Seeds::Keep);
    }
    if matches!(int::<u64>(v), Int::NotAnInteger) && !v.is_instance_of::<PyString>() {
        if let Ok(items) = v.try_iter() {
            let each = items
                .map(|item| seed(&item?))
                .collect::<PyResult<Vec<u64>>>()?;
            return Ok(Seeds::Each(each));
        }
    }
    seed(v).map(Seeds::Derive)
}

pub fn n_robots(v: &Bound<'_, PyAny>) -> PyResult<Option<usize>> {
    optional_integer("n_robots", v, 1, MAX_ROBOTS).map_err(raise(v.py(), Error::Start))
}

pub fn num_envs(v: &Bound<'_, PyAny>) -> PyResult<usize> {
    integer("num_envs", v, 1, MAX_ENVS).map_err(raise(v.py(), Error::Config))
}

pub fn threads(v: &Bound<'_, PyAny>) -> PyResult<usize> {
    integer("threads", v, 1, MAX_THREADS).map_err(raise(v.py(), Error::Config))
}

pub fn render_scale(v: &Bound<'_, PyAny>) -> PyResult<usize> {
    integer("render_scale", v, 1, MAX_RENDER_SCALE).map_err(raise(v.py(), Error::Config))
}

pub fn iterations(v: &Bound<'_, PyAny>) -> PyResult<u32> {
    integer("iterations", v, 1, u32::MAX).map_err(raise(v.py(), Error::Config))
}

pub fn depth(v: &Bound<'_, PyAny>) -> PyResult<u32> {
    integer("depth", v, 0, MAX_DEPTH).map_err(raise(v.py(), Error::Config))
}

pub fn replan_components(v: &Bound<'_, PyAny>) -> PyResult<Option<usize>> {
    if v.is_none() {
        return Ok(None);
    }
    at_least("replan_components", v, 0)
        .map(Some)
        .map_err(raise(v.py(), Error::Config))
}
