//! Start poses: checked before a world is built from them.

use super::model::MapModel;
use super::MAX_ROBOTS;
use crate::error::{Error, Result};

/// Checks start poses: finite, on the map, clear of obstacles, apart.
pub fn check_starts(model: &MapModel, starts: &[[f64; 3]]) -> Result<()> {
    if starts.is_empty() || starts.len() > MAX_ROBOTS {
        return Err(Error::Start(format!(
            "need between 1 and {MAX_ROBOTS} robots, got {}",
            starts.len()
        )));
    }
    let r = model.radius;
    for (i, s) in starts.iter().enumerate() {
        if s.iter().any(|v| !v.is_finite()) {
            return Err(Error::Start(format!("start {i} {s:?} is not finite")));
        }
        if !model.map.contains(s[0], s[1]) {
            return Err(Error::Start(format!(
                "start {i} ({}, {}) lies outside the map (x in [{}, {}), y in [{}, {}))",
                s[0],
                s[1],
                model.map.origin()[0],
                model.map.origin()[0] + model.map.width(),
                model.map.origin()[1],
                model.map.origin()[1] + model.map.height()
            )));
        }
        if model.collides(s[0], s[1]) {
            return Err(Error::Start(format!(
                "start {i} ({}, {}) puts the robot (radius {r} m) inside an obstacle or across the map edge",
                s[0], s[1]
            )));
        }
        for (j, t) in starts[..i].iter().enumerate() {
            let d = (s[0] - t[0]).hypot(s[1] - t[1]);
            if d < 2.0 * r {
                return Err(Error::Start(format!(
                    "starts {j} and {i} are {d:.3} m apart; robots of radius {r} m need at least {} m",
                    2.0 * r
                )));
            }
        }
    }
    Ok(())
}
