//! Steady-state Kalman gains of one discrete model: one for every sensor the car has, and
//! one for each set with a single sensor left out (what the filter runs on while that
//! sensor is flagged). Each comes with the innovation variance of every sensor, for the
//! χ² tests.

use nalgebra::SMatrix;

use super::model::{DiscreteModel, MatX, NX, NY};
use super::riccati::filter_covariance;

/// Filter gain.
pub type MatK = SMatrix<f64, NX, NY>;

/// The gain of one sensor set.
#[derive(Debug, Clone)]
pub struct Gain {
    /// x̂ = x⁻ + K ν; the columns of sensors outside the set are zero.
    pub k: MatK,
    /// The next prior gains L ν: what the accelerometers told of this step's unmodelled
    /// force, beyond what the update made of it (S R⁻¹ (I − C K)).
    pub l: MatK,
    /// Each sensor's prior innovation variance C P Cᵀ + R (its own, inside the set or not).
    pub innovation_variance: [f64; NY],
    /// The prior error σ of each state (square roots of P's diagonal).
    pub state_sigma: [f64; NX],
}

/// Why a sensor set gives no gain.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum GainError {
    /// The Riccati iteration did not converge: these sensors cannot observe the car.
    #[error("the Riccati iteration did not converge")]
    NotConverged,
}

/// The gain for the sensors marked in `used`.
///
/// The process and sensor noise are correlated (S): the filter is solved on the equivalent
/// model x' = (Φ − S R⁻¹ C) x + S R⁻¹ y + w̃ with Q̃ = Q − S R⁻¹ Sᵀ, whose noise is not.
pub fn gain(model: &DiscreteModel, used: &[bool; NY]) -> Result<Gain, GainError> {
    type MatR = SMatrix<f64, NY, NY>;
    let mut c_used = model.c;
    let mut s_used = model.s;
    // Sensors outside the set: no row, no correlation, a unit variance that nothing reads.
    let r_used = MatR::from_fn(|i, j| match (used[i] && used[j], i == j) {
        (true, _) => model.r[(i, j)],
        (false, true) => 1.0,
        (false, false) => 0.0,
    });
    for (i, u) in used.iter().enumerate() {
        if !u {
            c_used.row_mut(i).fill(0.0);
            s_used.column_mut(i).fill(0.0);
        }
    }
    let r_inv = r_used.try_inverse().ok_or(GainError::NotConverged)?;
    let s_r_inv = s_used * r_inv;
    let phi = model.phi - s_r_inv * c_used;
    let q = model.qd - s_r_inv * s_used.transpose();
    let q = 0.5 * (q + q.transpose());
    let g: MatX = c_used.transpose() * r_inv * c_used;
    let g = 0.5 * (g + g.transpose());
    let p = filter_covariance(&phi, &g, &q).ok_or(GainError::NotConverged)?;
    let innovation = c_used * p * c_used.transpose() + r_used;
    let innovation_inv = innovation.try_inverse().ok_or(GainError::NotConverged)?;
    let k = p * c_used.transpose() * innovation_inv;
    let mut l = s_r_inv * (MatR::identity() - c_used * k);
    let mut k = k;
    // Subnormal entries (the correlation reaches only the accelerometers' masses) would make
    // every cycle's product slow for nothing.
    for v in k.iter_mut().chain(l.iter_mut()) {
        if v.abs() < f64::MIN_POSITIVE {
            *v = 0.0;
        }
    }
    let full = model.c * p * model.c.transpose();
    let innovation_variance = std::array::from_fn(|i| full[(i, i)] + model.r[(i, i)]);
    let finite = k.iter().chain(l.iter()).all(|v| v.is_finite());
    if !(finite && innovation_variance.iter().all(|v| *v > 0.0)) {
        return Err(GainError::NotConverged);
    }
    Ok(Gain {
        k,
        l,
        innovation_variance,
        state_sigma: std::array::from_fn(|i| p[(i, i)].max(0.0).sqrt()),
    })
}

/// How much larger than with every sensor the error σ of a deflection or a rate may be with
/// one sensor left out, for that set still to count as observing the car.
pub const OBSERVABLE_SIGMA_RATIO: f64 = 3.0;

/// Whether `g` still observes what the laws need as well as `all` does, within
/// [`OBSERVABLE_SIGMA_RATIO`]: every deflection sensor's innovation σ and every rate's σ.
fn observes(g: &Gain, all: &Gain, model: &DiscreteModel) -> bool {
    use super::model::sensor;
    let deflections = (sensor::RIDE..sensor::RIDE + 4)
        .chain([sensor::SEAT_DEFLECTION])
        .filter(|&i| model.fitted[i])
        .all(|i| {
            let ratio = (g.innovation_variance[i] / all.innovation_variance[i]).sqrt();
            ratio <= OBSERVABLE_SIGMA_RATIO
        });
    let rates = (8..16).all(|i| g.state_sigma[i] <= OBSERVABLE_SIGMA_RATIO * all.state_sigma[i]);
    deflections && rates
}

/// The gains of one model: every fitted sensor, then each fitted sensor left out in turn
/// (`None` where that set cannot observe the car: its Riccati iteration does not converge,
/// or some deflection or rate is known [`OBSERVABLE_SIGMA_RATIO`] times worse).
#[derive(Debug, Clone)]
pub struct GainSet {
    /// All fitted sensors.
    pub all: Gain,
    /// Without sensor i.
    pub without: [Option<Gain>; NY],
}

impl GainSet {
    /// Solves every set of `model`.
    pub fn new(model: &DiscreteModel) -> Result<Self, GainError> {
        let all = gain(model, &model.fitted)?;
        let without = std::array::from_fn(|i| {
            if !model.fitted[i] {
                return None;
            }
            let mut used = model.fitted;
            used[i] = false;
            gain(model, &used).ok().filter(|g| observes(g, &all, model))
        });
        Ok(GainSet { all, without })
    }
}
