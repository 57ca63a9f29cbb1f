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
            let v = r.f64s()?;
            if v.len() != 5 || v.iter().any(|x| !x.is_finite()) {
                return Err(Error::Snapshot(
                    "a robot's state is not 5 finite numbers".into(),
                ));
            }
            robots.push(State {
                x: v[0],
                y: v[1],
                theta: v[2],
                v: v[3],
                omega: v[4],
            });
        }
        let coverage = Coverage::read(r, &model)?;
        if coverage.k() != cfg.k {
            return Err(Error::Snapshot("the snapshot counts to another k".into()));
        }
        let reach = Arc::new(GridBits::read(r, rows, cols)?);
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
        if path_length.len() != n_robots {
            return Err(Error::Snapshot(
                "the path lengths do not fit the team".into(),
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
