//! The controller's linear design model of the car: 8 DOFs (four wheels, seat, body heave,
//! pitch, roll), passive springs and mean dampers, tyres to a road at zero, five actuator
//! inputs (four corners, seat). State order as [`crate::Measurement::state_vector`].

use nalgebra::{DMatrix, SMatrix};

use crate::vehicle::Vehicle;

/// States.
pub const N: usize = 16;
/// Inputs: FL, FR, RL, RR, seat.
pub const M: usize = 5;

/// Continuous-time ẋ = A x + B u.
#[derive(Debug, Clone)]
pub struct DesignModel {
    /// State matrix.
    pub a: SMatrix<f64, N, N>,
    /// Input matrix.
    pub b: SMatrix<f64, N, M>,
}

/// Gradient of corner i's suspension deflection (body corner minus wheel) over the 8 DOFs.
pub fn corner_gradient(vehicle: &Vehicle, corner: usize) -> [f64; 8] {
    let (x, y) = vehicle.corner_xy()[corner];
    let mut g = [0.0; 8];
    g[5] = 1.0;
    g[6] = -x;
    g[7] = y;
    g[corner] = -1.0;
    g
}

/// Gradient of the seat deflection (seat minus body at the mount) over the 8 DOFs.
pub fn seat_gradient(vehicle: &Vehicle) -> [f64; 8] {
    let mut g = [0.0; 8];
    g[4] = 1.0;
    g[5] = -1.0;
    g[6] = vehicle.seat_x;
    g[7] = -vehicle.seat_y;
    g
}

impl DesignModel {
    /// The model of a vehicle. Without a seat, the seat DOF is pinned (its rows stay zero).
    pub fn of(vehicle: &Vehicle) -> Self {
        let mut k = SMatrix::<f64, 8, 8>::zeros();
        let mut c = SMatrix::<f64, 8, 8>::zeros();
        let mut input = SMatrix::<f64, 8, M>::zeros();
        let outer = |m: &mut SMatrix<f64, 8, 8>, g: &[f64; 8], coefficient: f64| {
            for i in 0..8 {
                for j in 0..8 {
                    m[(i, j)] += coefficient * g[i] * g[j];
                }
            }
        };
        let springs = vehicle.springs();
        for corner in 0..4 {
            let g = corner_gradient(vehicle, corner);
            outer(&mut k, &g, springs[corner]);
            outer(&mut c, &g, vehicle.damping);
            k[(corner, corner)] += vehicle.tyre_stiffness;
            for i in 0..8 {
                input[(i, corner)] = g[i];
            }
        }
        let wheel = vehicle.wheel_masses();
        let mut mass = [
            wheel[0],
            wheel[1],
            wheel[2],
            wheel[3],
            vehicle.seat_mass,
            vehicle.body_mass,
            vehicle.pitch_inertia,
            vehicle.roll_inertia,
        ];
        if vehicle.has_seat() {
            let g = seat_gradient(vehicle);
            outer(&mut k, &g, vehicle.seat_spring);
            outer(&mut c, &g, vehicle.seat_damping);
            for i in 0..8 {
                input[(i, 4)] = g[i];
            }
        } else {
            mass[4] = 1.0; // pinned: no coupling, no input
        }
        let mut a = SMatrix::<f64, N, N>::zeros();
        let mut b = SMatrix::<f64, N, M>::zeros();
        for i in 0..8 {
            a[(i, 8 + i)] = 1.0;
            if i == 4 && !vehicle.has_seat() {
                a[(i, 8 + i)] = 0.0;
                continue;
            }
            for j in 0..8 {
                a[(8 + i, j)] = -k[(i, j)] / mass[i];
                a[(8 + i, 8 + j)] = -c[(i, j)] / mass[i];
            }
            for j in 0..M {
                b[(8 + i, j)] = input[(i, j)] / mass[i];
            }
        }
        DesignModel { a, b }
    }

    /// Zero-order-hold discretisation at step `dt`: (Ad, Bd).
    pub fn discretise(&self, dt: f64) -> (SMatrix<f64, N, N>, SMatrix<f64, N, M>) {
        let mut aug = DMatrix::<f64>::zeros(N + M, N + M);
        aug.view_mut((0, 0), (N, N)).copy_from(&(self.a * dt));
        aug.view_mut((0, N), (N, M)).copy_from(&(self.b * dt));
        let e = aug.exp();
        let ad = SMatrix::<f64, N, N>::from_fn(|i, j| e[(i, j)]);
        let bd = SMatrix::<f64, N, M>::from_fn(|i, j| e[(i, N + j)]);
        (ad, bd)
    }
}
