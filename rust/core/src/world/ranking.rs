//! The ranking of a robot's candidates: feasibility, scores, and the
//! order that turns them into actions.
//!
//! Feasible: reachable within the acceleration limits, every sub-step
//! inside the map, clear of blocked cells and clear of every teammate's
//! current disc (what the LiDAR shows of them), and (with a communication
//! model) in radio contact with at least one teammate's current position.
//! Teammates move too, so contacts can still happen; joint execution
//! resolves them.
//! Candidates the limits let the robot reach are scored, then checked for
//! feasibility best first until the action set is full (for `Top3`, until
//! three are found; in a playout, which plays only the best, until one is),
//! so the costly sub-step checks run only where they can change the answer.
//! Score = gain / cost, where gain counts the
//! not-yet-covered cells visible from the end pose (line of sight, heading
//! rounded to 1/32 turn; for the footprint sensor, the cells its disc
//! sweeps on the way) and cost = 1 + cost_length * path / (v_max dt) +
//! cost_turn * |turn| / (omega_max dt) is at least 1, so a zero-length or
//! zero-turn candidate never divides by zero. A footprint gain, a walk of
//! the disc along the path, is counted for `Top3` only when a cheap upper
//! bound (the uncovered cells in the box the path's discs stay in) could
//! still rank the candidate.

use crate::config::{ActionSet, Config, CountRule, SensorKind, HOLD, N_CANDIDATES};
use crate::grid::angle::{heading_bin, HEADING_BINS};
use crate::grid::bits::GridBits;
use crate::grid::map::Map;
use crate::rng::Rng;
use crate::robot::candidates::{command, path_length, trajectory, Start};
use crate::robot::comm;
use crate::robot::kinematics::{reachable, simulate, MotionTable, State};
use crate::sensing::{cell_box, InSight, Visibility};
use crate::world::coverage::Coverage;
use crate::world::model::MapModel;
use crate::world::swept::{Near, SweptWords};

/// One robot's candidates after scoring and feasibility.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ranking {
    /// Feasible candidates, best first (ties by candidate index). With
    /// `Top3` only the three best feasible ones are looked for (fewer in a
    /// playout, see [`Context::wanted`]).
    pub order: [u8; N_CANDIDATES],
    pub n_feasible: u8,
    /// Bit i set when candidate i was checked and found feasible.
    pub feasible: u16,
    /// Score of each candidate the limits let the robot reach; 0 for the
    /// others and for those checked and found infeasible. A footprint
    /// `Top3` ranking leaves the candidates that could not rank at a bound
    /// (see [`coverage_ranking`]).
    pub scores: [f32; N_CANDIDATES],
    /// Uncovered cells each reachable candidate would count (see
    /// [`gains`]), at least, where its score is a bound; 0 for the others.
    /// Kept for the action features, which would otherwise sense from
    /// every end again: every action's candidate has its count.
    pub gains: [u32; N_CANDIDATES],
}

impl Ranking {
    /// The candidate an action index stands for, or None when that action
    /// is masked. Action 0 of `Top3` is hold when nothing is feasible; hold
    /// is always legal in `Raw`.
    pub fn candidate(&self, set: ActionSet, action: usize) -> Option<usize> {
        match set {
            ActionSet::Top3 if action < self.n_feasible as usize => {
                Some(self.order[action] as usize)
            }
            ActionSet::Top3 if action == 0 => Some(HOLD),
            ActionSet::Top3 => None,
            ActionSet::Raw if action == HOLD || self.feasible >> action & 1 == 1 => Some(action),
            ActionSet::Raw => None,
        }
    }

    /// How many ranked actions there are to choose from: the feasible ones
    /// (at most three in `Top3`), or one (hold) when none is.
    pub fn n_ranked(&self, set: ActionSet) -> usize {
        let n = (self.n_feasible as usize).max(1);
        match set {
            ActionSet::Top3 => n.min(3),
            ActionSet::Raw => n,
        }
    }

    /// The action, in `set`'s numbering, of the `k`-th best feasible
    /// candidate (`k < n_ranked(set)`); hold when nothing is feasible.
    pub fn action_at(&self, set: ActionSet, k: usize) -> usize {
        match set {
            ActionSet::Top3 => k,
            ActionSet::Raw if k < self.n_feasible as usize => self.order[k] as usize,
            ActionSet::Raw => HOLD,
        }
    }

    /// The most useful legal action: what the greedy policy plays.
    pub fn best(&self, set: ActionSet) -> usize {
        self.action_at(set, 0)
    }

    /// A legal action drawn uniformly from the mask.
    pub fn random_legal(&self, set: ActionSet, rng: &mut Rng) -> usize {
        match set {
            ActionSet::Top3 => rng.below(self.n_ranked(set)),
            ActionSet::Raw => {
                let legal = self.feasible | 1 << HOLD;
                let j = rng.below(legal.count_ones() as usize);
                (0..N_CANDIDATES)
                    .filter(|&a| legal >> a & 1 == 1)
                    .nth(j)
                    .unwrap_or(HOLD)
            }
        }
    }

    /// 1 where the action is legal, for an action space of `set.size()`.
    pub fn mask(&self, set: ActionSet, out: &mut [i8]) {
        for (a, m) in out.iter_mut().enumerate().take(set.size()) {
            *m = self.candidate(set, a).is_some() as i8;
        }
    }
}

/// A robot's target: steps to it from every cell, and its cells.
#[derive(Clone, Copy)]
pub struct Target<'a> {
    pub field: &'a [u16],
    pub cells: &'a [u32],
}

/// Everything `rank` reads, borrowed from the world.
#[derive(Clone, Copy)]
pub struct Context<'a> {
    pub model: &'a MapModel,
    pub cfg: &'a Config,
    pub motions: &'a MotionTable,
    pub coverage: &'a Coverage,
    pub robots: &'a [State],
    /// Steps taken so far (priorities in a standoff rotate with them).
    pub steps: u32,
    /// Per robot, the cell it last counted from and what scores take it
    /// to have seen there already.
    pub viewpoints: &'a [usize],
    pub looked: &'a [GridBits],
    /// How many feasible candidates a ranking looks for: the action set's
    /// size, or, where only the best move will be played (see
    /// `World::step_for_playout`), one (two for a robot the guidance
    /// steers, whose hold rule asks whether it had a choice).
    pub wanted: usize,
}

/// A robot's candidates that the acceleration limits let it reach, with
/// their end poses and costs.
pub struct Moves {
    robot: usize,
    start: Start,
    cands: [u8; N_CANDIDATES],
    len: usize,
    ends: [State; N_CANDIDATES],
    costs: [f64; N_CANDIDATES],
    /// Path length, which bounds how far any sub-step gets from the start.
    lengths: [f64; N_CANDIDATES],
}

impl Moves {
    fn iter(&self) -> impl Iterator<Item = usize> + '_ {
        self.cands[..self.len].iter().map(|&c| c as usize)
    }
}

/// The reachable candidates of robot `i`. `traj` is scratch.
pub fn moves(ctx: &Context, i: usize, traj: &mut Vec<State>) -> Moves {
    let cfg = ctx.cfg;
    let start = ctx.robots[i];
    let mut out = Moves {
        robot: i,
        start: Start::new(ctx.motions, &start),
        cands: [0; N_CANDIDATES],
        len: 0,
        ends: [start; N_CANDIDATES],
        costs: [0.0; N_CANDIDATES],
        lengths: [0.0; N_CANDIDATES],
    };
    let (full_length, full_turn) = (cfg.robot.v_max * cfg.dt, cfg.robot.omega_max * cfg.dt);
    for cand in 0..N_CANDIDATES {
        let Some((end, length)) = reach(ctx, &out.start, cand, traj) else {
            continue;
        };
        let turn = (end.theta - start.theta).abs();
        out.costs[cand] =
            1.0 + cfg.cost_length * length / full_length + cfg.cost_turn * turn / full_turn;
        out.ends[cand] = end;
        out.lengths[cand] = length;
        out.cands[out.len] = cand as u8;
        out.len += 1;
    }
    out
}

/// Where candidate `cand` takes a robot at `start` and its path length, or
/// None when the acceleration limits do not let it reach that command.
/// `traj` is scratch.
#[inline(always)]
fn reach(ctx: &Context, start: &Start, cand: usize, traj: &mut Vec<State>) -> Option<(State, f64)> {
    let cfg = ctx.cfg;
    let (v, w) = command(cand, cfg);
    match start.row {
        // A table row knows which commands its velocity can reach.
        Some(r) => (ctx.motions.reachable_from(r) >> cand & 1 == 1).then(|| {
            (
                ctx.motions.end(&start.frame, r, cand),
                ctx.motions.length(r, cand),
            )
        }),
        None => reachable(&start.state, v, w, &cfg.robot, cfg.dt).then(|| {
            simulate(&start.state, v, w, &cfg.robot, cfg.dt, cfg.substeps, traj);
            (traj[traj.len() - 1], path_length(&start.state, traj))
        }),
    }
}

/// Features per action, what a policy can tell its choices apart by.
pub const ACTION_FEATURES: usize = 5;
/// Uncovered cells in view at which the gain feature reads 1.
pub const GAIN_SCALE: f64 = 100.0;

/// Writes robot `i`'s features of each action of `set` into `out`
/// (actions x [`ACTION_FEATURES`], each in [0, 1]): the commanded speed
/// over `v_max`, the turn rate as `(omega + omega_max) / (2 omega_max)`,
/// the uncovered cells its end cell sees (over [`GAIN_SCALE`], at most 1),
/// its path length over one step at full speed and its heading change over
/// one step at the full turn rate. A masked action's features are 0.
pub fn action_features(ctx: &Context, i: usize, ranking: &Ranking, out: &mut [f32]) {
    let cfg = ctx.cfg;
    let set = cfg.action_set;
    let mut traj = Vec::with_capacity(cfg.substeps);
    let start = Start::new(ctx.motions, &ctx.robots[i]);
    let (full_length, full_turn) = (cfg.robot.v_max * cfg.dt, cfg.robot.omega_max * cfg.dt);
    out.fill(0.0);
    for (action, row) in out.chunks_exact_mut(ACTION_FEATURES).enumerate() {
        let Some(cand) = ranking.candidate(set, action) else {
            continue;
        };
        let (v, w) = command(cand, cfg);
        // Hold where the limits do not reach it (nothing else feasible):
        // the robot stays put.
        let (end, length) = reach(ctx, &start, cand, &mut traj).unwrap_or((start.state, 0.0));
        let turn = (end.theta - start.state.theta).abs();
        let unit = |x: f64| x.clamp(0.0, 1.0) as f32;
        row.copy_from_slice(&[
            unit(v / cfg.robot.v_max),
            unit((w + cfg.robot.omega_max) / (2.0 * cfg.robot.omega_max)),
            unit(ranking.gains[cand] as f64 / GAIN_SCALE),
            unit(length / full_length),
            unit(turn / full_turn),
        ]);
    }
}

/// Coverage scores: not-yet-covered cells seen from the end pose (`gains`)
/// per cost.
pub fn coverage_scores(moves: &Moves, gains: &[u32; N_CANDIDATES]) -> [f32; N_CANDIDATES] {
    let mut scores = [0f32; N_CANDIDATES];
    for cand in moves.iter() {
        scores[cand] = coverage_score(moves, gains[cand], cand);
    }
    scores
}

/// Candidate `cand`'s coverage score for `gain`: never lower for a larger
/// gain, so that a bound on the gain bounds the score.
fn coverage_score(moves: &Moves, gain: u32, cand: usize) -> f32 {
    (gain as f64 / moves.costs[cand]) as f32
}

/// Guided scores: how much nearer along the target's field a move ends,
/// plus how well it ends facing the way on (not divided by the cost:
/// guidance is a heading, not a harvest, and standing still would win).
/// None where the robot is off the field.
///
/// `thorough` is for a robot that would otherwise hold with nowhere to
/// give way to (its way on lies closer than its shortest move, past a wall
/// just ahead): every move's distance is then searched from its own end,
/// and moves that stay on the spot rank last, so the robot moves on by
/// whichever way is open.
pub fn guided_scores(
    ctx: &Context,
    moves: &Moves,
    target: &Target,
    thorough: bool,
) -> Option<[f32; N_CANDIDATES]> {
    let start = &moves.start.state;
    let way = descent(ctx, target.field, start.x, start.y);
    let mut goal = waypoint(ctx, target, moves.robot, way.and_then(|w| w.1))?;
    // A robot giving way faces away from the teammate it gives way to.
    if let Some(m) = giving_way_to(ctx, moves.robot) {
        goal = (2.0 * start.x - m.x, 2.0 * start.y - m.y);
    }
    let from_start = way.map(|d| d.0);
    let start_dist = from_start.unwrap_or_else(|| distance(goal, start));
    // The way on from the start is kept for every move, so one search of
    // the neighbours serves them all.
    let through = way
        .and_then(|w| w.1)
        .filter(|_| !thorough)
        .map(|c| (c, start_dist - distance(c, start)));
    // Facing is judged against the way from the start: near the goal the
    // bearing from a move's end would swing about.
    let heading = (goal.1 - start.y).atan2(goal.0 - start.x);
    let mut scores = [0f32; N_CANDIDATES];
    let mates = outranking(ctx, moves.robot);
    let mut facing = Facing::new(heading);
    // Turns in place end where the candidate before them did: they share
    // its distance to the target.
    let mut last: Option<(u64, u64, f64)> = None;
    for cand in moves.iter() {
        let end = &moves.ends[cand];
        let at = (end.x.to_bits(), end.y.to_bits());
        let to_goal = match last {
            Some((x, y, seen)) if (x, y) == at => seen,
            _ => match through {
                Some((centre, rest)) => rest + distance(centre, end),
                None => match descent(ctx, target.field, end.x, end.y) {
                    Some((d, _)) if from_start.is_some() => d,
                    // Off the field at either end: straight-line distance.
                    _ => start_dist + distance(goal, end) - distance(goal, start),
                },
            },
        };
        last = Some((at.0, at.1, to_goal));
        let room = yielding(ctx, mates, end);
        let facing = facing.cos(end.theta);
        scores[cand] = (progress(ctx, start_dist, to_goal, facing) - room) as f32;
    }
    if thorough {
        // Turning on the spot only leads back to the same choice: any move
        // that goes somewhere ranks above it, and holding ranks last.
        for cand in moves.iter() {
            let end = &moves.ends[cand];
            if (end.x, end.y) == (start.x, start.y) {
                scores[cand] = f32::MIN / 2.0;
            }
        }
        scores[HOLD] = f32::MIN;
    }
    Some(scores)
}

/// Orders robot `i`'s moves by `scores` and checks them best first until
/// `ctx.wanted` are found feasible. `traj` is scratch. The ranking's gains
/// are left 0: the world's ranking pass sets them, once per robot,
/// whichever scores ranked it.
pub fn check(
    ctx: &Context,
    i: usize,
    moves: &Moves,
    scores: &[f32; N_CANDIDATES],
    traj: &mut Vec<State>,
) -> Ranking {
    // Nothing pending: `exact` is never asked.
    check_counting(ctx, i, moves, scores, 0, |_, _| 0.0, traj)
}

/// [`check`] where the candidates of `pending` (bits) hold upper bounds in
/// `scores`, and `exact(cand, traj)` counts one's score when it comes up
/// for a place: it then goes back in line at that score. A bound not
/// above the scores of the candidates taken is never counted, and the
/// order is the one the exact scores give.
fn check_counting(
    ctx: &Context,
    i: usize,
    moves: &Moves,
    scores: &[f32; N_CANDIDATES],
    mut pending: u16,
    mut exact: impl FnMut(usize, &mut Vec<State>) -> f32,
    traj: &mut Vec<State>,
) -> Ranking {
    let (cfg, model) = (ctx.cfg, ctx.model);
    let start = moves.start.state;
    let mut ranking = Ranking {
        order: [0; N_CANDIDATES],
        n_feasible: 0,
        feasible: 0,
        scores: *scores,
        gains: [0; N_CANDIDATES],
    };
    // Best score first, ties by index: one integer key per candidate, the
    // score's total order (as f32::total_cmp) negated above the index.
    // Candidates are taken smallest key first until the set is full, which
    // seldom takes more than a few of them.
    const TAKEN: u64 = u64::MAX;
    let key = |score: f32, c: usize| {
        let bits = score.to_bits();
        let ordered = if bits >> 31 == 1 {
            !bits
        } else {
            bits | 1 << 31
        };
        (u64::from(!ordered) << 8) | c as u64
    };
    let mut keys = [TAKEN; N_CANDIDATES];
    for c in moves.iter() {
        keys[c] = key(scores[c], c);
    }
    // No sub-step gets farther from the start than the candidate's path
    // length: a start with more room than that, to obstacles or to every
    // teammate, settles the candidate without walking its sub-steps.
    let room = model.point_clearance(start.x, start.y) - model.radius;
    let gap = ctx
        .robots
        .iter()
        .enumerate()
        .filter(|&(j, _)| j != i)
        .map(|(_, mate)| ((mate.x - start.x).powi(2) + (mate.y - start.y).powi(2)).sqrt())
        .fold(f64::INFINITY, f64::min)
        - 2.0 * model.radius;
    let wanted = ctx.wanted;
    let mut n = 0;
    while n < wanted {
        let first = keys.iter().copied().min().unwrap_or(TAKEN);
        if first == TAKEN {
            break;
        }
        let cand = first as u8 as usize;
        if pending >> cand & 1 == 1 {
            pending &= !(1 << cand);
            let score = exact(cand, traj);
            ranking.scores[cand] = score;
            keys[cand] = key(score, cand);
            continue;
        }
        keys[cand] = TAKEN;
        // The clearance table is f32: 1e-6 covers its rounding.
        let length = moves.lengths[cand];
        let (open, apart) = (room >= length + 1e-6, gap >= length + 1e-9);
        let blocked = if open && apart && cfg.comm.is_none() {
            false
        } else {
            trajectory(ctx.motions, cfg, &moves.start, cand, traj);
            (!open && !model.path_clear(traj))
                || (!apart && traj.iter().any(|s| near_teammate(ctx, i, s)))
                || !traj.iter().all(|s| in_radio_contact(ctx, i, s))
        };
        if blocked {
            ranking.scores[cand] = 0.0;
            continue;
        }
        ranking.feasible |= 1 << cand;
        ranking.order[n] = cand as u8;
        n += 1;
    }
    ranking.n_feasible = n as u8;
    ranking
}

/// The point a guided robot heads for: the centre of the neighbouring cell
/// its field distance runs through, or None off the field. A robot already
/// where its field ends, yet
/// seeing nothing uncovered from any candidate (its target lies in every
/// candidate's blind wedge, or the field predates cells covered since),
/// heads for the nearest still uncovered cell of its target itself.
pub fn waypoint(
    ctx: &Context,
    target: &Target,
    robot: usize,
    toward: Option<(f64, f64)>,
) -> Option<(f64, f64)> {
    let start = &ctx.robots[robot];
    let map = &ctx.model.map;
    let cols = map.cols();
    let field = target.field;
    let (r, c) = map.cell_of(start.x, start.y)?;
    let here = crate::world::guidance::steps_near(field, r * cols + c, cols);
    match here {
        crate::world::guidance::FAR => return None,
        0 => {
            let uncovered = ctx.coverage.uncovered();
            // Under the new-viewpoint rule what it has looked at from here
            // would not count again.
            let fresh = |r: usize, c: usize| {
                uncovered.get(r, c)
                    && (ctx.cfg.count_rule == CountRule::EveryStep || !ctx.looked[robot].get(r, c))
            };
            let d2 = |i: u32| {
                let (x, y) = map.centre(i as usize / map.cols(), i as usize % map.cols());
                (x - start.x).powi(2) + (y - start.y).powi(2)
            };
            return target
                .cells
                .iter()
                .copied()
                .filter(|&i| fresh(i as usize / map.cols(), i as usize % map.cols()))
                .min_by(|&a, &b| d2(a).total_cmp(&d2(b)).then(a.cmp(&b)))
                .map(|i| map.centre(i as usize / map.cols(), i as usize % map.cols()));
        }
        _ => {}
    }
    Some(toward.unwrap_or_else(|| map.centre(r, c)))
}

/// Metres to the target along its field from (x, y), and the centre of the
/// neighbouring cell that way (None where the robot's own cell is
/// nearest). The distance is the least, over the cell there and its
/// neighbours that the robot can drive to straight, of the cell's field
/// steps plus the way to its centre: unlike a cell's own value it changes
/// with every move, and it only falls along the field, so guided robots
/// never turn back at a ridge between two ways down. None off the field.
fn descent(ctx: &Context, field: &[u16], x: f64, y: f64) -> Option<(f64, Option<(f64, f64)>)> {
    use crate::world::guidance::FAR;
    let map = &ctx.model.map;
    let (rows, cols, res) = (map.rows(), map.cols(), map.resolution());
    let (r, c) = map.cell_of(x, y)?;
    // (distance, cell centre, the robot's own cell) for each neighbour on
    // the field, nearest first; the straight-line check runs only until
    // one passes.
    let mut ways = [(f64::INFINITY, (0.0, 0.0), false); 9];
    let mut n = 0;
    for dr in -1..=1isize {
        for dc in -1..=1isize {
            // Off the map's first row or column wraps past the last.
            let (nr, nc) = (r.wrapping_add_signed(dr), c.wrapping_add_signed(dc));
            if nr >= rows || nc >= cols || field[nr * cols + nc] == FAR {
                continue;
            }
            let centre = map.centre(nr, nc);
            let way = ((centre.0 - x).powi(2) + (centre.1 - y).powi(2)).sqrt();
            ways[n] = (
                field[nr * cols + nc] as f64 * res + way,
                centre,
                (dr, dc) == (0, 0),
            );
            n += 1;
        }
    }
    let ways = &mut ways[..n];
    let open = |w: &(f64, (f64, f64), bool)| w.2 || straight_clear(ctx.model, x, y, w.1);
    let nearest = ways.iter().min_by(|a, b| a.0.total_cmp(&b.0))?;
    let way = if open(nearest) {
        *nearest
    } else {
        ways.sort_by(|a, b| a.0.total_cmp(&b.0));
        *ways.iter().find(|w| open(w))?
    };
    Some((way.0, (!way.2).then_some(way.1)))
}

/// True when the robot disc can slide from (x, y) to `to` in a straight
/// line without touching a blocked cell.
fn straight_clear(model: &MapModel, x: f64, y: f64, to: (f64, f64)) -> bool {
    let (dx, dy) = (to.0 - x, to.1 - y);
    let length = (dx * dx + dy * dy).sqrt();
    // Every point of the segment lies within half its length of the middle.
    if model.point_clearance(x + 0.5 * dx, y + 0.5 * dy) - 0.5 * length > model.radius {
        return true;
    }
    let steps = (length / (0.25 * model.map.resolution())).ceil() as usize;
    (1..=steps).all(|k| {
        let t = k as f64 / steps as f64;
        !model.collides(x + t * dx, y + t * dy)
    })
}

/// Teammates closer than this (in radii) make a guided robot of lower
/// priority give way.
const GIVE_WAY_RADII: f64 = 4.0;

/// Steps for which one order of priority holds in a standoff.
const PRIORITY_PERIOD: u32 = 25;

/// The robots with priority over robot `i`, as bits: by index, in an
/// order that rotates every `PRIORITY_PERIOD` steps, so that a robot that
/// cannot give way (backed into a dead end) is given way to in its turn.
fn outranking(ctx: &Context, i: usize) -> u64 {
    let n = ctx.robots.len();
    let shift = (ctx.steps / PRIORITY_PERIOD) as usize % n;
    let rank = |j: usize| (j + n - shift) % n;
    (0..n)
        .filter(|&j| j != i && rank(j) < rank(i))
        .fold(0, |m, j| m | 1 << j)
}

/// True when robot `i` stands inside the give-way circle of a teammate of
/// higher priority.
pub fn gives_way(ctx: &Context, i: usize) -> bool {
    giving_way_to(ctx, i).is_some()
}

/// The first teammate of higher priority whose give-way circle holds
/// robot `i`, if any.
fn giving_way_to<'a>(ctx: &Context<'a>, i: usize) -> Option<&'a State> {
    let reach = GIVE_WAY_RADII * ctx.model.radius;
    let s = &ctx.robots[i];
    let mates = outranking(ctx, i);
    ctx.robots.iter().enumerate().find_map(|(j, m)| {
        let near = (m.x - s.x).powi(2) + (m.y - s.y).powi(2) < reach * reach;
        (mates >> j & 1 == 1 && near).then_some(m)
    })
}

/// The standoff rule: a guided robot near a teammate of higher priority
/// pays for each metre it stands inside that teammate's give-way circle,
/// so it backs off or steps aside until the teammate has passed, while the
/// teammate keeps its way. Two robots meeting in a door or an aisle
/// therefore never wait for each other forever. `mates` are the robots
/// with priority (see [`outranking`]).
fn yielding(ctx: &Context, mates: u64, at: &State) -> f64 {
    let reach = GIVE_WAY_RADII * ctx.model.radius;
    ctx.robots
        .iter()
        .enumerate()
        .filter(|&(j, _)| mates >> j & 1 == 1)
        .map(|(_, m)| {
            let d2 = (m.x - at.x).powi(2) + (m.y - at.y).powi(2);
            if d2 < reach * reach {
                reach - d2.sqrt()
            } else {
                0.0
            }
        })
        .sum::<f64>()
        * 2.0
}

/// The distance from `s` to the waypoint `goal`.
fn distance(goal: (f64, f64), s: &State) -> f64 {
    ((goal.0 - s.x).powi(2) + (goal.1 - s.y).powi(2)).sqrt()
}

/// How much a move closes on the target (metres), from `start_dist` to
/// `to_goal` at its end, plus a quarter of how well it ends facing the way
/// on (`facing`, see [`Facing`]), shifted to be positive.
fn progress(ctx: &Context, start_dist: f64, to_goal: f64, facing: f64) -> f64 {
    let shift = ctx.cfg.robot.v_max * ctx.cfg.dt + 0.25;
    start_dist - to_goal + 0.25 * facing + shift
}

/// How well end headings face a bearing: the cosine of the angle between
/// them, computed once per heading. Candidates with the same turn-rate
/// command end with the same heading, so fifteen candidates have about six.
struct Facing {
    bearing: f64,
    seen: [(u64, f64); N_CANDIDATES],
    len: usize,
}

impl Facing {
    fn new(bearing: f64) -> Facing {
        Facing {
            bearing,
            seen: [(0, 0.0); N_CANDIDATES],
            len: 0,
        }
    }

    fn cos(&mut self, theta: f64) -> f64 {
        let key = theta.to_bits();
        if let Some(&(_, cos)) = self.seen[..self.len].iter().find(|e| e.0 == key) {
            return cos;
        }
        // Each candidate asks once, so the table never fills up.
        let cos = (self.bearing - theta).cos();
        self.seen[self.len] = (key, cos);
        self.len += 1;
        cos
    }
}

/// True without a radio model, alone, or when `end` links to a teammate
/// (where the teammate stands now).
fn in_radio_contact(ctx: &Context, i: usize, end: &State) -> bool {
    let Some(radio) = &ctx.cfg.comm else {
        return true;
    };
    ctx.robots.len() == 1
        || ctx.robots.iter().enumerate().any(|(j, mate)| {
            j != i && comm::linked(radio, &ctx.model.map, (end.x, end.y), (mate.x, mate.y))
        })
}

/// True when `s` puts robot `i` closer than two radii to a teammate.
fn near_teammate(ctx: &Context, i: usize, s: &State) -> bool {
    let min_d2 = (2.0 * ctx.model.radius).powi(2);
    ctx.robots
        .iter()
        .enumerate()
        .any(|(j, m)| j != i && (m.x - s.x).powi(2) + (m.y - s.y).powi(2) < min_d2)
}

/// What each move would add to the counts of uncovered cells: the
/// uncovered cells visible from its end pose (for the footprint sensor, the
/// cells its disc overlaps along the whole path). Under the new-viewpoint
/// rule a move that ends in the cell the robot last counted from gains only
/// what it has not counted there. Candidates often end in the same cell
/// (turning in place always does), so what a cell sees is gathered once and
/// then counted per heading bin.
pub fn gains(ctx: &Context, moves: &Moves, traj: &mut Vec<State>) -> [u32; N_CANDIDATES] {
    let model = ctx.model;
    let map = &model.map;
    let cols = map.cols();
    let uncovered = ctx.coverage.uncovered();
    let mut gains = [0u32; N_CANDIDATES];
    let Some(vis) = sight(ctx) else {
        if let Some(mut sweeps) = Sweeps::new(ctx, moves) {
            for cand in moves.iter() {
                gains[cand] = sweeps.gain(ctx, moves, cand, traj);
            }
        }
        return gains;
    };
    // Each end's cell as a flat index, grouped by bitmasks of candidates.
    // A cell's score is what it sees from wherever in it the move ends (its
    // robust window), so that a score promises only what the robot will see.
    const OFF_MAP: u32 = u32::MAX;
    let mut cells = [OFF_MAP; N_CANDIDATES];
    let mut todo = 0u16;
    for cand in moves.iter() {
        let end = &moves.ends[cand];
        if let Some((r, c)) = map.cell_of(end.x, end.y) {
            cells[cand] = (r * cols + c) as u32;
        }
        todo |= 1 << cand;
    }
    let geo = model.geometry();
    let mut rows = [0; 64];
    while todo != 0 {
        let cell = cells[todo.trailing_zeros() as usize];
        let mut same =
            (0..N_CANDIDATES).fold(0u16, |m, i| m | u16::from(cells[i] == cell) << i) & todo;
        todo &= !same;
        if cell == OFF_MAP {
            continue;
        }
        let (r, c) = (cell as usize / cols, cell as usize % cols);
        let Some(window) = vis.robust(cols, r, c) else {
            continue;
        };
        let seen = seen_from(ctx, moves.robot, cell as usize);
        let sight = InSight::new(geo, window, r, c, uncovered, seen, &mut rows);
        let mut by_bin = [None; HEADING_BINS];
        while same != 0 {
            let cand = same.trailing_zeros() as usize;
            same &= same - 1;
            let bin = heading_bin(moves.ends[cand].theta);
            gains[cand] = *by_bin[bin].get_or_insert_with(|| sight.count(geo, bin));
        }
    }
    gains
}

/// The LiDAR's visibility tables, or None where robots see by their
/// footprint.
fn sight<'c>(ctx: &Context<'c>) -> Option<&'c Visibility> {
    match (ctx.cfg.sensor, &ctx.model.visibility) {
        (SensorKind::Lidar, Some(vis)) => Some(vis),
        _ => None,
    }
}

/// What a move of robot `i` ending in `cell` would not count again: what
/// it has looked at from there, under the new-viewpoint rule.
fn seen_from<'c>(ctx: &Context<'c>, i: usize, cell: usize) -> Option<&'c GridBits> {
    (ctx.cfg.count_rule == CountRule::NewViewpoint && cell == ctx.viewpoints[i])
        .then(|| &ctx.looked[i])
}

/// A footprint robot's gains (see [`gains`]), counted one move at a time,
/// and upper bounds on them that need no walk along the move's path.
pub struct Sweeps {
    near: Option<Near>,
    disc: Option<GridBits>,
}

impl Sweeps {
    /// None when no move can gain anything.
    pub fn new(ctx: &Context, moves: &Moves) -> Option<Sweeps> {
        let (model, i) = (ctx.model, moves.robot);
        let map = &model.map;
        // No sub-step gets further from the start than its path is long,
        // so every disc lies in the box that far out (and a cell more, for
        // rounding): its uncovered cells are all a move can gain, and with
        // none, as on most moves across covered ground, every gain is 0.
        let travel = moves.iter().map(|c| moves.lengths[c]).fold(0.0, f64::max);
        let start = &ctx.robots[i];
        let reach = travel + model.radius + map.resolution();
        let fresh_rule = ctx.cfg.count_rule == CountRule::NewViewpoint;
        let looked = fresh_rule.then(|| &ctx.looked[i]);
        let uncovered = ctx.coverage.uncovered();
        let near = Near::gather(map, uncovered, looked, (start.x, start.y), reach);
        if near.as_ref().is_some_and(|n| !n.any()) {
            return None;
        }
        Some(Sweeps { near, disc: None })
    }

    /// Candidate `cand`'s gain. `traj` is scratch.
    pub fn gain(
        &mut self,
        ctx: &Context,
        moves: &Moves,
        cand: usize,
        traj: &mut Vec<State>,
    ) -> u32 {
        let (model, map) = (ctx.model, &ctx.model.map);
        let end = &moves.ends[cand];
        let Some((r, c)) = map.cell_of(end.x, end.y) else {
            return 0;
        };
        trajectory(ctx.motions, ctx.cfg, &moves.start, cand, traj);
        let seen = seen_from(ctx, moves.robot, r * map.cols() + c);
        let swept = self
            .near
            .as_ref()
            .and_then(|n| n.swept(map, model.radius, traj, seen.is_some()));
        swept.unwrap_or_else(|| {
            let uncovered = ctx.coverage.uncovered();
            swept_gain(map, model.radius, traj, uncovered, seen, &mut self.disc)
        })
    }

    /// At least candidate `cand`'s gain: the uncovered cells in the box its
    /// discs stay in along the path. None where there is no such bound to
    /// hand (a velocity off the motion table, or a box past the cells
    /// gathered near the robot).
    pub fn bound(&self, ctx: &Context, moves: &Moves, cand: usize) -> Option<u32> {
        let (near, row) = (self.near.as_ref()?, moves.start.row?);
        let [x, y, hx, hy] = ctx.motions.bounds(&moves.start.frame, row, cand);
        let r = ctx.model.radius;
        near.in_box(cell_box(&ctx.model.map, x, y, hx + r, hy + r)?)
    }
}

/// Robot `i`'s ranking by its coverage scores ([`coverage_scores`] of its
/// [`gains`], then [`check`]), or None when no move gains anything, and
/// the gains. With the footprint sensor and `Top3`, a move's gain is
/// counted only once its bound could rank it (most of the time it cannot:
/// three moves are wanted of up to fifteen); the gains of the others are
/// left as their bounds. The order is the one counting every gain gives.
pub fn coverage_ranking(
    ctx: &Context,
    i: usize,
    moves: &Moves,
    traj: &mut Vec<State>,
) -> (Option<Ranking>, [u32; N_CANDIDATES]) {
    if sight(ctx).is_some() || ctx.cfg.action_set != ActionSet::Top3 {
        let gains = gains(ctx, moves, traj);
        let scores = coverage_scores(moves, &gains);
        let sees = scores.iter().any(|&s| s > 0.0);
        return (sees.then(|| check(ctx, i, moves, &scores, traj)), gains);
    }
    let mut gains = [0u32; N_CANDIDATES];
    let Some(mut sweeps) = Sweeps::new(ctx, moves) else {
        return (None, gains);
    };
    let mut pending = 0u16;
    for cand in moves.iter() {
        match sweeps.bound(ctx, moves, cand) {
            Some(bound) => {
                gains[cand] = bound;
                pending |= 1 << cand;
            }
            None => gains[cand] = sweeps.gain(ctx, moves, cand, traj),
        }
    }
    // Bounds of 0 and counts of 0 throughout: nothing to gain, no ranking
    // to make.
    if moves.iter().all(|c| gains[c] == 0) {
        return (None, gains);
    }
    let scores = coverage_scores(moves, &gains);
    // From counted gains only: when none gains anything, every move left
    // at its bound ranked below three that gain nothing, so its bound, and
    // its gain, is 0.
    let mut sees = moves.iter().any(|c| pending >> c & 1 == 0 && gains[c] > 0);
    let exact = |cand: usize, traj: &mut Vec<State>| {
        let gain = sweeps.gain(ctx, moves, cand, traj);
        gains[cand] = gain;
        sees |= gain > 0;
        coverage_score(moves, gain, cand)
    };
    let ranking = check_counting(ctx, i, moves, &scores, pending, exact, traj);
    (sees.then_some(ranking), gains)
}

/// Uncovered cells, less `seen`, that the disc of `radius` overlaps at some
/// pose of `path`. A step sweeps a handful of bitmap words, counted as
/// gathered; a path that sweeps more is gathered on `disc`, a whole-grid
/// scratch bitmap made when first needed.
fn swept_gain(
    map: &Map,
    radius: f64,
    path: &[State],
    uncovered: &GridBits,
    seen: Option<&GridBits>,
    disc: &mut Option<GridBits>,
) -> u32 {
    let or_into = |disc: &mut GridBits, words: &[(usize, u64)]| {
        words
            .iter()
            .for_each(|&(i, bits)| disc.words_mut()[i] |= bits);
    };
    let (mut words, mut spilled) = (SweptWords::new(), false);
    words.gather(map, radius, uncovered.words_per_row(), None, path, |w| {
        let disc = disc.get_or_insert_with(|| GridBits::new(map.rows(), map.cols()));
        if !spilled {
            disc.clear_all();
            spilled = true;
        }
        or_into(disc, w);
    });
    let fresh = |i: usize| uncovered.words()[i] & !seen.map_or(0, |s| s.words()[i]);
    if !spilled {
        let gathered = words.words().iter();
        return gathered
            .map(|&(i, bits)| (bits & fresh(i)).count_ones())
            .sum();
    }
    let disc = disc.as_mut().expect("spilled onto it");
    or_into(disc, words.words());
    disc.words()
        .iter()
        .enumerate()
        .map(|(i, &bits)| (bits & fresh(i)).count_ones())
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::bits::random_bits;
    use crate::sensing::footprint_cells;

    fn ranking(feasible: &[u8]) -> Ranking {
        let mut r = Ranking {
            order: [0; N_CANDIDATES],
            n_feasible: feasible.len() as u8,
            feasible: 0,
            scores: [0.0; N_CANDIDATES],
            gains: [0; N_CANDIDATES],
        };
        for (i, &c) in feasible.iter().enumerate() {
            r.order[i] = c;
            r.feasible |= 1 << c;
        }
        r
    }

    #[test]
    fn masks_follow_the_ranking() {
        let r = ranking(&[4, 12]);
        let mut m = [9i8; 3];
        r.mask(ActionSet::Top3, &mut m);
        assert_eq!(m, [1, 1, 0]);
        assert_eq!(r.candidate(ActionSet::Top3, 1), Some(12));
        assert_eq!(r.candidate(ActionSet::Top3, 2), None);
        let mut raw = [9i8; 15];
        r.mask(ActionSet::Raw, &mut raw);
        assert_eq!(raw.iter().filter(|&&v| v == 1).count(), 3, "4, 12 and hold");
        assert_eq!(raw[HOLD], 1);
    }

    #[test]
    fn action_zero_is_hold_when_nothing_is_feasible() {
        let r = ranking(&[]);
        let mut m = [9i8; 3];
        r.mask(ActionSet::Top3, &mut m);
        assert_eq!(m, [1, 0, 0]);
        assert_eq!(r.candidate(ActionSet::Top3, 0), Some(HOLD));
    }

    fn straight(x: f64, y: f64, heading: f64, reach: f64) -> Vec<State> {
        (0..=10)
            .map(|j| State {
                x: x + reach * j as f64 / 10.0 * heading.cos(),
                y: y + reach * j as f64 / 10.0 * heading.sin(),
                theta: heading,
                v: 0.0,
                omega: 0.0,
            })
            .collect()
    }

    /// What `swept_gain` counts, drawn cell by cell on the whole grid.
    fn swept_on_grid(
        map: &Map,
        radius: f64,
        path: &[State],
        uncovered: &GridBits,
        seen: Option<&GridBits>,
    ) -> u32 {
        let mut disc = GridBits::new(map.rows(), map.cols());
        for p in path {
            footprint_cells(map, p.x, p.y, radius, |r, c| disc.set(r, c));
        }
        disc.and_assign(uncovered);
        if let Some(seen) = seen {
            disc.and_not_assign(seen);
        }
        disc.count() as u32
    }

    #[test]
    fn swept_gains_count_what_the_whole_grid_counts() {
        use crate::grid::map::FREE;
        // Wider than a word, so sweeps straddle words; paths start on and
        // off cell boundaries, run off the edges, and (the 40 m ones and
        // the 3 m discs) sweep more words than are gathered at once. Both
        // resolutions: 0.5 m divides exactly, 0.3 m goes through a division.
        let (rows, cols) = (40, 150);
        let mut rng = Rng::new(7);
        let (uncovered, seen) = (
            random_bits(rows, cols, 0.7, &mut rng),
            random_bits(rows, cols, 0.3, &mut rng),
        );
        // One scratch for every path, as a robot's candidates share one.
        let mut disc = None;
        for res in [0.5, 0.3] {
            let origin = [-1.0, 2.0, 0.0];
            let map = Map::new(rows, cols, vec![FREE; rows * cols], res, origin).unwrap();
            let (mut gathered, mut spilled) = (0, 0);
            for k in 0..3000 {
                let at =
                    |u: f64, n: usize, o: f64| o + (u * (n as f64 + 4.0) - 2.0).round() * res / 2.0;
                let (x, y) = (
                    at(rng.next_f64(), 2 * cols, origin[0]),
                    at(rng.next_f64(), 2 * rows, origin[1]),
                );
                let reach = [0.0, 0.7, 3.0, 40.0][k % 4];
                let radius = [0.25, 0.9, 3.0][k / 4 % 3];
                let path = straight(x, y, rng.next_f64() * 6.3, reach);
                let seen = (k / 12 % 2 == 0).then_some(&seen);
                let whole = swept_on_grid(&map, radius, &path, &uncovered, seen);
                let mut fresh = None;
                let n = swept_gain(&map, radius, &path, &uncovered, seen, &mut fresh);
                assert_eq!(n, whole, "res {res}, path {k} from ({x}, {y})");
                assert_eq!(
                    swept_gain(&map, radius, &path, &uncovered, seen, &mut disc),
                    whole
                );
                match fresh {
                    None => gathered += usize::from(n > 0),
                    Some(_) => spilled += 1,
                }
            }
            assert!(
                gathered > 1000 && spilled > 300,
                "res {res}: {gathered} gathered, {spilled} spilled"
            );
        }
        let map = Map::new(rows, cols, vec![FREE; rows * cols], 1.0, [0.0; 3]).unwrap();
        let off_map = straight(-20.0, -20.0, 0.0, 1.0);
        assert_eq!(
            swept_gain(&map, 0.4, &off_map, &uncovered, None, &mut None),
            0
        );
    }

    #[test]
    fn near_boxes_count_what_the_whole_grid_counts() {
        use crate::grid::map::FREE;
        use crate::world::swept::Near;
        let (rows, cols) = (40, 150);
        let mut rng = Rng::new(11);
        let looked = random_bits(rows, cols, 0.3, &mut rng);
        // Sparse, so that many boxes hold nothing, and dense.
        for density in [0.003, 0.5] {
            let uncovered = random_bits(rows, cols, density, &mut rng);
            for res in [0.5, 0.3, 0.1] {
                let origin = [-1.0, 2.0, 0.0];
                let map = Map::new(rows, cols, vec![FREE; rows * cols], res, origin).unwrap();
                let (mut empty, mut counted) = (0, 0);
                for k in 0..2000 {
                    // Starts on and off the map's edges.
                    let (x, y) = (
                        origin[0] + (rng.next_f64() * 1.1 - 0.05) * cols as f64 * res,
                        origin[1] + (rng.next_f64() * 1.1 - 0.05) * rows as f64 * res,
                    );
                    let (reach, radius) = ([0.0, 0.7, 1.5][k % 3], [0.25, 0.9][k / 3 % 2]);
                    let path = straight(x, y, rng.next_f64() * 6.3, reach);
                    let Some(near) = Near::gather(
                        &map,
                        &uncovered,
                        Some(&looked),
                        (x, y),
                        reach + radius + res,
                    ) else {
                        continue;
                    };
                    let whole = swept_on_grid(&map, radius, &path, &uncovered, None);
                    let less = swept_on_grid(&map, radius, &path, &uncovered, Some(&looked));
                    if !near.any() {
                        empty += 1;
                        assert_eq!(whole, 0);
                    }
                    assert_eq!(near.swept(&map, radius, &path, false), Some(whole), "{k}");
                    assert_eq!(near.swept(&map, radius, &path, true), Some(less), "{k}");
                    counted += 1;
                }
                assert!(counted > 1500, "res {res}: {counted} counted");
                assert!(density > 0.1 || empty > 300, "res {res}: {empty} empty");
            }
        }
    }

    #[test]
    fn candidate_table_matches_the_contract() {
        let cfg = Config::default();
        assert_eq!(command(HOLD, &cfg), (0.0, 0.0));
        for i in 0..5 {
            assert_eq!(command(i, &cfg).1, 0.0);
            assert_eq!(command(5 + i, &cfg).0, 0.0);
            let (v, w) = command(10 + i, &cfg);
            assert!(v > 0.0 && w != 0.0);
        }
    }
}
