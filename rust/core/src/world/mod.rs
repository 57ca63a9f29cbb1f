//! The world: robots, counts and the step that moves them.
//!
//! One step executes a joint action: every robot's chosen candidate is
//! integrated over the sub-steps; a robot that would hit an obstacle (only
//! hold can, when braking from speed) stops at its last safe sub-step;
//! robots that would come closer than two radii stop at their last safe
//! sub-step too, and each such pair is one contact. Then each robot adds
//! one detection to every cell it saw from any of its sub-steps, and the
//! candidates of the next step are ranked.

pub mod components;
pub mod coverage;
pub mod guidance;
pub mod model;

use std::sync::{Arc, OnceLock};

use crate::config::HOLD;
use crate::robot::actions::{self, Context, Ranking};
use crate::grid::bits::GridBits;
use crate::config::{Config, SensorKind};
use components::{components_of, Component};
use coverage::Coverage;
use crate::error::{Error, Result};
use guidance::Fields;
use crate::robot::kinematics::{settle, MotionTable, State};
use model::MapModel;
use crate::rng::Rng;
use crate::grid::angle::wrap_pi;
use crate::sensing::{any_in_window, footprint_cells, footprint_rows, or_window};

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
    /// Cells each robot's disc has swept (for overlap_max).
    swept: Vec<GridBits>,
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

/// Marks the cells of `words` swept by robot `i`; returns how many of
/// those new to it a teammate had swept before.
fn mark_swept(swept: &mut [GridBits], i: usize, words: &[(usize, u64)]) -> u32 {
    let mut shared = 0;
    for &(w, bits) in words {
        let new = bits & !swept[i].words()[w];
        if new == 0 {
            continue;
        }
        let others = swept
            .iter()
            .enumerate()
            .filter(|&(j, _)| j != i)
            .fold(0, |acc, (_, s)| acc | s.words()[w]);
        shared += (new & others).count_ones();
        swept[i].words_mut()[w] |= new;
    }
    shared
}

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
    fn motions(&mut self, cfg: &Config) -> Arc<MotionTable> {
        let same =
            |c: &Config| c.robot == cfg.robot && c.dt == cfg.dt && c.substeps == cfg.substeps;
        match &self.motions {
            Some((c, table)) if same(c) => table.clone(),
            _ => {
                let table = Arc::new(actions::motion_table(cfg));
                self.motions = Some((cfg.clone(), table.clone()));
                table
            }
        }
    }

    /// The reachable and coverable cells from start cells `starts`.
    fn region(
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
            shared_sweeps: 0,
            path_length: vec![0.0; n],
            rankings: Vec::with_capacity(n),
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
        let mut window = vec![0u64; world.model.geometry.window_len()];
        for i in 0..n {
            let s = world.robots[i];
            seen.clear_all();
            world.sense(&[s], &mut seen, &mut window);
            world.coverage.add(&world.model, &seen);
            world.sweep(i, None, &[s]);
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

    pub fn rankings(&self) -> &[Ranking] {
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
        let set = self.cfg.action_set;
        out.clear();
        out.extend(self.rankings.iter().map(|r| r.random_legal(set, rng)));
    }

    /// Action masks of every robot, row-major (n_robots x action space).
    pub fn masks(&self, out: &mut [i8]) {
        let a = self.cfg.action_set.size();
        out.fill(0);
        for (ranking, row) in self.rankings.iter().zip(out.chunks_exact_mut(a)) {
            ranking.mask(self.cfg.action_set, row);
        }
    }

    /// Executes one joint action (one action index per robot).
    pub fn step(&mut self, actions: &[usize]) -> Result<StepInfo> {
        self.step_inner(actions, true, None)
    }

    /// [`World::step`], also writing every robot's state after each
    /// sub-step into `trace` (robot-major, `substeps` states each; a robot
    /// that stopped early repeats its resting state).
    pub fn step_traced(&mut self, actions: &[usize], trace: &mut Vec<State>) -> Result<StepInfo> {
        trace.clear();
        self.step_inner(actions, true, Some(trace))
    }

    /// Plays `line` (joint actions) on a copy of the world, stopping early
    /// when the episode ends, and returns what each robot would do.
    pub fn preview(&self, line: &[Vec<usize>]) -> Result<Preview> {
        let mut world = self.clone();
        let (n, s) = (self.n_robots(), self.cfg.substeps);
        let mut out = Preview {
            steps: 0,
            states: vec![Vec::new(); n],
            commands: vec![Vec::new(); n],
        };
        let mut theta: Vec<f64> = self.robots.iter().map(|r| r.theta).collect();
        let mut trace = Vec::new();
        for joint in line {
            if world.done() {
                break;
            }
            world.step_traced(joint, &mut trace)?;
            out.steps += 1;
            for (i, path) in trace.chunks_exact(s).enumerate() {
                // Headings are carried on unwrapped, so plans turn smoothly
                // through +-pi.
                let offset = theta[i] - wrap_pi(theta[i]);
                out.states[i].extend(path.iter().map(|st| [st.x, st.y, st.theta + offset, st.v, st.omega]));
                let last = &path[s - 1];
                theta[i] = last.theta + offset;
                out.commands[i].push([last.v, last.omega]);
            }
        }
        Ok(out)
    }

    /// [`World::step`] for a world that is only looked at afterwards (the
    /// last step of a rollout): the next step's candidates are not ranked,
    /// so `rankings` and `masks` are empty until the next `step` ranks them.
    pub fn step_last(&mut self, actions: &[usize]) -> Result<StepInfo> {
        self.step_inner(actions, false, None)
    }

    fn step_inner(
        &mut self,
        actions: &[usize],
        rank_next: bool,
        mut trace: Option<&mut Vec<State>>,
    ) -> Result<StepInfo> {
        if self.rankings.len() != self.robots.len() {
            self.rank_all();
        }
        if self.done {
            return Err(Error::Action(
                "the episode is over (terminated or truncated); call reset()".into(),
            ));
        }
        let n = self.robots.len();
        if actions.len() != n {
            return Err(Error::Action(format!(
                "expected {n} actions (one per robot), got {}",
                actions.len()
            )));
        }
        let set = self.cfg.action_set;
        let mut masked = 0u64;
        let mut chosen = [HOLD; MAX_ROBOTS];
        for (i, &a) in actions.iter().enumerate() {
            if a >= set.size() {
                return Err(Error::Action(format!(
                    "robot_{i}: action {a} is outside Discrete({})",
                    set.size()
                )));
            }
            match self.rankings[i].candidate(set, a) {
                Some(c) => chosen[i] = c,
                None => masked |= 1 << i,
            }
        }
        let s = self.cfg.substeps;
        let mut trajs = Vec::with_capacity(n * s);
        let mut traj = Vec::with_capacity(s);
        let mut moving = vec![0usize; n];
        for (i, robot) in self.robots.iter().enumerate() {
            let start = actions::Start::new(&self.motions, robot);
            actions::trajectory(&self.motions, &self.cfg, &start, chosen[i], &mut traj);
            // Ranking already checked feasible candidates against the map.
            let checked = self.rankings[i].feasible >> chosen[i] & 1 == 1;
            moving[i] = if checked {
                s
            } else {
                traj.iter()
                    .position(|p| self.model.collides(p.x, p.y))
                    .unwrap_or(s)
            };
            trajs.extend_from_slice(&traj);
        }
        let contacts = self.resolve_contacts(&trajs, &mut moving);
        let before = self.coverage.cpr();
        let covered = self.coverage.n_covered();

        let mut seen = GridBits::new(self.model.map.rows(), self.model.map.cols());
        let mut window = vec![0u64; self.model.geometry.window_len()];
        for i in 0..n {
            let path = &trajs[i * s..i * s + moving[i]];
            let start = self.robots[i];
            let end = match path.last() {
                Some(last) if moving[i] == s => settle(last),
                Some(last) => State {
                    v: 0.0,
                    omega: 0.0,
                    ..settle(last)
                },
                None => State {
                    v: 0.0,
                    omega: 0.0,
                    ..start
                },
            };
            if let Some(t) = trace.as_deref_mut() {
                t.extend_from_slice(path);
                t.extend(std::iter::repeat_n(end, s - path.len()));
            }
            seen.clear_all();
            let stay = [end];
            let poses: &[State] = if path.is_empty() { &stay } else { path };
            self.sense(poses, &mut seen, &mut window);
            self.coverage.add(&self.model, &seen);
            self.sweep(i, Some((start.x, start.y)), poses);
            self.path_length[i] += actions::path_length(&start, poses);
            self.robots[i] = end;
        }

        if self.coverage.n_covered() != covered {
            self.components = OnceLock::new();
        }
        self.steps += 1;
        self.contacts += contacts;
        self.masked_actions += masked.count_ones();
        let (terminated, truncated) = self.finish_step();
        let w = &self.cfg.reward;
        let reward_coverage = w.coverage * (self.coverage.cpr() - before);
        let reward_time = -w.time;
        let reward_contact = -w.contact * contacts as f64;
        if rank_next {
            self.rank_all();
        } else {
            self.rankings.clear();
        }
        Ok(StepInfo {
            reward: reward_coverage + reward_time + reward_contact,
            reward_coverage,
            reward_time,
            reward_contact,
            contacts,
            masked,
            terminated,
            truncated,
        })
    }

    /// Updates the episode's end flags; returns (terminated, truncated).
    fn finish_step(&mut self) -> (bool, bool) {
        let reached = self.coverage.cpr() >= self.cfg.target - 1e-12;
        if reached && self.steps_to_full.is_none() {
            self.steps_to_full = Some(self.steps);
        }
        let terminated = reached && self.steps > 0;
        let truncated = !terminated && self.steps >= self.cfg.max_cycles;
        self.done = terminated || truncated;
        (terminated, truncated)
    }

    /// Stops robots at their last sub-step clear of every other robot;
    /// `moving[i]` is how many sub-steps robot i executes. Returns the
    /// number of robot pairs that made contact.
    fn resolve_contacts(&self, trajs: &[State], moving: &mut [usize]) -> u32 {
        let n = self.robots.len();
        if n < 2 {
            return 0;
        }
        let s = self.cfg.substeps;
        let min_d2 = (2.0 * self.model.radius).powi(2);
        let pos = |i: usize, k: usize, moving: &[usize]| -> (f64, f64) {
            let m = k.min(moving[i]);
            if m == 0 {
                (self.robots[i].x, self.robots[i].y)
            } else {
                let p = &trajs[i * s + m - 1];
                (p.x, p.y)
            }
        };
        let mut touched = vec![false; n * n];
        for k in 1..=s {
            // Stopping a robot can bring a third one into contact with it,
            // so repeat until nothing changes; all robots were apart at k - 1.
            loop {
                let mut changed = false;
                for i in 0..n {
                    for j in i + 1..n {
                        let (a, b) = (pos(i, k, moving), pos(j, k, moving));
                        if (a.0 - b.0).powi(2) + (a.1 - b.1).powi(2) < min_d2 {
                            touched[i * n + j] = true;
                            for r in [i, j] {
                                if moving[r] >= k {
                                    moving[r] = k - 1;
                                    changed = true;
                                }
                            }
                        }
                    }
                }
                if !changed {
                    break;
                }
            }
        }
        touched.iter().filter(|&&t| t).count() as u32
    }

    /// ORs into `seen` what a robot sees from `poses`.
    fn sense(&self, poses: &[State], seen: &mut GridBits, window: &mut [u64]) {
        let model = &self.model;
        let map = &model.map;
        match (&model.visibility, self.cfg.sensor) {
            (Some(vis), SensorKind::Lidar) => {
                // Consecutive sub-steps in one cell share a viewpoint; their
                // fields of view merge into one heading interval while each
                // overlaps the one before (always, unless the field of view
                // is narrower than a sub-step's turn).
                let chain = 2.0 * model.geometry.half_fov;
                let cell_at = |j: usize| map.cell_of(poses[j].x, poses[j].y);
                let mut i = 0;
                let mut cell = poses.first().and_then(|p| map.cell_of(p.x, p.y));
                while i < poses.len() {
                    let (mut a, mut b) = (poses[i].theta, poses[i].theta);
                    let mut j = i + 1;
                    // The cell of pose j, once it ends the chain.
                    let mut next = None;
                    while j < poses.len() {
                        let here = cell_at(j);
                        if here == cell && (poses[j].theta - poses[j - 1].theta).abs() <= chain {
                            a = a.min(poses[j].theta);
                            b = b.max(poses[j].theta);
                            j += 1;
                        } else {
                            next = here;
                            break;
                        }
                    }
                    if let Some((r, c)) = cell {
                        if let Some(w) = vis.window(map.cols(), r, c) {
                            model.geometry.clear_blind(w, a, b, window);
                            or_window(&model.geometry, window, r, c, seen);
                        }
                    }
                    (i, cell) = (j, next);
                }
            }
            _ => {
                for p in poses {
                    footprint_cells(map, p.x, p.y, model.radius, |r, c| seen.set(r, c));
                }
            }
        }
    }

    /// Marks the cells robot i's disc covers at `poses`; a pose at `from`
    /// (where the robot stood, already swept) adds nothing.
    fn sweep(&mut self, i: usize, from: Option<(f64, f64)>, poses: &[State]) {
        let map = &self.model.map;
        // The footprint gathered as bitmap words, (word index, bits): one
        // step covers a few rows, so a handful of words.
        let mut words: [(usize, u64); 16] = [(0, 0); 16];
        let mut used = 0;
        let mut last = from;
        for p in poses {
            // Turning in place sweeps nothing new.
            if last == Some((p.x, p.y)) {
                continue;
            }
            last = Some((p.x, p.y));
            footprint_rows(map, p.x, p.y, self.model.radius, |r, c0, c1| {
                // The run c0..=c1, a word at a time.
                let mut c = c0;
                while c <= c1 {
                    let end = c1.min(c | 63);
                    let w = self.swept[i].word_of(r, c).0;
                    let bits = (u64::MAX >> (63 - (end - c))) << (c % 64);
                    match words[..used].iter_mut().find(|e| e.0 == w) {
                        Some(e) => e.1 |= bits,
                        None => {
                            if used == words.len() {
                                self.shared_sweeps += mark_swept(&mut self.swept, i, &words);
                                used = 0;
                            }
                            words[used] = (w, bits);
                            used += 1;
                        }
                    }
                    c = end + 1;
                }
            });
        }
        self.shared_sweeps += mark_swept(&mut self.swept, i, &words[..used]);
    }

    /// True when `other` is in the same state: the same robots, rankings,
    /// counts, sweeps, step and episode length (what a planner checks before
    /// reusing a subtree).
    pub fn same_state(&self, other: &World) -> bool {
        self.steps == other.steps
            && self.robots == other.robots
            && self.rankings == other.rankings
            && self.shared_sweeps == other.shared_sweeps
            && self.cfg.max_cycles == other.cfg.max_cycles
            && self.coverage.counts() == other.coverage.counts()
            && Arc::ptr_eq(&self.model, &other.model)
    }

    /// Approximate heap bytes of this world's own state (shared tables
    /// excluded), for memory accounting.
    pub fn own_bytes(&self) -> usize {
        let grid = self.coverage.counts().len();
        let bitmap = self.coverage.uncovered().words().len() * 8;
        std::mem::size_of::<World>()
            + grid
            + bitmap * (1 + self.swept.len())
            + self.robots.len()
                * (std::mem::size_of::<State>() + std::mem::size_of::<Ranking>() + 8)
            + 256 * 4
    }

    /// Cells robots swept that a teammate had swept before them.
    pub fn shared_sweeps(&self) -> u32 {
        self.shared_sweeps
    }

    fn rank_all(&mut self) {
        let ctx = Context {
            model: &self.model,
            cfg: &self.cfg,
            motions: &self.motions,
            coverage: &self.coverage,
            robots: &self.robots,
        };
        let n = self.robots.len();
        let mut traj = Vec::with_capacity(self.cfg.substeps);
        let moves: Vec<_> = (0..n).map(|i| actions::moves(&ctx, i, &mut traj)).collect();
        let mut scores: Vec<_> = moves
            .iter()
            .map(|m| actions::coverage_scores(&ctx, m))
            .collect();
        // Robots none of whose moves sees anything uncovered are scored by
        // the way to their share of what is left.
        let idle: Vec<usize> = (0..n)
            .filter(|&i| actions::sees_nothing(&moves[i], &scores[i]))
            .collect();
        if !idle.is_empty() && self.coverage.n_covered() < self.coverage.n_coverable() {
            let (fields, assigned) = self.targets(&idle);
            for &i in &idle {
                if let Some(k) = assigned[i] {
                    let guide = actions::Guide {
                        field: fields.field(k),
                        cells: fields.cells(k),
                    };
                    if let Some(s) = actions::guided_scores(&ctx, &moves[i], &guide) {
                        scores[i] = s;
                    }
                }
            }
            self.fields = Some(fields);
        }
        self.rankings = (0..n)
            .map(|i| actions::check(&ctx, i, &moves[i], &scores[i], &mut traj))
            .collect();
    }

    /// Guide fields, kept or rebuilt, and the component each robot is sent
    /// to (see [`crate::guide`] for when fields are rebuilt).
    fn targets(&self, idle: &[usize]) -> (Arc<Fields>, Vec<Option<usize>>) {
        let uncovered = self.coverage.uncovered();
        let map = &self.model.map;
        let cells: Vec<usize> = self
            .robots
            .iter()
            .map(|s| map.cell_of(s.x, s.y).map_or(0, |(r, c)| r * map.cols() + c))
            .collect();
        let (model, reach) = (&self.model, &self.reach);
        let count = self.robots.len() + 1;
        let sees_some = |cell: usize| {
            let (r, c) = (cell / map.cols(), cell % map.cols());
            match model
                .visibility
                .as_ref()
                .and_then(|v| v.window(map.cols(), r, c))
            {
                Some(w) => any_in_window(&model.geometry, w, r, c, uncovered),
                None => true,
            }
        };
        let assign = |f: &Fields| {
            let alive: Vec<bool> = (0..f.len()).map(|k| f.alive(k, uncovered)).collect();
            f.assign(&cells, &alive)
        };
        let mut fields = match &self.fields {
            Some(f) => f.clone(),
            None => Fields::build(model, reach, uncovered, count),
        };
        let mut assigned = assign(&fields);
        if idle.iter().any(|&i| assigned[i].is_none()) && !fields.exact(uncovered) {
            fields = Fields::build(model, reach, uncovered, count);
            assigned = assign(&fields);
        }
        // Arrived where the field ends and nothing is in sight: that end was
        // computed for cells covered since.
        for &i in idle {
            if let Some(k) = assigned[i] {
                if fields.steps_from(k, cells[i], map.cols()) == 0 && !sees_some(cells[i]) {
                    fields = fields.refresh(k, model, uncovered);
                }
            }
        }
        (fields, assigned)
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
