//! Checks of the sensing layer against independent references.

use std::f64::consts::PI;
use std::sync::Arc;

use super::footprint::*;
use super::geometry::*;
use super::in_sight::*;
use super::visibility::*;
use crate::grid::angle::{wrap_pi, HEADING_BINS};
use crate::grid::bits::GridBits;
use crate::grid::map::Map;
use crate::grid::map::{FREE, OCCUPIED};

/// Independent reference: the closed cell square around (i, j) meets the
/// segment from `origin` (see `sub_origin`) to the centre of cell (dc, dr),
/// decided with integer orientation tests in units of 1 / 6 cell.
fn segment_meets_cell(origin: (i64, i64), dr: i64, dc: i64, i: i64, j: i64) -> bool {
    let unit = 2 * SUBS as i64;
    let (ay, ax) = origin;
    let (ex, ey) = (unit * dc, unit * dr);
    let h = unit / 2;
    let (x0, x1, y0, y1) = (unit * i - h, unit * i + h, unit * j - h, unit * j + h);
    if ex.max(ax) < x0 || ex.min(ax) > x1 || ey.max(ay) < y0 || ey.min(ay) > y1 {
        return false;
    }
    let side = |x: i64, y: i64| ((ex - ax) * (y - ay) - (ey - ay) * (x - ax)).signum();
    let s = [side(x0, y0), side(x1, y0), side(x0, y1), side(x1, y1)];
    !(s.iter().all(|&v| v > 0) || s.iter().all(|&v| v < 0))
}

#[test]
fn supercover_matches_exact_intersection_from_every_sub_cell() {
    for sub in 0..SUBS * SUBS {
        let origin = sub_origin(sub);
        for dr in -9i32..=9 {
            for dc in -9i32..=9 {
                if (dr, dc) == (0, 0) {
                    continue;
                }
                let mut walked: Vec<_> = segment_cells(origin, dr, dc);
                walked.sort();
                let mut exact = vec![];
                for j in -9..=9 {
                    for i in -9..=9 {
                        if (j, i) != (0, 0)
                            && (j, i) != (dr, dc)
                            && segment_meets_cell(origin, dr as i64, dc as i64, i as i64, j as i64)
                        {
                            exact.push((j, i));
                        }
                    }
                }
                exact.sort();
                assert_eq!(walked, exact, "sub-cell {sub}, offset ({dr}, {dc})");
            }
        }
    }
}

#[test]
fn hand_checked_segments() {
    let centre = sub_origin(CENTRE_SUB);
    assert_eq!(centre, (0, 0));
    assert_eq!(segment_cells(centre, 0, 3), vec![(0, 1), (0, 2)]);
    // Through the corner between (0, 1) and (1, 0).
    assert_eq!(segment_cells(centre, 1, 1), vec![(0, 1), (1, 0)]);
    assert_eq!(segment_cells(centre, 1, 2), vec![(0, 1), (1, 1)]);
    assert_eq!(segment_cells(centre, 0, 1), vec![]);
    // From the lower-left sub-cell (a third of a cell down and left) the
    // segment to (1, 1) runs through the corner too; to (2, 1) it passes
    // left of the corner at (0.5, 0.5), through (1, 0).
    assert_eq!(sub_origin(0), (-2, -2));
    assert_eq!(segment_cells(sub_origin(0), 1, 1), vec![(0, 1), (1, 0)]);
    assert_eq!(segment_cells(sub_origin(0), 2, 1), vec![(1, 0), (1, 1)]);
}

fn grid(rows: &[&str]) -> Map {
    // Text rows top (highest y) first; '#' occupied.
    let (h, w) = (rows.len(), rows[0].len());
    let mut g = vec![FREE; h * w];
    for (i, line) in rows.iter().enumerate() {
        for (c, ch) in line.chars().enumerate() {
            if ch == '#' {
                g[(h - 1 - i) * w + c] = OCCUPIED;
            }
        }
    }
    Map::new(h, w, g, 1.0, [0.0; 3]).unwrap()
}

fn blocked_of(map: &Map) -> GridBits {
    let mut bits = GridBits::new(map.rows(), map.cols());
    for r in 0..map.rows() {
        for c in 0..map.cols() {
            if map.blocks(r, c) {
                bits.set(r, c);
            }
        }
    }
    bits
}

/// What a sensor of `range` cells and `fov` degrees at the centre of cell
/// (r, c) sees over headings [lo, hi].
fn seen(
    map: &Map,
    range: f64,
    fov: f64,
    r: usize,
    c: usize,
    lo: f64,
    hi: f64,
) -> Vec<(usize, usize)> {
    let views = Arc::new(Sight::new(range, fov));
    let geo = &views[CENTRE_SUB];
    let vis = Visibility::build(&blocked_of(map), views.clone()).unwrap();
    let mut w = vec![0; geo.window_len()];
    geo.clear_blind(
        vis.window(map.cols(), r, c, CENTRE_SUB).unwrap(),
        lo,
        hi,
        &mut w,
    );
    let mut out = GridBits::new(map.rows(), map.cols());
    or_window(geo, &w, r, c, &mut out);
    let mut v = vec![];
    out.for_each(|r, c| v.push((r, c)));
    v
}

#[test]
fn wall_hides_what_is_behind_it() {
    // Viewer at row 1, col 0; a wall at col 2 of rows 0..=2.
    let map = grid(&["..#..", "..#..", "..#.."]);
    let v = seen(&map, 10.0, 360.0, 1, 0, 0.0, 0.0);
    assert!(v.contains(&(1, 2)), "the wall's face is seen");
    assert!(!v.contains(&(1, 3)) && !v.contains(&(0, 4)) && !v.contains(&(2, 3)));
    assert!(v.contains(&(0, 1)) && v.contains(&(2, 1)));
}

#[test]
fn diagonal_walls_are_solid_and_range_holds() {
    let map = grid(&["...", ".#.", "#.."]);
    // Row 0 is the bottom row "#..".
    let v = seen(&map, 10.0, 360.0, 0, 1, 0.0, 0.0);
    // (1, 0) sits past the corner between (0, 0) '#' and (1, 1) '#'.
    assert!(!v.contains(&(1, 0)));
    let v = seen(&map, 1.0, 360.0, 0, 1, 0.0, 0.0);
    assert!(v.contains(&(0, 2)));
    assert!(
        !v.contains(&(1, 2)),
        "diagonal neighbour lies beyond range 1"
    );
}

#[test]
fn field_of_view_is_centred_on_heading() {
    let map = grid(&["........."; 9]);
    // Heading +x: the blind wedge is the 90 degrees around -x.
    let v = seen(&map, 10.0, 270.0, 4, 4, 0.0, 0.0);
    assert!(v.contains(&(4, 8)) && v.contains(&(8, 4)) && v.contains(&(0, 4)));
    assert!(!v.contains(&(4, 0)) && !v.contains(&(5, 0)));
    // Exactly 135 degrees is inside the field of view.
    assert!(v.contains(&(8, 0)) && v.contains(&(0, 0)));
    // A sweep of headings widens the view.
    let v = seen(&map, 10.0, 270.0, 4, 4, 0.0, PI / 4.0);
    assert!(v.contains(&(5, 0)) && !v.contains(&(3, 0)));
}

#[test]
fn footprint_disc() {
    let map = grid(&["....", "....", "...."]);
    let mut cells = vec![];
    footprint_cells(&map, 1.0, 1.0, 0.25, |r, c| cells.push((r, c)));
    assert_eq!(cells, vec![(0, 0), (0, 1), (1, 0), (1, 1)]);
    cells.clear();
    footprint_cells(&map, 1.5, 1.5, 0.25, |r, c| cells.push((r, c)));
    assert_eq!(cells, vec![(1, 1)]);
}

#[test]
fn partition_near_is_partition_point() {
    let mut rng = crate::rng::Rng::new(3);
    for _ in 0..200 {
        let mut v: Vec<u32> = (0..rng.below(40)).map(|_| rng.below(30) as u32).collect();
        v.sort();
        for _ in 0..10 {
            let (t, guess) = (rng.below(32) as u32, rng.below(v.len() + 3));
            assert_eq!(
                partition_near(&v, guess, |&x| x < t),
                v.partition_point(|&x| x < t)
            );
        }
    }
}

/// Every cell of the window: the disc and the centre.
fn full_window(geo: &Geometry) -> Vec<u64> {
    let mut w = vec![0; geo.window_len()];
    geo.set_bit(&mut w, 0, 0);
    for o in &geo.offsets {
        geo.set_bit(&mut w, o.dr, o.dc);
    }
    w
}

#[test]
fn clear_blind_removes_exactly_the_open_wedge() {
    let mut rng = crate::rng::Rng::new(7);
    for (range, fov) in [
        (10.0, 270.0),
        (20.0, 270.0),
        (4.2, 120.0),
        (40.0, 200.0),
        (3.0, 360.0),
    ] {
        for sub in [CENTRE_SUB, 0, 5] {
            let geo = Geometry::viewed_from(range, fov, sub);
            let full = full_window(&geo);
            let mut out = vec![0; geo.window_len()];
            for k in 0..400 {
                // Random sweeps, some landing on offset angles and on pi.
                let lo = match k % 4 {
                    0 => geo.offsets[rng.below(geo.offsets.len())].angle - geo.half_fov,
                    1 => PI - geo.half_fov,
                    _ => rng.uniform(-PI, PI),
                };
                let hi = lo
                    + if k % 3 == 0 {
                        0.0
                    } else {
                        rng.uniform(0.0, 1.5)
                    };
                geo.clear_blind(&full, lo, hi, &mut out);
                let blind = 2.0 * PI - 2.0 * geo.half_fov - (hi - lo);
                let start = wrap_pi(hi + geo.half_fov);
                let end = start + blind;
                let mut want = full.clone();
                for o in &geo.offsets {
                    let hidden = blind > 0.0
                        && if end > PI {
                            o.angle > start || o.angle < end - 2.0 * PI
                        } else {
                            o.angle > start && o.angle < end
                        };
                    if hidden {
                        want[o.word as usize] &= !(1u64 << o.bit);
                    }
                }
                assert_eq!(
                    out, want,
                    "sub-cell {sub}, range {range}, fov {fov}, [{lo}, {hi}]"
                );
            }
        }
    }
}

#[test]
fn in_sight_counts_match_a_cell_by_cell_count() {
    let mut rng = crate::rng::Rng::new(9);
    // Packed (one word a row both sides) and wide (two-word windows or rows).
    for (range, rows, cols) in [
        (10.0, 40, 40),
        (20.0, 30, 64),
        (10.0, 40, 100),
        (40.0, 50, 50),
    ] {
        let sub = rng.below(SUBS * SUBS);
        let geo = Geometry::viewed_from(range, 270.0, sub);
        let (oy, ox) = (geo.origin.0 as f64 / 6.0, geo.origin.1 as f64 / 6.0);
        let mut weights = GridBits::new(rows, cols);
        for r in 0..rows {
            for c in 0..cols {
                if rng.below(3) == 0 {
                    weights.set(r, c);
                }
            }
        }
        for _ in 0..30 {
            let (r, c) = (rng.below(rows), rng.below(cols));
            let mut window = vec![0; geo.window_len()];
            let kept: Vec<(i16, i16)> = std::iter::once((0, 0))
                .chain(geo.offsets.iter().map(|o| (o.dr, o.dc)))
                .filter(|_| rng.below(4) != 0)
                .collect();
            for &(dr, dc) in &kept {
                geo.set_bit(&mut window, dr, dc);
            }
            let mut packed = [0; 64];
            let sight = InSight::new(&geo, &window, r, c, &weights, None, &mut packed);
            for bin in 0..HEADING_BINS {
                let heading = (bin as f64 + 0.5) * 2.0 * PI / HEADING_BINS as f64;
                let want = kept
                    .iter()
                    .filter(|&&(dr, dc)| {
                        let (tr, tc) = (r as isize + dr as isize, c as isize + dc as isize);
                        let in_view = (dr, dc) == (0, 0)
                            || wrap_pi((dr as f64 - oy).atan2(dc as f64 - ox) - heading).abs()
                                <= geo.half_fov;
                        in_view
                            && (0..rows as isize).contains(&tr)
                            && (0..cols as isize).contains(&tc)
                            && weights.get(tr as usize, tc as usize)
                    })
                    .count() as u32;
                assert_eq!(
                    sight.count(&geo, bin),
                    want,
                    "range {range}, sub-cell {sub}, cell ({r}, {c}), bin {bin}"
                );
            }
        }
    }
}

#[test]
fn footprint_rows_match_a_cell_by_cell_test() {
    let mut rng = crate::rng::Rng::new(13);
    for (res, origin) in [
        (0.5, [0.0, 0.0, 0.0]),
        (0.3, [-1.1, 0.7, 0.0]),
        (0.05, [2.0, -3.0, 0.0]),
    ] {
        let map = Map::new(12, 15, vec![FREE; 180], res, origin).unwrap();
        let (w, h) = (map.width(), map.height());
        for _ in 0..300 {
            let x = origin[0] + rng.uniform(-0.2 * w, 1.2 * w);
            let y = origin[1] + rng.uniform(-0.2 * h, 1.2 * h);
            let radius = rng.uniform(0.01, 1.5 * res);
            let mut got = vec![];
            footprint_rows(&map, x, y, radius, |r, c0, c1| {
                got.extend((c0..=c1).map(|c| (r, c)))
            });
            let mut want = vec![];
            for r in 0..map.rows() {
                for c in 0..map.cols() {
                    let (cx0, cy0) = (origin[0] + c as f64 * res, origin[1] + r as f64 * res);
                    let dx = (cx0 - x).max(0.0).max(x - (cx0 + res));
                    let dy = (cy0 - y).max(0.0).max(y - (cy0 + res));
                    if dx * dx + dy * dy < radius * radius {
                        want.push((r, c));
                    }
                }
            }
            assert_eq!(got, want, "({x}, {y}), radius {radius}, resolution {res}");
        }
    }
}

#[test]
fn robust_windows_and_seers_agree_with_the_sub_cell_views() {
    let map = grid(&[
        "..........",
        "..#....#..",
        "..#..###..",
        "......#...",
        ".##.......",
        "....#..#..",
    ]);
    let views = Arc::new(Sight::new(6.0, 360.0));
    let geo = &views[CENTRE_SUB];
    let vis = Visibility::build(&blocked_of(&map), views.clone()).unwrap();
    let cols = map.cols();
    let has = |w: &[u64], dr: i16, dc: i16| {
        let (i, m) = geo.bit(dr, dc);
        w[i] & m != 0
    };
    let rad = geo.radius as i16;
    let mut partial = 0;
    for r in 0..map.rows() {
        for c in 0..cols {
            let Some(robust) = vis.robust(cols, r, c) else {
                continue;
            };
            for dr in -rad..=rad {
                for dc in -rad..=rad {
                    let seen = (0..SUBS * SUBS)
                        .filter(|&s| has(vis.window(cols, r, c, s).unwrap(), dr, dc))
                        .count();
                    assert_eq!(
                        has(robust, dr, dc),
                        seen == SUBS * SUBS,
                        "({r}, {c}) + ({dr}, {dc})"
                    );
                    partial += usize::from(seen > 0 && seen < SUBS * SUBS);
                    // Seers: (r, c) is in the robust window of (r, c) + (dr, dc).
                    let (sr, sc) = (r as i16 + dr, c as i16 + dc);
                    let on_map =
                        sr >= 0 && sc >= 0 && (sr as usize) < map.rows() && (sc as usize) < cols;
                    let sees_back = on_map
                        && vis
                            .robust(cols, sr as usize, sc as usize)
                            .is_some_and(|w| has(w, -dr, -dc));
                    assert_eq!(has(vis.seers(cols, r, c).unwrap(), dr, dc), sees_back);
                }
            }
        }
    }
    assert!(
        partial > 0,
        "some offsets are seen from some sub-cells only"
    );
}

#[test]
fn sub_cell_windows_are_the_sight_lines_that_no_blocked_cell_cuts() {
    // Random maps, sparse to dense, with viewpoints along every edge; a
    // range past 32 cells puts two words in a window row. Every window
    // must hold exactly the viewpoint's cell and the offsets in the
    // sub-cell's range, on the map, whose lines enter no blocked cell.
    let mut seed = 0x2545_f491_4f6c_dd1du64;
    let mut next = move || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        seed
    };
    for (rows, cols, density, range, stride) in [
        (9, 13, 0.3, 4.0, 1),
        (23, 17, 0.15, 6.5, 1),
        (12, 40, 0.45, 9.0, 1),
        (21, 83, 0.03, 33.0, 7),
    ] {
        let text: Vec<String> = (0..rows)
            .map(|_| {
                (0..cols)
                    .map(|_| {
                        if next() % 1000 < (density * 1000.0) as u64 {
                            '#'
                        } else {
                            '.'
                        }
                    })
                    .collect()
            })
            .collect();
        let map = grid(&text.iter().map(String::as_str).collect::<Vec<_>>());
        let sight = Arc::new(Sight::new(range, 270.0));
        let vis = Visibility::build(&blocked_of(&map), sight.clone()).unwrap();
        let mut checked = 0;
        for r in 0..rows {
            for c in 0..cols {
                if map.blocks(r, c) || (r * cols + c) % stride != 0 {
                    continue;
                }
                let mut in_all = vec![u64::MAX; sight[0].window_len()];
                for (s, geo) in sight.iter().enumerate() {
                    let mut want = vec![0u64; geo.window_len()];
                    geo.set_bit(&mut want, 0, 0);
                    for (j, o) in geo.offsets.iter().enumerate() {
                        let (tr, tc) = (r as i32 + o.dr as i32, c as i32 + o.dc as i32);
                        let on_map = tr >= 0 && tc >= 0 && tr < rows as i32 && tc < cols as i32;
                        let clear = || {
                            geo.line(j).iter().all(|&(dr, dc)| {
                                let (lr, lc) = (r as i32 + dr as i32, c as i32 + dc as i32);
                                !map.blocks(lr as usize, lc as usize)
                            })
                        };
                        if on_map && clear() {
                            geo.set_bit(&mut want, o.dr, o.dc);
                        }
                    }
                    let got = vis.window(cols, r, c, s).unwrap();
                    assert_eq!(
                        got,
                        &want[..],
                        "{rows} x {cols}, range {range}: ({r}, {c}), sub {s}"
                    );
                    for (a, b) in in_all.iter_mut().zip(&want) {
                        *a &= b;
                    }
                }
                let robust = vis.robust(cols, r, c).unwrap();
                assert_eq!(robust, &in_all[..], "robust, {rows} x {cols}: ({r}, {c})");
                // Seers: the cells whose robust window holds this one.
                let geo = &sight[CENTRE_SUB];
                let rad = geo.radius as i32;
                let mut seers = vec![0u64; geo.window_len()];
                for dr in -rad..=rad {
                    for dc in -rad..=rad {
                        let (sr, sc) = (r as i32 + dr, c as i32 + dc);
                        if sr < 0 || sc < 0 || sr >= rows as i32 || sc >= cols as i32 {
                            continue;
                        }
                        let sees = vis.robust(cols, sr as usize, sc as usize).is_some_and(|w| {
                            let (i, m) = geo.bit(-dr as i16, -dc as i16);
                            w[i] & m != 0
                        });
                        if sees {
                            geo.set_bit(&mut seers, dr as i16, dc as i16);
                        }
                    }
                }
                assert_eq!(
                    vis.seers(cols, r, c).unwrap(),
                    &seers[..],
                    "seers: ({r}, {c})"
                );
                checked += 1;
            }
        }
        assert!(checked > 10, "{rows} x {cols}: {checked} cells checked");
    }
}
