//! The filter's model: the controller's 16-state design model with the actuators' lag
//! (the LQR's 21 states), each wheel's road height as a first-order Gauss-Markov state with a
//! low-frequency break, a slowly varying force at each corner and at the seat (the mean force
//! the linear model misses: asymmetric dampers push the body down on a rough road; it also
//! takes up the deflection sensors' offsets), the body accelerometer's bias and the two gyro
//! biases: 33 states.
//! Thirteen sensors read it: four ride heights, four hub accelerometers, the body IMU's
//! vertical acceleration, pitch and roll rates, the seat accelerometer and the seat
//! deflection sensor, in the order of the SENSOR group's signals.

use nalgebra::{DMatrix, SMatrix};

use super::config::ObserverConfig;
use crate::design_model::{corner_gradient, seat_gradient, M};
use crate::laws::lqr::{augmented_model, NA};
use crate::vehicle::Vehicle;

/// Filter states.
pub const NX: usize = NA + 4 + M + 3;
/// Sensors.
pub const NY: usize = 13;
/// First actuator-force state (FL, FR, RL, RR, seat).
pub const FORCE: usize = 16;
/// First road-height state (FL, FR, RL, RR).
pub const ROAD: usize = NA;
/// First force-bias state (FL, FR, RL, RR, seat).
pub const FORCE_BIAS: usize = NA + 4;
/// The body accelerometer's bias.
pub const ACCEL_BIAS: usize = FORCE_BIAS + M;
/// The pitch gyro's bias (the roll gyro's follows).
pub const GYRO_BIAS: usize = ACCEL_BIAS + 1;

/// Sensor indices.
pub mod sensor {
    /// Ride height (suspension deflection) FL; FR, RL, RR follow.
    pub const RIDE: usize = 0;
    /// Hub accelerometer FL; FR, RL, RR follow.
    pub const HUB: usize = 4;
    /// Body vertical acceleration.
    pub const BODY_ACCEL: usize = 8;
    /// Pitch rate.
    pub const PITCH_RATE: usize = 9;
    /// Roll rate.
    pub const ROLL_RATE: usize = 10;
    /// Seat acceleration.
    pub const SEAT_ACCEL: usize = 11;
    /// Seat deflection.
    pub const SEAT_DEFLECTION: usize = 12;
    /// Names, for logs and the report.
    pub const NAMES: [&str; super::NY] = [
        "ride_fl",
        "ride_fr",
        "ride_rl",
        "ride_rr",
        "hub_fl",
        "hub_fr",
        "hub_rl",
        "hub_rr",
        "body_accel",
        "pitch_rate",
        "roll_rate",
        "seat_accel",
        "seat_deflection",
    ];
}

/// State transition.
pub type MatX = SMatrix<f64, NX, NX>;
/// Input matrix.
pub type MatU = SMatrix<f64, NX, M>;
/// Measurement matrix.
pub type MatC = SMatrix<f64, NY, NX>;
/// Sensor noise covariance.
pub type MatR = SMatrix<f64, NY, NY>;
/// Covariance of the process noise with the sensor noise of the same step.
pub type MatS = SMatrix<f64, NX, NY>;

/// The discrete model at one speed and control period.
#[derive(Debug, Clone)]
pub struct DiscreteModel {
    /// x' = Φ x + Γ u.
    pub phi: MatX,
    /// Input: the commanded forces (four corners, seat).
    pub gamma: MatU,
    /// y = C x.
    pub c: MatC,
    /// Process noise covariance per step.
    pub qd: MatX,
    /// Sensor noise covariance: each sensor's own noise and quantisation, and in the
    /// accelerometers the unmodelled force of the step, which they feel at once (so hub and
    /// body accelerometers of a corner share it).
    pub r: MatR,
    /// E[w vᵀ]: the same unmodelled force is process noise of the step and noise of the
    /// accelerometers read at its start.
    pub s: MatS,
    /// Sensors the car has: those the configuration lists (no seat: no seat sensors).
    pub fitted: [bool; NY],
}

/// DBC resolutions of the SENSOR signals: quantisation adds step²/12 to each variance.
pub const RESOLUTION: [f64; NY] = [
    1e-4, 1e-4, 1e-4, 1e-4, 0.05, 0.05, 0.05, 0.05, 0.005, 0.001, 0.001, 0.005, 1e-4,
];

/// DBC range (±) of the SENSOR signals: a reading at its limit may have been clipped.
pub const RANGE: [f64; NY] = [
    0.4, 0.4, 0.4, 0.4, 200.0, 200.0, 200.0, 200.0, 20.0, 4.0, 4.0, 20.0, 0.4,
];

/// The continuous model.
struct Continuous {
    /// ẋ = A x + B u + Bf f + (road and bias walks).
    a: MatX,
    b: MatU,
    /// Where the unmodelled forces f act: where the suspension and seat forces act.
    bf: MatU,
    /// y = C x + Cf f + v: the accelerometers feel f at once.
    c: MatC,
    cf: SMatrix<f64, NY, M>,
    /// Intensity of the road's driving noise and of the biases' walks.
    qc: MatX,
}

/// The accelerometers' rows: which state's derivative each reads.
const ACCELEROMETERS: [(usize, usize); 6] = [
    (sensor::HUB, 8),
    (sensor::HUB + 1, 9),
    (sensor::HUB + 2, 10),
    (sensor::HUB + 3, 11),
    (sensor::BODY_ACCEL, 13),
    (sensor::SEAT_ACCEL, 12),
];

fn continuous(vehicle: &Vehicle, config: &ObserverConfig, speed: f64) -> Continuous {
    let (a21, b21) = augmented_model(vehicle);
    let mut a = MatX::zeros();
    let mut b = MatU::zeros();
    a.fixed_view_mut::<NA, NA>(0, 0).copy_from(&a21);
    b.fixed_view_mut::<NA, M>(0, 0).copy_from(&b21);
    let wheel_mass = vehicle.wheel_masses();
    let road_pole = 2.0 * std::f64::consts::PI * config.road_break * speed;
    for w in 0..4 {
        // The tyre pushes the wheel towards the road under it.
        a[(8 + w, ROAD + w)] = vehicle.tyre_stiffness / wheel_mass[w];
        a[(ROAD + w, ROAD + w)] = -road_pole;
    }
    // The force biases act where the actuators act.
    for input in 0..M {
        for i in 0..16 {
            a[(i, FORCE_BIAS + input)] = a21[(i, FORCE + input)];
        }
    }
    if !vehicle.has_seat() {
        // No seat DOF: its states decay, so the filter has nothing undamped it cannot see.
        a[(4, 4)] = -1.0;
        a[(12, 12)] = -1.0;
        a[(FORCE_BIAS + 4, FORCE_BIAS + 4)] = -1.0;
    }
    let mut c = MatC::zeros();
    for corner in 0..4 {
        let g = corner_gradient(vehicle, corner);
        for (j, v) in g.iter().enumerate() {
            c[(sensor::RIDE + corner, j)] = *v;
        }
        c.set_row(sensor::HUB + corner, &a.row(8 + corner));
    }
    c.set_row(sensor::BODY_ACCEL, &a.row(13));
    c[(sensor::BODY_ACCEL, ACCEL_BIAS)] = 1.0;
    c[(sensor::PITCH_RATE, 8 + 6)] = 1.0;
    c[(sensor::PITCH_RATE, GYRO_BIAS)] = 1.0;
    c[(sensor::ROLL_RATE, 8 + 7)] = 1.0;
    c[(sensor::ROLL_RATE, GYRO_BIAS + 1)] = 1.0;
    if vehicle.has_seat() {
        c.set_row(sensor::SEAT_ACCEL, &a.row(12));
        for (j, v) in seat_gradient(vehicle).iter().enumerate() {
            c[(sensor::SEAT_DEFLECTION, j)] = *v;
        }
    }
    let model_b = crate::design_model::DesignModel::of(vehicle).b;
    let bf = MatU::from_fn(|i, k| if i < 16 { model_b[(i, k)] } else { 0.0 });
    let mut cf = SMatrix::<f64, NY, M>::zeros();
    for (sensor, state) in ACCELEROMETERS {
        if sensor != sensor::SEAT_ACCEL || vehicle.has_seat() {
            cf.set_row(sensor, &bf.row(state));
        }
    }
    // Process noise besides the unmodelled forces: the road's driving noise (ISO 8608: a
    // one-sided Gd(n0) (n/n0)⁻² becomes white road velocity of intensity 2π² Gd n0² V), and
    // the sensor biases' walks.
    let mut qc = MatX::zeros();
    let n0: f64 = 0.1;
    let road_intensity =
        2.0 * std::f64::consts::PI.powi(2) * config.road_roughness * n0 * n0 * speed;
    for w in 0..4 {
        qc[(ROAD + w, ROAD + w)] = road_intensity;
    }
    for input in 0..M {
        let walk = if input < 4 {
            config.force_bias_walk
        } else if vehicle.has_seat() {
            config.seat_force_bias_walk
        } else {
            0.0
        };
        qc[(FORCE_BIAS + input, FORCE_BIAS + input)] = walk.powi(2);
    }
    qc[(ACCEL_BIAS, ACCEL_BIAS)] = config.body_accel_bias_walk.powi(2);
    qc[(GYRO_BIAS, GYRO_BIAS)] = config.gyro_bias_walk.powi(2);
    qc[(GYRO_BIAS + 1, GYRO_BIAS + 1)] = config.gyro_bias_walk.powi(2);
    Continuous {
        a,
        b,
        bf,
        c,
        cf,
        qc,
    }
}

impl DiscreteModel {
    /// The model of `vehicle` at `speed` (m/s) and control period `dt` (s).
    pub fn new(vehicle: &Vehicle, config: &ObserverConfig, speed: f64, dt: f64) -> Self {
        let Continuous {
            a,
            b,
            bf,
            c,
            cf,
            qc,
        } = continuous(vehicle, config, speed);
        // Φ, Γ and Γf: zero-order hold of the commanded forces and of the unmodelled ones
        // (white, σ `unmodelled_force` each step, held through it).
        let mut hold = DMatrix::<f64>::zeros(NX + 2 * M, NX + 2 * M);
        hold.view_mut((0, 0), (NX, NX)).copy_from(&(a * dt));
        hold.view_mut((0, NX), (NX, M)).copy_from(&(b * dt));
        hold.view_mut((0, NX + M), (NX, M)).copy_from(&(bf * dt));
        let e = hold.exp();
        let phi = MatX::from_fn(|i, j| e[(i, j)]);
        let gamma = MatU::from_fn(|i, j| e[(i, NX + j)]);
        let gamma_f = MatU::from_fn(|i, j| e[(i, NX + M + j)]);
        // Qd by Van Loan: exp([[-A, Qc], [0, Aᵀ]] dt) = [[·, Φ⁻¹ Qd], [0, Φᵀ]].
        let mut van_loan = DMatrix::<f64>::zeros(2 * NX, 2 * NX);
        van_loan.view_mut((0, 0), (NX, NX)).copy_from(&(-a * dt));
        van_loan.view_mut((0, NX), (NX, NX)).copy_from(&(qc * dt));
        van_loan
            .view_mut((NX, NX), (NX, NX))
            .copy_from(&(a.transpose() * dt));
        let f = van_loan.exp();
        let upper = MatX::from_fn(|i, j| f[(i, NX + j)]);
        let force_variance = config.unmodelled_force.powi(2);
        let qd = phi * upper + gamma_f * gamma_f.transpose() * force_variance;
        let qd = 0.5 * (qd + qd.transpose());
        let sigma = config.sensor_noise();
        let own = MatR::from_fn(|i, j| {
            if i == j {
                sigma[i].powi(2) + RESOLUTION[i].powi(2) / 12.0
            } else {
                0.0
            }
        });
        let r = own + cf * cf.transpose() * force_variance;
        let r = 0.5 * (r + r.transpose());
        let s = gamma_f * cf.transpose() * force_variance;
        let mut fitted = config.fitted().unwrap_or([true; NY]);
        if !vehicle.has_seat() {
            fitted[sensor::SEAT_ACCEL] = false;
            fitted[sensor::SEAT_DEFLECTION] = false;
        }
        DiscreteModel {
            phi,
            gamma,
            c,
            qd,
            r,
            s,
            fitted,
        }
    }
}
