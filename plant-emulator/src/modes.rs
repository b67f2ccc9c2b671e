//! Modal analysis of the linearised car: natural frequency |λ|/2π, damping ratio −Re λ/|λ|
//! and a label from which DOF holds most of the mode's kinetic energy.
//!
//! An underdamped mode is a complex pair of eigenvalues. An overdamped one (dampers stiff
//! enough, say 5000 N·s/m) is two real eigenvalues λ1, λ2 with the same shape; it is listed
//! too, marked, with its undamped natural frequency √(λ1λ2)/2π and damping ratio
//! −(λ1 + λ2)/(2√(λ1λ2)) > 1, so the list always holds one mode per degree of freedom.

use nalgebra::{Complex, DMatrix};
use serde::Serialize;

use crate::linear::LinearModel;
use crate::model::{Car, HEAVE, PITCH, ROLL, SEAT};

/// One vibration mode.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Mode {
    /// Natural frequency, Hz.
    pub hz: f64,
    /// Damping ratio.
    pub zeta: f64,
    /// Two real eigenvalues instead of a complex pair: the mode does not oscillate.
    pub overdamped: bool,
    /// `heave`, `pitch`, `roll`, `seat`, `wheel-hop front` or `wheel-hop rear`.
    pub label: String,
    /// Share of the mode's kinetic energy per full-state DOF (sums to 1).
    #[serde(skip)]
    pub energy_share: [f64; crate::model::DOF],
}

fn eigenvector(a: &DMatrix<f64>, lambda: Complex<f64>) -> Vec<Complex<f64>> {
    let n = a.nrows();
    let shifted = DMatrix::from_fn(n, n, |i, j| {
        Complex::new(a[(i, j)], 0.0)
            - if i == j {
                lambda
            } else {
                Complex::new(0.0, 0.0)
            }
    });
    let svd = shifted.svd(false, true);
    let v_t = svd
        .v_t
        .unwrap_or_else(|| unreachable!("SVD was asked for V"));
    let smallest = svd
        .singular_values
        .iter()
        .enumerate()
        .min_by(|x, y| x.1.total_cmp(y.1))
        .map_or(0, |(i, _)| i);
    // Rows of V^H are conjugated right singular vectors.
    (0..n).map(|j| v_t[(smallest, j)].conj()).collect()
}

/// Eigenvalues with an imaginary part below this are real (rad/s).
const REAL: f64 = 1e-9;

/// The modes of a car, lowest frequency first.
pub fn modes(car: &Car) -> Vec<Mode> {
    let model = LinearModel::of(car);
    let a = model.state_matrix();
    let n = model.dof_count();
    let inertia = car.dof_inertia();
    let shape = |lambda: Complex<f64>| {
        let v = eigenvector(&a, lambda);
        let mut share = [0.0; crate::model::DOF];
        // Velocities are lambda times positions: the position part carries the shape.
        for (r, &j) in model.dofs.iter().enumerate().take(n) {
            share[j] = inertia[j] * v[r].norm_sqr();
        }
        let total: f64 = share.iter().sum();
        if total > 0.0 {
            share.iter_mut().for_each(|s| *s /= total);
        }
        share
    };
    let eigenvalues = a.complex_eigenvalues();
    let mut out: Vec<Mode> = eigenvalues
        .iter()
        .filter(|l| l.im > REAL)
        .map(|&lambda| Mode {
            hz: lambda.norm() / (2.0 * std::f64::consts::PI),
            zeta: -lambda.re / lambda.norm(),
            overdamped: false,
            label: String::new(),
            energy_share: shape(lambda),
        })
        .collect();
    let real: Vec<(f64, [f64; crate::model::DOF])> = eigenvalues
        .iter()
        .filter(|l| l.im.abs() <= REAL)
        .map(|&lambda| (lambda.re, shape(lambda)))
        .collect();
    out.extend(overdamped_modes(real));
    out.sort_by(|x, y| x.hz.total_cmp(&y.hz));
    label(&mut out);
    out
}

/// Pairs real eigenvalues whose shapes agree most into overdamped modes (one left without a
/// partner, which a car's model does not produce, is listed alone).
fn overdamped_modes(mut real: Vec<(f64, [f64; crate::model::DOF])>) -> Vec<Mode> {
    let similarity = |x: &[f64; crate::model::DOF], y: &[f64; crate::model::DOF]| -> f64 {
        x.iter().zip(y).map(|(a, b)| a.min(*b)).sum()
    };
    let mut modes = Vec::new();
    while let Some((l1, s1)) = real.pop() {
        let partner = real
            .iter()
            .enumerate()
            .max_by(|x, y| similarity(&s1, &x.1 .1).total_cmp(&similarity(&s1, &y.1 .1)))
            .map(|(i, _)| i);
        let (omega, zeta, share) = match partner {
            Some(i) => {
                let (l2, s2) = real.swap_remove(i);
                let omega = (l1 * l2).abs().sqrt();
                let share = std::array::from_fn(|k| 0.5 * (s1[k] + s2[k]));
                (omega, -(l1 + l2) / (2.0 * omega), share)
            }
            None => (l1.abs(), 1.0, s1),
        };
        modes.push(Mode {
            hz: omega / (2.0 * std::f64::consts::PI),
            zeta,
            overdamped: true,
            label: String::new(),
            energy_share: share,
        });
    }
    modes
}

fn label(modes: &mut [Mode]) {
    let body = |m: &Mode| m.energy_share[HEAVE] + m.energy_share[PITCH] + m.energy_share[ROLL];
    let front = |m: &Mode| m.energy_share[0] + m.energy_share[1];
    let rear = |m: &Mode| m.energy_share[2] + m.energy_share[3];
    let mut body_modes = Vec::new();
    for (i, m) in modes.iter_mut().enumerate() {
        let groups = [
            (body(m), "body"),
            (m.energy_share[SEAT], "seat"),
            (front(m), "wheel-hop front"),
            (rear(m), "wheel-hop rear"),
        ];
        let (_, group) = groups
            .iter()
            .copied()
            .max_by(|x, y| x.0.total_cmp(&y.0))
            .unwrap_or((0.0, "body"));
        if group == "body" {
            body_modes.push(i);
        } else {
            m.label = group.to_string();
        }
    }
    // Body modes are coupled: give heave, pitch and roll each to the mode that holds most
    // of it, strongest first.
    let mut free = vec![(HEAVE, "heave"), (PITCH, "pitch"), (ROLL, "roll")];
    let mut unlabelled = body_modes.clone();
    while !unlabelled.is_empty() {
        let best = unlabelled
            .iter()
            .flat_map(|&i| free.iter().map(move |&(dof, name)| (i, dof, name)))
            .max_by(|x, y| modes[x.0].energy_share[x.1].total_cmp(&modes[y.0].energy_share[y.1]));
        let Some((i, dof, name)) = best else {
            for &i in &unlabelled {
                modes[i].label = "body".to_string();
            }
            break;
        };
        modes[i].label = name.to_string();
        unlabelled.retain(|&k| k != i);
        free.retain(|&(d, _)| d != dof);
    }
}
