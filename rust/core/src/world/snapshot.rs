//! A world's whole dynamic state as bytes, and back. The static half (the
//! map model and the motion table) is the caller's to supply: it is built
//! again from the env's configuration rather than stored.

use std::sync::{Arc, OnceLock};

use super::guidance::Fields;
use super::ranking::Ranking;
use super::World;
use crate::bytes::{Reader, Writer};
use crate::config::{Config, N_CANDIDATES};
use crate::error::{Error, Result};
use crate::grid::bits::GridBits;
use crate::robot::kinematics::{MotionTable, State};
use crate::world::coverage::Coverage;
use crate::world::model::MapModel;

impl World {
    /// The motion table the world's robots move by (shared by its clones).
    pub fn motions(&self) -> &Arc<MotionTable> {
        &self.motions
    }

    pub fn write_state(&self, w: &mut Writer) {
        self.debug_assert_fully_ranked();
        w.u32(self.cfg.max_cycles);
        w.len(self.robots.len());
        for s in &self.robots {
            w.f64s(&[s.x, s.y, s.theta, s.v, s.omega]);
        }
        self.coverage.write(w);
        self.reach.write(w);
        w.bool(self.fields.is_some());
        if let Some(f) = &self.fields {
            f.write(w);
        }
        w.len(self.rankings.len());
        for r in &self.rankings {
            w.bytes(&r.order);
            w.u8(r.n_feasible);
            w.u16(r.feasible);
            w.f32s(&r.scores);
            w.u32s(&r.gains);
        }
        for i in 0..self.robots.len() {
            self.swept[i].write(w);
            w.u64(self.viewpoint[i] as u64);
            self.counted[i].write(w);
            self.looked[i].write(w);
        }
        w.u32(self.shared_sweeps);
        w.f64s(&self.path_length);
        w.u32(self.steps);
        w.u32(self.contacts);
        w.u32(self.masked_actions);
        w.bool(self.steps_to_full.is_some());
        w.u32(self.steps_to_full.unwrap_or(0));
        w.bool(self.done);
    }

    /// The world `write_state` wrote, for `n_robots` robots on `model`
    /// with `cfg` (less its episode length, which the bytes hold).
    pub fn read_state(
        r: &mut Reader,
        model: Arc<MapModel>,
        cfg: &Config,
        motions: Arc<MotionTable>,
        n_robots: usize,
    ) -> Result<World> {
        let (rows, cols) = (model.map.rows(), model.map.cols());
        let cfg = Arc::new(Config {
            max_cycles: r.u32()?,
            ..cfg.clone()
        });
        r.len_of(8, n_robots, "the team")?;
        let mut robots = Vec::with_capacity(n_robots);
        for _ in 0..n_robots {
            robots.push(robot_state(&r.f64s()?, &model, &cfg)?);
        }
        let coverage = Coverage::read(r, &model)?;
        if coverage.k() != cfg.k {
            return Err(Error::Snapshot("the snapshot counts to another k".into()));
        }
        let reach = GridBits::read(r, rows, cols)?;
        if !reach.within(&model.free) {
            return Err(Error::Snapshot(
                "the snapshot's reachable cells include blocked ones".into(),
            ));
        }
        let reach = Arc::new(reach);
        let fields = match r.bool()? {
            true => Some(Fields::read(r, &model, &reach)?),
            false => None,
        };
        let ranked = r.len(8)?;
        if ranked != 0 && ranked != n_robots {
            return Err(Error::Snapshot("the rankings do not fit the team".into()));
        }
        let mut rankings = Vec::with_capacity(ranked);
        for _ in 0..ranked {
            let order = r.bytes()?;
            let (n_feasible, feasible) = (r.u8()?, r.u16()?);
            let (scores, gains) = (r.f32s()?, r.u32s()?);
            if order.len() != N_CANDIDATES
                || scores.len() != N_CANDIDATES
                || gains.len() != N_CANDIDATES
                || n_feasible as usize > N_CANDIDATES
                || order.iter().any(|&c| c as usize >= N_CANDIDATES)
                || scores.iter().any(|s| !s.is_finite())
            {
                return Err(Error::Snapshot("a ranking is malformed".into()));
            }
            rankings.push(Ranking {
                order: std::array::from_fn(|i| order[i]),
                n_feasible,
                feasible,
                scores: std::array::from_fn(|i| scores[i]),
                gains: std::array::from_fn(|i| gains[i]),
            });
        }
        let (mut swept, mut viewpoint, mut counted, mut looked) = (vec![], vec![], vec![], vec![]);
        for _ in 0..n_robots {
            swept.push(GridBits::read(r, rows, cols)?);
            let cell = r.u64()?;
            if cell as usize >= rows * cols {
                return Err(Error::Snapshot("a viewpoint lies off the map".into()));
            }
            viewpoint.push(cell as usize);
            counted.push(GridBits::read(r, rows, cols)?);
            looked.push(GridBits::read(r, rows, cols)?);
        }
        let shared_sweeps = r.u32()?;
        let path_length = r.f64s()?;
        if path_length.len() != n_robots
            || path_length.iter().any(|l| !(l.is_finite() && *l >= 0.0))
        {
            return Err(Error::Snapshot(
                "the path lengths do not fit the team or are not finite lengths".into(),
            ));
        }
        let (steps, contacts, masked_actions) = (r.u32()?, r.u32()?, r.u32()?);
        let (full, at) = (r.bool()?, r.u32()?);
        let done = r.bool()?;
        Ok(World {
            model,
            cfg,
            motions,
            robots,
            coverage,
            reach,
            fields,
            components: OnceLock::new(),
            rankings,
            best_only: false,
            fields_before_best: None,
            swept,
            viewpoint,
            counted,
            looked,
            shared_sweeps,
            path_length,
            steps,
            contacts,
            masked_actions,
            steps_to_full: full.then_some(at),
            done,
        })
    }
}

/// A robot's state as a snapshot holds it (x, y, theta, v, omega), if a
/// robot could be in it: finite, its whole disc clear of obstacles and
/// inside the map (what every move is checked against), and moving within
/// its limits (no candidate reverses).
fn robot_state(held: &[f64], model: &MapModel, cfg: &Config) -> Result<State> {
    let s = match *held {
        [x, y, theta, v, omega] if held.iter().all(|a| a.is_finite()) => State {
            x,
            y,
            theta,
            v,
            omega,
        },
        _ => {
            return Err(Error::Snapshot(
                "a robot's state is not 5 finite numbers".into(),
            ))
        }
    };
    if model.collides(s.x, s.y) {
        return Err(Error::Snapshot(format!(
            "a robot at ({}, {}) is off the map or inside an obstacle",
            s.x, s.y
        )));
    }
    let (limits, slack) = (&cfg.robot, 1e-9);
    if !(-slack..=limits.v_max + slack).contains(&s.v) || s.omega.abs() > limits.omega_max + slack {
        return Err(Error::Snapshot(format!(
            "a robot moves at v = {} m/s, omega = {} rad/s, beyond its limits ({}, {})",
            s.v, s.omega, limits.v_max, limits.omega_max
        )));
    }
    Ok(s)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::map::{Map, FREE, OCCUPIED};

    /// Bytes that are well formed and checksummed but hold what no step
    /// could have made are refused by what they break.
    #[test]
    fn crafted_states_are_refused() {
        let (rows, cols) = (10, 10);
        let mut grid = vec![FREE; rows * cols];
        grid[5 * cols + 5] = OCCUPIED;
        let cfg = Config::default();
        let model =
            MapModel::new(Map::new(rows, cols, grid, 0.5, [0.0; 3]).unwrap(), &cfg).unwrap();
        let world = World::new(model.clone(), Arc::new(cfg.clone()), &[[1.25, 1.25, 0.0]]).unwrap();
        let read = |w: &World| {
            let mut out = Writer::new(0, 0);
            w.write_state(&mut out);
            let bytes = out.finish();
            let mut r = Reader::new(&bytes, 0, 0)?;
            World::read_state(&mut r, model.clone(), &cfg, w.motions().clone(), 1).map(|_| ())
        };
        read(&world).unwrap();
        let refused = |change: &dyn Fn(&mut World), want: &str| {
            let mut w = world.clone();
            change(&mut w);
            let msg = read(&w).unwrap_err().to_string();
            assert!(msg.contains(want), "{want}: {msg}");
        };
        refused(
            &|w| w.robots[0].x = 1e6,
            "off the map or inside an obstacle",
        );
        refused(
            &|w| (w.robots[0].x, w.robots[0].y) = (2.75, 2.75),
            "inside an obstacle",
        );
        refused(&|w| w.robots[0].v = 3.0, "beyond its limits");
        refused(&|w| w.robots[0].omega = -2.0, "beyond its limits");
        refused(&|w| w.robots[0].v = -0.1, "beyond its limits");
        // Its centre in a free cell, its disc across the obstacle's edge.
        refused(
            &|w| (w.robots[0].x, w.robots[0].y) = (2.4, 2.75),
            "inside an obstacle",
        );
        refused(
            &|w| w.robots[0].x = 0.1,
            "off the map or inside an obstacle",
        );
        refused(&|w| w.path_length[0] = f64::INFINITY, "not finite lengths");
        refused(
            &|w| w.rankings[0].scores[1] = f32::NAN,
            "a ranking is malformed",
        );
        let with_blocked = |bits: &GridBits| {
            let mut bits = bits.clone();
            bits.set(5, 5);
            bits
        };
        refused(
            &|w| w.reach = Arc::new(with_blocked(&w.reach)),
            "reachable cells include blocked",
        );
        refused(
            &|w| {
                let coverable = Arc::new(with_blocked(w.coverage.coverable()));
                w.coverage = Coverage::new(&w.model, coverable, w.cfg.k);
            },
            "coverable cells include blocked",
        );
    }
}
