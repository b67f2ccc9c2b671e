//! The car linearised about static equilibrium: M q̈ + C q̇ + K q = B u + R r.
//!
//! Built from the geometry and the elements' slopes at zero deflection and rate (spring
//! rates, mean damping plus the strut friction's slope, tyre rates, seat), independently of
//! the nonlinear force code, so a finite-difference Jacobian of that code checks it.

use nalgebra::DMatrix;

use crate::model::{Car, DOF, HEAVE, PITCH, ROLL, SEAT, WHEEL};

/// Actuator inputs: four corner forces then the seat force.
pub const INPUTS: usize = 5;

/// Second-order linear model over the car's active DOFs.
#[derive(Debug, Clone)]
pub struct LinearModel {
    /// Full-state DOF index of each row (the seat is absent from a 7-DOF car).
    pub dofs: Vec<usize>,
    /// Mass matrix.
    pub mass: DMatrix<f64>,
    /// Damping matrix.
    pub damping: DMatrix<f64>,
    /// Stiffness matrix.
    pub stiffness: DMatrix<f64>,
    /// Generalised forces of the five actuator inputs (columns FL, FR, RL, RR, seat).
    pub input: DMatrix<f64>,
    /// Generalised forces of the four road heights (columns FL, FR, RL, RR).
    pub road: DMatrix<f64>,
}

impl LinearModel {
    /// The linearisation of a car.
    pub fn of(car: &Car) -> Self {
        let dofs: Vec<usize> = (0..DOF).filter(|&j| j != SEAT || car.has_seat()).collect();
        let n = dofs.len();
        let row = |full: usize| dofs.iter().position(|&j| j == full);
        let p = car.params();
        let s = &p.suspension;
        let inertia = car.dof_inertia();
        let mut mass = DMatrix::zeros(n, n);
        for (r, &j) in dofs.iter().enumerate() {
            mass[(r, r)] = inertia[j];
        }
        let mut damping = DMatrix::zeros(n, n);
        let mut stiffness = DMatrix::zeros(n, n);
        let mut input = DMatrix::zeros(n, 5);
        let mut road = DMatrix::zeros(n, 4);
        // Add a coefficient times g g^T for a deflection d = g . q.
        let add = |m: &mut DMatrix<f64>, g: &[(usize, f64)], coefficient: f64| {
            for &(a, ga) in g {
                for &(b, gb) in g {
                    if let (Some(ra), Some(rb)) = (row(a), row(b)) {
                        m[(ra, rb)] += coefficient * ga * gb;
                    }
                }
            }
        };
        let strut_damping = s.damping + s.coulomb_friction / s.friction_velocity;
        for corner in 0..4 {
            let (x, y) = car.corner_xy(corner);
            let g = [(HEAVE, 1.0), (PITCH, -x), (ROLL, y), (WHEEL + corner, -1.0)];
            add(&mut stiffness, &g, car.spring_rate(corner));
            add(&mut damping, &g, strut_damping);
            for &(j, gj) in &g {
                if let Some(r) = row(j) {
                    input[(r, corner)] += gj;
                }
            }
            if let Some(r) = row(WHEEL + corner) {
                stiffness[(r, r)] += p.wheels.tyre_stiffness;
                road[(r, corner)] += p.wheels.tyre_stiffness;
            }
        }
        if car.has_seat() {
            let seat = &p.seat;
            let g = [(SEAT, 1.0), (HEAVE, -1.0), (PITCH, seat.x), (ROLL, -seat.y)];
            add(&mut stiffness, &g, seat.stiffness);
            add(&mut damping, &g, seat.damping);
            for &(j, gj) in &g {
                if let Some(r) = row(j) {
                    input[(r, 4)] += gj;
                }
            }
        }
        LinearModel {
            dofs,
            mass,
            damping,
            stiffness,
            input,
            road,
        }
    }

    /// Number of DOFs.
    pub fn dof_count(&self) -> usize {
        self.dofs.len()
    }

    fn mass_inverse(&self) -> DMatrix<f64> {
        // Diagonal by construction.
        DMatrix::from_diagonal(&self.mass.diagonal().map(|m| 1.0 / m))
    }

    /// First-order state matrix over [q, q̇].
    pub fn state_matrix(&self) -> DMatrix<f64> {
        let n = self.dof_count();
        let minv = self.mass_inverse();
        let mut a = DMatrix::zeros(2 * n, 2 * n);
        a.view_mut((0, n), (n, n)).fill_with_identity();
        a.view_mut((n, 0), (n, n))
            .copy_from(&(-&minv * &self.stiffness));
        a.view_mut((n, n), (n, n))
            .copy_from(&(-&minv * &self.damping));
        a
    }

    /// First-order input matrix of the five actuators.
    pub fn input_matrix(&self) -> DMatrix<f64> {
        let n = self.dof_count();
        let mut b = DMatrix::zeros(2 * n, 5);
        b.view_mut((n, 0), (n, 5))
            .copy_from(&(self.mass_inverse() * &self.input));
        b
    }

    /// First-order input matrix of the four road heights.
    pub fn road_matrix(&self) -> DMatrix<f64> {
        let n = self.dof_count();
        let mut b = DMatrix::zeros(2 * n, 4);
        b.view_mut((n, 0), (n, 4))
            .copy_from(&(self.mass_inverse() * &self.road));
        b
    }
}
