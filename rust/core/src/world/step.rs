//! The step: one joint action executed over the sub-steps, contacts
//! resolved, what each robot saw counted, and the next candidates ranked.

use std::cell::RefCell;
use std::sync::{Arc, OnceLock};

use super::guidance::{self, Fields};
use super::ranking::{self, Context, Ranking};
use super::swept::SweptWords;
use super::{Preview, StepInfo, World, MAX_ROBOTS};
use crate::config::{ActionSet, CountRule, SensorKind, HOLD, N_CANDIDATES};
use crate::error::{Error, Result};
use crate::grid::angle::{heading_bin, wrap_pi};
use crate::grid::bits::GridBits;
use crate::robot::candidates::{self, Start};
use crate::robot::kinematics::{settle, State};
use crate::sensing::{any_in_window, footprint_cells, or_bin_view, or_window};

thread_local! {
    /// Buffers of the step and of ranking, kept between steps to save
    /// their allocations (a few on every step). Borrowed in place (moving
    /// them in and out would cost about as much), by one of the two at a
    /// time.
    static SCRATCH: RefCell<Scratch> = RefCell::default();
}

/// See [`SCRATCH`]; every buffer is cleared or resized before use.
#[derive(Default)]
struct Scratch {
    /// Every robot's sub-steps, robot-major, and one robot's.
    trajs: Vec<State>,
    traj: Vec<State>,
    /// Sub-steps each robot executes.
    moving: Vec<usize>,
    /// Robot pairs in contact (row-major, n x n).
    touched: Vec<bool>,
    /// What a robot saw, and a line-of-sight window's worth of words.
    seen: GridBits,
    window: Vec<u64>,
    /// Per robot: its moves, their gains, its ranking so far.
    moves: Vec<ranking::Moves>,
    gains: Vec<[u32; N_CANDIDATES]>,
    ranked: Vec<Option<Ranking>>,
    /// Robots ranked by guidance.
    idle: Vec<usize>,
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

/// How far the step ranks the candidates of the step after it.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Next {
    /// Every ranked action, for masks, features and any choice.
    Full,
    /// Each robot's best move only (see [`World::step_for_playout`]).
    Best,
    /// Not at all (see [`World::step_last`]).
    Unranked,
}

impl World {
    /// Executes one joint action (one action index per robot).
    pub fn step(&mut self, actions: &[usize]) -> Result<StepInfo> {
        self.step_inner(actions, Next::Full, None)
    }

    /// [`World::step`], also writing every robot's state after each
    /// sub-step into `trace` (robot-major, `substeps` states each; a robot
    /// that stopped early repeats its resting state).
    pub fn step_traced(&mut self, actions: &[usize], trace: &mut Vec<State>) -> Result<StepInfo> {
        trace.clear();
        self.step_inner(actions, Next::Full, Some(trace))
    }

    /// [`World::step`] for a world that is only looked at afterwards (the
    /// last step of a rollout): the next step's candidates are not ranked,
    /// so `rankings` and `masks` are empty until the next `step` ranks them.
    pub fn step_last(&mut self, actions: &[usize]) -> Result<StepInfo> {
        self.step_inner(actions, Next::Unranked, None)
    }

    /// [`World::step`] for a playout of the guidance, whose every later step
    /// plays each robot's best-ranked action: the next step's candidates
    /// are ranked only until each robot's best feasible move is known
    /// (and, for a robot the guidance steers, whether it has a second),
    /// which the full ranking would put first too. Masks, features and the
    /// rankings of such a world cover those moves only; a step that plays
    /// any other action first makes the full ranking, from the guidance
    /// fields the partial one began with, so it plays what a fully ranked
    /// world would.
    pub(crate) fn step_for_playout(&mut self, actions: &[usize]) -> Result<StepInfo> {
        self.step_inner(actions, Next::Best, None)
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
                out.states[i].extend(
                    path.iter()
                        .map(|st| [st.x, st.y, st.theta + offset, st.v, st.omega]),
                );
                let last = &path[s - 1];
                theta[i] = last.theta + offset;
                out.commands[i].push([last.v, last.omega]);
            }
        }
        Ok(out)
    }

    fn step_inner(
        &mut self,
        actions: &[usize],
        next: Next,
        trace: Option<&mut Vec<State>>,
    ) -> Result<StepInfo> {
        let set = self.cfg.action_set;
        // A wrong number of actions is refused below, ranked or not.
        let beyond_best = || {
            let best = self.rankings.iter().map(|r| r.best(set));
            actions.iter().zip(best).any(|(&a, b)| a != b)
        };
        if self.best_only && beyond_best() {
            // Ranking refreshes the guidance fields: the full ranking starts
            // from the fields the partial one began with.
            self.fields = self.fields_before_best.take();
            self.rank_all();
        } else if self.rankings.len() != self.robots.len() {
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
        let before = self.coverage.cpr();
        let covered = self.coverage.n_covered();
        let contacts =
            SCRATCH.with_borrow_mut(|scratch| self.execute(&chosen[..n], scratch, trace));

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
        match next {
            Next::Full => self.rank_all(),
            Next::Best => self.rank_best(),
            Next::Unranked => self.rankings.clear(),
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

    /// Runs each robot's `chosen` candidate over the sub-steps, stops it
    /// short of obstacles and teammates, and counts what it saw; returns
    /// the number of robot pairs that made contact.
    fn execute(
        &mut self,
        chosen: &[usize],
        scratch: &mut Scratch,
        mut trace: Option<&mut Vec<State>>,
    ) -> u32 {
        let (n, s) = (self.robots.len(), self.cfg.substeps);
        let Scratch {
            trajs,
            traj,
            moving,
            touched,
            seen,
            window,
            ..
        } = scratch;
        trajs.clear();
        moving.clear();
        moving.resize(n, 0);
        for (i, robot) in self.robots.iter().enumerate() {
            let start = Start::new(&self.motions, robot);
            candidates::trajectory(&self.motions, &self.cfg, &start, chosen[i], traj);
            // Ranking already checked feasible candidates against the map.
            let checked = self.rankings[i].feasible >> chosen[i] & 1 == 1;
            moving[i] = if checked {
                s
            } else {
                traj.iter()
                    .position(|p| self.model.collides(p.x, p.y))
                    .unwrap_or(s)
            };
            trajs.extend_from_slice(traj);
        }
        let contacts = self.resolve_contacts(trajs, moving, touched);

        let (rows, cols) = (self.model.map.rows(), self.model.map.cols());
        if (seen.rows(), seen.cols()) != (rows, cols) {
            *seen = GridBits::new(rows, cols);
        }
        // Every use overwrites the window whole.
        window.resize(self.model.geometry().window_len(), 0);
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
            let footprint = !self.senses_by_sight();
            if footprint {
                // What the footprint sensor sees is what the disc sweeps:
                // one gather marks both. From no pose: the start's disc,
                // swept when the robot got there, adds no sweep but is seen.
                self.sweep(i, None, poses, Some(seen));
            } else {
                self.sense(poses, seen, window);
            }
            self.moved_to(i, &end);
            self.count(i, &end, seen, window);
            if !footprint {
                self.sweep(i, Some((start.x, start.y)), poses, None);
            }
            self.path_length[i] += candidates::path_length(&start, poses);
            self.robots[i] = end;
        }
        contacts
    }

    /// Updates the episode's end flags; returns (terminated, truncated).
    pub(super) fn finish_step(&mut self) -> (bool, bool) {
        let reached = self.coverage.cpr() >= self.cfg.target - 1e-12;
        if reached && self.steps_to_full.is_none() {
            self.steps_to_full = Some(self.steps);
        }
        let terminated = reached && self.steps > 0;
        let truncated = !terminated && self.steps >= self.cfg.max_cycles;
        self.done = terminated || truncated;
        (terminated, truncated)
    }

    /// True when no two robots can come within two radii of each other
    /// along `trajs`: each stays within its farthest sub-step's distance
    /// of where it starts, and every pair starts farther apart than that.
    /// Robots are seldom that close, and the check is cheaper than walking
    /// every pair's sub-steps.
    fn far_apart(&self, trajs: &[State]) -> bool {
        let s = self.cfg.substeps;
        let mut reach = [0f64; MAX_ROBOTS];
        for ((r, start), path) in reach.iter_mut().zip(&self.robots).zip(trajs.chunks(s)) {
            *r = path
                .iter()
                .map(|p| ((p.x - start.x).powi(2) + (p.y - start.y).powi(2)).sqrt())
                .fold(0.0, f64::max);
        }
        // The margin keeps rounding from letting a contact through.
        let gap = 2.0 * self.model.radius + 1e-9;
        let robots = &self.robots;
        (0..robots.len()).all(|i| {
            (i + 1..robots.len()).all(|j| {
                let (a, b) = (&robots[i], &robots[j]);
                let d = ((a.x - b.x).powi(2) + (a.y - b.y).powi(2)).sqrt();
                d - reach[i] - reach[j] > gap
            })
        })
    }

    /// Stops robots at their last sub-step clear of every other robot;
    /// `moving[i]` is how many sub-steps robot i executes. Returns the
    /// number of robot pairs that made contact.
    fn resolve_contacts(
        &self,
        trajs: &[State],
        moving: &mut [usize],
        touched: &mut Vec<bool>,
    ) -> u32 {
        let n = self.robots.len();
        if n < 2 || self.far_apart(trajs) {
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
        touched.clear();
        touched.resize(n * n, false);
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

    /// Robot `i`'s viewpoint moves on when it ends a step in another cell.
    pub(super) fn moved_to(&mut self, i: usize, end: &State) {
        let map = &self.model.map;
        if let Some((r, c)) = map.cell_of(end.x, end.y) {
            let cell = r * map.cols() + c;
            if cell != self.viewpoint[i] {
                self.viewpoint[i] = cell;
                self.counted[i].clear_all();
                self.looked[i].clear_all();
            }
        }
    }

    /// Adds what robot `i` saw (`seen`, left as what counted) to the counts,
    /// under the configured [`CountRule`]; `end` is where it stands now and
    /// `window` scratch.
    pub(super) fn count(&mut self, i: usize, end: &State, seen: &mut GridBits, window: &mut [u64]) {
        if self.cfg.count_rule == CountRule::NewViewpoint {
            seen.and_not_assign(&self.counted[i]);
            self.counted[i].or_assign(seen);
            self.looked[i].or_assign(seen);
            let model = &self.model;
            let map = &model.map;
            if let (SensorKind::Lidar, Some(vis), Some((r, c, sub))) = (
                self.cfg.sensor,
                &model.visibility,
                model.viewpoint(end.x, end.y),
            ) {
                if let Some(w) = vis.window(map.cols(), r, c, sub) {
                    let bin = heading_bin(end.theta);
                    let geo = &model.views[sub];
                    or_bin_view(geo, w, bin, r, c, window, &mut self.looked[i]);
                }
            }
        }
        self.coverage.add(&self.model, seen);
    }

    /// Whether robots see by line of sight (the LiDAR with its visibility
    /// tables) rather than by their footprint.
    fn senses_by_sight(&self) -> bool {
        self.model.visibility.is_some() && self.cfg.sensor == SensorKind::Lidar
    }

    /// ORs into `seen` what a robot sees from `poses`.
    pub(super) fn sense(&self, poses: &[State], seen: &mut GridBits, window: &mut [u64]) {
        let model = &self.model;
        let map = &model.map;
        match (&model.visibility, self.cfg.sensor) {
            (Some(vis), SensorKind::Lidar) => {
                // Consecutive sub-steps in one sub-cell share a viewpoint;
                // their fields of view merge into one heading interval while
                // each overlaps the one before (always, unless the field of
                // view is narrower than a sub-step's turn).
                let chain = 2.0 * model.geometry().half_fov;
                let cell_at = |j: usize| model.viewpoint(poses[j].x, poses[j].y);
                let mut i = 0;
                let mut cell = poses.first().and_then(|p| model.viewpoint(p.x, p.y));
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
                    if let Some((r, c, sub)) = cell {
                        if let Some(w) = vis.window(map.cols(), r, c, sub) {
                            model.views[sub].clear_blind(w, a, b, window);
                            or_window(model.geometry(), window, r, c, seen);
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

    /// Marks the cells robot i's disc covers at `poses`, and adds them to
    /// `seen` if given; a pose at `from` (where the robot stood, already
    /// swept) adds nothing.
    pub(super) fn sweep(
        &mut self,
        i: usize,
        from: Option<(f64, f64)>,
        poses: &[State],
        mut seen: Option<&mut GridBits>,
    ) {
        let (map, radius) = (&self.model.map, self.model.radius);
        let wpr = self.swept[i].words_per_row();
        let (mut words, mut shared) = (SweptWords::new(), 0);
        let mut or_seen = |w: &[(usize, u64)]| {
            if let Some(seen) = seen.as_deref_mut() {
                w.iter().for_each(|&(k, bits)| seen.words_mut()[k] |= bits);
            }
        };
        words.gather(map, radius, wpr, from, poses, |w| {
            or_seen(w);
            shared += mark_swept(&mut self.swept, i, w)
        });
        or_seen(words.words());
        shared += mark_swept(&mut self.swept, i, words.words());
        self.shared_sweeps += shared;
    }

    /// The action, in this world's action set, that best steers each
    /// robot toward its target cell (row-major index) along the reachable
    /// cells, by the guidance's scores and the standoff rule; a robot
    /// without a target, or whose target is off its reach, takes its best
    /// ranked action. With `Top3` the choice is among the three ranked
    /// actions (action 0 when the steering move is not one of them).
    pub fn steer(&self, targets: &[Option<usize>]) -> Result<Vec<usize>> {
        if targets.len() != self.robots.len() {
            return Err(Error::Action(format!(
                "steer needs one target per robot ({}), got {}",
                self.robots.len(),
                targets.len()
            )));
        }
        if self.rankings.len() != self.robots.len() {
            return Err(Error::Action(
                "steer needs a ranked world (not one left by step_last)".into(),
            ));
        }
        self.debug_assert_fully_ranked();
        let cells = self.model.map.cells();
        if let Some(bad) = targets.iter().flatten().find(|&&c| c >= cells) {
            return Err(Error::Action(format!(
                "target cell {bad} is off the map ({cells} cells)"
            )));
        }
        let ctx = self.context();
        let set = self.cfg.action_set;
        let mut traj = Vec::with_capacity(self.cfg.substeps);
        let mut out = self.best_actions();
        for (i, target) in targets.iter().enumerate() {
            let Some(cell) = *target else { continue };
            let field = guidance::field_to_cell(&self.reach, cell);
            let target = ranking::Target {
                field: &field,
                cells: &[cell as u32],
            };
            let moves = ranking::moves(&ctx, i, &mut traj);
            let Some(steered) = guided_ranking(&ctx, i, &moves, &target, &mut traj) else {
                continue;
            };
            if steered.n_feasible == 0 {
                continue;
            }
            let cand = steered.order[0] as usize;
            let ranked = &self.rankings[i];
            out[i] = match set {
                ActionSet::Raw => cand,
                ActionSet::Top3 => (0..ranked.n_ranked(set))
                    .find(|&k| ranked.n_feasible as usize > k && ranked.order[k] as usize == cand)
                    .unwrap_or(0),
            };
        }
        Ok(out)
    }

    /// Every robot's action features (robots x actions x
    /// [`ranking::ACTION_FEATURES`], see [`ranking::action_features`]);
    /// zeros for a world left unranked by `step_last`.
    pub fn action_features(&self, out: &mut [f32]) {
        self.debug_assert_fully_ranked();
        let per_robot = self.cfg.action_set.size() * ranking::ACTION_FEATURES;
        out.fill(0.0);
        let ctx = self.context();
        for (i, (r, row)) in self
            .rankings
            .iter()
            .zip(out.chunks_exact_mut(per_robot))
            .enumerate()
        {
            ranking::action_features(&ctx, i, r, row);
        }
    }

    /// What ranking reads of this world.
    fn context(&self) -> Context<'_> {
        Context {
            model: &self.model,
            cfg: &self.cfg,
            motions: &self.motions,
            coverage: &self.coverage,
            robots: &self.robots,
            steps: self.steps,
            viewpoints: &self.viewpoint,
            looked: &self.looked,
            wanted: self.cfg.action_set.size(),
        }
    }

    pub(super) fn rank_all(&mut self) {
        let wanted = self.cfg.action_set.size();
        SCRATCH.with_borrow_mut(|scratch| self.rank_with(scratch, wanted));
        self.best_only = false;
        self.fields_before_best = None;
    }

    /// Ranks each robot's candidates only until its best feasible move is
    /// known (see [`World::step_for_playout`]).
    fn rank_best(&mut self) {
        self.fields_before_best = self.fields.clone();
        let wanted = 1;
        SCRATCH.with_borrow_mut(|scratch| self.rank_with(scratch, wanted));
        self.best_only = true;
    }

    fn rank_with(&mut self, scratch: &mut Scratch, wanted: usize) {
        let Scratch {
            traj,
            moves,
            gains,
            ranked,
            idle,
            ..
        } = scratch;
        // Taken out while the context borrows the world, and refilled.
        let mut rankings = std::mem::take(&mut self.rankings);
        let ctx = Context {
            wanted,
            ..self.context()
        };
        let n = self.robots.len();
        moves.clear();
        moves.extend((0..n).map(|i| ranking::moves(&ctx, i, traj)));
        gains.clear();
        ranked.clear();
        for (i, m) in moves.iter().enumerate() {
            // A robot none of whose moves sees anything uncovered is ranked
            // by the way to its share of what is left, and so is one whose
            // only moves that do turn out infeasible.
            let (ranking, g) = ranking::coverage_ranking(&ctx, i, m, traj);
            ranked.push(ranking);
            gains.push(g);
        }
        idle.clear();
        idle.extend((0..n).filter(|&i| match &ranked[i] {
            None => true,
            Some(r) => r.n_feasible > 0 && r.scores[r.order[0] as usize] == 0.0,
        }));
        let mut new_fields = None;
        if !idle.is_empty() && self.coverage.n_covered() < self.coverage.n_coverable() {
            let (fields, assigned) = self.targets(idle);
            for &i in idle.iter() {
                if let Some(k) = assigned[i] {
                    let target = ranking::Target {
                        field: fields.field(k),
                        cells: fields.cells(k),
                    };
                    if let Some(r) = guided_ranking(&ctx, i, &moves[i], &target, traj) {
                        ranked[i] = Some(r);
                    }
                }
            }
            new_fields = Some(fields);
        }
        // Robots left unranked (no target, or off its field) rank by their
        // coverage scores, all zero.
        rankings.clear();
        rankings.extend(ranked.iter().enumerate().map(|(i, r)| {
            r.unwrap_or_else(|| ranking::check(&ctx, i, &moves[i], &[0.0; N_CANDIDATES], traj))
        }));
        for (r, g) in rankings.iter_mut().zip(gains.iter()) {
            r.gains = *g;
        }
        self.rankings = rankings;
        if new_fields.is_some() {
            self.fields = new_fields;
        }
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
        // Whether robot i, where it stands, sees an uncovered cell that
        // would count.
        let sees_some = |i: usize| {
            let cell = cells[i];
            let (r, c) = (cell / map.cols(), cell % map.cols());
            let Some(vis) = &model.visibility else {
                // A footprint field ends in uncovered cells themselves.
                return uncovered.get(r, c);
            };
            let s = &self.robots[i];
            let Some(w) = model
                .viewpoint(s.x, s.y)
                .and_then(|(r, c, sub)| vis.window(map.cols(), r, c, sub))
            else {
                return true;
            };
            let minus = (self.cfg.count_rule == CountRule::NewViewpoint).then(|| &self.looked[i]);
            any_in_window(model.geometry(), w, r, c, uncovered, minus)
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
                if fields.steps_from(k, cells[i], map.cols()) == 0 && !sees_some(i) {
                    fields = Fields::refresh(&fields, k, model, uncovered, cells[i]);
                }
            }
        }
        (fields, assigned)
    }
}

/// Robot `i`'s moves ranked by the guidance toward `target`, or None off
/// its field. Holding while nobody needs the room leads nowhere, so a robot
/// that would hold without giving way is ranked again thoroughly.
fn guided_ranking(
    ctx: &Context,
    i: usize,
    moves: &ranking::Moves,
    target: &ranking::Target,
    traj: &mut Vec<State>,
) -> Option<Ranking> {
    // Whether a guided hold had a choice takes a second feasible move.
    let ctx = &Context {
        wanted: ctx.wanted.max(2),
        ..*ctx
    };
    let scores = ranking::guided_scores(ctx, moves, target, false)?;
    let ranked = ranking::check(ctx, i, moves, &scores, traj);
    if ranked.n_feasible > 1 && ranked.order[0] as usize == HOLD && !ranking::gives_way(ctx, i) {
        if let Some(scores) = ranking::guided_scores(ctx, moves, target, true) {
            return Some(ranking::check(ctx, i, moves, &scores, traj));
        }
    }
    Some(ranked)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Config;
    use crate::grid::map::{Map, FREE, OCCUPIED};
    use crate::rng::Rng;
    use crate::world::model::MapModel;

    /// A 12 m square, 0.5 m cells, with two walls that leave doorways.
    fn rooms() -> Map {
        let n = 24;
        let mut grid = vec![FREE; n * n];
        for i in 0..n {
            if !(10..13).contains(&i) {
                grid[8 * n + i] = OCCUPIED;
            }
            if i > 12 && !(17..19).contains(&i) {
                grid[i * n + 14] = OCCUPIED;
            }
        }
        Map::new(n, n, grid, 0.5, [0.0; 3]).unwrap()
    }

    /// The gains a ranking keeps are those of the world it ranks, sensed
    /// again from scratch, after every step: exactly for every action's
    /// move (what the action features read), and at least for the moves
    /// no action stands for (footprint `Top3` leaves them at a bound).
    #[test]
    fn rankings_keep_the_gains_of_their_world() {
        let mut rng = Rng::new(5);
        let (mut actions, mut traj) = (Vec::new(), Vec::new());
        let starts = [[1.5, 1.5, 0.0], [10.5, 1.5, 3.0], [2.5, 10.5, -1.0]];
        for (sensor, k) in [(SensorKind::Lidar, 2), (SensorKind::Footprint, 1)] {
            for (action_set, count_rule) in [
                (ActionSet::Top3, CountRule::NewViewpoint),
                (ActionSet::Raw, CountRule::EveryStep),
            ] {
                let cfg = Config {
                    sensor,
                    k,
                    action_set,
                    count_rule,
                    ..Config::default()
                };
                let model = MapModel::new(rooms(), &cfg).unwrap();
                let mut world = World::new(model, Arc::new(cfg), &starts).unwrap();
                let mut gaining = 0;
                for _ in 0..60 {
                    world.random_actions(&mut rng, &mut actions);
                    if world.step(&actions).unwrap().terminated {
                        break;
                    }
                    let ctx = world.context();
                    for (i, r) in world.rankings().iter().enumerate() {
                        let moves = ranking::moves(&ctx, i, &mut traj);
                        let fresh = ranking::gains(&ctx, &moves, &mut traj);
                        for action in 0..action_set.size() {
                            if let Some(cand) = r.candidate(action_set, action) {
                                assert_eq!(r.gains[cand], fresh[cand], "{sensor:?} {action_set:?}");
                            }
                        }
                        let at_least = r.gains.iter().zip(&fresh).all(|(kept, g)| kept >= g);
                        assert!(at_least, "{sensor:?} {action_set:?}");
                        if action_set == ActionSet::Raw {
                            assert_eq!(r.gains, fresh, "{sensor:?}");
                        }
                        gaining += fresh.iter().any(|&g| g > 0) as usize;
                    }
                }
                assert!(gaining > 0, "{sensor:?} {action_set:?}: nothing to gain");
            }
        }
    }

    /// A playout's world, ranked for its best moves only, plays the same
    /// line as a world ranked in full, on both sensors and action sets;
    /// it does rank less; and given an action other than its best, it
    /// plays the step the fully ranked world plays.
    #[test]
    fn playouts_ranked_for_the_best_moves_play_the_fully_ranked_line() {
        let starts = [[1.5, 1.5, 0.0], [10.5, 1.5, 3.0], [2.5, 10.5, -1.0]];
        for (sensor, k) in [(SensorKind::Lidar, 2), (SensorKind::Footprint, 1)] {
            for action_set in [ActionSet::Top3, ActionSet::Raw] {
                let cfg = Config {
                    sensor,
                    k,
                    action_set,
                    ..Config::default()
                };
                let model = MapModel::new(rooms(), &cfg).unwrap();
                let mut full = World::new(model, Arc::new(cfg), &starts).unwrap();
                let mut best = full.clone();
                let (mut fewer, mut switched) = (0, false);
                for step in 0..80 {
                    let actions = full.best_actions();
                    assert_eq!(
                        best.best_actions(),
                        actions,
                        "{sensor:?} {action_set:?} {step}"
                    );
                    let (a, b) = (
                        full.step(&actions).unwrap(),
                        best.step_for_playout(&actions).unwrap(),
                    );
                    assert_eq!((a.reward, a.masked), (b.reward, b.masked));
                    assert_eq!(full.robots, best.robots);
                    assert_eq!(full.coverage.counts(), best.coverage.counts());
                    if full.done() {
                        break;
                    }
                    let found = |w: &World| w.rankings.iter().map(|r| r.n_feasible).sum::<u8>();
                    fewer += (found(&best) < found(&full)) as usize;
                    // A ranked action beyond those a playout ranks: ranked in
                    // full first, from the fields the partial ranking began
                    // with, so the step is the one the fully ranked world
                    // takes (unranked, it would run as a masked hold).
                    let (i, r) = (full.rankings.iter().enumerate())
                        .max_by_key(|(_, r)| r.n_feasible)
                        .unwrap();
                    if !switched && r.n_feasible >= 3 {
                        let mut other = full.best_actions();
                        other[i] = r.action_at(action_set, 2);
                        let (mut f, mut b) = (full.clone(), best.clone());
                        f.step(&other).unwrap();
                        b.step(&other).unwrap();
                        assert!(f.same_state(&b), "{sensor:?} {action_set:?}");
                        switched = true;
                    }
                }
                assert!(
                    fewer > 0,
                    "{sensor:?} {action_set:?}: ranked as much as in full"
                );
                assert!(
                    switched,
                    "{sensor:?} {action_set:?}: never three ranked actions"
                );
            }
        }
    }

    /// Counting a footprint move's gain only when its bound could rank it
    /// ranks as counting every gain does, with the same gains for the
    /// moves ranked; and it does leave moves uncounted.
    #[test]
    fn footprint_moves_counted_when_they_could_rank_rank_as_all_counted() {
        let mut rng = Rng::new(11);
        let (mut actions, mut traj) = (Vec::new(), Vec::new());
        let starts = [[1.5, 1.5, 0.0], [10.5, 1.5, 3.0], [2.5, 10.5, -1.0]];
        let (mut left_at_bounds, mut seeing_nothing) = (0, 0);
        for count_rule in [CountRule::NewViewpoint, CountRule::EveryStep] {
            let cfg = Config {
                sensor: SensorKind::Footprint,
                k: 1,
                count_rule,
                ..Config::default()
            };
            let model = MapModel::new(rooms(), &cfg).unwrap();
            let mut world = World::new(model, Arc::new(cfg), &starts).unwrap();
            for _ in 0..150 {
                let ctx = world.context();
                for i in 0..world.robots().len() {
                    let moves = ranking::moves(&ctx, i, &mut traj);
                    let all = ranking::gains(&ctx, &moves, &mut traj);
                    let scores = ranking::coverage_scores(&moves, &all);
                    let sees = scores.iter().any(|&s| s > 0.0);
                    let counted = sees.then(|| ranking::check(&ctx, i, &moves, &scores, &mut traj));
                    let (lazy, gains) = ranking::coverage_ranking(&ctx, i, &moves, &mut traj);
                    let key = |r: &Ranking| (r.order, r.n_feasible, r.feasible);
                    assert_eq!(lazy.as_ref().map(key), counted.as_ref().map(key));
                    if let Some(r) = &counted {
                        for &cand in &r.order[..r.n_feasible as usize] {
                            assert_eq!(gains[cand as usize], all[cand as usize]);
                        }
                    }
                    assert!(gains.iter().zip(&all).all(|(g, a)| g >= a));
                    left_at_bounds += (gains != all) as usize;
                    seeing_nothing += (!sees) as usize;
                }
                world.random_actions(&mut rng, &mut actions);
                if world.step(&actions).unwrap().terminated {
                    break;
                }
            }
        }
        assert!(left_at_bounds > 0, "every gain was counted");
        assert!(seeing_nothing > 0, "no robot ever saw nothing");
    }
}
