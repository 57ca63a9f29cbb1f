//! Keyword configuration from Python into a core `Config`.

use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict};
use robocover_core::config::CommParams;
use robocover_core::{ActionSet, Config, Error, SensorKind};

use crate::errors::to_py;

/// Every key `Config` takes from Python, in the order the docs list them.
const KEYS: [&str; 22] = [
    "sensor",
    "sensor_range",
    "fov_deg",
    "k",
    "target",
    "robot_radius",
    "v_max",
    "omega_max",
    "accel_table",
    "decel",
    "alpha",
    "dt",
    "substeps",
    "comm_range",
    "comm_wall_loss_db",
    "action_set",
    "reward_coverage",
    "time_penalty",
    "contact_penalty",
    "cost_length",
    "cost_turn",
    "max_cycles",
];

/// The configuration keys the engine accepts.
#[pyfunction]
pub fn config_keys() -> Vec<&'static str> {
    KEYS.to_vec()
}

fn bad(key: &str, expected: &str, got: &Bound<'_, PyAny>) -> Error {
    let shown = got
        .repr()
        .map(|r| r.to_string())
        .unwrap_or_else(|_| "?".into());
    Error::Config(format!("{key} must be {expected}, got {shown}"))
}

fn float(key: &str, v: &Bound<'_, PyAny>) -> Result<f64, Error> {
    if v.is_instance_of::<PyBool>() {
        return Err(bad(key, "a number", v));
    }
    let x: f64 = v.extract().map_err(|_| bad(key, "a number", v))?;
    if !x.is_finite() {
        return Err(Error::Config(format!(
            "{key} must be a finite number, got {x}"
        )));
    }
    Ok(x)
}

fn int(key: &str, v: &Bound<'_, PyAny>) -> Result<i64, Error> {
    if v.is_instance_of::<PyBool>() {
        return Err(bad(key, "an integer", v));
    }
    v.extract::<i64>().map_err(|_| bad(key, "an integer", v))
}

fn string(key: &str, v: &Bound<'_, PyAny>) -> Result<String, Error> {
    v.extract::<String>().map_err(|_| bad(key, "a string", v))
}

fn in_range<T: PartialOrd + std::fmt::Display>(key: &str, v: T, lo: T, hi: T) -> Result<T, Error> {
    if v < lo || v > hi {
        return Err(Error::Config(format!(
            "{key} must be in [{lo}, {hi}], got {v}"
        )));
    }
    Ok(v)
}

/// Builds a validated `Config` from keyword arguments; `max_cycles` is
/// returned apart because scenarios supply their own default.
pub fn parse(
    py: Python<'_>,
    kwargs: Option<&Bound<'_, PyDict>>,
) -> PyResult<(Config, Option<u32>)> {
    parse_inner(kwargs).map_err(|e| to_py(py, e))
}

fn parse_inner(kwargs: Option<&Bound<'_, PyDict>>) -> Result<(Config, Option<u32>), Error> {
    let mut cfg = Config::default();
    let mut max_cycles = None;
    let mut comm_range = None;
    let mut wall_loss = None;
    let Some(kwargs) = kwargs else {
        return Ok((cfg, None));
    };
    for (k, v) in kwargs.iter() {
        let key: String = k
            .extract()
            .map_err(|_| Error::Config("config keys must be strings".into()))?;
        if v.is_none() && matches!(key.as_str(), "comm_range" | "max_cycles") {
            continue;
        }
        let v = &v;
        match key.as_str() {
            "sensor" => {
                cfg.sensor = match string(&key, v)?.as_str() {
                    "lidar" => SensorKind::Lidar,
                    "footprint" => SensorKind::Footprint,
                    other => {
                        return Err(Error::Config(format!(
                            "sensor must be \"lidar\" or \"footprint\", got {other:?}"
                        )))
                    }
                }
            }
            "sensor_range" => cfg.sensor_range = float(&key, v)?,
            "fov_deg" => cfg.fov_deg = float(&key, v)?,
            "k" => cfg.k = in_range(&key, int(&key, v)?, 1, 254)? as u8,
            "target" => cfg.target = float(&key, v)?,
            "robot_radius" => cfg.robot.radius = float(&key, v)?,
            "v_max" => cfg.robot.v_max = float(&key, v)?,
            "omega_max" => cfg.robot.omega_max = float(&key, v)?,
            "accel_table" => {
                let pairs: Vec<(Bound<'_, PyAny>, Bound<'_, PyAny>)> = v
                    .extract()
                    .map_err(|_| bad(&key, "a list of (speed, acceleration) pairs", v))?;
                cfg.robot.accel_table = pairs
                    .iter()
                    .map(|(s, a)| Ok((float(&key, s)?, float(&key, a)?)))
                    .collect::<Result<_, Error>>()?;
            }
            "decel" => cfg.robot.decel = float(&key, v)?,
            "alpha" => cfg.robot.alpha = float(&key, v)?,
            "dt" => cfg.dt = float(&key, v)?,
            "substeps" => cfg.substeps = in_range(&key, int(&key, v)?, 1, 1000)? as usize,
            "comm_range" => comm_range = Some(float(&key, v)?),
            "comm_wall_loss_db" => wall_loss = Some(float(&key, v)?),
            "action_set" => {
                cfg.action_set = match string(&key, v)?.as_str() {
                    "top3" => ActionSet::Top3,
                    "raw" => ActionSet::Raw,
                    other => {
                        return Err(Error::Config(format!(
                            "action_set must be \"top3\" or \"raw\", got {other:?}"
                        )))
                    }
                }
            }
            "reward_coverage" => cfg.reward.coverage = float(&key, v)?,
            "time_penalty" => cfg.reward.time = float(&key, v)?,
            "contact_penalty" => cfg.reward.contact = float(&key, v)?,
            "cost_length" => cfg.cost_length = float(&key, v)?,
            "cost_turn" => cfg.cost_turn = float(&key, v)?,
            "max_cycles" => {
                max_cycles = Some(in_range(&key, int(&key, v)?, 1, u32::MAX as i64)? as u32)
            }
            other => {
                return Err(Error::Config(format!(
                    "unknown config key {other:?}; expected one of {}",
                    KEYS.join(", ")
                )))
            }
        }
    }
    if let Some(range) = comm_range {
        let mut radio = CommParams::with_range(range);
        if let Some(loss) = wall_loss {
            radio.wall_loss_db = loss;
        }
        cfg.comm = Some(radio);
    } else if wall_loss.is_some() {
        return Err(Error::Config("comm_wall_loss_db needs comm_range".into()));
    }
    cfg.validate()?;
    Ok((cfg, max_cycles))
}
