//! The one error type of the engine. Each variant names a kind of bad
//! input; the Python bindings map each to one exception class.

/// What went wrong, with a message that names the offending value and what
/// was expected instead.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Error {
    /// A malformed map: wrong shape, unknown cell values, no free cell, bad
    /// resolution or origin, an unreadable image or YAML file.
    #[error("{0}")]
    Map(String),
    /// A configuration value out of its domain (non-finite, negative, ...).
    #[error("{0}")]
    Config(String),
    /// Start poses that cannot hold: inside an obstacle, outside the map,
    /// overlapping, or a start zone too small for the team.
    #[error("{0}")]
    Start(String),
    /// An action outside the action space, or a step after the episode ended.
    #[error("{0}")]
    Action(String),
    /// Snapshot bytes that are truncated, from another version or format,
    /// or from an env of another configuration.
    #[error("{0}")]
    Snapshot(String),
    /// A watched call stopped early because its caller asked it to (see
    /// [`crate::threads::Pool::watched`]).
    #[error("interrupted")]
    Interrupted,
    /// A file that could not be read.
    #[error("{path}: {message}")]
    Io {
        path: String,
        message: String,
        not_found: bool,
    },
}

pub type Result<T> = std::result::Result<T, Error>;

impl Error {
    pub fn io(path: &std::path::Path, err: &std::io::Error) -> Self {
        Error::Io {
            path: path.display().to_string(),
            message: err.to_string(),
            not_found: err.kind() == std::io::ErrorKind::NotFound,
        }
    }
}

/// `value` as a message shows it: short, in exponent form when far from 1
/// (`1e-300`, not three hundred digits).
pub fn short(value: f64) -> String {
    let a = value.abs();
    if a != 0.0 && a.is_finite() && !(1e-4..1e6).contains(&a) {
        format!("{value:e}")
    } else {
        format!("{value}")
    }
}

/// Fails with a [`Error::Config`] unless `value` is finite.
pub(crate) fn finite(name: &str, value: f64) -> Result<f64> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(Error::Config(format!(
            "{name} must be a finite number, got {}",
            short(value)
        )))
    }
}

/// Fails with a [`Error::Config`] unless `value` lies in (lo, hi] (or
/// [lo, hi] with `closed`), naming the bound and its unit.
pub(crate) fn within(
    name: &str,
    value: f64,
    lo: f64,
    closed: bool,
    hi: f64,
    unit: &str,
) -> Result<f64> {
    finite(name, value)?;
    let above = if closed { value >= lo } else { value > lo };
    if above && value <= hi {
        return Ok(value);
    }
    let open = if closed { '[' } else { '(' };
    Err(Error::Config(format!(
        "{name} must be in {open}{}, {}]{unit}, got {}",
        short(lo),
        short(hi),
        short(value)
    )))
}

/// Fails with a [`Error::Config`] unless `value` is finite and > 0.
pub(crate) fn positive(name: &str, value: f64) -> Result<f64> {
    finite(name, value)?;
    if value > 0.0 {
        Ok(value)
    } else {
        Err(Error::Config(format!(
            "{name} must be > 0, got {}",
            short(value)
        )))
    }
}

/// Fails with a [`Error::Config`] unless `value` is finite and >= 0.
pub(crate) fn non_negative(name: &str, value: f64) -> Result<f64> {
    finite(name, value)?;
    if value >= 0.0 {
        Ok(value)
    } else {
        Err(Error::Config(format!(
            "{name} must be >= 0, got {}",
            short(value)
        )))
    }
}
