//! What the worlds of one env share across resets: the motion table and
//! the reachable region of the last start poses.

use std::sync::Arc;

use super::coverage;
use super::model::MapModel;
use crate::config::Config;
use crate::grid::bits::GridBits;
use crate::robot::candidates;
use crate::robot::kinematics::MotionTable;

/// What consecutive episodes can share: the motion table of a robot
/// configuration and the coverable set of the last reachable region.
#[derive(Clone, Debug, Default)]
pub struct EpisodeCache {
    motions: Option<(Config, Arc<MotionTable>)>,
    region: Option<Region>,
}

/// A reachable region with its coverable cells.
#[derive(Clone, Debug)]
struct Region {
    model: Arc<MapModel>,
    reach: Arc<GridBits>,
    coverable: Arc<GridBits>,
    /// True when every start was navigable and all of them lay in one
    /// 4-connected component, which `reach` then is: any navigable starts
    /// inside it reach exactly it, with no search.
    component: bool,
}

impl EpisodeCache {
    pub(super) fn motions(&mut self, cfg: &Config) -> Arc<MotionTable> {
        let same =
            |c: &Config| c.robot == cfg.robot && c.dt == cfg.dt && c.substeps == cfg.substeps;
        match &self.motions {
            Some((c, table)) if same(c) => table.clone(),
            _ => {
                let table = Arc::new(candidates::motion_table(cfg));
                self.motions = Some((cfg.clone(), table.clone()));
                table
            }
        }
    }

    /// The reachable and coverable cells from start cells `starts`.
    pub(super) fn region(
        &mut self,
        model: &Arc<MapModel>,
        starts: &[(usize, usize)],
    ) -> (Arc<GridBits>, Arc<GridBits>) {
        let navigable = starts.iter().all(|&(r, c)| model.navigable(r, c));
        if let Some(region) = &self.region {
            let inside = starts.iter().all(|&(r, c)| region.reach.get(r, c));
            if Arc::ptr_eq(&region.model, model) && region.component && navigable && inside {
                return (region.reach.clone(), region.coverable.clone());
            }
        }
        // Navigable starts inside the first one's component reach just it.
        let first = coverage::reachable(model, &starts[..1]);
        let component = navigable && starts.iter().all(|&(r, c)| first.get(r, c));
        let reach = match component {
            true => first,
            false => coverage::reachable(model, starts),
        };
        if let Some(region) = &self.region {
            if Arc::ptr_eq(&region.model, model) && *region.reach == reach {
                return (region.reach.clone(), region.coverable.clone());
            }
        }
        let region = Region {
            model: model.clone(),
            coverable: Arc::new(coverage::coverable(model, &reach)),
            reach: Arc::new(reach),
            component,
        };
        let out = (region.reach.clone(), region.coverable.clone());
        self.region = Some(region);
        out
    }
}
