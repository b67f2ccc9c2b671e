//! Modal analysis of the linearised car: natural frequency |λ|/2π, damping ratio −Re λ/|λ|
//! and a label from which DOF holds most of the mode's kinetic energy.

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

/// The modes of a car, lowest frequency first.
pub fn modes(car: &Car) -> Vec<Mode> {
    let model = LinearModel::of(car);
    let a = model.state_matrix();
    let n = model.dof_count();
    let inertia = car.dof_inertia();
    let mut out: Vec<Mode> = a
        .complex_eigenvalues()
        .iter()
        .filter(|l| l.im > 1e-9)
        .map(|&lambda| {
            let v = eigenvector(&a, lambda);
            let mut share = [0.0; crate::model::DOF];
            // Velocities are lambda times positions: the position part carries the shape.
            for (r, &j) in model.dofs.iter().enumerate().take(n) {
                share[j] = inertia[j] * v[r].norm_sqr();
            }
            let total: f64 = share.iter().sum();
            share.iter_mut().for_each(|s| *s /= total);
            Mode {
                hz: lambda.norm() / (2.0 * std::f64::consts::PI),
                zeta: -lambda.re / lambda.norm(),
                label: String::new(),
                energy_share: share,
            }
        })
        .collect();
    out.sort_by(|x, y| x.hz.total_cmp(&y.hz));
    label(&mut out);
    out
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
