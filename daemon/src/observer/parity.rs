//! Kinematic parity: relations between the sensors that hold for the rigid body whatever the
//! road, the springs or the forces, so a sensor that breaks one is faulty.
//!
//! Each corner's deflection is the body corner minus the wheel, and the seat's the seat
//! minus the body at its mount, so over any stretch of time the deflection's second
//! difference equals the accelerations' double integral:
//!
//!   d(t) − 2d(t−T) + d(t−2T) = ∫ K(s) d̈(s) ds,  K the triangle of height T over [t−2T, t],
//!
//! with d̈ = a_body − x θ̈ + y φ̈ − a_hub at a corner and a_seat − (a_body − x θ̈ + y φ̈) at
//! the seat, and ∫ K θ̈ = θ's second difference, the gyro's rate integrated over the last T
//! minus over the T before. A residual is the left side minus the right, from the readings
//! alone: no model, no state. Every reading is first averaged over a few cycles (the
//! relation holds for any filter applied to all of them alike), which takes the ride
//! heights' noise, most of the residual's (√6 σ for single readings), down by its root; an
//! accelerometer's bias b shows as b τ²/2 a time τ after it starts (b T² after T), a gyro's
//! bias step as b τ times the lever for a stretch of 2T and then not at all, a gain error as
//! its share of the sensor's own term. Each sensor moves the five residuals in its own
//! direction: a corner's ride height or hub its corner's alone, the body accelerometer all
//! four corners one way and the seat the other, the gyros the corners by their levers, the
//! seat sensors the seat's alone. A reading at its DBC range's limit (a hub hitting a kerb
//! reads 200 m/s² when it felt 500) breaks the relations without a fault, and so does a
//! wheel on its bump stop (a stiff spring's force rises and falls between samples): no
//! residual until the readings it entered have left the sums.
//!
//! The sums integrate samples: exact while an acceleration is smooth at the sample rate, not
//! when it jumps between two samples (a bump's edge, a damper switched). Each residual comes
//! with an estimate of that error from the accelerations' second differences (the trapezoid
//! rule's error is dt³ a''/12 per cycle), their root sum of squares at the triangle's
//! weights, for the isolation to add to the residual's spread where it exceeds its usual
//! level (which the learnt spread holds).

use super::model::{sensor, NY, RANGE, RESOLUTION};
use super::triangle_sums::TriangleSums;
use crate::vehicle::Vehicle;

/// Residuals: the four corners, then the seat.
pub const NR: usize = 5;

/// The residuals of one cycle, m.
pub type Residuals = [f64; NR];

/// The sensors' readings over the last 2T and the running sums the residuals need.
#[derive(Debug, Clone)]
pub struct KinematicParity {
    n: usize,
    dt: f64,
    corners: [(f64, f64); 4],
    seat: (f64, f64),
    smoothing: Vec<[f64; NY]>,
    smoothing_next: usize,
    smoothing_filled: usize,
    smoothed: [f64; NY],
    history: Vec<[f64; NY]>,
    next: usize,
    filled: usize,
    /// The triangle sums of the averaged accelerations and rates (SUMMED's order).
    sums: TriangleSums<{ SUMMED.len() }>,
    /// Cycles until a clipped reading, or one near the bump stops, has left the sums.
    clipped: usize,
    /// m: a deflection beyond this is near the bump stops.
    near_stops: f64,
    /// The last two raw accelerations, and the triangle sums of their second differences.
    raw: [[f64; ROUGH.len()]; 2],
    raw_filled: usize,
    roughness: TriangleSums<{ ROUGH.len() }>,
    sampling_error: Residuals,
}

/// The accelerometers whose sampling error is estimated: the hubs, the body, the seat.
const ROUGH: [usize; 6] = [
    sensor::HUB,
    sensor::HUB + 1,
    sensor::HUB + 2,
    sensor::HUB + 3,
    sensor::BODY_ACCEL,
    sensor::SEAT_ACCEL,
];

/// The accelerometers and gyros, whose readings are summed, in `summed`'s order.
const SUMMED: [usize; 8] = [
    sensor::HUB,
    sensor::HUB + 1,
    sensor::HUB + 2,
    sensor::HUB + 3,
    sensor::BODY_ACCEL,
    sensor::PITCH_RATE,
    sensor::ROLL_RATE,
    sensor::SEAT_ACCEL,
];

/// Where each summed reading sits in the triangle sums.
mod summed {
    pub const HUB: usize = 0;
    pub const BODY_ACCEL: usize = 4;
    pub const PITCH_RATE: usize = 5;
    pub const ROLL_RATE: usize = 6;
    pub const SEAT_ACCEL: usize = 7;
}

impl KinematicParity {
    /// Residuals over stretches of `n` cycles of `dt` (T = n dt), of readings averaged over
    /// `smoothing` cycles (both at least one), none while a deflection is beyond
    /// `near_stops` (m).
    pub fn new(vehicle: &Vehicle, n: usize, smoothing: usize, near_stops: f64, dt: f64) -> Self {
        let n = n.max(1);
        KinematicParity {
            n,
            dt,
            corners: vehicle.corner_xy(),
            seat: (vehicle.seat_x, vehicle.seat_y),
            smoothing: vec![[0.0; NY]; smoothing.max(1)],
            smoothing_next: 0,
            smoothing_filled: 0,
            smoothed: [0.0; NY],
            history: vec![[0.0; NY]; 2 * n + 1],
            next: 0,
            filled: 0,
            sums: TriangleSums::new(n),
            clipped: 0,
            near_stops,
            raw: [[0.0; ROUGH.len()]; 2],
            raw_filled: 0,
            roughness: TriangleSums::new(n),
            sampling_error: [0.0; NR],
        }
    }

    /// The estimated sampling error of the last residuals, m.
    pub fn sampling_error(&self) -> &Residuals {
        &self.sampling_error
    }

    /// Forgets every reading (a gap, a reset): residuals again after 2T of readings.
    pub fn restart(&mut self) {
        self.smoothing_next = 0;
        self.smoothing_filled = 0;
        self.smoothed = [0.0; NY];
        self.next = 0;
        self.filled = 0;
        self.sums.restart();
        self.clipped = 0;
        self.raw_filled = 0;
        self.roughness.restart();
    }

    /// The last reading as averaged for the test.
    pub fn averaged(&self) -> [f64; NY] {
        let m = self.smoothing.len() as f64;
        std::array::from_fn(|i| self.smoothed[i] / m)
    }

    /// The reading `lag` cycles ago (0: this cycle's).
    fn ago(&self, lag: usize) -> &[f64; NY] {
        let len = self.history.len();
        &self.history[(self.next + len - 1 - lag) % len]
    }

    /// One cycle's reading; the residuals once 2T of consecutive readings are in (and the
    /// smoothing's).
    pub fn observe(&mut self, reading: &[f64; NY]) -> Option<Residuals> {
        // A non-finite reading would poison the running sums for good: held back as a
        // clipped one, its place taken by zero.
        let finite = reading.iter().all(|v| v.is_finite());
        let reading = &std::array::from_fn(|i| {
            if reading[i].is_finite() {
                reading[i]
            } else {
                0.0
            }
        });
        let m = self.smoothing.len();
        let deflections = [
            sensor::RIDE,
            sensor::RIDE + 1,
            sensor::RIDE + 2,
            sensor::RIDE + 3,
            sensor::SEAT_DEFLECTION,
        ];
        if !finite
            || (0..NY).any(|i| reading[i].abs() >= RANGE[i] - RESOLUTION[i])
            || deflections
                .iter()
                .any(|&i| reading[i].abs() > self.near_stops)
        {
            self.clipped = m + self.history.len();
        }
        let clipped = self.clipped > 0;
        self.clipped = self.clipped.saturating_sub(1);
        let now: [f64; ROUGH.len()] = std::array::from_fn(|k| reading[ROUGH[k]]);
        let curvature: [f64; ROUGH.len()] = std::array::from_fn(|k| {
            if self.raw_filled >= 2 {
                (now[k] - 2.0 * self.raw[1][k] + self.raw[0][k]).powi(2)
            } else {
                0.0
            }
        });
        self.raw = [self.raw[1], now];
        self.raw_filled = (self.raw_filled + 1).min(2);
        let rough = *self.roughness.push(curvature);
        let oldest = self.smoothing[self.smoothing_next];
        let full = self.smoothing_filled == m;
        for i in 0..NY {
            self.smoothed[i] += reading[i] - if full { oldest[i] } else { 0.0 };
        }
        self.smoothing[self.smoothing_next] = *reading;
        self.smoothing_next = (self.smoothing_next + 1) % m;
        self.smoothing_filled = (self.smoothing_filled + 1).min(m);
        if self.smoothing_filled < m {
            return None;
        }
        let y: [f64; NY] = std::array::from_fn(|i| self.smoothed[i] / m as f64);
        let y = &y;
        let len = self.history.len();
        self.history[self.next] = *y;
        self.next = (self.next + 1) % len;
        self.filled = (self.filled + 1).min(len);
        let n = self.n;
        let triangle = *self.sums.push(std::array::from_fn(|k| y[SUMMED[k]]));
        let filled = self.filled;
        if filled < len || clipped {
            return None;
        }
        let dt2 = self.dt * self.dt;
        let second_difference = |i: usize| y[i] - 2.0 * self.ago(n)[i] + self.ago(2 * n)[i];
        // θ(t) − 2θ(t−T) + θ(t−2T) from the rates, trapezoidal: exact for a rate linear in time.
        let angle = |i: usize, k: usize| {
            self.dt
                * (self.sums.box_difference(k) + self.ago(n)[i] - 0.5 * (y[i] + self.ago(2 * n)[i]))
        };
        let pitch = angle(sensor::PITCH_RATE, summed::PITCH_RATE);
        let roll = angle(sensor::ROLL_RATE, summed::ROLL_RATE);
        let body = dt2 * triangle[summed::BODY_ACCEL];
        let mut r = [0.0; NR];
        for (c, (x, yc)) in self.corners.iter().enumerate() {
            let corner = body - x * pitch + yc * roll;
            let wheel = dt2 * triangle[summed::HUB + c];
            r[c] = second_difference(sensor::RIDE + c) - (corner - wheel);
        }
        let (sx, sy) = self.seat;
        let mount = body - sx * pitch + sy * roll;
        r[4] = second_difference(sensor::SEAT_DEFLECTION)
            - (dt2 * triangle[summed::SEAT_ACCEL] - mount);
        // Errors of opposite signs cancel: their root sum of squares, each at its weight
        // (about n times the triangle sum of the squares).
        let body_rough = rough[4];
        let weight = n as f64;
        self.sampling_error = std::array::from_fn(|j| {
            let own = if j < 4 { rough[j] } else { rough[5] };
            dt2 * (weight * (own + body_rough)).sqrt() / 12.0
        });
        Some(r)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Readings of a rigid body moving in heave, pitch and roll as smooth functions of
    /// time, its wheels and seat on their own paths: every relation holds.
    fn reading(v: &Vehicle, t: f64) -> [f64; NY] {
        let w = [7.0, 9.0, 11.0, 13.0];
        let (z, zdd) = (0.02 * (3.0 * t).sin(), -0.18 * (3.0 * t).sin());
        let (th, thd) = (0.01 * (5.0 * t).sin(), 0.05 * (5.0 * t).cos());
        let (ph, phd) = (0.01 * (4.0 * t).cos(), -0.04 * (4.0 * t).sin());
        let mut y = [0.0; NY];
        for (c, (x, yc)) in v.corner_xy().iter().enumerate() {
            let wheel = 0.01 * (w[c] * t).sin();
            let wheel_acc = -0.01 * w[c] * w[c] * (w[c] * t).sin();
            y[sensor::RIDE + c] = z - x * th + yc * ph - wheel;
            y[sensor::HUB + c] = wheel_acc;
        }
        y[sensor::BODY_ACCEL] = zdd;
        y[sensor::PITCH_RATE] = thd;
        y[sensor::ROLL_RATE] = phd;
        let seat = 0.03 * (2.0 * t).sin();
        y[sensor::SEAT_ACCEL] = -0.12 * (2.0 * t).sin();
        y[sensor::SEAT_DEFLECTION] = seat - (z - v.seat_x * th + v.seat_y * ph);
        y
    }

    #[test]
    fn a_rigid_body_leaves_every_residual_near_zero_and_a_hub_bias_only_its_corner() {
        let v = Vehicle::default();
        let dt = 0.002;
        let mut p = KinematicParity::new(&v, 50, 1, 1.0, dt);
        let mut peak = [0.0f64; NR];
        for k in 0..2000 {
            let y = reading(&v, k as f64 * dt);
            let r = p.observe(&y);
            assert_eq!(r.is_none(), k < 100, "cycle {k}");
            for (m, r) in peak.iter_mut().zip(r.unwrap_or_default()) {
                *m = m.max(r.abs());
            }
        }
        // Against millimetres of motion: the trapezoidal sums' error is micrometres.
        assert!(peak.iter().all(|m| *m < 2e-6), "{peak:?}");
        // A 1 m/s² bias on the rear-left hub from now: b T² at that corner after T.
        let mut r = [0.0; NR];
        for k in 2000..2100 {
            let mut y = reading(&v, k as f64 * dt);
            y[sensor::HUB + 2] += 1.0;
            r = p.observe(&y).unwrap();
        }
        let t2 = (50.0 * dt) * (50.0 * dt);
        assert!((r[2] - t2).abs() < 1e-4 * t2 + 2e-6, "{r:?}");
        for c in [0, 1, 3, 4] {
            assert!(r[c].abs() < 2e-6, "{r:?}");
        }
    }

    /// The test at 2 ms, averaging 10 cycles, after 200 cycles of the rigid body.
    fn after_200_cycles() -> (Vehicle, f64, KinematicParity) {
        let v = Vehicle::default();
        let dt = 0.002;
        let mut p = KinematicParity::new(&v, 50, 10, 1.0, dt);
        for k in 0..200 {
            p.observe(&reading(&v, k as f64 * dt));
        }
        (v, dt, p)
    }

    #[test]
    fn a_reading_at_its_range_limit_holds_the_residuals_back_until_it_has_left_the_sums() {
        let (v, dt, mut p) = after_200_cycles();
        let mut y = reading(&v, 200.0 * dt);
        y[sensor::HUB + 1] = RANGE[sensor::HUB + 1];
        assert_eq!(p.observe(&y), None);
        // The 10-cycle average and the 101 cycles of sums it entered.
        for k in 201..311 {
            assert_eq!(p.observe(&reading(&v, k as f64 * dt)), None, "cycle {k}");
        }
        assert!(p.observe(&reading(&v, 311.0 * dt)).is_some());
    }

    #[test]
    fn a_non_finite_reading_is_held_back_and_leaves_the_sums_usable() {
        let (v, dt, mut p) = after_200_cycles();
        let mut y = reading(&v, 200.0 * dt);
        y[sensor::BODY_ACCEL] = f64::NAN;
        assert_eq!(p.observe(&y), None);
        let mut last = None;
        for k in 201..400 {
            last = p.observe(&reading(&v, k as f64 * dt));
        }
        let r = last.expect("residuals again");
        assert!(r.iter().all(|v| v.abs() < 2e-6), "{r:?}");
    }

    #[test]
    fn each_summed_reading_is_where_the_residuals_look_for_it() {
        let places = [
            (summed::HUB, sensor::HUB),
            (summed::HUB + 3, sensor::HUB + 3),
            (summed::BODY_ACCEL, sensor::BODY_ACCEL),
            (summed::PITCH_RATE, sensor::PITCH_RATE),
            (summed::ROLL_RATE, sensor::ROLL_RATE),
            (summed::SEAT_ACCEL, sensor::SEAT_ACCEL),
        ];
        for (k, i) in places {
            assert_eq!(SUMMED[k], i, "{}", sensor::NAMES[i]);
        }
    }

    #[test]
    fn the_ranges_are_the_dbcs() {
        use suspension_dbc::{SensorBodyMotion, SensorHubAccel, SensorRideHeight, SensorSeat};
        let signals = [
            (SensorRideHeight::SPEC, "SUSP_DEFLECTION_FL"),
            (SensorRideHeight::SPEC, "SUSP_DEFLECTION_FR"),
            (SensorRideHeight::SPEC, "SUSP_DEFLECTION_RL"),
            (SensorRideHeight::SPEC, "SUSP_DEFLECTION_RR"),
            (SensorHubAccel::SPEC, "HUB_ACCEL_FL"),
            (SensorHubAccel::SPEC, "HUB_ACCEL_FR"),
            (SensorHubAccel::SPEC, "HUB_ACCEL_RL"),
            (SensorHubAccel::SPEC, "HUB_ACCEL_RR"),
            (SensorBodyMotion::SPEC, "BODY_VERT_ACCEL"),
            (SensorBodyMotion::SPEC, "BODY_PITCH_RATE_MEAS"),
            (SensorBodyMotion::SPEC, "BODY_ROLL_RATE_MEAS"),
            (SensorBodyMotion::SPEC, "SEAT_ACCEL"),
            (SensorSeat::SPEC, "SEAT_DEFLECTION"),
        ];
        for (i, (spec, name)) in signals.iter().enumerate() {
            let signal = spec.signal(name).unwrap();
            assert_eq!((signal.min, signal.max), (-RANGE[i], RANGE[i]), "{name}");
        }
    }
}
