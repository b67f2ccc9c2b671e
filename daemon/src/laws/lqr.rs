//! LQR on the 16-state linear design model augmented with the actuators' first-order lag
//! (21 states), designed in discrete time at the control period.
//!
//! Cost ∫ Σ weight·quantity² dt over body and seat displacements, rates and accelerations,
//! suspension deflections, wheel heaves and commanded forces. The actuator forces are states
//! the controller does not measure: it tracks them with its own lag model fed by what it
//! commands (saturated), as the plant's actuators follow the same commands. The discrete
//! Riccati equation is iterated to convergence. u = −K z.

use nalgebra::{SMatrix, SVector};

use super::config::LqrConfig;
use super::{ControlLaw, LawName};
use crate::design_model::{corner_gradient, DesignModel, M, N};
use crate::measurement::{Command, CornerMode, Measurement};
use crate::vehicle::Vehicle;

/// States with the actuators: 16 car states then 5 actuator forces.
pub const NA: usize = N + M;
type MatA = SMatrix<f64, NA, NA>;
type MatB = SMatrix<f64, NA, M>;
type MatM = SMatrix<f64, M, M>;

/// The state indices of heave, pitch, roll and seat displacement.
const CHANNEL_DOF: [usize; 4] = [5, 6, 7, 4];

/// Solves the discrete algebraic Riccati equation by fixed-point iteration.
pub fn dare(a: &MatA, b: &MatB, q: &MatA, r: &MatM) -> Option<MatA> {
    let mut p = *q;
    for _ in 0..200_000 {
        let bt_p = b.transpose() * p;
        let gain = (r + bt_p * b).try_inverse()? * bt_p * a;
        let next = a.transpose() * p * (a - b * gain) + q;
        let change = (next - p).norm();
        p = 0.5 * (next + next.transpose());
        if !change.is_finite() {
            return None;
        }
        if change <= 1e-11 * p.norm() {
            return Some(p);
        }
    }
    None
}

/// The LQR design did not converge.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("the LQR design did not converge: check the [lqr] weights (force weights above zero, no weight on a seat the vehicle lacks)")]
pub struct LqrDesignError;

/// Continuous-time model with the actuator lag: ż = A z + B u.
pub fn augmented_model(vehicle: &Vehicle) -> (MatA, MatB) {
    let model = DesignModel::of(vehicle);
    let tau = vehicle.actuator_time_constant.max(1e-4);
    let mut a = MatA::zeros();
    let mut b = MatB::zeros();
    a.fixed_view_mut::<N, N>(0, 0).copy_from(&model.a);
    a.fixed_view_mut::<N, M>(0, N).copy_from(&model.b);
    for i in 0..M {
        a[(N + i, N + i)] = -1.0 / tau;
        b[(N + i, i)] = 1.0 / tau;
    }
    (a, b)
}

fn discretise(a: &MatA, b: &MatB, dt: f64) -> (MatA, MatB) {
    let mut aug = nalgebra::DMatrix::<f64>::zeros(NA + M, NA + M);
    aug.view_mut((0, 0), (NA, NA)).copy_from(&(a * dt));
    aug.view_mut((0, NA), (NA, M)).copy_from(&(b * dt));
    let e = aug.exp();
    (
        MatA::from_fn(|i, j| e[(i, j)]),
        MatB::from_fn(|i, j| e[(i, NA + j)]),
    )
}

/// The feedback gain K (u = −K z) of a configuration.
pub fn gain(
    config: &LqrConfig,
    vehicle: &Vehicle,
    dt: f64,
) -> Result<SMatrix<f64, M, NA>, LqrDesignError> {
    let (a, b) = augmented_model(vehicle);
    let mut q = MatA::zeros();
    let mut r = MatM::zeros();
    let seat = vehicle.has_seat();
    for (ch, &dof) in CHANNEL_DOF.iter().enumerate() {
        if dof == 4 && !seat {
            continue;
        }
        q[(dof, dof)] += config.displacement[ch];
        q[(8 + dof, 8 + dof)] += config.velocity[ch];
        let acc = a.row(8 + dof).transpose();
        q += config.acceleration[ch] * acc * acc.transpose();
    }
    for corner in 0..4 {
        let g = corner_gradient(vehicle, corner);
        let mut row = SVector::<f64, NA>::zeros();
        for (i, gi) in g.iter().enumerate() {
            row[i] = *gi;
        }
        q += config.travel * row * row.transpose();
        q[(corner, corner)] += config.tyre;
        r[(corner, corner)] += config.corner_force;
    }
    r[(4, 4)] += config.seat_force;
    let (ad, bd) = discretise(&a, &b, dt);
    let (qd, rd) = (q * dt, r * dt);
    let p = dare(&ad, &bd, &qd, &rd).ok_or(LqrDesignError)?;
    let bt_p = bd.transpose() * p;
    let k = (rd + bt_p * bd).try_inverse().ok_or(LqrDesignError)? * bt_p * ad;
    let mut k = k;
    if config.ignore_wheel_position {
        for corner in 0..4 {
            k.column_mut(corner).fill(0.0);
        }
    }
    if k.iter().all(|v| v.is_finite()) {
        Ok(k)
    } else {
        Err(LqrDesignError)
    }
}

/// LQR state feedback with an internal actuator model.
#[derive(Debug, Clone)]
pub struct Lqr {
    gain: SMatrix<f64, M, NA>,
    actuator: [f64; M],
    lag: f64,
    limit: [f64; M],
}

impl Lqr {
    /// Designs the gain for a vehicle at control period `dt`.
    pub fn new(config: &LqrConfig, vehicle: &Vehicle, dt: f64) -> Result<Self, LqrDesignError> {
        let c = vehicle.corner_force_limit;
        Ok(Lqr {
            gain: gain(config, vehicle, dt)?,
            actuator: [0.0; M],
            lag: 1.0 - (-dt / vehicle.actuator_time_constant.max(1e-4)).exp(),
            limit: [c, c, c, c, vehicle.seat_force_limit],
        })
    }

    /// The gain.
    pub fn gain(&self) -> &SMatrix<f64, M, NA> {
        &self.gain
    }
}

impl ControlLaw for Lqr {
    fn name(&self) -> LawName {
        LawName::Lqr
    }

    fn step(&mut self, m: &Measurement, _: f64) -> Command {
        let x = m.state_vector();
        let z = SVector::<f64, NA>::from_fn(|i, _| if i < N { x[i] } else { self.actuator[i - N] });
        let u = -(self.gain * z);
        for i in 0..M {
            let commanded = u[i].clamp(-self.limit[i], self.limit[i]);
            self.actuator[i] += (commanded - self.actuator[i]) * self.lag;
        }
        Command {
            mode: CornerMode::Force,
            corners: [u[0], u[1], u[2], u[3]],
            seat: u[4],
        }
    }

    fn reset(&mut self) {
        self.actuator = [0.0; M];
    }
}
