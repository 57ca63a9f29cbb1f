//! Pictures of a world: text (the `ansi` render mode) and RGB frames
//! (`rgb_array`, and the videos).

use crate::grid::angle::wrap_pi;
use crate::obs::metrics::Metrics;
use crate::world::World;

/// The map as text, top row = highest y: `#` occupied, `?` unknown, a
/// blank for free cells that are not coverable, `.` for coverable cells not
/// yet seen, `1`-`9` for detection counts (`+` above 9), and an arrow per
/// robot showing its heading. A header line gives the step and coverage.
pub fn ansi(world: &World) -> String {
    let map = &world.model().map;
    let (rows, cols) = (map.rows(), map.cols());
    let counts = world.coverage().counts();
    let coverable = world.coverage().coverable();
    let mut cells: Vec<char> = (0..rows * cols)
        .map(|i| {
            let (r, c) = (i / cols, i % cols);
            match map.value(r, c) {
                crate::grid::map::OCCUPIED => '#',
                crate::grid::map::UNKNOWN => '?',
                _ if !coverable.get(r, c) => ' ',
                _ => match counts[i] {
                    0 => '.',
                    n @ 1..=9 => (b'0' + n) as char,
                    _ => '+',
                },
            }
        })
        .collect();
    const ARROWS: [char; 8] = ['→', '↗', '↑', '↖', '←', '↙', '↓', '↘'];
    for s in world.robots() {
        if let Some((r, c)) = map.cell_of(s.x, s.y) {
            let octant =
                ((wrap_pi(s.theta) / (std::f64::consts::PI / 4.0)).round() as i64).rem_euclid(8);
            cells[r * cols + c] = ARROWS[octant as usize];
        }
    }
    let m = Metrics::of(world);
    let mut out = format!(
        "step {}  cpr {:.1} %  (k = {})  k1 {:.1} %  contacts {}\n",
        m.steps,
        100.0 * m.cpr,
        world.config().k,
        100.0 * m.coverage_k1,
        m.contacts
    );
    for r in (0..rows).rev() {
        out.extend(&cells[r * cols..(r + 1) * cols]);
        out.push('\n');
    }
    out
}

/// Largest frame drawn, pixels.
pub const MAX_PIXELS: usize = 1 << 25;

/// Robot colours, in order (teams larger than this reuse them).
const ROBOT_COLOURS: [[u8; 3]; 9] = [
    [31, 119, 180],
    [255, 127, 14],
    [148, 103, 189],
    [214, 39, 40],
    [140, 86, 75],
    [227, 119, 194],
    [127, 127, 127],
    [188, 189, 34],
    [23, 190, 207],
];
const OCCUPIED_RGB: [u8; 3] = [45, 49, 58];
const UNKNOWN_RGB: [u8; 3] = [120, 120, 120];
const OUTSIDE_RGB: [u8; 3] = [236, 236, 236];
/// Coverable cells seen fewer than k times: paler to deeper orange.
const SHORT_RGB: [[u8; 3]; 2] = [[254, 232, 222], [250, 160, 110]];
/// Covered cells: paler to deeper green with the counts above k.
const COVERED_RGB: [[u8; 3]; 4] = [
    [199, 233, 192],
    [161, 217, 155],
    [116, 196, 118],
    [65, 171, 93],
];
const COMPONENT_RGB: [u8; 3] = [200, 30, 45];
/// Radius of the drawn sensor wedge, metres (the sensor reaches farther).
const WEDGE_M: f64 = 1.5;

/// What each cell colour of a frame means, for figure legends.
pub const CELL_KEY: [(&str, [u8; 3]); 9] = [
    ("obstacle", OCCUPIED_RGB),
    ("unknown", UNKNOWN_RGB),
    ("not coverable", OUTSIDE_RGB),
    ("not seen", SHORT_RGB[0]),
    ("seen, fewer than k times", SHORT_RGB[1]),
    ("covered: k", COVERED_RGB[0]),
    ("k + 1", COVERED_RGB[1]),
    ("k + 2", COVERED_RGB[2]),
    ("k + 3 or more", COVERED_RGB[3]),
];

/// The colour of robot `i`.
pub fn robot_colour(i: usize) -> [u8; 3] {
    ROBOT_COLOURS[i % ROBOT_COLOURS.len()]
}

/// An RGB frame, row-major from the top (highest y), `scale` pixels per
/// cell.
pub struct Frame {
    pub width: usize,
    pub height: usize,
    pub pixels: Vec<u8>,
}

impl Frame {
    #[inline]
    fn blend(&mut self, x: usize, y: usize, rgb: [u8; 3], alpha: f32) {
        let i = (y * self.width + x) * 3;
        for (p, &c) in self.pixels[i..i + 3].iter_mut().zip(&rgb) {
            let old = *p as f32;
            *p = (old + (c as f32 - old) * alpha).round() as u8;
        }
    }

    fn fill_rect(&mut self, x0: usize, y0: usize, x1: usize, y1: usize, rgb: [u8; 3]) {
        for y in y0..y1.min(self.height) {
            for x in x0..x1.min(self.width) {
                let i = (y * self.width + x) * 3;
                self.pixels[i..i + 3].copy_from_slice(&rgb);
            }
        }
    }
}

/// Cell colour: obstacles, unknown, outside the coverable set, or the
/// detection count against k.
fn cell_rgb(value: u8, coverable: bool, count: u8, k: u8) -> [u8; 3] {
    match value {
        crate::grid::map::OCCUPIED => OCCUPIED_RGB,
        crate::grid::map::UNKNOWN => UNKNOWN_RGB,
        _ if !coverable => OUTSIDE_RGB,
        _ if count < k => SHORT_RGB[(count > 0) as usize],
        _ => COVERED_RGB[((count - k) as usize).min(COVERED_RGB.len() - 1)],
    }
}

/// The world as a picture: occupancy, detection counts as heat colours,
/// every robot's swept cells in its colour, the uncovered components'
/// bounding boxes, and each robot as a disc with a heading tick inside a
/// short wedge of its sensor's field of view.
pub fn rgb(world: &World, scale: usize) -> crate::error::Result<Frame> {
    let model = world.model();
    let map = &model.map;
    let (rows, cols) = (map.rows(), map.cols());
    let s = scale.max(1);
    let pixels = (rows * s)
        .checked_mul(cols * s)
        .filter(|&p| p <= MAX_PIXELS);
    if pixels.is_none() {
        return Err(crate::error::Error::Config(format!(
            "a {rows} x {cols} map at {s} pixels per cell is larger than {MAX_PIXELS} pixels; use a smaller render_scale"
        )));
    }
    let mut f = Frame {
        width: cols * s,
        height: rows * s,
        pixels: vec![0; cols * s * rows * s * 3],
    };
    let counts = world.coverage().counts();
    let coverable = world.coverage().coverable();
    let k = world.config().k;
    for r in 0..rows {
        let y0 = (rows - 1 - r) * s;
        for c in 0..cols {
            let rgb = cell_rgb(
                map.value(r, c),
                coverable.get(r, c),
                counts[r * cols + c],
                k,
            );
            f.fill_rect(c * s, y0, (c + 1) * s, y0 + s, rgb);
        }
    }
    // Trails: the cells each robot has swept, tinted with its colour.
    for (i, swept) in world.swept().iter().enumerate() {
        let colour = robot_colour(i);
        swept.for_each(|r, c| {
            let (x0, y0) = (c * s, (rows - 1 - r) * s);
            for y in y0..y0 + s {
                for x in x0..x0 + s {
                    f.blend(x, y, colour, 0.35);
                }
            }
        });
    }
    for comp in world.components() {
        let (r0, c0, r1, c1) = comp.bbox;
        let (x0, x1) = (c0 * s, (c1 + 1) * s - 1);
        let (y0, y1) = ((rows - 1 - r1) * s, (rows - r0) * s - 1);
        for x in x0..=x1 {
            f.blend(x, y0, COMPONENT_RGB, 1.0);
            f.blend(x, y1, COMPONENT_RGB, 1.0);
        }
        for y in y0..=y1 {
            f.blend(x0, y, COMPONENT_RGB, 1.0);
            f.blend(x1, y, COMPONENT_RGB, 1.0);
        }
    }
    let px_per_m = s as f64 / map.resolution();
    let half_fov = world.config().fov_deg.to_radians() / 2.0;
    for (i, robot) in world.robots().iter().enumerate() {
        let colour = robot_colour(i);
        // Pixel centre of the robot; y grows downward in the image.
        let cx = (robot.x - map.origin()[0]) * px_per_m;
        let cy = f.height as f64 - (robot.y - map.origin()[1]) * px_per_m;
        let wedge = WEDGE_M * px_per_m;
        let disc = (model.radius * px_per_m).max(4.5);
        let span = wedge.max(disc).ceil() as i64 + 1;
        for dy in -span..=span {
            for dx in -span..=span {
                let (x, y) = (cx.floor() as i64 + dx, cy.floor() as i64 + dy);
                if x < 0 || y < 0 || x >= f.width as i64 || y >= f.height as i64 {
                    continue;
                }
                let (ox, oy) = (x as f64 + 0.5 - cx, cy - (y as f64 + 0.5));
                let d = ox.hypot(oy);
                let (x, y) = (x as usize, y as usize);
                if d <= disc {
                    f.blend(x, y, colour, 1.0);
                } else if d <= wedge && wrap_pi(oy.atan2(ox) - robot.theta).abs() <= half_fov {
                    f.blend(x, y, colour, 0.18);
                }
            }
        }
        // Heading tick from the centre to the rim, in white.
        let steps = (disc * 2.0).ceil() as usize;
        for t in 0..=steps {
            let a = disc * t as f64 / steps as f64;
            let (x, y) = (cx + a * robot.theta.cos(), cy - a * robot.theta.sin());
            if x >= 0.0 && y >= 0.0 && (x as usize) < f.width && (y as usize) < f.height {
                f.blend(x as usize, y as usize, [255, 255, 255], 1.0);
            }
        }
    }
    Ok(f)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Config;
    use crate::episode::env::{Env, EnvSpec};

    #[test]
    fn frames_draw_walls_robots_and_counts() {
        let spec = EnvSpec {
            scenario: Some("warehouse".into()),
            ..EnvSpec::default()
        };
        let env = Env::new(spec, Config::default(), 1).unwrap();
        let f = rgb(env.world(), 4).unwrap();
        assert_eq!(
            (f.width, f.height, f.pixels.len()),
            (160, 160, 160 * 160 * 3)
        );
        // The top-left pixel is the outer wall.
        assert_eq!(&f.pixels[..3], &OCCUPIED_RGB);
        // Each robot's centre pixel is in its colour (or the white tick).
        for (i, r) in env.world().robots().iter().enumerate() {
            let (x, y) = (
                (r.x / 0.5 * 4.0) as usize,
                160 - 1 - (r.y / 0.5 * 4.0) as usize,
            );
            let px = &f.pixels[(y * 160 + x) * 3..][..3];
            assert!(
                px == robot_colour(i) || px == [255, 255, 255],
                "robot {i}: {px:?}"
            );
        }
    }
}
