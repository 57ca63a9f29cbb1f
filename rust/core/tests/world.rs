//! Behaviour of whole worlds: line of sight against an independent
//! reference, counts, encoding, components, masks, contacts, clones.

mod common;
use common::text_map;

use std::f64::consts::PI;
use std::sync::Arc;

use robocover_core::config::HOLD;
use robocover_core::config::{ActionSet, Config};
use robocover_core::episode::env::{Env, EnvSpec};
use robocover_core::episode::scenario;
use robocover_core::grid::angle::wrap_pi;
use robocover_core::grid::bits::GridBits;
use robocover_core::grid::map::Map;
use robocover_core::obs::encoding::{obs_len, observations, state};
use robocover_core::obs::metrics::Metrics;
use robocover_core::rng::Rng;
use robocover_core::sensing::geometry::{sub_origin, CENTRE_SUB, SUBS};
use robocover_core::sensing::or_window;
use robocover_core::world::model::MapModel;
use robocover_core::world::World;

fn warehouse() -> Arc<MapModel> {
    MapModel::new(
        scenario::build_map("warehouse", 0, None).unwrap(),
        &Config::default(),
    )
    .unwrap()
}

/// Units per cell of the reference's exact coordinates: sub-cell centres
/// (sixths of a cell) and the test positions are integers in them.
const UNIT: i64 = 60;

/// The contract's definition, evaluated directly: from the point `at`
/// (row, col offsets from the centre of cell (r, c), in 1 / UNIT cell),
/// every cell centre within range and field of view whose segment meets no
/// blocked cell (closed squares, exact integer test).
fn reference_view(
    map: &Map,
    (r, c): (usize, usize),
    at: (i64, i64),
    heading: f64,
    range: f64,
    fov_deg: f64,
) -> GridBits {
    let mut out = GridBits::new(map.rows(), map.cols());
    let half = fov_deg.to_radians() / 2.0;
    let rr = range / map.resolution();
    for tr in 0..map.rows() {
        for tc in 0..map.cols() {
            let (dr, dc) = (tr as i64 - r as i64, tc as i64 - c as i64);
            if (dr, dc) == (0, 0) {
                out.set(tr, tc);
                continue;
            }
            let to = (dr * UNIT, dc * UNIT);
            let (y, x) = (
                (to.0 - at.0) as f64 / UNIT as f64,
                (to.1 - at.1) as f64 / UNIT as f64,
            );
            if x * x + y * y > rr * rr + 1e-9 {
                continue;
            }
            if wrap_pi(y.atan2(x) - heading).abs() > half {
                continue;
            }
            // Only squares in the segment's bounding box can meet it.
            let blocked = (tr.min(r)..=tr.max(r)).any(|br| {
                (tc.min(c)..=tc.max(c)).any(|bc| {
                    let (j, i) = (br as i64 - r as i64, bc as i64 - c as i64);
                    (j, i) != (0, 0)
                        && (j, i) != (dr, dc)
                        && map.blocks(br, bc)
                        && meets(at, to, j, i)
                })
            });
            if !blocked {
                out.set(tr, tc);
            }
        }
    }
    out
}

/// Does the segment from `a` to `b` ((row, col) in 1 / UNIT cell) meet the
/// closed square of cell (j, i)?
fn meets(a: (i64, i64), b: (i64, i64), j: i64, i: i64) -> bool {
    let h = UNIT / 2;
    let (x0, x1, y0, y1) = (UNIT * i - h, UNIT * i + h, UNIT * j - h, UNIT * j + h);
    let ((ay, ax), (by, bx)) = (a, b);
    if ax.max(bx) < x0 || ax.min(bx) > x1 || ay.max(by) < y0 || ay.min(by) > y1 {
        return false;
    }
    let side = |x: i64, y: i64| ((bx - ax) * (y - ay) - (by - ay) * (x - ax)).signum();
    let s = [side(x0, y0), side(x1, y0), side(x0, y1), side(x1, y1)];
    !(s.iter().all(|&v| v > 0) || s.iter().all(|&v| v < 0))
}

/// Where the sensor of sub-cell `sub` sits, in the reference's units.
fn sub_at(sub: usize) -> (i64, i64) {
    let (y, x) = sub_origin(sub);
    let scale = UNIT / (2 * SUBS as i64);
    (y * scale, x * scale)
}

/// What the tables say a sensor sees from the sub-cell `sub` of (r, c) with
/// headings [lo, hi].
fn table_view(model: &MapModel, (r, c): (usize, usize), sub: usize, lo: f64, hi: f64) -> GridBits {
    let map = &model.map;
    let full = model
        .visibility
        .as_ref()
        .unwrap()
        .window(map.cols(), r, c, sub)
        .unwrap();
    let mut window = vec![0; full.len()];
    model.views[sub].clear_blind(full, lo, hi, &mut window);
    let mut out = GridBits::new(map.rows(), map.cols());
    or_window(model.geometry(), &window, r, c, &mut out);
    out
}

#[test]
fn line_of_sight_matches_the_reference_on_a_cluttered_map() {
    let map = text_map(&[
        "####################",
        "#......#...........#",
        "#......#....##.....#",
        "#..##..#....##.....#",
        "#..##.......#......#",
        "#.........#.#...#..#",
        "#....#....#........#",
        "#....#.......#.#...#",
        "#............#.#...#",
        "####################",
    ]);
    for (range, fov) in [(10.0, 270.0), (3.0, 360.0), (4.2, 120.0)] {
        let cfg = Config {
            sensor_range: range,
            fov_deg: fov,
            ..Config::default()
        };
        let model = MapModel::new(map.clone(), &cfg).unwrap();
        let mut rng = Rng::new(11);
        for r in 0..map.rows() {
            for c in 0..map.cols() {
                if map.blocks(r, c) {
                    continue;
                }
                for sub in 0..SUBS * SUBS {
                    let heading = rng.uniform(-PI, PI);
                    let fast = table_view(&model, (r, c), sub, heading, heading);
                    let want = reference_view(&map, (r, c), sub_at(sub), heading, range, fov);
                    assert_eq!(
                        fast, want,
                        "cell ({r}, {c}), sub-cell {sub}, heading {heading}, range {range}, fov {fov}"
                    );
                }
            }
        }
    }
}

#[test]
fn heading_sweeps_see_the_union_of_their_views() {
    let model = warehouse();
    let map = &model.map;
    let mut rng = Rng::new(5);
    for _ in 0..20 {
        let (r, c) = loop {
            let (r, c) = (rng.below(map.rows()), rng.below(map.cols()));
            if !map.blocks(r, c) {
                break (r, c);
            }
        };
        let sub = rng.below(SUBS * SUBS);
        let lo = rng.uniform(-PI, PI);
        let hi = lo + rng.uniform(0.0, 1.0);
        let swept = table_view(&model, (r, c), sub, lo, hi);
        let mut union = GridBits::new(map.rows(), map.cols());
        for k in 0..=16 {
            let heading = lo + (hi - lo) * k as f64 / 16.0;
            union.or_assign(&reference_view(
                map,
                (r, c),
                sub_at(sub),
                heading,
                10.0,
                270.0,
            ));
        }
        // The sweep is a superset of sampled headings and adds only cells
        // within the swept field of view.
        assert_eq!(union.count_and(&swept), union.count());
        let extra = swept.count() - union.count();
        assert!(extra <= 20, "{extra} cells beyond the sampled union");
    }
}

/// Jaccard similarity of two cell sets.
fn jaccard(a: &GridBits, b: &GridBits) -> f64 {
    let both = a.count_and(b) as f64;
    both / (a.count() as f64 + b.count() as f64 - both)
}

/// Sensing from the sub-cell that holds the robot against sensing from its
/// exact position: the tables must agree closely, and far more closely than
/// a viewpoint at the cell's centre does.
#[test]
fn sub_cell_views_follow_the_exact_position() {
    let model = warehouse();
    let map = &model.map;
    let mut rng = Rng::new(17);
    let (mut sub_sum, mut centre_sum, mut worst) = (0.0, 0.0, 1.0f64);
    let n = 300;
    for _ in 0..n {
        let (r, c) = loop {
            let (r, c) = (rng.below(map.rows()), rng.below(map.cols()));
            if model.navigable(r, c) {
                break (r, c);
            }
        };
        // A position anywhere in the cell, exact in the reference's units.
        let inside = |rng: &mut Rng| rng.below(UNIT as usize - 1) as i64 - (UNIT / 2 - 1);
        let at = (inside(&mut rng), inside(&mut rng));
        let (x, y) = map.centre(r, c);
        let res = map.resolution();
        let (px, py) = (
            x + at.1 as f64 / UNIT as f64 * res,
            y + at.0 as f64 / UNIT as f64 * res,
        );
        let (vr, vc, sub) = model.viewpoint(px, py).unwrap();
        assert_eq!((vr, vc), (r, c));
        let heading = rng.uniform(-PI, PI);
        let exact = reference_view(map, (r, c), at, heading, 10.0, 270.0);
        let j = jaccard(&table_view(&model, (r, c), sub, heading, heading), &exact);
        let centre = table_view(&model, (r, c), CENTRE_SUB, heading, heading);
        sub_sum += j;
        worst = worst.min(j);
        centre_sum += jaccard(&centre, &exact);
    }
    let (sub_mean, centre_mean) = (sub_sum / n as f64, centre_sum / n as f64);
    println!("Jaccard with the exact position: sub-cell mean {sub_mean:.4} (worst {worst:.4}), cell centre mean {centre_mean:.4}");
    assert!(
        sub_mean >= 0.975,
        "sub-cell views agree on {sub_mean:.4} on average"
    );
    assert!(
        1.0 - sub_mean <= 0.5 * (1.0 - centre_mean),
        "sub-cell views ({sub_mean:.4}) should halve the centre's disagreement ({centre_mean:.4})"
    );
}

fn world(starts: &[[f64; 3]]) -> World {
    World::new(warehouse(), Arc::new(Config::default()), starts).unwrap()
}

#[test]
fn first_scan_counts_once_per_robot() {
    let w = world(&[[3.0, 2.0, 0.0]]);
    let counts = w.coverage().counts();
    assert!(counts.iter().all(|&c| c <= 1));
    let (r, c) = w.model().map.cell_of(3.0, 2.0).unwrap();
    assert_eq!(counts[r * 40 + c], 1, "the robot's own cell");
    // Behind the robot (heading +x) nothing is seen: cell at x = 1.25.
    let (br, bc) = w.model().map.cell_of(1.25, 2.0).unwrap();
    assert_eq!(counts[br * 40 + bc], 0);
    // Two robots looking at the same cell give it 2.
    let w2 = world(&[[3.0, 2.0, 0.0], [3.0, 3.0, 0.0]]);
    let (tr, tc) = w2.model().map.cell_of(8.0, 2.5).unwrap();
    assert_eq!(w2.coverage().counts()[tr * 40 + tc], 2);
}

#[test]
fn a_step_adds_at_most_one_per_robot_and_cpr_tracks_counts() {
    let mut w = world(&[[3.0, 2.0, 0.0], [10.0, 3.0, PI / 2.0], [16.0, 2.0, PI]]);
    let mut rng = Rng::new(3);
    let k = w.config().k;
    for _ in 0..40 {
        let before = w.coverage().counts().to_vec();
        let mut acts = vec![];
        w.random_actions(&mut rng, &mut acts);
        let info = w.step(&acts).unwrap();
        let after = w.coverage().counts();
        assert!(before
            .iter()
            .zip(after)
            .all(|(b, a)| a >= b && *a as usize <= *b as usize + 3));
        let cov = w.coverage().coverable();
        let covered = (0..after.len())
            .filter(|&i| cov.get(i / 40, i % 40) && after[i] >= k)
            .count();
        assert_eq!(covered as u32, w.coverage().n_covered());
        assert!((w.cpr() - covered as f64 / cov.count() as f64).abs() < 1e-12);
        assert!(
            (info.reward - (info.reward_coverage + info.reward_time + info.reward_contact)).abs()
                < 1e-12
        );
        if info.terminated || info.truncated {
            break;
        }
    }
}

#[test]
fn encoding_slices_and_ranges() {
    let mut w = world(&[[3.0, 2.0, 0.3], [10.0, 3.0, -2.0], [16.0, 2.0, PI]]);
    for _ in 0..5 {
        w.step(&[0, 1, 2]).unwrap();
    }
    let n = 3;
    let len = obs_len(n);
    assert_eq!(len, 286);
    let mut obs = vec![-1f32; n * len];
    observations(&w, &mut obs);
    assert!(obs.iter().all(|v| (0.0..=1.0).contains(v)));
    let mut st = vec![-1f32; len];
    state(&w, &mut st);
    assert_eq!(&obs[..len], &st[..], "robot 0's observation is the state");
    // Robot 2's observation starts its pose block with its own pose.
    let ego2 = &obs[2 * len..3 * len];
    assert_eq!(&ego2[256..261], &st[256 + 10..256 + 15]);
    assert_eq!(&ego2[261..266], &st[256..261]);
    let p = w.robots()[1];
    let expect = [
        (p.x / 20.0) as f32,
        (p.y / 20.0) as f32,
        (p.theta.rem_euclid(2.0 * PI) / (2.0 * PI)) as f32,
        (p.v / 0.7) as f32,
        ((p.omega + 0.8) / 1.6).clamp(0.0, 1.0) as f32,
    ];
    assert_eq!(&st[261..266], &expect);
}

#[test]
fn components_follow_the_uncovered_cells() {
    // An empty 10 x 10 room: the robot, facing +x from the west wall, sees
    // all but its blind wedge; what is left is one component behind it.
    let mut rows = vec!["##########"];
    rows.extend(std::iter::repeat_n("#........#", 8));
    rows.push("##########");
    let model = MapModel::new(text_map(&rows), &Config::default()).unwrap();
    let w = World::new(model, Arc::new(Config::default()), &[[1.25, 2.5, 0.0]]).unwrap();
    // Nothing is seen twice yet, so everything coverable is one component.
    let comps = w.components();
    assert_eq!(comps.len(), 1);
    let c = comps[0];
    assert_eq!(c.cells, 64);
    assert!(
        (c.cx - 2.5).abs() < 1e-9 && (c.cy - 2.5).abs() < 1e-9,
        "centroid of the room"
    );
    assert_eq!(c.bbox, (1, 1, 8, 8));
    // A long thin strip lies along x: angle 0; a column along y: pi/2.
    let strip = text_map(&["##########", "#........#", "##########"]);
    let m = MapModel::new(strip, &Config::default()).unwrap();
    let w = World::new(
        m,
        Arc::new(Config {
            k: 3,
            ..Config::default()
        }),
        &[[0.75, 0.75, 0.0]],
    )
    .unwrap();
    let comps = w.components();
    assert_eq!(
        comps.len(),
        0,
        "8 cells = 2 m^2 is not above the 2 m^2 threshold"
    );
    let strip = text_map(&["############", "#..........#", "############"]);
    let m = MapModel::new(strip, &Config::default()).unwrap();
    let w = World::new(
        m,
        Arc::new(Config {
            k: 3,
            ..Config::default()
        }),
        &[[0.75, 0.75, 0.0]],
    )
    .unwrap();
    let comps = w.components();
    assert_eq!(comps.len(), 1);
    assert!(comps[0].angle.abs() < 1e-9);
    let column = text_map(&[
        "###", "#.#", "#.#", "#.#", "#.#", "#.#", "#.#", "#.#", "#.#", "#.#", "#.#", "###",
    ]);
    let m = MapModel::new(column, &Config::default()).unwrap();
    let w = World::new(
        m,
        Arc::new(Config {
            k: 3,
            ..Config::default()
        }),
        &[[0.75, 0.75, 0.0]],
    )
    .unwrap();
    assert!((w.components()[0].angle - PI / 2.0).abs() < 1e-9);
}

#[test]
fn masks_hold_and_raw_actions() {
    // Facing the west wall from 0.9 m: every forward move (at least 0.25 m
    // from rest) would bring the disc within 0.25 m of it.
    let map = text_map(&["########", "#......#", "#......#", "#......#", "########"]);
    let cfg = Config {
        action_set: ActionSet::Raw,
        ..Config::default()
    };
    let model = MapModel::new(map, &cfg).unwrap();
    let mut w = World::new(model, Arc::new(cfg), &[[0.9, 1.25, PI]]).unwrap();
    let mut mask = vec![0i8; 15];
    w.masks(&mut mask);
    assert_eq!(&mask[..5], &[0, 0, 0, 0, 0]);
    assert_eq!(mask[HOLD], 1);
    assert!(
        mask[5..10].iter().all(|&m| m == 1),
        "turning in place is always possible here"
    );
    let info = w.step(&[2]).unwrap();
    assert_eq!(info.masked, 1);
    assert_eq!(w.robots()[0].x, 0.9);
    assert!(w.step(&[15]).is_err());
    assert!(w.step(&[0, 0]).is_err());
}

#[test]
fn contacts_stop_both_robots_and_are_counted() {
    // From rest, 0.7 m/s ramps to 0.385 m in a step; 0.5 m/s to 0.33 m.
    let map = text_map(&[
        "##########",
        "#........#",
        "#........#",
        "#........#",
        "##########",
    ]);
    let cfg = Arc::new(Config {
        action_set: ActionSet::Raw,
        ..Config::default()
    });
    let model = MapModel::new(map, &cfg).unwrap();
    let mut mask = vec![0i8; 30];
    // 0.8 m apart: a robot will not drive to within two radii of where its
    // teammate stands, but the slower move still fits.
    let w = World::new(
        model.clone(),
        cfg.clone(),
        &[[1.5, 1.25, 0.0], [2.3, 1.25, PI]],
    )
    .unwrap();
    w.masks(&mut mask);
    assert_eq!((mask[4], mask[0]), (0, 1));
    // 1.0 m apart: each move is feasible alone, together they meet at the
    // eighth sub-step, so both stop after the seventh.
    let mut w = World::new(model, cfg, &[[1.5, 1.25, 0.0], [2.5, 1.25, PI]]).unwrap();
    w.masks(&mut mask);
    assert_eq!((mask[4], mask[15 + 4]), (1, 1));
    let info = w.step(&[4, 4]).unwrap();
    assert_eq!(info.contacts, 1);
    let (a, b) = (w.robots()[0], w.robots()[1]);
    assert!(b.x - a.x >= 0.5, "stopped apart: {} {}", a.x, b.x);
    assert!((a.x - (1.5 + 0.196)).abs() < 1e-9, "{}", a.x);
    assert!(a.v == 0.0 && b.v == 0.0);
    assert_eq!(Metrics::of(&w).contacts, 1);
}

#[test]
fn clones_are_independent() {
    let mut a = world(&[[3.0, 2.0, 0.0], [10.0, 3.0, 1.0]]);
    let b = a.clone();
    let counts = b.coverage().counts().to_vec();
    let poses = b.robots().to_vec();
    for _ in 0..10 {
        a.step(&[0, 0]).unwrap();
    }
    assert_eq!(b.coverage().counts(), &counts[..]);
    assert_eq!(b.robots(), &poses[..]);
    assert_ne!(a.coverage().counts(), &counts[..]);
    assert_eq!(b.steps(), 0);
}

#[test]
fn same_seed_same_episode_and_truncation() {
    let spec = || EnvSpec {
        scenario: Some("office".into()),
        max_cycles: Some(25),
        ..EnvSpec::default()
    };
    let run = |seed| {
        let mut env = Env::new(spec(), Config::default(), seed).unwrap();
        let mut rng = Rng::new(9);
        let mut trace = vec![];
        loop {
            let mut acts = vec![];
            env.world().random_actions(&mut rng, &mut acts);
            let info = env.world_mut().step(&acts).unwrap();
            trace.push((env.world().robots().to_vec(), info.clone()));
            if info.terminated || info.truncated {
                assert!(info.truncated && env.world().steps() == 25);
                break;
            }
        }
        (trace, env.world().coverage().counts().to_vec())
    };
    assert_eq!(run(4), run(4));
    assert_ne!(run(4).1, run(5).1);
}

#[test]
fn full_coverage_terminates() {
    // A small open room is covered within a few greedy steps.
    let mut rows = vec!["########"];
    rows.extend(std::iter::repeat_n("#......#", 4));
    rows.push("########");
    let model = MapModel::new(text_map(&rows), &Config::default()).unwrap();
    let mut w = World::new(model, Arc::new(Config::default()), &[[2.0, 1.5, 0.0]]).unwrap();
    let mut steps = 0;
    loop {
        let info = w.step(&[0]).unwrap();
        steps += 1;
        if info.terminated {
            break;
        }
        assert!(steps < 50, "never covered");
    }
    let m = Metrics::of(&w);
    assert_eq!(m.cpr, 1.0);
    assert_eq!(m.steps_to_full, Some(steps));
    assert!(w.step(&[0]).is_err(), "stepping past the end");
}

#[test]
fn guidance_lets_the_best_candidate_finish_the_warehouse() {
    // Action 0 alone, every step: once nothing uncovered is in sight, the
    // guide leads each robot to its own share of what is left.
    for seed in 0..3 {
        let spec = EnvSpec {
            scenario: Some("warehouse".into()),
            ..EnvSpec::default()
        };
        let mut env = Env::new(spec, Config::default(), seed).unwrap();
        loop {
            let info = env.world_mut().step(&[0, 0, 0]).unwrap();
            if info.terminated || info.truncated {
                break;
            }
        }
        let m = Metrics::of(env.world());
        assert_eq!(m.cpr, 1.0, "seed {seed}: {m:?}");
        assert!(m.steps_to_full.unwrap() < 250);
    }
}

#[test]
fn envs_share_a_map_model_only_where_it_fits() {
    let map = || scenario::build_map("warehouse", 0, None).unwrap();
    let cfg = Config::default();
    let a = MapModel::shared(map(), &cfg).unwrap();
    let b = MapModel::shared(map(), &cfg).unwrap();
    assert!(Arc::ptr_eq(&a, &b));
    let mut fast = Config::default();
    fast.robot.v_max *= 2.0;
    let c = MapModel::shared(map(), &fast).unwrap();
    assert!(!Arc::ptr_eq(&a, &c) && c.fits(&fast) && !a.fits(&fast));
    let other = MapModel::shared(scenario::build_map("open", 0, None).unwrap(), &cfg).unwrap();
    assert!(!Arc::ptr_eq(&a, &other));
}
