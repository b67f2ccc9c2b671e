//! Generalised body forces (heave force, pitch moment, roll moment) to the four corners.
//!
//! A corner force f_i at (x_i, y_i) gives heave Σf, pitch moment −Σx f and roll moment Σy f
//! (pitch positive nose down, roll positive right side down). Four actuators for three
//! channels: the least-squares (minimum-norm) split u = Gᵀ(GGᵀ)⁻¹ w.

use nalgebra::{Matrix3, SMatrix, Vector3};

use crate::vehicle::Vehicle;

/// Corner positions that cannot split a force into heave, pitch and roll: all four on one
/// line, or so far apart or so close that GGᵀ cannot be inverted in floating point.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("the corner positions {corners:?} (x, y from the CG, m) cannot carry heave, pitch and roll apart: check the vehicle's cg_to_* distances")]
pub struct SingularGeometry {
    /// Corner (x, y) FL, FR, RL, RR.
    pub corners: [(f64, f64); 4],
}

/// The corner allocation of one vehicle.
#[derive(Debug, Clone)]
pub struct Allocator {
    pseudo_inverse: SMatrix<f64, 4, 3>,
    geometry: SMatrix<f64, 3, 4>,
}

impl Allocator {
    /// For a vehicle's corner positions.
    pub fn new(vehicle: &Vehicle) -> Result<Self, SingularGeometry> {
        let xy = vehicle.corner_xy();
        let geometry = SMatrix::<f64, 3, 4>::from_fn(|r, c| match r {
            0 => 1.0,
            1 => -xy[c].0,
            _ => xy[c].1,
        });
        let ggt: Matrix3<f64> = geometry * geometry.transpose();
        let pseudo_inverse = ggt
            .try_inverse()
            .map(|inverse| geometry.transpose() * inverse)
            .filter(|p| p.iter().all(|v| v.is_finite()))
            .ok_or(SingularGeometry { corners: xy })?;
        Ok(Allocator {
            pseudo_inverse,
            geometry,
        })
    }

    /// Corner forces FL, FR, RL, RR for [heave force, pitch moment, roll moment].
    pub fn corners(&self, generalised: [f64; 3]) -> [f64; 4] {
        let u = self.pseudo_inverse * Vector3::from(generalised);
        [u[0], u[1], u[2], u[3]]
    }

    /// The generalised forces of corner forces.
    pub fn generalised(&self, corners: [f64; 4]) -> [f64; 3] {
        let w = self.geometry * nalgebra::Vector4::from(corners);
        [w[0], w[1], w[2]]
    }
}
