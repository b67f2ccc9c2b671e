//! ANFSMC, adaptive neuro-fuzzy sliding mode control (paper section IV), in two forms.
//!
//! Per channel (heave, pitch, roll, seat) the paper's law, `anfsmc`, is the network's output
//! alone (eq. 19): force = M k u_net, M the channel's inertia. `anfsmc-eq`, this project's
//! extension, adds the equivalent control u_eq of [`super::smc::equivalent_control`] under
//! it: force = u_eq + M k u_net. The network:
//!
//! - inputs x₁ = e/e_scale and x₂ = ė/ė_scale (e = y − y_ref, y_ref = 0);
//! - Gaussian sets μᵢⱼ(xᵢ) = exp(−(xᵢ − gᵢⱼ)²/(2σᵢⱼ²)), `sets` per input;
//! - rule l = (a, b) fires αₗ = μ₁ₐ(x₁)·μ₂ᵦ(x₂) (product);
//! - consequent qₗ = wₗ·hₗ, hₗ = tanh(sₗ/ψₗ), sₗ = ė + λₗe + cₗ;
//! - weighted average u_net = −Σ αₗqₗ / Σ αₗ (eq. 19), so u_net ∈ [−max w, max w].
//!
//! Adaptation: gradient descent on J = ½x₁², taking ∂y/∂u ≈ r (eqs. 27-32), so for every
//! parameter θ: θ̇ = −η_θ · x₁ · r · ∂u_net/∂θ − ν (θ − θ₀), then projection onto bounds. The
//! printed derivatives (eqs. 33-38) contain slips; these are derived from the network above,
//! with ᾱₗ = αₗ/S, S = Σαₗ and Q = Σ ᾱₗqₗ (so u_net = −Q):
//!
//! - ∂u/∂wₗ = −ᾱₗ hₗ
//! - ∂u/∂λₗ = −ᾱₗ wₗ (1 − hₗ²) e/ψₗ
//! - ∂u/∂cₗ = −ᾱₗ wₗ (1 − hₗ²)/ψₗ
//! - ∂u/∂ψₗ = +ᾱₗ wₗ (1 − hₗ²) sₗ/ψₗ²
//! - ∂u/∂αₗ = −(qₗ − Q)/S, with ∂αₗ/∂gᵢⱼ = αₗ (xᵢ − gᵢⱼ)/σᵢⱼ² and
//!   ∂αₗ/∂σᵢⱼ = αₗ (xᵢ − gᵢⱼ)²/σᵢⱼ³ for the rules that use set j of input i.
//!
//! The leakage ν and the projection keep every parameter finite and bounded (σ, ψ > 0), so
//! the loop cannot diverge; w ≥ its lower bound > 0 keeps the network a sliding-mode term.

use super::allocation::Allocator;
use super::channels::{errors, SEAT};
use super::config::{AnfsmcConfig, EquivalentControl};
use super::smc::equivalent_control;
use super::{ControlLaw, LawName};
use crate::measurement::{Command, CornerMode, Measurement};
use crate::vehicle::Vehicle;

/// tanh through one `exp_m1`, clamped where it is ±1 to double precision anyway.
fn tanh(x: f64) -> f64 {
    let x = x.clamp(-19.0, 19.0);
    let e = (2.0 * x).exp_m1();
    e / (e + 2.0)
}

/// One channel's network. All storage is allocated at construction.
#[derive(Debug, Clone)]
pub struct Network {
    sets: usize,
    /// Set centres per input.
    pub g: [Vec<f64>; 2],
    /// Set widths per input.
    pub sigma: [Vec<f64>; 2],
    /// Consequent weights per rule.
    pub w: Vec<f64>,
    /// Surface slopes per rule.
    pub lambda: Vec<f64>,
    /// Surface offsets per rule.
    pub c: Vec<f64>,
    /// Boundary widths per rule.
    pub psi: Vec<f64>,
    initial: Box<Network0>,
    mu: [Vec<f64>; 2],
    alpha: Vec<f64>,
    h: Vec<f64>,
    s: Vec<f64>,
}

#[derive(Debug, Clone)]
struct Network0 {
    g: [Vec<f64>; 2],
    sigma: [Vec<f64>; 2],
    w: Vec<f64>,
    lambda: Vec<f64>,
    psi: Vec<f64>,
}

impl Network {
    fn new(config: &AnfsmcConfig, channel: usize) -> Self {
        let sets = config.sets.max(2);
        let rules = sets * sets;
        let centres: Vec<f64> = (0..sets)
            .map(|j| -1.0 + 2.0 * j as f64 / (sets - 1) as f64)
            .collect();
        let shaped = |outer: f64, centre: f64| 1.0 + (outer - 1.0) * centre.abs();
        let lambda: Vec<f64> = (0..rules)
            .map(|l| config.lambda[channel] * shaped(config.outer_error_lambda, centres[l / sets]))
            .collect();
        let w: Vec<f64> = (0..rules)
            .map(|l| shaped(config.outer_rate_weight, centres[l % sets]))
            .collect();
        let initial = Network0 {
            g: [centres.clone(), centres.clone()],
            sigma: [vec![config.sigma; sets], vec![config.sigma; sets]],
            w,
            lambda,
            psi: vec![config.psi[channel]; rules],
        };
        Network {
            sets,
            g: initial.g.clone(),
            sigma: initial.sigma.clone(),
            w: initial.w.clone(),
            lambda: initial.lambda.clone(),
            c: vec![0.0; rules],
            psi: initial.psi.clone(),
            initial: Box::new(initial),
            mu: [vec![0.0; sets], vec![0.0; sets]],
            alpha: vec![0.0; rules],
            h: vec![0.0; rules],
            s: vec![0.0; rules],
        }
    }

    fn reset(&mut self) {
        let i = &self.initial;
        // clone_from, not clone: the shapes match, so the buffers are reused and a reset
        // (every failsafe entry, on the control thread) allocates nothing.
        self.g.clone_from(&i.g);
        self.sigma.clone_from(&i.sigma);
        self.w.copy_from_slice(&i.w);
        self.lambda.copy_from_slice(&i.lambda);
        self.psi.copy_from_slice(&i.psi);
        self.c.iter_mut().for_each(|c| *c = 0.0);
    }

    /// u_net for normalised inputs `x` and physical (e, ė); fills the scratch for adaptation.
    fn output(&mut self, x: [f64; 2], e: f64, e_rate: f64) -> f64 {
        for (input, &xi) in x.iter().enumerate() {
            for j in 0..self.sets {
                let d = xi - self.g[input][j];
                let sg = self.sigma[input][j];
                self.mu[input][j] = (-0.5 * d * d / (sg * sg)).exp();
            }
        }
        let mut total = 0.0;
        let mut weighted = 0.0;
        for a in 0..self.sets {
            for b in 0..self.sets {
                let l = a * self.sets + b;
                let alpha = self.mu[0][a] * self.mu[1][b];
                let s = e_rate + self.lambda[l] * e + self.c[l];
                let h = tanh(s / self.psi[l]);
                self.alpha[l] = alpha;
                self.s[l] = s;
                self.h[l] = h;
                total += alpha;
                weighted += alpha * self.w[l] * h;
            }
        }
        // Gaussian sets never all vanish for finite inputs; the guard keeps far outliers finite.
        if total < 1e-300 {
            return 0.0;
        }
        -weighted / total
    }

    /// One gradient step of J = ½x₁² after `output`.
    fn adapt(&mut self, config: &AnfsmcConfig, channel: usize, x: [f64; 2], e: f64, dt: f64) {
        let rates = &config.rates;
        let bounds = &config.bounds;
        let total: f64 = self.alpha.iter().sum();
        if total < 1e-300 {
            return;
        }
        let inv_total = 1.0 / total;
        let q_mean: f64 = (0..self.alpha.len())
            .map(|l| self.alpha[l] * self.w[l] * self.h[l])
            .sum::<f64>()
            * inv_total;
        let grad = x[0] * config.r; // ∂J/∂u
        let leak = config.leakage;
        let psi0 = config.psi[channel];
        let lambda0 = config.lambda[channel];
        // Step sizes of this cycle, hoisted out of the rule loop.
        let (step_w, step_lambda, step_c, step_psi) = (
            dt * rates.w * grad,
            dt * rates.lambda * grad,
            dt * rates.c * grad,
            dt * rates.psi * grad,
        );
        let pull = dt * leak;
        let (lambda_lo, lambda_hi) = (bounds.lambda.0 * lambda0, bounds.lambda.1 * lambda0);
        let (psi_lo, psi_hi) = (bounds.psi.0 * psi0, bounds.psi.1 * psi0);
        let c_max = bounds.c * psi0;
        let init = &self.initial;
        for l in 0..self.alpha.len() {
            let abar = self.alpha[l] * inv_total;
            let (w, h, s, psi, lambda, c) = (
                self.w[l],
                self.h[l],
                self.s[l],
                self.psi[l],
                self.lambda[l],
                self.c[l],
            );
            let inv_psi = 1.0 / psi;
            let common = abar * w * (1.0 - h * h) * inv_psi;
            // ∂u/∂w = −ᾱh, ∂u/∂λ = −common·e, ∂u/∂c = −common, ∂u/∂ψ = common·s/ψ.
            self.w[l] =
                (w + step_w * abar * h - pull * (w - init.w[l])).clamp(bounds.w.0, bounds.w.1);
            self.lambda[l] = (lambda + step_lambda * common * e - pull * (lambda - init.lambda[l]))
                .clamp(lambda_lo, lambda_hi);
            self.c[l] = (c + step_c * common - pull * c).clamp(-c_max, c_max);
            self.psi[l] = (psi - step_psi * common * s * inv_psi - pull * (psi - init.psi[l]))
                .clamp(psi_lo, psi_hi);
        }
        // Premise parameters: through every rule that uses the set.
        for (input, &xi) in x.iter().enumerate() {
            for j in 0..self.sets {
                let (gc, sg) = (self.g[input][j], self.sigma[input][j]);
                let d = xi - gc;
                // Σ over the rules using this set of ∂u/∂α · α; then the set's own factors.
                let mut through_rules = 0.0;
                for other in 0..self.sets {
                    let l = if input == 0 {
                        j * self.sets + other
                    } else {
                        other * self.sets + j
                    };
                    through_rules -= (self.w[l] * self.h[l] - q_mean) * self.alpha[l];
                }
                let du_dg = through_rules * inv_total * d / (sg * sg);
                let du_dsigma = du_dg * d / sg;
                let init = &self.initial;
                let g0 = init.g[input][j];
                self.g[input][j] = (gc - dt * (rates.g * grad * du_dg + leak * (gc - g0)))
                    .clamp(g0 - bounds.g, g0 + bounds.g);
                self.sigma[input][j] = (sg
                    - dt * (rates.sigma * grad * du_dsigma + leak * (sg - init.sigma[input][j])))
                    .clamp(bounds.sigma.0, bounds.sigma.1);
            }
        }
    }

    /// Every adapted parameter, for inspection.
    pub fn parameters(&self) -> impl Iterator<Item = f64> + '_ {
        self.g
            .iter()
            .chain(&self.sigma)
            .flatten()
            .chain(&self.w)
            .chain(&self.lambda)
            .chain(&self.c)
            .chain(&self.psi)
            .copied()
    }
}

/// Which ANFSMC.
#[derive(Debug, Clone, PartialEq)]
pub enum Form {
    /// The paper's law as printed: the network alone.
    Printed,
    /// The network on top of an equivalent control (`anfsmc-eq`).
    OnEquivalentControl(EquivalentControl),
}

/// The ANFSMC law.
#[derive(Debug, Clone)]
pub struct Anfsmc {
    config: AnfsmcConfig,
    form: Form,
    adapt: bool,
    networks: [Network; 4],
    allocator: Allocator,
    vehicle: Vehicle,
}

impl Anfsmc {
    /// For a vehicle; `adapt` false freezes the network at its initial parameters.
    pub fn new(config: &AnfsmcConfig, form: Form, vehicle: &Vehicle, adapt: bool) -> Self {
        let networks = std::array::from_fn(|ch| Network::new(config, ch));
        Anfsmc {
            config: config.clone(),
            form,
            adapt,
            networks,
            allocator: Allocator::new(vehicle),
            vehicle: vehicle.clone(),
        }
    }

    /// The paper's law.
    pub fn printed(config: &AnfsmcConfig, vehicle: &Vehicle, adapt: bool) -> Self {
        Self::new(config, Form::Printed, vehicle, adapt)
    }

    /// The generalised force of each channel (heave N, pitch and roll N m, seat N) for this
    /// cycle, before allocation and limits; adapts the networks after their output.
    pub fn channel_forces(&mut self, m: &Measurement, dt: f64) -> [f64; 4] {
        let c = &self.config;
        let base = match &self.form {
            Form::Printed => [0.0; 4],
            Form::OnEquivalentControl(equivalent) => {
                equivalent_control(equivalent, &self.vehicle, m, &c.lambda)
            }
        };
        let inertia = self.vehicle.channel_inertia();
        let e = errors(m);
        std::array::from_fn(|ch| {
            let x = [e[ch].0 / c.error_scale[ch], e[ch].1 / c.rate_scale[ch]];
            let u_net = self.networks[ch].output(x, e[ch].0, e[ch].1);
            if self.adapt {
                self.networks[ch].adapt(c, ch, x, e[ch].0, dt);
            }
            base[ch] + inertia[ch] * c.k[ch] * u_net
        })
    }

    /// The channel networks: heave, pitch, roll, seat.
    pub fn networks(&self) -> &[Network; 4] {
        &self.networks
    }

    /// The channel networks, to set their parameters (a saved adaptation, a test's).
    pub fn networks_mut(&mut self) -> &mut [Network; 4] {
        &mut self.networks
    }

    /// Whether every adapted parameter is finite and within its bounds.
    pub fn within_bounds(&self) -> bool {
        let b = &self.config.bounds;
        self.networks.iter().enumerate().all(|(ch, n)| {
            let psi0 = self.config.psi[ch];
            let lambda0 = self.config.lambda[ch];
            let tol = 1e-12;
            n.parameters().all(f64::is_finite)
                && n.w.iter().all(|w| (b.w.0 - tol..=b.w.1 + tol).contains(w))
                && n.psi
                    .iter()
                    .all(|p| *p > 0.0 && (b.psi.0 * psi0 - tol..=b.psi.1 * psi0 + tol).contains(p))
                && n.lambda
                    .iter()
                    .all(|l| (b.lambda.0 * lambda0 - tol..=b.lambda.1 * lambda0 + tol).contains(l))
                && n.c.iter().all(|c| c.abs() <= b.c * psi0 + tol)
                && n.sigma
                    .iter()
                    .flatten()
                    .all(|s| *s > 0.0 && (b.sigma.0 - tol..=b.sigma.1 + tol).contains(s))
        })
    }
}

impl ControlLaw for Anfsmc {
    fn name(&self) -> LawName {
        match (&self.form, self.adapt) {
            (Form::Printed, true) => LawName::Anfsmc,
            (Form::Printed, false) => LawName::AnfsmcFixed,
            (Form::OnEquivalentControl(_), true) => LawName::AnfsmcEq,
            (Form::OnEquivalentControl(_), false) => LawName::AnfsmcEqFixed,
        }
    }

    fn step(&mut self, m: &Measurement, dt: f64) -> Command {
        let force = self.channel_forces(m, dt);
        Command {
            mode: CornerMode::Force,
            corners: self.allocator.corners([force[0], force[1], force[2]]),
            seat: force[SEAT],
        }
    }

    fn reset(&mut self) {
        self.networks.iter_mut().for_each(Network::reset);
    }

    fn adaptation_within_bounds(&self) -> Option<bool> {
        Some(self.within_bounds())
    }
}
