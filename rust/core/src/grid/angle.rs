//! Angle arithmetic shared by kinematics, sensing and drawing.

use std::f64::consts::PI;

/// Heading bins of the precomputed field-of-view masks used to score
/// candidate trajectories (the count update itself is exact).
pub const HEADING_BINS: usize = 32;

/// `a.rem_euclid(2 pi)`, without the division for angles within one turn
/// of zero (where the remainder is `a` or `a + 2 pi`, exactly as
/// `rem_euclid` computes it).
#[inline]
pub fn rem_turn(a: f64) -> f64 {
    const TURN: f64 = 2.0 * PI;
    if (0.0..TURN).contains(&a) {
        a
    } else if a > -TURN && a < 0.0 {
        a + TURN
    } else {
        a.rem_euclid(TURN)
    }
}

/// Wraps an angle into (-pi, pi].
#[inline]
pub fn wrap_pi(a: f64) -> f64 {
    let w = rem_turn(a);
    if w > PI {
        w - 2.0 * PI
    } else {
        w
    }
}

/// The heading bin that holds heading `theta`.
#[inline]
pub fn heading_bin(theta: f64) -> usize {
    let t = rem_turn(theta) / (2.0 * PI);
    // t lies in [0, 1] (or is NaN, which casts to 0): the cast through u32
    // gives the same floor as one to usize, in fewer instructions.
    ((t * HEADING_BINS as f64) as u32 as usize).min(HEADING_BINS - 1)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rem_turn_is_rem_euclid() {
        let turn = 2.0 * PI;
        for a in [
            0.0,
            -0.0,
            1e-300,
            -1e-300,
            3.0,
            -3.0,
            turn,
            -turn,
            turn - 1e-12,
            -turn + 1e-12,
            7.5,
            -7.5,
            100.0,
            f64::NAN,
        ] {
            assert_eq!(rem_turn(a).to_bits(), a.rem_euclid(turn).to_bits(), "{a}");
        }
    }
}
