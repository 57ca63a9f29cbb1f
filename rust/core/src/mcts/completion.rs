//! The completion check: before the planner departs from the guidance, it
//! plays the guidance out to the end of the episode from both moves and
//! keeps the search's move only if that finishes no later. This is the
//! fortified rollout algorithm (Bertsekas, Tsitsiklis & Wu 1997, "Rollout
//! Algorithms for Combinatorial Optimization") with the guidance as its
//! base policy: the move the planner plays always starts a line whose
//! guided finish is at least as early as the one it had before, so an
//! episode played by the planner never takes more steps to its target
//! than the guidance alone would from the same start. Steps are
//! deterministic, so one playout per move is exact. Within that bound the
//! check also keeps the team's paths apart: a line whose final overlap_max
//! is within [`OVERLAP_LIMIT`] beats one that finishes sooner beyond it.

use std::cmp::Ordering;
use std::time::{Duration, Instant};

use rayon::prelude::*;

use super::config::Decision;
use crate::error::Result;
use crate::obs::metrics::overlap_max;
use crate::world::World;

/// How an episode ends when `first` is played and then the guidance: the
/// step at which it reached its target (None if it ran out of steps), the
/// CPR it ended at, and the CPR summed over its steps.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Finish {
    pub steps: Option<u32>,
    /// Whether the line's final overlap_max exceeds [`OVERLAP_LIMIT`].
    pub overlapping: bool,
    pub cpr: f64,
    pub cpr_sum: f64,
}

/// The most two robots' swept paths should share (the mission asks that no
/// two paths overlap by more than 15 %).
pub const OVERLAP_LIMIT: f64 = 0.15;

impl Finish {
    fn steps_or_never(&self) -> u32 {
        self.steps.unwrap_or(u32::MAX)
    }

    /// Whether this line is better than `other`, for a decision whose
    /// guidance line finishes at `bound` (`u32::MAX` if it does not).
    /// Lines that finish, and no later than the guidance's, come first, so
    /// a decision never promises a later finish than the one before it.
    /// Among those, a line whose paths stay within the overlap limit beats
    /// one that does not (where no line can, as with larger teams in the
    /// same aisles, this decides nothing), then sooner is better. Otherwise
    /// more CPR is better, and lines that end alike are told apart by how
    /// fast they covered on the way (the summed CPR): with a whole team, a
    /// single robot's move seldom changes the step at which the last cell
    /// is seen.
    pub fn cmp_better(&self, other: &Finish, bound: u32) -> Ordering {
        let late = |f: &Finish| f.steps.is_none_or(|s| s > bound);
        let overlap = if late(self) || late(other) {
            Ordering::Equal
        } else {
            self.overlapping.cmp(&other.overlapping)
        };
        late(self)
            .cmp(&late(other))
            .then(overlap)
            .then(self.steps_or_never().cmp(&other.steps_or_never()))
            .then(other.cpr.total_cmp(&self.cpr))
            .then(other.cpr_sum.total_cmp(&self.cpr_sum))
    }
}

/// A played line: how it finishes and the CPR after each of its steps.
#[derive(Clone, Debug)]
pub struct Line {
    pub finish: Finish,
    cprs: Vec<f64>,
}

impl Line {
    fn new(steps: Option<u32>, overlapping: bool, cprs: Vec<f64>) -> Line {
        Line {
            finish: Finish {
                steps,
                overlapping,
                cpr: cprs.last().copied().unwrap_or(0.0),
                cpr_sum: cprs.iter().sum(),
            },
            cprs,
        }
    }

    /// The line the guidance plays from the world after this line's first
    /// step: this line without that step, as steps are deterministic.
    /// None when the first step ended the episode.
    fn one_step_on(&self) -> Option<Line> {
        (self.cprs.len() > 1).then(|| {
            Line::new(
                self.finish.steps,
                self.finish.overlapping,
                self.cprs[1..].to_vec(),
            )
        })
    }
}

/// Plays `first` from `world`, then every robot's best-ranked action until
/// the episode ends. With a `cutoff` step, a line still running when it
/// reaches that step is given up (None): it has lost to the line the
/// cutoff was taken from (see [`cutoff`]).
fn play_out(world: &World, first: &[usize], cutoff: Option<u32>) -> Result<Option<Line>> {
    let mut world = world.clone();
    let mut info = world.step_for_playout(first)?;
    let mut cprs = vec![world.cpr()];
    while !world.done() {
        if cutoff.is_some_and(|c| world.steps() >= c) {
            return Ok(None);
        }
        crate::threads::check_interrupt()?;
        info = world.step_for_playout(&world.best_actions())?;
        cprs.push(world.cpr());
    }
    let overlapping = overlap_max(&world) > OVERLAP_LIMIT;
    Ok(Some(Line::new(
        info.terminated.then_some(world.steps()),
        overlapping,
        cprs,
    )))
}

/// The step from which a line that has not finished is worse than
/// `incumbent` for a decision bounded by `bound` (see
/// [`Finish::cmp_better`]): the incumbent's own finish when its paths stay
/// apart, else the bound itself (a line that finishes later but with its
/// paths apart would still win). None when the incumbent does not finish
/// within the bound: then any line that finishes at all beats it.
fn cutoff(incumbent: &Finish, bound: u32) -> Option<u32> {
    match incumbent.steps {
        Some(s) if s <= bound && !incumbent.overlapping => Some(s),
        Some(s) if s <= bound => Some(bound),
        _ => None,
    }
}

/// The guidance's move and how its line finishes, and the time its playout
/// took.
#[derive(Clone, Debug)]
pub struct Guided {
    actions: Vec<usize>,
    line: Line,
    pub time: Duration,
}

impl Guided {
    pub fn play(world: &World) -> Result<Guided> {
        let start = Instant::now();
        let actions = world.best_actions();
        let line = play_out(world, &actions, None)?.expect("no cutoff");
        Ok(Guided {
            actions,
            line,
            time: start.elapsed(),
        })
    }
}

/// The guidance's line from the world a decision leads to, known without
/// a playout: the decided line one step on. The planner keeps it with
/// that world and uses it when the next decision is asked for the same
/// state.
pub struct Next {
    pub world: World,
    pub guided: Guided,
}

/// Checks the search's decision against the guidance's move and refines
/// it robot by robot, as time allows: with a `deadline` a playout is
/// started only when one like the guidance's would end before it. Returns
/// what the guidance will play from the world the decision leads to.
pub fn check(
    world: &World,
    decision: &mut Decision,
    guided: Guided,
    deadline: Option<Instant>,
) -> Result<Option<Next>> {
    let Guided {
        actions: guided_actions,
        mut line,
        time,
    } = guided;
    let fits = |playouts: u32| deadline.is_none_or(|d| Instant::now() + time * playouts <= d);
    let (bound, guided_steps) = (line.finish.steps_or_never(), line.cprs.len());
    if decision.actions != guided_actions {
        let searched = if fits(1) {
            play_out(world, &decision.actions, cutoff(&line.finish, bound))?
        } else {
            None
        };
        match searched {
            Some(l) if l.finish.cmp_better(&line.finish, bound).is_le() => line = l,
            _ => {
                decision.actions = guided_actions;
                decision.line = vec![decision.actions.clone()];
                decision.choice = "guidance";
            }
        }
    }
    let (actions, line) = refine(world, decision.actions.clone(), line, bound, fits)?;
    if actions != decision.actions {
        decision.actions = actions;
        decision.line = vec![decision.actions.clone()];
        decision.choice = "rollout";
    }
    decision.finish = line.finish.steps;
    let Some(rest) = line.one_step_on() else {
        return Ok(None);
    };
    let mut next = world.clone();
    next.step(&decision.actions)?;
    // What its playout would take, as deadlines reckon: this decision's
    // guidance playout, per step, times the steps left.
    let time = time.mul_f64(rest.cprs.len() as f64 / guided_steps as f64);
    Ok(Some(Next {
        guided: Guided {
            actions: next.best_actions(),
            line: rest,
            time,
        },
        world: next,
    }))
}

/// Improves the joint action `best` (whose line is `line`) robot by robot,
/// each with its teammates' actions fixed: robot i's other ranked actions
/// are played out, and the soonest finish replaces the incumbent when it
/// is sooner (the multiagent rollout of Bertsekas 2020, "Multiagent
/// Rollout Algorithms and Reinforcement Learning", whose cost grows with
/// the team size instead of exponentially). A robot's alternatives are
/// played out in parallel, each given up once it has lost to the
/// incumbent, and robots are refined in turn while `fits` says the next
/// robot's rounds of playouts fit.
fn refine(
    world: &World,
    mut best: Vec<usize>,
    mut line: Line,
    bound: u32,
    fits: impl Fn(u32) -> bool,
) -> Result<(Vec<usize>, Line)> {
    let set = world.config().action_set;
    let threads = rayon::current_num_threads().max(1) as u32;
    for (robot, ranking) in world.rankings().iter().enumerate() {
        let tries: Vec<Vec<usize>> = (0..ranking.n_ranked(set).min(3))
            .map(|k| ranking.action_at(set, k))
            .filter(|&a| a != best[robot])
            .map(|a| {
                let mut joint = best.clone();
                joint[robot] = a;
                joint
            })
            .collect();
        if !fits((tries.len() as u32).div_ceil(threads)) {
            break;
        }
        let stop = cutoff(&line.finish, bound);
        let lines: Vec<Option<Line>> = crate::threads::install(|| {
            tries
                .par_iter()
                .map(|joint| play_out(world, joint, stop))
                .collect::<Result<_>>()
        })??;
        for (joint, l) in tries.into_iter().zip(lines) {
            if let Some(l) = l.filter(|l| l.finish.cmp_better(&line.finish, bound).is_lt()) {
                (best, line) = (joint, l);
            }
        }
    }
    Ok((best, line))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Config;
    use crate::episode::env::{Env, EnvSpec};

    fn warehouse() -> Env {
        let spec = EnvSpec {
            scenario: Some("warehouse".into()),
            ..EnvSpec::default()
        };
        Env::new(spec, Config::default(), 2).unwrap()
    }

    fn same_line(a: &Line, b: &Line) -> bool {
        let bits = |l: &Line| l.cprs.iter().map(|c| c.to_bits()).collect::<Vec<_>>();
        a.finish.steps == b.finish.steps
            && a.finish.overlapping == b.finish.overlapping
            && a.finish.cpr.to_bits() == b.finish.cpr.to_bits()
            && a.finish.cpr_sum.to_bits() == b.finish.cpr_sum.to_bits()
            && bits(a) == bits(b)
    }

    #[test]
    fn the_next_guidance_line_is_the_decided_line_one_step_on() {
        let mut env = warehouse();
        for _ in 0..3 {
            let world = env.world().clone();
            let mut decision = Decision::cleanup(&world, Instant::now());
            // A move other than the guidance's, so that the check plays it.
            decision.actions[0] = world.rankings()[0].action_at(world.config().action_set, 1);
            let next = check(&world, &mut decision, Guided::play(&world).unwrap(), None)
                .unwrap()
                .expect("the episode goes on");
            env.world_mut().step(&decision.actions).unwrap();
            assert!(next.world.same_state(env.world()));
            let fresh = Guided::play(env.world()).unwrap();
            assert_eq!(next.guided.actions, fresh.actions);
            assert!(same_line(&next.guided.line, &fresh.line));
        }
    }

    #[test]
    fn cutoffs_follow_the_order_of_lines() {
        // Apart: nothing still running at the incumbent's finish can beat it.
        assert_eq!(cutoff(&line(Some(35), false, 1.0), 40), Some(35));
        // Overlapping: a later line with its paths apart wins up to the bound.
        assert_eq!(cutoff(&line(Some(35), true, 1.0), 40), Some(40));
        // Late or unfinished: any line that finishes wins, however late.
        assert_eq!(cutoff(&line(Some(45), false, 1.0), 40), None);
        assert_eq!(cutoff(&line(None, false, 0.9), u32::MAX), None);
    }

    #[test]
    fn a_line_is_cut_off_only_when_it_would_have_lost() {
        let env = warehouse();
        let world = env.world();
        let set = world.config().action_set;
        let joints: Vec<Vec<usize>> = (0..world.n_robots())
            .flat_map(|robot| {
                let ranking = &world.rankings()[robot];
                (0..ranking.n_ranked(set).min(3)).map(move |k| (robot, ranking.action_at(set, k)))
            })
            .map(|(robot, a)| {
                let mut joint = world.best_actions();
                joint[robot] = a;
                joint
            })
            .collect();
        let full: Vec<Line> = joints
            .iter()
            .map(|j| play_out(world, j, None).unwrap().unwrap())
            .collect();
        let mut cut = 0;
        for incumbent in &full {
            for bound in [incumbent.finish.steps_or_never(), u32::MAX] {
                let stop = cutoff(&incumbent.finish, bound);
                for (joint, line) in joints.iter().zip(&full) {
                    match play_out(world, joint, stop).unwrap() {
                        None => {
                            cut += 1;
                            assert!(line.finish.cmp_better(&incumbent.finish, bound).is_gt());
                        }
                        Some(l) => assert!(same_line(&l, line)),
                    }
                }
            }
        }
        assert!(cut > 0, "no line was cut off: the test shows nothing");
    }

    fn line(steps: Option<u32>, overlapping: bool, cpr: f64) -> Finish {
        Finish {
            steps,
            overlapping,
            cpr,
            cpr_sum: 0.0,
        }
    }

    #[test]
    fn lines_within_the_overlap_limit_win_only_within_the_guidance_bound() {
        let bound = 40;
        let apart = line(Some(40), false, 1.0);
        let sooner_shared = line(Some(35), true, 1.0);
        let later_apart = line(Some(41), false, 1.0);
        // Paths within the limit beat a sooner finish that overlaps...
        assert!(apart.cmp_better(&sooner_shared, bound).is_lt());
        // ... but never by finishing after the guidance's line.
        assert!(sooner_shared.cmp_better(&later_apart, bound).is_lt());
        assert!(line(None, false, 0.9)
            .cmp_better(&sooner_shared, bound)
            .is_gt());
        // Where every line overlaps, sooner wins, then more CPR.
        assert!(sooner_shared
            .cmp_better(&line(Some(36), true, 1.0), bound)
            .is_lt());
        assert!(line(None, true, 0.9)
            .cmp_better(&line(None, false, 0.8), u32::MAX)
            .is_lt());
        // A guidance that never finishes bounds nothing, but finishing
        // still comes before the overlap.
        assert!(line(Some(300), true, 1.0)
            .cmp_better(&line(None, false, 0.99), u32::MAX)
            .is_lt());
    }
}
