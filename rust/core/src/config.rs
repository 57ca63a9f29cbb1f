//! Every tunable number of a world, with its default and its domain.

use crate::error::{finite, non_negative, positive, short, within, Error, Result};

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SensorKind {
    /// 2-D LiDAR: field of view centred on the heading, range-limited,
    /// occluded by occupied and unknown cells.
    Lidar,
    /// The robot's own disc, no occlusion: floor-cleaning style coverage.
    Footprint,
}

/// How many candidate trajectories a robot has each step.
pub const N_CANDIDATES: usize = 15;
/// The candidate that stands still, always legal in the raw action set.
pub const HOLD: usize = 7;

/// When a robot's view adds to a cell's count.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CountRule {
    /// Only from a new viewpoint: a robot counts a cell again only after it
    /// has moved to another cell since it last counted it, so k means k
    /// viewpoints and standing still never raises coverage.
    NewViewpoint,
    /// Every step that sees a cell counts it (the rule of robocover 0.1,
    /// kept to reproduce its results).
    EveryStep,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ActionSet {
    /// The three best-scored feasible candidates: `Discrete(3)`.
    Top3,
    /// All fifteen candidates: `Discrete(15)`.
    Raw,
}

impl ActionSet {
    pub fn size(self) -> usize {
        match self {
            ActionSet::Top3 => 3,
            ActionSet::Raw => N_CANDIDATES,
        }
    }
}

/// Differential-drive limits.
#[derive(Clone, Debug, PartialEq)]
pub struct RobotParams {
    pub radius: f64,
    pub v_max: f64,
    pub omega_max: f64,
    /// Linear acceleration limit as a function of speed: (speed m/s,
    /// limit m/s^2) points, linearly interpolated, flat beyond the ends
    /// (motor torque falls with speed).
    pub accel_table: Vec<(f64, f64)>,
    /// Braking limit, m/s^2.
    pub decel: f64,
    /// Angular acceleration limit, rad/s^2.
    pub alpha: f64,
}

impl Default for RobotParams {
    fn default() -> Self {
        RobotParams {
            radius: 0.25,
            v_max: 0.7,
            omega_max: 0.8,
            accel_table: vec![(0.0, 0.7), (0.7, 0.4)],
            decel: 1.0,
            alpha: 1.2,
        }
    }
}

impl RobotParams {
    /// Acceleration limit at speed `v`.
    pub fn accel_at(&self, v: f64) -> f64 {
        let t = &self.accel_table;
        if v <= t[0].0 {
            return t[0].1;
        }
        for w in t.windows(2) {
            let ((v0, a0), (v1, a1)) = (w[0], w[1]);
            if v <= v1 {
                return a0 + (a1 - a0) * (v - v0) / (v1 - v0);
            }
        }
        t[t.len() - 1].1
    }
}

/// Team reward weights: reward = coverage * (CPR_t - CPR_{t-1})
/// - time - contact * (contacts this step).
#[derive(Clone, Debug, PartialEq)]
pub struct RewardWeights {
    pub coverage: f64,
    pub time: f64,
    pub contact: f64,
}

impl Default for RewardWeights {
    fn default() -> Self {
        RewardWeights {
            coverage: 100.0,
            time: 0.1,
            contact: 1.0,
        }
    }
}

/// Log-distance radio model: RSSI(d) = p0 - 10 n log10(max(d, 1 m)),
/// less wall_loss per blocked cell the straight line crosses. A link holds
/// while RSSI >= RSSI_free(range), so `range` is the free-space reach.
#[derive(Clone, Debug, PartialEq)]
pub struct CommParams {
    pub range: f64,
    pub p0_dbm: f64,
    pub exponent: f64,
    pub wall_loss_db: f64,
}

impl CommParams {
    pub fn with_range(range: f64) -> Self {
        CommParams {
            range,
            p0_dbm: -40.0,
            exponent: 2.5,
            wall_loss_db: 3.0,
        }
    }
}

/// Domains of the physical values: wide enough for any real robot, sensor
/// and step, narrow enough that the tables built from them (motion,
/// clearance, line of sight) stay small and quick to build.
pub const MIN_RANGE: f64 = 0.1;
pub const MAX_RANGE: f64 = 100.0;
pub const MIN_FOV: f64 = 1.0;
pub const MIN_RADIUS: f64 = 0.01;
pub const MAX_RADIUS: f64 = 10.0;
pub const MAX_SPEED: f64 = 20.0;
pub const MAX_TURN_RATE: f64 = 20.0;
pub const MAX_ACCEL: f64 = 100.0;
pub const MAX_ACCEL_POINTS: usize = 64;
pub const MIN_DT: f64 = 1e-3;
pub const MAX_DT: f64 = 10.0;
pub const MAX_TRAVEL: f64 = 10.0;
pub const MAX_SUBSTEPS: usize = 1000;
pub const MAX_COMM_RANGE: f64 = 1000.0;
/// The random scenario's hall: from half its default side to 100 m (a
/// 200 x 200-cell map, whose LiDAR tables take about 150 MB).
pub const MIN_MAP_SIZE: f64 = 10.0;
pub const MAX_MAP_SIZE: f64 = 100.0;

#[derive(Clone, Debug, PartialEq)]
pub struct Config {
    pub sensor: SensorKind,
    pub sensor_range: f64,
    pub fov_deg: f64,
    /// Requirement level: a cell is covered when seen at least k times.
    pub k: u8,
    pub count_rule: CountRule,
    /// CPR at which the episode terminates.
    pub target: f64,
    pub robot: RobotParams,
    /// Duration of one step, seconds.
    pub dt: f64,
    /// Integration sub-steps per step.
    pub substeps: usize,
    pub comm: Option<CommParams>,
    pub action_set: ActionSet,
    pub max_cycles: u32,
    pub reward: RewardWeights,
    /// Candidate cost = 1 + cost_length * (path / (v_max dt))
    /// + cost_turn * (|turn| / (omega_max dt)); score = gain / cost.
    pub cost_length: f64,
    pub cost_turn: f64,
    /// Side, metres, of the square hall the `random` scenario draws (None:
    /// its 20 m); the fixed scenarios and given maps refuse it.
    pub map_size: Option<f64>,
}

impl Default for Config {
    fn default() -> Self {
        Config {
            sensor: SensorKind::Lidar,
            sensor_range: 10.0,
            fov_deg: 270.0,
            k: 2,
            count_rule: CountRule::NewViewpoint,
            target: 1.0,
            robot: RobotParams::default(),
            dt: 1.0,
            substeps: 10,
            comm: None,
            action_set: ActionSet::Top3,
            max_cycles: 300,
            reward: RewardWeights::default(),
            cost_length: 0.5,
            cost_turn: 0.25,
            map_size: None,
        }
    }
}

impl Config {
    /// Checks every value against its domain; the message names the key.
    pub fn validate(&self) -> Result<()> {
        within(
            "sensor_range",
            self.sensor_range,
            MIN_RANGE,
            true,
            MAX_RANGE,
            " m",
        )?;
        within("fov_deg", self.fov_deg, MIN_FOV, true, 360.0, " degrees")?;
        if self.k == 0 {
            return Err(Error::Config("k must be >= 1".into()));
        }
        positive("target", self.target)?;
        if self.target > 1.0 {
            return Err(Error::Config(format!(
                "target must be in (0, 1], got {}",
                self.target
            )));
        }
        let r = &self.robot;
        within("robot_radius", r.radius, MIN_RADIUS, true, MAX_RADIUS, " m")?;
        within("v_max", r.v_max, 0.0, false, MAX_SPEED, " m/s")?;
        within(
            "omega_max",
            r.omega_max,
            0.0,
            false,
            MAX_TURN_RATE,
            " rad/s",
        )?;
        within("decel", r.decel, 0.0, false, MAX_ACCEL, " m/s^2")?;
        within("alpha", r.alpha, 0.0, false, MAX_ACCEL, " rad/s^2")?;
        if r.accel_table.is_empty() || r.accel_table.len() > MAX_ACCEL_POINTS {
            return Err(Error::Config(format!(
                "accel_table must have 1 to {MAX_ACCEL_POINTS} (speed, accel) points, got {}",
                r.accel_table.len()
            )));
        }
        for (i, &(v, a)) in r.accel_table.iter().enumerate() {
            within("accel_table speed", v, 0.0, true, MAX_SPEED, " m/s")?;
            within(
                "accel_table acceleration",
                a,
                0.0,
                false,
                MAX_ACCEL,
                " m/s^2",
            )?;
            if i > 0 && v <= r.accel_table[i - 1].0 {
                return Err(Error::Config(
                    "accel_table speeds must be strictly increasing".into(),
                ));
            }
        }
        within("dt", self.dt, MIN_DT, true, MAX_DT, " s")?;
        // Clearances are precomputed out to one step's travel.
        let travel = r.v_max * self.dt;
        if travel > MAX_TRAVEL {
            return Err(Error::Config(format!(
                "v_max x dt (the travel of one step) must be <= {MAX_TRAVEL} m, got {}",
                short(travel)
            )));
        }
        if !(1..=MAX_SUBSTEPS).contains(&self.substeps) {
            return Err(Error::Config(format!(
                "substeps must be in [1, {MAX_SUBSTEPS}], got {}",
                self.substeps
            )));
        }
        if let Some(c) = &self.comm {
            within("comm_range", c.range, 0.0, false, MAX_COMM_RANGE, " m")?;
            finite("comm p0_dbm", c.p0_dbm)?;
            positive("comm exponent", c.exponent)?;
            non_negative("comm wall_loss_db", c.wall_loss_db)?;
        }
        if self.max_cycles == 0 {
            return Err(Error::Config("max_cycles must be >= 1".into()));
        }
        finite("reward_coverage", self.reward.coverage)?;
        finite("time_penalty", self.reward.time)?;
        finite("contact_penalty", self.reward.contact)?;
        non_negative("cost_length", self.cost_length)?;
        non_negative("cost_turn", self.cost_turn)?;
        if let Some(size) = self.map_size {
            within("map_size", size, MIN_MAP_SIZE, true, MAX_MAP_SIZE, " m")?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_bad_values_named() {
        Config::default().validate().unwrap();
        let c = Config {
            sensor_range: f64::NAN,
            ..Config::default()
        };
        assert!(c
            .validate()
            .unwrap_err()
            .to_string()
            .contains("sensor_range"));
        let mut c = Config::default();
        c.robot.radius = -1.0;
        assert!(c
            .validate()
            .unwrap_err()
            .to_string()
            .contains("robot_radius"));
        let c = Config {
            fov_deg: 400.0,
            ..Config::default()
        };
        assert!(c.validate().is_err());
    }

    #[test]
    fn accel_table_interpolates() {
        let r = RobotParams::default();
        assert_eq!(r.accel_at(0.0), 0.7);
        assert!((r.accel_at(0.35) - 0.55).abs() < 1e-12);
        assert_eq!(r.accel_at(2.0), 0.4);
    }
}
