//! The 8-DOF nonlinear full-car model with a passenger seat, about static equilibrium.
//!
//! Coordinates: x forward, y to the left, z up. Body heave `z` at the CG, pitch `θ` positive
//! nose down, roll `φ` positive right side down, so a body point at (x, y) sits at
//! `z − x·θ + y·φ`. Each corner has a spring, damper, strut friction, bump stops and an
//! actuator (or a variable damper) between body and wheel; each tyre is a spring to the road
//! that can lift off. The seat is a spring and damper (and its own actuator) on the body.

use crate::params::CarParams;

/// Corners in state order.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Corner {
    /// Front left.
    FrontLeft,
    /// Front right.
    FrontRight,
    /// Rear left.
    RearLeft,
    /// Rear right.
    RearRight,
}

impl Corner {
    /// All four, in state order.
    pub const ALL: [Corner; 4] = [
        Corner::FrontLeft,
        Corner::FrontRight,
        Corner::RearLeft,
        Corner::RearRight,
    ];

    /// Short name.
    pub const fn short(self) -> &'static str {
        match self {
            Corner::FrontLeft => "FL",
            Corner::FrontRight => "FR",
            Corner::RearLeft => "RL",
            Corner::RearRight => "RR",
        }
    }

    /// Whether on the front axle.
    pub const fn is_front(self) -> bool {
        matches!(self, Corner::FrontLeft | Corner::FrontRight)
    }

    /// Whether on the left side.
    pub const fn is_left(self) -> bool {
        matches!(self, Corner::FrontLeft | Corner::RearLeft)
    }
}

/// Number of positions (degrees of freedom) in the state.
pub const DOF: usize = 8;
/// Number of states: positions then velocities.
pub const STATES: usize = 2 * DOF;
/// Index of the first wheel heave; wheels FL, FR, RL, RR follow.
pub const WHEEL: usize = 0;
/// Index of the seat heave.
pub const SEAT: usize = 4;
/// Index of the body heave.
pub const HEAVE: usize = 5;
/// Index of the body pitch.
pub const PITCH: usize = 6;
/// Index of the body roll.
pub const ROLL: usize = 7;

/// The 16 states: positions (four wheel heaves, seat heave, body heave, pitch, roll) then
/// their velocities.
pub type State = [f64; STATES];

/// What the suspension devices apply during one step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DeviceForces {
    /// Active force per corner, N, positive pushing body and wheel apart.
    pub corner_force: [f64; 4],
    /// Variable damper coefficient per corner (N s/m) replacing the passive damper, if the
    /// corners run as semi-active dampers.
    pub variable_damping: Option<[f64; 4]>,
    /// Seat actuator force, N, positive pushing seat and body apart.
    pub seat_force: f64,
}

impl DeviceForces {
    /// Halfway between these forces and `other` (a damper switched to or from variable
    /// damping takes `other`'s kind).
    pub fn halfway_to(&self, other: &DeviceForces) -> DeviceForces {
        let mean = |a: f64, b: f64| 0.5 * (a + b);
        DeviceForces {
            corner_force: std::array::from_fn(|i| {
                mean(self.corner_force[i], other.corner_force[i])
            }),
            variable_damping: match (self.variable_damping, other.variable_damping) {
                (Some(a), Some(b)) => Some(std::array::from_fn(|i| mean(a[i], b[i]))),
                (_, b) => b,
            },
            seat_force: mean(self.seat_force, other.seat_force),
        }
    }

    /// Passive car: no active force, passive dampers.
    pub const PASSIVE: DeviceForces = DeviceForces {
        corner_force: [0.0; 4],
        variable_damping: None,
        seat_force: 0.0,
    };
}

/// Forces and deflections of one evaluation, for metrics and logs.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Internals {
    /// Suspension deflection per corner (body corner minus wheel), m, positive extended.
    pub deflection: [f64; 4],
    /// Its rate, m/s.
    pub deflection_rate: [f64; 4],
    /// Absolute tyre contact force per wheel, N (zero when lifted off).
    pub contact_force: [f64; 4],
    /// Force of the controllable device per corner, N: the active force, or the variable
    /// damper's force.
    pub device_force: [f64; 4],
    /// Seat deflection (seat minus body at the mount), m.
    pub seat_deflection: f64,
    /// Its rate, m/s.
    pub seat_deflection_rate: f64,
}

/// A validated car with the quantities derived from its parameters.
#[derive(Debug, Clone)]
pub struct Car {
    params: CarParams,
    /// Corner positions (x, y) from the CG.
    corner_xy: [(f64, f64); 4],
    wheel_mass: [f64; 4],
    spring: [f64; 4],
    /// Static tyre load per wheel, N.
    static_tyre_load: [f64; 4],
    /// Tyre compression change at which the tyre leaves the road (negative).
    lift_off_compression: [f64; 4],
}

impl Car {
    /// Builds the model of a validated parameter set.
    pub fn new(params: CarParams) -> Self {
        let g = &params.geometry;
        let corner_xy = [
            (g.cg_to_front_axle, g.cg_to_left_wheels),
            (g.cg_to_front_axle, -g.cg_to_right_wheels),
            (-g.cg_to_rear_axle, g.cg_to_left_wheels),
            (-g.cg_to_rear_axle, -g.cg_to_right_wheels),
        ];
        let w = &params.wheels;
        let wheel_mass = [w.front_mass, w.front_mass, w.rear_mass, w.rear_mass];
        let s = &params.suspension;
        let spring = [
            s.front_stiffness,
            s.front_stiffness,
            s.rear_stiffness,
            s.rear_stiffness,
        ];
        let mut car = Car {
            params,
            corner_xy,
            wheel_mass,
            spring,
            static_tyre_load: [0.0; 4],
            lift_off_compression: [0.0; 4],
        };
        car.static_tyre_load = crate::statics::static_tyre_loads(&car);
        for i in 0..4 {
            car.lift_off_compression[i] = car.solve_lift_off(car.static_tyre_load[i]);
        }
        car
    }

    /// The parameters.
    pub fn params(&self) -> &CarParams {
        &self.params
    }

    /// Whether the seat DOF is present.
    pub fn has_seat(&self) -> bool {
        self.params.seat.enabled
    }

    /// Corner (x, y) from the CG.
    pub fn corner_xy(&self, corner: usize) -> (f64, f64) {
        self.corner_xy[corner]
    }

    /// Mass of each wheel.
    pub fn wheel_mass(&self, corner: usize) -> f64 {
        self.wheel_mass[corner]
    }

    /// Linear spring rate of each corner.
    pub fn spring_rate(&self, corner: usize) -> f64 {
        self.spring[corner]
    }

    /// Static tyre load of each wheel, N.
    pub fn static_tyre_load(&self, corner: usize) -> f64 {
        self.static_tyre_load[corner]
    }

    /// Mass (or inertia) of each DOF, state order.
    pub fn dof_inertia(&self) -> [f64; DOF] {
        let b = &self.params.body;
        [
            self.wheel_mass[0],
            self.wheel_mass[1],
            self.wheel_mass[2],
            self.wheel_mass[3],
            self.params.seat.mass,
            b.mass,
            b.pitch_inertia,
            b.roll_inertia,
        ]
    }

    fn solve_lift_off(&self, static_load: f64) -> f64 {
        // kt d + k3 d^3 = -static_load, d < 0; Newton from the linear answer.
        let kt = self.params.wheels.tyre_stiffness;
        let k3 = self.params.wheels.tyre_cubic;
        let mut d = -static_load / kt;
        for _ in 0..50 {
            let f = kt * d + k3 * d * d * d + static_load;
            let df = kt + 3.0 * k3 * d * d;
            d -= f / df;
        }
        d
    }

    /// Height of the body at (x, y) from the CG.
    pub fn body_point(x: &State, px: f64, py: f64) -> (f64, f64) {
        (
            x[HEAVE] - px * x[PITCH] + py * x[ROLL],
            x[DOF + HEAVE] - px * x[DOF + PITCH] + py * x[DOF + ROLL],
        )
    }

    /// Passive spring, bump stop, damper and friction force on the body at a corner (the
    /// wheel feels the opposite), for a deflection and its rate.
    pub fn strut_force(&self, corner: usize, d: f64, v: f64, variable_damping: Option<f64>) -> f64 {
        let s = &self.params.suspension;
        let k = self.spring[corner];
        let spring = k * d + s.spring_cubic_ratio * k * d * d * d;
        let over = d.abs() - s.rattle_space;
        let bump_stop = if over > 0.0 {
            s.bump_stop_stiffness * over * d.signum()
        } else {
            0.0
        };
        let damper = match variable_damping {
            Some(c) => c * v,
            None => s.damping * (1.0 + s.damping_asymmetry * (v / s.asymmetry_velocity).tanh()) * v,
        };
        let friction = s.coulomb_friction * (v / s.friction_velocity).tanh();
        -(spring + bump_stop + damper + friction)
    }

    /// Dynamic tyre force on the wheel (about the static load), N, for a compression change.
    pub fn tyre_force(&self, corner: usize, compression: f64) -> f64 {
        let w = &self.params.wheels;
        let elastic = w.tyre_stiffness * compression + w.tyre_cubic * compression.powi(3);
        elastic.max(-self.static_tyre_load[corner])
    }

    /// The state derivative and the internal forces, for road heights under each wheel.
    pub fn derivative(
        &self,
        x: &State,
        road: &[f64; 4],
        devices: &DeviceForces,
    ) -> (State, Internals) {
        let mut dx = [0.0; STATES];
        let mut internals = Internals::default();
        dx[..DOF].copy_from_slice(&x[DOF..]);
        let mut body_force = 0.0;
        let mut pitch_moment = 0.0;
        let mut roll_moment = 0.0;
        for i in 0..4 {
            let (cx, cy) = self.corner_xy[i];
            let (zb, vb) = Self::body_point(x, cx, cy);
            let d = zb - x[WHEEL + i];
            let v = vb - x[DOF + WHEEL + i];
            let variable = devices.variable_damping.map(|c| c[i]);
            let device = match variable {
                Some(c) => -c * v,
                None => devices.corner_force[i],
            };
            let active = if variable.is_some() {
                0.0
            } else {
                devices.corner_force[i]
            };
            let on_body = self.strut_force(i, d, v, variable) + active;
            let compression = road[i] - x[WHEEL + i];
            let tyre = self.tyre_force(i, compression);
            dx[DOF + WHEEL + i] = (tyre - on_body) / self.wheel_mass[i];
            body_force += on_body;
            pitch_moment -= cx * on_body;
            roll_moment += cy * on_body;
            internals.deflection[i] = d;
            internals.deflection_rate[i] = v;
            internals.contact_force[i] = self.static_tyre_load[i] + tyre;
            internals.device_force[i] = device;
        }
        if self.has_seat() {
            let seat = &self.params.seat;
            let (zb, vb) = Self::body_point(x, seat.x, seat.y);
            let d = x[SEAT] - zb;
            let v = x[DOF + SEAT] - vb;
            let on_seat = -(seat.stiffness * d + seat.damping * v) + devices.seat_force;
            dx[DOF + SEAT] = on_seat / seat.mass;
            body_force -= on_seat;
            pitch_moment -= seat.x * -on_seat;
            roll_moment += seat.y * -on_seat;
            internals.seat_deflection = d;
            internals.seat_deflection_rate = v;
        } else {
            dx[SEAT] = 0.0;
            dx[DOF + SEAT] = 0.0;
        }
        let b = &self.params.body;
        dx[DOF + HEAVE] = body_force / b.mass;
        dx[DOF + PITCH] = pitch_moment / b.pitch_inertia;
        dx[DOF + ROLL] = roll_moment / b.roll_inertia;
        (dx, internals)
    }

    /// Total mechanical energy (kinetic + springs + bump stops + tyres + gravity) about
    /// static equilibrium, J.
    pub fn energy(&self, x: &State, road: &[f64; 4]) -> f64 {
        let inertia = self.dof_inertia();
        let mut energy = 0.0;
        for (j, m) in inertia.iter().enumerate() {
            if j == SEAT && !self.has_seat() {
                continue;
            }
            energy += 0.5 * m * x[DOF + j] * x[DOF + j];
        }
        let s = &self.params.suspension;
        let w = &self.params.wheels;
        for i in 0..4 {
            let (cx, cy) = self.corner_xy[i];
            let d = Self::body_point(x, cx, cy).0 - x[WHEEL + i];
            let k = self.spring[i];
            energy += 0.5 * k * d * d + 0.25 * s.spring_cubic_ratio * k * d.powi(4);
            let over = d.abs() - s.rattle_space;
            if over > 0.0 {
                energy += 0.5 * s.bump_stop_stiffness * over * over;
            }
            // Tyre elastic energy in contact; beyond lift-off the wheel only climbs against
            // the static load (its weight and the suspension preload).
            let c = road[i] - x[WHEEL + i];
            let c0 = self.lift_off_compression[i];
            let elastic = |c: f64| 0.5 * w.tyre_stiffness * c * c + 0.25 * w.tyre_cubic * c.powi(4);
            energy += if c >= c0 {
                elastic(c)
            } else {
                elastic(c0) - self.static_tyre_load[i] * (c - c0)
            };
        }
        if self.has_seat() {
            let seat = &self.params.seat;
            let d = x[SEAT] - Self::body_point(x, seat.x, seat.y).0;
            energy += 0.5 * seat.stiffness * d * d;
        }
        energy
    }
}
