//! The discrete algebraic Riccati equation of a Kalman filter, solved by the structure-
//! preserving doubling algorithm (Chu, Fan, Lin and Wang, 2004): quadratic convergence, a
//! few dozen iterations of fixed-size matrix work, so every gain of the speed table is made
//! at start-up in milliseconds.

use nalgebra::SMatrix;

/// The prior error covariance P of the steady-state filter for x' = Φ x + w (covariance
/// `qd`), y = C x + v, where `g = Cᵀ R⁻¹ C`: the solution of
/// P = Φ P (I + G P)⁻¹ Φᵀ + Qd. `None` when the iteration does not converge (a mode that the
/// sensors cannot see and the model does not damp) or leaves finite numbers.
pub fn filter_covariance<const N: usize>(
    phi: &SMatrix<f64, N, N>,
    g: &SMatrix<f64, N, N>,
    qd: &SMatrix<f64, N, N>,
) -> Option<SMatrix<f64, N, N>> {
    let identity = SMatrix::<f64, N, N>::identity();
    let mut a = phi.transpose();
    let mut g = *g;
    let mut h = *qd;
    for _ in 0..MAX_ITERATIONS {
        let w_inv = (identity + g * h).try_inverse()?;
        let a_w = a * w_inv;
        let a_next = a_w * a;
        let g_next = g + a_w * g * a.transpose();
        let h_next = h + a.transpose() * h * w_inv * a;
        let change = (h_next - h).norm();
        a = a_next;
        g = 0.5 * (g_next + g_next.transpose());
        h = 0.5 * (h_next + h_next.transpose());
        if !(change.is_finite() && h.iter().all(|v| v.is_finite())) {
            return None;
        }
        if change <= TOLERANCE * h.norm() {
            return Some(h);
        }
    }
    None
}

/// Doubling iterations before giving up (each doubles the horizon: 2⁶⁰ steps).
pub const MAX_ITERATIONS: usize = 60;
/// Relative change of P that counts as converged.
pub const TOLERANCE: f64 = 1e-12;
