//! Keyword configuration from Python into a core `Config`.

use pyo3::prelude::*;
use pyo3::types::PyDict;
use robocover_core::config::CommParams;
use robocover_core::{ActionSet, Config, CountRule, Error, SensorKind};

use crate::args;
use crate::errors::to_py;

/// Every configuration key an env takes, in the order the docs list them.
const KEYS: [&str; 25] = [
    "sensor",
    "sensor_range",
    "fov_deg",
    "k",
    "count_rule",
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
    "obs_mode",
    "action_set",
    "reward_coverage",
    "time_penalty",
    "contact_penalty",
    "cost_length",
    "cost_turn",
    "max_cycles",
    "map_size",
];

/// The configuration keys an env accepts.
#[pyfunction]
pub fn config_keys() -> Vec<&'static str> {
    KEYS.to_vec()
}

/// How observations reach Python: the vector alone, or a dict that holds
/// the action mask beside it. The engine's encoding is the same for both.
#[derive(Clone, Copy, PartialEq, Eq)]
pub enum ObsMode {
    Vector,
    Dict,
}

impl ObsMode {
    pub fn name(self) -> &'static str {
        match self {
            ObsMode::Vector => "vector",
            ObsMode::Dict => "dict",
        }
    }
}

/// What the configuration keys make: the engine's `Config`, the episode
/// length if given (scenarios supply their own default) and the
/// observation mode.
pub struct Parsed {
    pub cfg: Config,
    pub max_cycles: Option<u32>,
    pub obs_mode: ObsMode,
}

fn float(key: &str, v: &Bound<'_, PyAny>) -> Result<f64, Error> {
    args::number(key, v).map_err(Error::Config)
}

fn choice<T: Copy>(key: &str, v: &Bound<'_, PyAny>, choices: &[(&str, T)]) -> Result<T, Error> {
    args::choice(key, v, choices).map_err(Error::Config)
}

/// Builds a validated `Config` from keyword arguments.
pub fn parse(py: Python<'_>, kwargs: Option<&Bound<'_, PyDict>>) -> PyResult<Parsed> {
    parse_inner(kwargs).map_err(|e| to_py(py, e))
}

fn parse_inner(kwargs: Option<&Bound<'_, PyDict>>) -> Result<Parsed, Error> {
    let mut out = Parsed {
        cfg: Config::default(),
        max_cycles: None,
        obs_mode: ObsMode::Vector,
    };
    let cfg = &mut out.cfg;
    let mut comm_range = None;
    let mut wall_loss = None;
    let Some(kwargs) = kwargs else {
        return Ok(out);
    };
    for (k, v) in kwargs.iter() {
        let key: String = k
            .extract()
            .map_err(|_| Error::Config("config keys must be strings".into()))?;
        if v.is_none() && matches!(key.as_str(), "comm_range" | "max_cycles" | "map_size") {
            continue;
        }
        let v = &v;
        match key.as_str() {
            "sensor" => {
                cfg.sensor = choice(
                    &key,
                    v,
                    &[
                        ("lidar", SensorKind::Lidar),
                        ("footprint", SensorKind::Footprint),
                    ],
                )?
            }
            "sensor_range" => cfg.sensor_range = float(&key, v)?,
            "fov_deg" => cfg.fov_deg = float(&key, v)?,
            "k" => cfg.k = args::integer(&key, v, 1, 254).map_err(Error::Config)?,
            "count_rule" => {
                cfg.count_rule = choice(
                    &key,
                    v,
                    &[
                        ("new_viewpoint", CountRule::NewViewpoint),
                        ("every_step", CountRule::EveryStep),
                    ],
                )?
            }
            "target" => cfg.target = float(&key, v)?,
            "robot_radius" => cfg.robot.radius = float(&key, v)?,
            "v_max" => cfg.robot.v_max = float(&key, v)?,
            "omega_max" => cfg.robot.omega_max = float(&key, v)?,
            "accel_table" => {
                let pairs: Vec<(Bound<'_, PyAny>, Bound<'_, PyAny>)> =
                    v.extract().map_err(|_| {
                        Error::Config(args::wrong(
                            &key,
                            "a list of (speed, acceleration) pairs",
                            v,
                        ))
                    })?;
                cfg.robot.accel_table = pairs
                    .iter()
                    .map(|(s, a)| Ok((float(&key, s)?, float(&key, a)?)))
                    .collect::<Result<_, Error>>()?;
            }
            "decel" => cfg.robot.decel = float(&key, v)?,
            "alpha" => cfg.robot.alpha = float(&key, v)?,
            "dt" => cfg.dt = float(&key, v)?,
            "substeps" => cfg.substeps = args::integer(&key, v, 1, 1000).map_err(Error::Config)?,
            "comm_range" => comm_range = Some(float(&key, v)?),
            "comm_wall_loss_db" => wall_loss = Some(float(&key, v)?),
            "obs_mode" => {
                out.obs_mode = choice(
                    &key,
                    v,
                    &[("vector", ObsMode::Vector), ("dict", ObsMode::Dict)],
                )?
            }
            "action_set" => {
                cfg.action_set = choice(
                    &key,
                    v,
                    &[("top3", ActionSet::Top3), ("raw", ActionSet::Raw)],
                )?
            }
            "reward_coverage" => cfg.reward.coverage = float(&key, v)?,
            "time_penalty" => cfg.reward.time = float(&key, v)?,
            "contact_penalty" => cfg.reward.contact = float(&key, v)?,
            "cost_length" => cfg.cost_length = float(&key, v)?,
            "cost_turn" => cfg.cost_turn = float(&key, v)?,
            "map_size" => cfg.map_size = Some(float(&key, v)?),
            "max_cycles" => {
                out.max_cycles = Some(args::integer(&key, v, 1, u32::MAX).map_err(Error::Config)?)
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
    Ok(out)
}
