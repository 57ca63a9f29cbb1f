//! The world: robots, counts and the step that moves them.
//!
//! One step executes a joint action: every robot's chosen candidate is
//! integrated over the sub-steps; a robot that would hit an obstacle (only
//! hold can, when braking from speed) stops at its last safe sub-step;
//! robots that would come closer than two radii stop at their last safe
//! sub-step too, and each such pair is one contact. Then each robot adds
//! one detection to every cell it saw from any of its sub-steps, and the
//! candidates of the next step are ranked.

mod cache;
pub mod components;
pub mod coverage;
pub mod guidance;
pub mod model;
pub mod ranking;
mod snapshot;
mod starts;
mod step;
mod swept;

use std::sync::{Arc, OnceLock};

use crate::config::Config;
use crate::error::{Error, Result};
use crate::grid::bits::GridBits;
use crate::rng::Rng;
use crate::robot::kinematics::{MotionTable, State};
pub use cache::EpisodeCache;
use components::{components_of, Component};
use coverage::Coverage;
use guidance::Fields;
use model::MapModel;
use ranking::Ranking;
pub use starts::check_starts;

/// Largest team a world holds (masks of one u64).
pub const MAX_ROBOTS: usize = 64;

/// What [`World::preview`] returns: per robot, its state `[x, y, theta,
/// v, omega]` after every sub-step of `steps` steps (headings unwrapped
/// across steps) and the `[v, omega]` reached at the end of each step.
#[derive(Clone, Debug)]
pub struct Preview {
    pub steps: usize,
    pub states: Vec<Vec<[f64; 5]>>,
    pub commands: Vec<Vec<[f64; 2]>>,
}

/// What one step did.
#[derive(Clone, Debug, PartialEq)]
pub struct StepInfo {
    /// Team reward: the sum of the three terms.
    pub reward: f64,
    pub reward_coverage: f64,
    pub reward_time: f64,
    pub reward_contact: f64,
    /// Robot pairs that came into contact this step.
    pub contacts: u32,
    /// Bit i set when robot i's action was masked and ran as hold.
    pub masked: u64,
    pub terminated: bool,
    pub truncated: bool,
}

#[derive(Clone, Debug)]
pub struct World {
    model: Arc<MapModel>,
    cfg: Arc<Config>,
    motions: Arc<MotionTable>,
    robots: Vec<State>,
    coverage: Coverage,
    /// Cells the robots can reach (coverable cells are seen from these).
    reach: Arc<GridBits>,
    /// Distance fields toward uncovered cells, while they fit the counts.
    fields: Option<Arc<Fields>>,
    /// The uncovered components, once asked for, until cells are covered.
    components: OnceLock<Vec<Component>>,
    rankings: Vec<Ranking>,
    /// True when `rankings` hold only each robot's best moves (see
    /// [`World::step_for_playout`]), and the guidance fields that ranking
    /// began from, from which the full ranking is made when it is needed.
    best_only: bool,
    fields_before_best: Option<Arc<Fields>>,
    /// Cells each robot's disc has swept (for overlap_max).
    swept: Vec<GridBits>,
    /// Per robot, the cell it last counted from and what it has counted
    /// since it entered that cell (see [`crate::config::CountRule::NewViewpoint`]).
    viewpoint: Vec<usize>,
    counted: Vec<GridBits>,
    /// `counted` and the heading-bin views of the robot's poses there:
    /// what candidate scores, which see by heading bins, take it to have
    /// seen already. Without the bins' extra cells a robot could turn
    /// back and forth for a cell its exact view never holds.
    looked: Vec<GridBits>,
    /// Cells a robot swept for the first time that a teammate had swept
    /// before (what planners penalise to keep paths apart).
    shared_sweeps: u32,
    path_length: Vec<f64>,
    steps: u32,
    contacts: u32,
    masked_actions: u32,
    steps_to_full: Option<u32>,
    done: bool,
}

impl World {
    /// A world at its first scan from `starts` (x, y, theta).
    pub fn new(model: Arc<MapModel>, cfg: Arc<Config>, starts: &[[f64; 3]]) -> Result<World> {
        World::with_cache(model, cfg, starts, &mut EpisodeCache::default())
    }

    /// [`World::new`], reusing what `cache` holds from earlier episodes.
    pub fn with_cache(
        model: Arc<MapModel>,
        cfg: Arc<Config>,
        starts: &[[f64; 3]],
        cache: &mut EpisodeCache,
    ) -> Result<World> {
        cfg.validate()?;
        if !model.fits(&cfg) {
            return Err(Error::Config(
                "the map model was built for another sensor or robot radius".into(),
            ));
        }
        check_starts(&model, starts)?;
        let map = &model.map;
        let robots: Vec<State> = starts
            .iter()
            .map(|s| State::at_rest(s[0], s[1], crate::grid::angle::wrap_pi(s[2])))
            .collect();
        let start_cells: Vec<_> = robots
            .iter()
            .map(|s| map.cell_of(s.x, s.y).expect("checked above"))
            .collect();
        let (reach, coverable) = cache.region(&model, &start_cells);
        let cover = Coverage::new(&model, coverable, cfg.k);
        let n = robots.len();
        let mut world = World {
            swept: vec![GridBits::new(map.rows(), map.cols()); n],
            viewpoint: start_cells
                .iter()
                .map(|&(r, c)| r * map.cols() + c)
                .collect(),
            counted: vec![GridBits::new(map.rows(), map.cols()); n],
            looked: vec![GridBits::new(map.rows(), map.cols()); n],
            shared_sweeps: 0,
            path_length: vec![0.0; n],
            rankings: Vec::with_capacity(n),
            best_only: false,
            fields_before_best: None,
            coverage: cover,
            reach,
            fields: None,
            components: OnceLock::new(),
            robots,
            model,
            motions: cache.motions(&cfg),
            cfg,
            steps: 0,
            contacts: 0,
            masked_actions: 0,
            steps_to_full: None,
            done: false,
        };
        let mut seen = GridBits::new(world.model.map.rows(), world.model.map.cols());
        let mut window = vec![0u64; world.model.geometry().window_len()];
        for i in 0..n {
            let s = world.robots[i];
            seen.clear_all();
            world.sense(&[s], &mut seen, &mut window);
            world.count(i, &s, &mut seen, &mut window);
            world.sweep(i, None, &[s], None);
        }
        world.finish_step();
        world.rank_all();
        Ok(world)
    }

    pub fn model(&self) -> &Arc<MapModel> {
        &self.model
    }

    pub fn config(&self) -> &Arc<Config> {
        &self.cfg
    }

    pub fn n_robots(&self) -> usize {
        self.robots.len()
    }

    pub fn robots(&self) -> &[State] {
        &self.robots
    }

    pub fn coverage(&self) -> &Coverage {
        &self.coverage
    }

    /// The cells the robots can reach (see [`coverage::reachable`]).
    pub fn reachable(&self) -> &GridBits {
        &self.reach
    }

    /// Readers of rankings, masks and features want a world ranked in full,
    /// not a playout's (see [`World::step_for_playout`]).
    fn debug_assert_fully_ranked(&self) {
        debug_assert!(
            !self.best_only,
            "a playout's world is ranked for its best moves only"
        );
    }

    pub fn rankings(&self) -> &[Ranking] {
        self.debug_assert_fully_ranked();
        &self.rankings
    }

    pub fn steps(&self) -> u32 {
        self.steps
    }

    pub fn done(&self) -> bool {
        self.done
    }

    pub fn cpr(&self) -> f64 {
        self.coverage.cpr()
    }

    /// The uncovered components (see [`components_of`]).
    pub fn components(&self) -> &[Component] {
        self.components
            .get_or_init(|| components_of(&self.model.map, self.coverage.uncovered()))
    }

    /// Sets the episode length; an episode already past it ends at its next step.
    pub fn set_max_cycles(&mut self, max_cycles: u32) -> Result<()> {
        if max_cycles == 0 {
            return Err(Error::Config("max_cycles must be >= 1".into()));
        }
        Arc::make_mut(&mut self.cfg).max_cycles = max_cycles;
        Ok(())
    }

    /// Each robot's most useful legal action: what the greedy policy plays.
    pub fn best_actions(&self) -> Vec<usize> {
        let set = self.cfg.action_set;
        self.rankings.iter().map(|r| r.best(set)).collect()
    }

    /// One legal action per robot, each drawn uniformly from its mask.
    pub fn random_actions(&self, rng: &mut Rng, out: &mut Vec<usize>) {
        self.debug_assert_fully_ranked();
        let set = self.cfg.action_set;
        out.clear();
        out.extend(self.rankings.iter().map(|r| r.random_legal(set, rng)));
    }

    /// Action masks of every robot, row-major (n_robots x action space).
    pub fn masks(&self, out: &mut [i8]) {
        self.debug_assert_fully_ranked();
        let a = self.cfg.action_set.size();
        out.fill(0);
        for (ranking, row) in self.rankings.iter().zip(out.chunks_exact_mut(a)) {
            ranking.mask(self.cfg.action_set, row);
        }
    }

    /// True when `other` is in the same state: the same map model and
    /// configuration, robots, rankings, counts, sweeps and step (what a
    /// planner checks before reusing a subtree or a playout).
    pub fn same_state(&self, other: &World) -> bool {
        self.debug_assert_fully_ranked();
        other.debug_assert_fully_ranked();
        self.steps == other.steps
            && self.robots == other.robots
            && self.rankings == other.rankings
            && self.shared_sweeps == other.shared_sweeps
            && (Arc::ptr_eq(&self.cfg, &other.cfg) || self.cfg == other.cfg)
            && self.coverage.counts() == other.coverage.counts()
            && self.swept == other.swept
            && self.viewpoint == other.viewpoint
            && self.counted == other.counted
            && self.looked == other.looked
            && Arc::ptr_eq(&self.model, &other.model)
    }

    /// Bytes this world owns, inline and on the heap (tables shared with
    /// other worlds excluded), for memory accounting and budgets.
    pub fn own_bytes(&self) -> usize {
        fn vec<T>(v: &Vec<T>) -> usize {
            v.capacity() * std::mem::size_of::<T>()
        }
        let bitmaps =
            |b: &Vec<GridBits>| vec(b) + b.iter().map(GridBits::heap_bytes).sum::<usize>();
        std::mem::size_of::<World>()
            + vec(&self.robots)
            + self.coverage.heap_bytes()
            + vec(&self.rankings)
            + bitmaps(&self.swept)
            + vec(&self.viewpoint)
            + bitmaps(&self.counted)
            + bitmaps(&self.looked)
            + vec(&self.path_length)
            + self.components.get().map_or(0, vec)
    }

    /// The allocations of this world's guidance fields (see
    /// [`Fields::parts`]); worlds that step from one another share them,
    /// so [`World::own_bytes`] leaves them out.
    pub fn field_parts(&self, f: impl FnMut(usize, usize)) {
        if let Some(fields) = &self.fields {
            fields.parts(f);
        }
    }

    /// Cells robots swept that a teammate had swept before them.
    pub fn shared_sweeps(&self) -> u32 {
        self.shared_sweeps
    }

    /// Cells each robot's disc has swept so far, robot by robot.
    pub fn swept(&self) -> &[GridBits] {
        &self.swept
    }

    pub(crate) fn path_lengths(&self) -> &[f64] {
        &self.path_length
    }

    pub(crate) fn totals(&self) -> (u32, u32, Option<u32>) {
        (self.contacts, self.masked_actions, self.steps_to_full)
    }
}
