//! The controller's nominal vehicle: geometry, masses and passive elements the laws are
//! designed on. It is the controller's own model of the car, configured apart from the
//! plant (a controller never knows the real car exactly); its defaults are the emulator's
//! default car, linear elements only.

use serde::{Deserialize, Serialize};

/// Nominal vehicle parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Vehicle {
    /// Body mass, kg.
    pub body_mass: f64,
    /// kg m².
    pub pitch_inertia: f64,
    /// kg m².
    pub roll_inertia: f64,
    /// CG to front axle, m.
    pub cg_to_front_axle: f64,
    /// CG to rear axle, m.
    pub cg_to_rear_axle: f64,
    /// CG to left wheels, m.
    pub cg_to_left_wheels: f64,
    /// CG to right wheels, m.
    pub cg_to_right_wheels: f64,
    /// Each front wheel, kg.
    pub front_wheel_mass: f64,
    /// Each rear wheel, kg.
    pub rear_wheel_mass: f64,
    /// N/m.
    pub tyre_stiffness: f64,
    /// N/m.
    pub front_spring: f64,
    /// N/m.
    pub rear_spring: f64,
    /// Mean passive damping, N s/m.
    pub damping: f64,
    /// Seat with passenger, kg (0: no seat channel).
    pub seat_mass: f64,
    /// N/m.
    pub seat_spring: f64,
    /// N s/m.
    pub seat_damping: f64,
    /// Seat position forward of the CG, m.
    pub seat_x: f64,
    /// Seat position left of the CG, m.
    pub seat_y: f64,
    /// Corner actuator limit, N.
    pub corner_force_limit: f64,
    /// Seat actuator limit, N.
    pub seat_force_limit: f64,
    /// Commanded force slew limit, N/s.
    pub force_rate_limit: f64,
    /// Actuator first-order lag, s.
    pub actuator_time_constant: f64,
    /// Variable damper range, N s/m.
    pub min_damping: f64,
    /// Variable damper range, N s/m.
    pub max_damping: f64,
    /// Rattle space, m.
    pub rattle_space: f64,
}

impl Default for Vehicle {
    fn default() -> Self {
        Vehicle {
            body_mass: 1100.0,
            pitch_inertia: 1848.0,
            roll_inertia: 550.0,
            cg_to_front_axle: 1.2,
            cg_to_rear_axle: 1.4,
            cg_to_left_wheels: 0.5,
            cg_to_right_wheels: 1.0,
            front_wheel_mass: 25.0,
            rear_wheel_mass: 45.0,
            tyre_stiffness: 250_000.0,
            front_spring: 15_000.0,
            rear_spring: 17_000.0,
            damping: 2500.0,
            seat_mass: 90.0,
            seat_spring: 15_000.0,
            seat_damping: 150.0,
            seat_x: 0.3,
            seat_y: 0.25,
            corner_force_limit: 4000.0,
            seat_force_limit: 1000.0,
            force_rate_limit: 400_000.0,
            actuator_time_constant: 0.005,
            min_damping: 500.0,
            max_damping: 5000.0,
            rattle_space: 0.15,
        }
    }
}

impl Vehicle {
    /// Corner (x, y) from the CG: FL, FR, RL, RR.
    pub fn corner_xy(&self) -> [(f64, f64); 4] {
        [
            (self.cg_to_front_axle, self.cg_to_left_wheels),
            (self.cg_to_front_axle, -self.cg_to_right_wheels),
            (-self.cg_to_rear_axle, self.cg_to_left_wheels),
            (-self.cg_to_rear_axle, -self.cg_to_right_wheels),
        ]
    }

    /// Spring rate per corner.
    pub fn springs(&self) -> [f64; 4] {
        [
            self.front_spring,
            self.front_spring,
            self.rear_spring,
            self.rear_spring,
        ]
    }

    /// Wheel mass per corner.
    pub fn wheel_masses(&self) -> [f64; 4] {
        [
            self.front_wheel_mass,
            self.front_wheel_mass,
            self.rear_wheel_mass,
            self.rear_wheel_mass,
        ]
    }

    /// Whether the seat channel exists.
    pub fn has_seat(&self) -> bool {
        self.seat_mass > 0.0
    }

    /// Inertia of each generalised body channel: heave, pitch, roll, seat.
    pub fn channel_inertia(&self) -> [f64; 4] {
        [
            self.body_mass,
            self.pitch_inertia,
            self.roll_inertia,
            self.seat_mass,
        ]
    }

    /// Force reach of each channel: what the four (or the seat's one) saturated actuators
    /// can do on heave (N), pitch and roll (N m) and the seat (N).
    pub fn channel_reach(&self) -> [f64; 4] {
        let xy = self.corner_xy();
        let c = self.corner_force_limit;
        [
            4.0 * c,
            2.0 * c * (xy[0].0 - xy[2].0),
            2.0 * c * (xy[0].1 - xy[1].1),
            self.seat_force_limit,
        ]
    }

    /// Checks that the model is usable; names the first bad key.
    pub fn validate(&self) -> Result<(), (&'static str, f64)> {
        let positive = [
            ("body_mass", self.body_mass),
            ("pitch_inertia", self.pitch_inertia),
            ("roll_inertia", self.roll_inertia),
            ("cg_to_front_axle", self.cg_to_front_axle),
            ("cg_to_rear_axle", self.cg_to_rear_axle),
            ("cg_to_left_wheels", self.cg_to_left_wheels),
            ("cg_to_right_wheels", self.cg_to_right_wheels),
            ("front_wheel_mass", self.front_wheel_mass),
            ("rear_wheel_mass", self.rear_wheel_mass),
            ("tyre_stiffness", self.tyre_stiffness),
            ("front_spring", self.front_spring),
            ("rear_spring", self.rear_spring),
            ("force_rate_limit", self.force_rate_limit),
            ("rattle_space", self.rattle_space),
        ];
        for (key, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err((key, v));
            }
        }
        let non_negative = [
            ("damping", self.damping),
            ("seat_mass", self.seat_mass),
            ("seat_spring", self.seat_spring),
            ("seat_damping", self.seat_damping),
            ("corner_force_limit", self.corner_force_limit),
            ("seat_force_limit", self.seat_force_limit),
            ("min_damping", self.min_damping),
            ("actuator_time_constant", self.actuator_time_constant),
        ];
        for (key, v) in non_negative {
            if !(v.is_finite() && v >= 0.0) {
                return Err((key, v));
            }
        }
        if !(self.max_damping.is_finite() && self.max_damping >= self.min_damping) {
            return Err(("max_damping", self.max_damping));
        }
        if self.has_seat() && (self.seat_spring.is_nan() || self.seat_spring <= 0.0) {
            return Err(("seat_spring", self.seat_spring));
        }
        for (key, v) in [("seat_x", self.seat_x), ("seat_y", self.seat_y)] {
            if !v.is_finite() {
                return Err((key, v));
            }
        }
        Ok(())
    }
}
