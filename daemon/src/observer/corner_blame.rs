//! Which of a corner's two sensors broke its kinematic relation ([`super::parity`]): the ride
//! height and the hub accelerometer move the corner's residual in the same direction, but
//! not with the same shape in time. From a fault's start t0, a ride height's gain error ε
//! adds ε times its reading's second difference (at first ε times the reading itself, a
//! jump), and its bias b adds b's second difference; a hub's gain error adds ε times its
//! readings' triangle sum and its bias b times the triangle's area, both growing from zero
//! as the triangle fills. Each of the four is fitted (least squares, the start scanned over
//! the recent cycles) to the residual of those cycles, and the sensor whose fault leaves
//! less is the one to blame.

/// Cycles of residual the fits are scored on.
const WINDOW: usize = 60;

/// The sensor of a corner to blame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Blame {
    /// The ride height.
    RideHeight,
    /// The hub accelerometer.
    Hub,
}

#[derive(Debug, Clone, Copy, Default)]
struct Entry {
    ride: [f64; 4],
    hub: [f64; 4],
    residual: [f64; 4],
}

/// The corners' recent averaged readings and residuals.
#[derive(Debug, Clone)]
pub struct CornerHistory {
    n: usize,
    dt: f64,
    entries: Vec<Entry>,
    next: usize,
    filled: usize,
}

/// Least squares of one residual on each of two regressors, accumulated.
#[derive(Debug, Clone, Copy, Default)]
struct Fit {
    aa: f64,
    ab: f64,
    bb: f64,
    ar: f64,
    br: f64,
    rr: f64,
}

impl Fit {
    fn add(&mut self, a: f64, b: f64, r: f64) {
        self.aa += a * a;
        self.ab += a * b;
        self.bb += b * b;
        self.ar += a * r;
        self.br += b * r;
        self.rr += r * r;
    }

    /// What the better of the two leaves of Σ r², each fitted alone: one fault is a gain
    /// error or a bias, not both (together they would fit any smooth growth).
    fn left(&self) -> f64 {
        let alone = |xx: f64, xr: f64| if xx > 0.0 { xr * xr / xx } else { 0.0 };
        let explained = alone(self.aa, self.ar).max(alone(self.bb, self.br));
        (self.rr - explained).max(0.0)
    }
}

impl CornerHistory {
    /// For the parity test's stretches of `n` cycles of `dt`.
    pub fn new(n: usize, dt: f64) -> Self {
        let n = n.max(1);
        CornerHistory {
            n,
            dt,
            entries: vec![Entry::default(); WINDOW + 2 * n + 1],
            next: 0,
            filled: 0,
        }
    }

    /// Forgets every cycle.
    pub fn restart(&mut self) {
        self.next = 0;
        self.filled = 0;
    }

    /// One cycle's averaged ride heights and hub accelerations and the corners' residuals
    /// (less their slow means).
    pub fn push(&mut self, ride: [f64; 4], hub: [f64; 4], residual: [f64; 4]) {
        let len = self.entries.len();
        self.entries[self.next] = Entry {
            ride,
            hub,
            residual,
        };
        self.next = (self.next + 1) % len;
        self.filled = (self.filled + 1).min(len);
    }

    /// The entry `lag` cycles ago (0: the last pushed).
    fn ago(&self, lag: usize) -> &Entry {
        let len = self.entries.len();
        &self.entries[(self.next + len - 1 - lag) % len]
    }

    /// Which sensor of `corner` explains its residual over the last cycles better; `None`
    /// until the history is full.
    pub fn blame(&self, corner: usize) -> Option<Blame> {
        self.fits(corner).map(|(ride, hub)| {
            if ride < hub {
                Blame::RideHeight
            } else {
                Blame::Hub
            }
        })
    }

    /// What a ride height's fault and a hub's, each at its best, leave of `corner`'s
    /// residual over the last cycles (m²); `None` until the history is full.
    pub fn fits(&self, corner: usize) -> Option<(f64, f64)> {
        if self.filled < self.entries.len() || corner >= 4 {
            return None;
        }
        let (n, dt2) = (self.n, self.dt * self.dt);
        let mut best = (f64::INFINITY, f64::INFINITY);
        // t0 from WINDOW cycles ago to the last few: t0's lag, oldest first.
        for start in 3..WINDOW {
            let mut ride = Fit::default();
            let mut hub = Fit::default();
            // The hub's triangle sums of readings (gain) and of ones (bias) from t0, run
            // forward: each cycle adds the last stretch's sum and takes the one before's.
            let (mut tri_a, mut recent_a, mut older_a) = (0.0, 0.0, 0.0);
            let (mut tri_1, mut recent_1, mut older_1) = (0.0, 0.0, 0.0);
            let mut pre_start = 0.0;
            for lag in (0..WINDOW).rev() {
                let e = self.ago(lag);
                let r = e.residual[corner];
                if lag > start {
                    pre_start += r * r;
                    continue;
                }
                // Cycles since t0.
                let since = start - lag;
                let value = |back: usize| -> f64 {
                    if back <= since {
                        self.ago(lag + back).ride[corner]
                    } else {
                        0.0
                    }
                };
                let one = |back: usize| -> f64 {
                    if back <= since {
                        1.0
                    } else {
                        0.0
                    }
                };
                let ride_gain = value(0) - 2.0 * value(n) + value(2 * n);
                let ride_bias = one(0) - 2.0 * one(n) + one(2 * n);
                let hub_of = |back: usize| -> f64 {
                    if back <= since {
                        self.ago(lag + back).hub[corner]
                    } else {
                        0.0
                    }
                };
                // The triangle leaves the cycle's own reading out: sums of the cycles before.
                if since > 0 {
                    tri_a += recent_a - older_a;
                    tri_1 += recent_1 - older_1;
                }
                recent_a += hub_of(0) - hub_of(n);
                older_a += hub_of(n) - hub_of(2 * n);
                recent_1 += one(0) - one(n);
                older_1 += one(n) - one(2 * n);
                ride.add(ride_gain, ride_bias, r);
                hub.add(dt2 * tri_a, dt2 * tri_1, r);
            }
            best.0 = best.0.min(pre_start + ride.left());
            best.1 = best.1.min(pre_start + hub.left());
        }
        Some(best)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn noise(k: usize) -> f64 {
        ((k as f64 * 0.618_034).fract() - 0.5) * 3.46e-4
    }

    /// A corner whose ride height moves as a slow sine and whose hub as a faster one, with
    /// a gain error or bias on one sensor from 30 cycles before the end.
    fn history(fault: impl Fn(usize, &Entry) -> f64) -> CornerHistory {
        let dt = 0.002;
        let mut h = CornerHistory::new(50, dt);
        let total = 200;
        for k in 0..total {
            let t = k as f64 * dt;
            let mut e = Entry {
                ride: [0.01 * (6.0 * t).sin() + 0.002; 4],
                hub: [3.0 * (70.0 * t).sin() + 0.5; 4],
                residual: [noise(k); 4],
            };
            e.residual[1] += fault(total - 1 - k, &e);
            h.push(e.ride, e.hub, e.residual);
        }
        h
    }

    #[test]
    fn a_jump_with_the_ride_reading_is_the_ride_height_and_a_growth_from_zero_the_hub() {
        let onset = 30;
        // Ride gain 50 %: half the reading at once (before its second stretch).
        let ride = history(|lag, e| if lag < onset { 0.5 * e.ride[1] } else { 0.0 });
        assert_eq!(ride.blame(1), Some(Blame::RideHeight));
        // Hub bias 1 m/s²: b dt² τ(τ+1)/2 (its triangle's area so far).
        let hub = history(|lag, _| {
            if lag < onset {
                let tau = (onset - lag) as f64;
                1.0 * 4e-6 * tau * (tau - 1.0) / 2.0
            } else {
                0.0
            }
        });
        assert_eq!(hub.blame(1), Some(Blame::Hub));
        // The other corners hold only noise: nothing to fit, either may be named; the
        // history must be full before anything is.
        assert_eq!(CornerHistory::new(50, 0.002).blame(1), None);
    }
}
