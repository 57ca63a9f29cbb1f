//! The fixed-length state: 256 + 5N + 15 floats, every one in [0, 1].
//!
//! | slice | content |
//! |---|---|
//! | 0..256 | 16 x 16 heatmap, row-major from the lower-left block: mean over the block's coverable cells of min(count, 5) / 5; 1.0 for a block without coverable cells |
//! | 256..256+5N | per robot (x - ox) / width, (y - oy) / height, theta mod 2 pi / 2 pi, v / v_max, (omega + omega_max) / (2 omega_max) |
//! | last 15 | up to 5 uncovered components (4-connected coverable cells with count < k, area > 2 m^2), largest first: centroid x, y over the map size, and major-axis angle mod pi / pi; zeros where absent |
//!
//! An agent's observation puts its own pose block first and the others
//! after in index order; the state keeps robot 0 first.

use std::f64::consts::PI;

use crate::world::model::HEATMAP;
use crate::world::World;

pub const HEAT_LEN: usize = HEATMAP * HEATMAP;
pub const POSE_LEN: usize = 5;
pub const MAX_COMPONENTS: usize = 5;
pub const COMPONENT_LEN: usize = 3;

/// Length of one observation for `n` robots.
pub fn obs_len(n: usize) -> usize {
    HEAT_LEN + POSE_LEN * n + MAX_COMPONENTS * COMPONENT_LEN
}

/// The parts every agent's observation shares.
struct Shared {
    heat: [f32; HEAT_LEN],
    comps: [f32; MAX_COMPONENTS * COMPONENT_LEN],
}

fn shared(world: &World) -> Shared {
    let mut heat = [0f32; HEAT_LEN];
    let values = world.coverage().heatmap();
    debug_assert_eq!(values.len(), HEAT_LEN);
    for (h, v) in heat.iter_mut().zip(values) {
        *h = v;
    }
    let map = &world.model().map;
    let (ox, oy) = (map.origin()[0], map.origin()[1]);
    let mut comps = [0f32; MAX_COMPONENTS * COMPONENT_LEN];
    for (slot, c) in comps
        .chunks_exact_mut(COMPONENT_LEN)
        .zip(world.components())
    {
        slot[0] = ((c.cx - ox) / map.width()) as f32;
        slot[1] = ((c.cy - oy) / map.height()) as f32;
        slot[2] = (c.angle / PI) as f32;
    }
    Shared { heat, comps }
}

fn write_pose(world: &World, i: usize, out: &mut [f32]) {
    let map = &world.model().map;
    let p = &world.config().robot;
    let s = &world.robots()[i];
    let unit = |v: f64| v.clamp(0.0, 1.0) as f32;
    out[0] = unit((s.x - map.origin()[0]) / map.width());
    out[1] = unit((s.y - map.origin()[1]) / map.height());
    out[2] = unit(crate::grid::angle::rem_turn(s.theta) / (2.0 * PI));
    out[3] = unit(s.v / p.v_max);
    out[4] = unit((s.omega + p.omega_max) / (2.0 * p.omega_max));
}

/// Writes the observation of every robot (ego first), `n` rows of
/// `obs_len(n)`.
pub fn observations(world: &World, out: &mut [f32]) {
    let n = world.n_robots();
    let len = obs_len(n);
    let sh = shared(world);
    for (ego, row) in out.chunks_exact_mut(len).enumerate().take(n) {
        write(world, &sh, ego, row);
    }
}

/// Writes the state (robot 0 first), `obs_len(n)` floats.
pub fn state(world: &World, out: &mut [f32]) {
    let sh = shared(world);
    write(world, &sh, usize::MAX, out);
}

fn write(world: &World, sh: &Shared, ego: usize, out: &mut [f32]) {
    let n = world.n_robots();
    out[..HEAT_LEN].copy_from_slice(&sh.heat);
    let order = (ego < n)
        .then_some(ego)
        .into_iter()
        .chain((0..n).filter(|&i| i != ego));
    for (slot, i) in order.enumerate() {
        let at = HEAT_LEN + POSE_LEN * slot;
        write_pose(world, i, &mut out[at..at + POSE_LEN]);
    }
    out[HEAT_LEN + POSE_LEN * n..].copy_from_slice(&sh.comps);
}
