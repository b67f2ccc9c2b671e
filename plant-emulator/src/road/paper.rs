//! The paper's road: a sequence of bumps, left and right tracks apart, so the car heaves,
//! pitches and rolls.
//!
//! The printed formula is damaged; the reading used here: each bump is
//! z = (A/2)(1 − cos 8πt), so its peak equals A, matching the paper's "the maximum
//! displacement of the road profile is 0.15 m". Left track: A = 0.10 m on 1 ≤ t ≤ 2 and
//! 9 ≤ t ≤ 10, A = 0.15 m on 15 ≤ t ≤ 16 and 17 ≤ t ≤ 18. Right track: A = 0.10 m on
//! 3 ≤ t ≤ 4 and 7 ≤ t ≤ 8, A = 0.15 m on 13 ≤ t ≤ 14 and 20 ≤ t ≤ 21. 24 s in all.

use super::TrackPair;

/// Run length of the paper's simulations, s.
pub const DURATION: f64 = 24.0;

const A: f64 = 0.10;
const B: f64 = 0.15;
const LEFT: [(f64, f64, f64); 4] = [
    (1.0, 2.0, A),
    (9.0, 10.0, A),
    (15.0, 16.0, B),
    (17.0, 18.0, B),
];
const RIGHT: [(f64, f64, f64); 4] = [
    (3.0, 4.0, A),
    (7.0, 8.0, A),
    (13.0, 14.0, B),
    (20.0, 21.0, B),
];

fn track(intervals: &[(f64, f64, f64)], t: f64) -> f64 {
    intervals
        .iter()
        .find(|(from, to, _)| (*from..=*to).contains(&t))
        .map_or(0.0, |(_, _, amplitude)| {
            0.5 * amplitude * (1.0 - (8.0 * std::f64::consts::PI * t).cos())
        })
}

/// The paper's bump sequence at the front axle.
#[derive(Debug, Clone, Copy)]
pub struct PaperBumps;

impl TrackPair for PaperBumps {
    fn at(&self, t: f64) -> (f64, f64) {
        (track(&LEFT, t), track(&RIGHT, t))
    }
}
