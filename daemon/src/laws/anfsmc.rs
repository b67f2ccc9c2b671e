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
//! parameter θ: θ̇ = −η_θ · x₁ · r · ∂u_net/∂θ − ν (θ − θ₀), then projection onto bounds (ν is
//! `offset_leakage` for c, faster than `leakage` for the rest: see its documentation). The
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
//!
//! The four channels' networks have the same shape, so they are computed side by side, one
//! SIMD lane per channel ([`Lanes`]): 60 exponentials a step become 15 vector ones, which
//! keeps the step near a microsecond on a plain x86-64 gateway.

use thiserror::Error;
use wide::f64x4;

use super::allocation::{Allocator, SingularGeometry};
use super::channels::{errors, SEAT};
use super::config::{AnfsmcConfig, EquivalentControl};
use super::smc::equivalent_control;
use super::{ControlLaw, LawName};
use crate::measurement::{Command, CornerMode, Measurement};
use crate::vehicle::Vehicle;

/// One value per channel: heave, pitch, roll, seat.
type Lanes = f64x4;

fn splat(value: f64) -> Lanes {
    Lanes::splat(value)
}

fn clamp(x: Lanes, lo: Lanes, hi: Lanes) -> Lanes {
    x.max(lo).min(hi)
}

/// tanh through one exponential, 1 − 2/(e²ʸ + 1), clamped where it is ±1 to double
/// precision anyway (its absolute error stays at a few 1e-16).
fn tanh(y: Lanes) -> Lanes {
    let y = clamp(y, splat(-19.0), splat(19.0));
    splat(1.0) - splat(2.0) / ((y + y).exp() + splat(1.0))
}

/// Below this firing total the sets have all vanished (a far outlier): the output is zero
/// and nothing adapts.
const LEAST_FIRING: f64 = 1e-300;

/// One channel's network parameters, to inspect or set.
#[derive(Debug, Clone, PartialEq)]
pub struct Network {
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
}

impl Network {
    /// Every parameter.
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

/// [`Anfsmc::set_networks`] was given a network of another shape than the law's.
#[derive(Debug, Error, PartialEq)]
#[error("the {channel} network has the wrong shape: this law has {sets} sets per input and {rules} rules")]
pub struct NetworkShapeError {
    /// The channel index (0 heave, 1 pitch, 2 roll, 3 seat).
    pub channel: usize,
    /// Sets per input the law has.
    pub sets: usize,
    /// Rules the law has.
    pub rules: usize,
}

/// The four channels' networks, one lane each. All storage is allocated at construction.
#[derive(Debug, Clone)]
struct Networks {
    sets: usize,
    g: [Vec<Lanes>; 2],
    sigma: [Vec<Lanes>; 2],
    w: Vec<Lanes>,
    lambda: Vec<Lanes>,
    c: Vec<Lanes>,
    psi: Vec<Lanes>,
    initial: Box<Initial>,
    mu: [Vec<Lanes>; 2],
    alpha: Vec<Lanes>,
    h: Vec<Lanes>,
    s: Vec<Lanes>,
    /// Σαₗ and Σαₗqₗ of the last output.
    total: Lanes,
    weighted: Lanes,
}

#[derive(Debug, Clone)]
struct Initial {
    g: [Vec<Lanes>; 2],
    sigma: [Vec<Lanes>; 2],
    w: Vec<Lanes>,
    lambda: Vec<Lanes>,
    psi: Vec<Lanes>,
}

impl Networks {
    fn new(config: &AnfsmcConfig) -> Self {
        let sets = config.sets.max(2);
        let rules = sets * sets;
        let centres: Vec<f64> = (0..sets)
            .map(|j| -1.0 + 2.0 * j as f64 / (sets - 1) as f64)
            .collect();
        let shaped = |outer: f64, centre: f64| 1.0 + (outer - 1.0) * centre.abs();
        let lambda0 = Lanes::new(config.lambda);
        let centre_lanes: Vec<Lanes> = centres.iter().copied().map(splat).collect();
        let initial = Initial {
            g: [centre_lanes.clone(), centre_lanes],
            sigma: [
                vec![splat(config.sigma); sets],
                vec![splat(config.sigma); sets],
            ],
            w: (0..rules)
                .map(|l| splat(shaped(config.outer_rate_weight, centres[l % sets])))
                .collect(),
            lambda: (0..rules)
                .map(|l| lambda0 * shaped(config.outer_error_lambda, centres[l / sets]))
                .collect(),
            psi: vec![Lanes::new(config.psi); rules],
        };
        let zero = splat(0.0);
        Networks {
            sets,
            g: initial.g.clone(),
            sigma: initial.sigma.clone(),
            w: initial.w.clone(),
            lambda: initial.lambda.clone(),
            c: vec![zero; rules],
            psi: initial.psi.clone(),
            initial: Box::new(initial),
            mu: [vec![zero; sets], vec![zero; sets]],
            alpha: vec![zero; rules],
            h: vec![zero; rules],
            s: vec![zero; rules],
            total: zero,
            weighted: zero,
        }
    }

    fn reset(&mut self) {
        let i = &self.initial;
        // Copies, not clones: the shapes match, so a reset (every failsafe entry, on the
        // control thread) allocates nothing.
        for input in 0..2 {
            self.g[input].copy_from_slice(&i.g[input]);
            self.sigma[input].copy_from_slice(&i.sigma[input]);
        }
        self.w.copy_from_slice(&i.w);
        self.lambda.copy_from_slice(&i.lambda);
        self.psi.copy_from_slice(&i.psi);
        self.c.iter_mut().for_each(|c| *c = splat(0.0));
    }

    /// u_net for normalised inputs `x` and physical (e, ė); fills the scratch for adaptation.
    fn output(&mut self, x: [Lanes; 2], e: Lanes, e_rate: Lanes) -> Lanes {
        for (input, &xi) in x.iter().enumerate() {
            let sets = self.g[input].iter().zip(&self.sigma[input]);
            for (mu, (&g, &sg)) in self.mu[input].iter_mut().zip(sets) {
                let d = xi - g;
                *mu = (splat(-0.5) * d * d / (sg * sg)).exp();
            }
        }
        let mut total = splat(0.0);
        let mut weighted = splat(0.0);
        let rules = self.alpha.len();
        let (mu0, mu1) = (&self.mu[0], &self.mu[1]);
        for l in 0..rules {
            let alpha = mu0[l / self.sets] * mu1[l % self.sets];
            let s = e_rate + self.lambda[l] * e + self.c[l];
            let h = tanh(s / self.psi[l]);
            self.alpha[l] = alpha;
            self.s[l] = s;
            self.h[l] = h;
            total += alpha;
            weighted += alpha * self.w[l] * h;
        }
        self.total = total;
        self.weighted = weighted;
        total
            .simd_ge(splat(LEAST_FIRING))
            .select(-weighted / total, splat(0.0))
    }

    /// One gradient step of J = ½x₁² after `output`.
    fn adapt(&mut self, config: &AnfsmcConfig, x: [Lanes; 2], e: Lanes, dt: f64) {
        let rates = &config.rates;
        let bounds = &config.bounds;
        let zero = splat(0.0);
        // Lanes whose sets all vanished keep their parameters: no gradient, no leakage.
        let firing = self.total.simd_ge(splat(LEAST_FIRING));
        let inv_total = firing.select(splat(1.0) / self.total, zero);
        let q_mean = self.weighted * inv_total;
        let grad = x[0] * config.r; // ∂J/∂u
        let leak = firing.select(splat(config.leakage), zero);
        let psi0 = Lanes::new(config.psi);
        let lambda0 = Lanes::new(config.lambda);
        let (step_w, step_lambda, step_c, step_psi) = (
            splat(dt * rates.w) * grad,
            splat(dt * rates.lambda) * grad,
            splat(dt * rates.c) * grad,
            splat(dt * rates.psi) * grad,
        );
        let pull = leak * dt;
        let pull_c = firing.select(splat(config.offset_leakage * dt), zero);
        let (w_lo, w_hi) = (splat(bounds.w.0), splat(bounds.w.1));
        let (lambda_lo, lambda_hi) = (lambda0 * bounds.lambda.0, lambda0 * bounds.lambda.1);
        let (psi_lo, psi_hi) = (psi0 * bounds.psi.0, psi0 * bounds.psi.1);
        let c_max = psi0 * bounds.c;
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
            let inv_psi = splat(1.0) / psi;
            let common = abar * w * (splat(1.0) - h * h) * inv_psi;
            // ∂u/∂w = −ᾱh, ∂u/∂λ = −common·e, ∂u/∂c = −common, ∂u/∂ψ = common·s/ψ.
            self.w[l] = clamp(w + step_w * abar * h - pull * (w - init.w[l]), w_lo, w_hi);
            self.lambda[l] = clamp(
                lambda + step_lambda * common * e - pull * (lambda - init.lambda[l]),
                lambda_lo,
                lambda_hi,
            );
            self.c[l] = clamp(c + step_c * common - pull_c * c, -c_max, c_max);
            self.psi[l] = clamp(
                psi - step_psi * common * s * inv_psi - pull * (psi - init.psi[l]),
                psi_lo,
                psi_hi,
            );
        }
        // Premise parameters: through every rule that uses the set.
        let (rate_g, rate_sigma) = (splat(rates.g) * grad, splat(rates.sigma) * grad);
        let (sigma_lo, sigma_hi) = (splat(bounds.sigma.0), splat(bounds.sigma.1));
        let sets = self.sets;
        for (input, &xi) in x.iter().enumerate() {
            for j in 0..sets {
                let (gc, sg) = (self.g[input][j], self.sigma[input][j]);
                let d = xi - gc;
                // Σ over the rules using this set of ∂u/∂α · α; then the set's own factors.
                let mut through_rules = zero;
                for other in 0..sets {
                    let l = if input == 0 {
                        j * sets + other
                    } else {
                        other * sets + j
                    };
                    through_rules -= (self.w[l] * self.h[l] - q_mean) * self.alpha[l];
                }
                let du_dg = through_rules * inv_total * d / (sg * sg);
                let du_dsigma = du_dg * d / sg;
                let (g0, sigma0) = (init.g[input][j], init.sigma[input][j]);
                self.g[input][j] = clamp(
                    gc - (rate_g * du_dg + leak * (gc - g0)) * dt,
                    g0 - bounds.g,
                    g0 + bounds.g,
                );
                self.sigma[input][j] = clamp(
                    sg - (rate_sigma * du_dsigma + leak * (sg - sigma0)) * dt,
                    sigma_lo,
                    sigma_hi,
                );
            }
        }
    }

    /// One channel's parameters.
    fn channel(&self, ch: usize) -> Network {
        let lane = |v: &[Lanes]| v.iter().map(|p| p.to_array()[ch]).collect::<Vec<f64>>();
        Network {
            g: [lane(&self.g[0]), lane(&self.g[1])],
            sigma: [lane(&self.sigma[0]), lane(&self.sigma[1])],
            w: lane(&self.w),
            lambda: lane(&self.lambda),
            c: lane(&self.c),
            psi: lane(&self.psi),
        }
    }

    /// Sets one channel's parameters; the caller has checked the shape.
    fn set_channel(&mut self, ch: usize, network: &Network) {
        let set = |to: &mut [Lanes], from: &[f64]| {
            for (p, &v) in to.iter_mut().zip(from) {
                p.as_mut_array()[ch] = v;
            }
        };
        for input in 0..2 {
            set(&mut self.g[input], &network.g[input]);
            set(&mut self.sigma[input], &network.sigma[input]);
        }
        set(&mut self.w, &network.w);
        set(&mut self.lambda, &network.lambda);
        set(&mut self.c, &network.c);
        set(&mut self.psi, &network.psi);
    }

    fn fits(&self, network: &Network) -> bool {
        let rules = self.sets * self.sets;
        network
            .g
            .iter()
            .chain(&network.sigma)
            .all(|v| v.len() == self.sets)
            && [&network.w, &network.lambda, &network.c, &network.psi]
                .iter()
                .all(|v| v.len() == rules)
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
    networks: Networks,
    /// M k per channel, and 1/e_scale, 1/ė_scale.
    gain: Lanes,
    error_scale: Lanes,
    rate_scale: Lanes,
    allocator: Allocator,
    vehicle: Vehicle,
}

impl Anfsmc {
    /// For a vehicle; `adapt` false freezes the network at its initial parameters.
    pub fn new(
        config: &AnfsmcConfig,
        form: Form,
        vehicle: &Vehicle,
        adapt: bool,
    ) -> Result<Self, SingularGeometry> {
        Ok(Anfsmc {
            config: config.clone(),
            form,
            adapt,
            networks: Networks::new(config),
            gain: Lanes::new(vehicle.channel_inertia()) * Lanes::new(config.k),
            error_scale: Lanes::new(config.error_scale),
            rate_scale: Lanes::new(config.rate_scale),
            allocator: Allocator::new(vehicle)?,
            vehicle: vehicle.clone(),
        })
    }

    /// The paper's law.
    pub fn printed(
        config: &AnfsmcConfig,
        vehicle: &Vehicle,
        adapt: bool,
    ) -> Result<Self, SingularGeometry> {
        Self::new(config, Form::Printed, vehicle, adapt)
    }

    /// The generalised force of each channel (heave N, pitch and roll N m, seat N) for this
    /// cycle, before allocation and limits; adapts the networks after their output.
    pub fn channel_forces(&mut self, m: &Measurement, dt: f64) -> [f64; 4] {
        let base = match &self.form {
            Form::Printed => [0.0; 4],
            Form::OnEquivalentControl(equivalent) => {
                equivalent_control(equivalent, &self.vehicle, m, &self.config.lambda)
            }
        };
        let errors = errors(m);
        let e = Lanes::new(errors.map(|(e, _)| e));
        let e_rate = Lanes::new(errors.map(|(_, rate)| rate));
        let x = [e / self.error_scale, e_rate / self.rate_scale];
        let u_net = self.networks.output(x, e, e_rate);
        if self.adapt {
            self.networks.adapt(&self.config, x, e, dt);
        }
        (Lanes::new(base) + self.gain * u_net).to_array()
    }

    /// The channel networks' parameters: heave, pitch, roll, seat.
    pub fn networks(&self) -> [Network; 4] {
        std::array::from_fn(|ch| self.networks.channel(ch))
    }

    /// Sets the channel networks' parameters (a saved adaptation, a test's); each must have
    /// this law's shape.
    pub fn set_networks(&mut self, networks: &[Network; 4]) -> Result<(), NetworkShapeError> {
        let sets = self.networks.sets;
        if let Some(channel) = networks.iter().position(|n| !self.networks.fits(n)) {
            return Err(NetworkShapeError {
                channel,
                sets,
                rules: sets * sets,
            });
        }
        for (ch, network) in networks.iter().enumerate() {
            self.networks.set_channel(ch, network);
        }
        Ok(())
    }

    /// Whether every adapted parameter is finite and within its bounds.
    pub fn within_bounds(&self) -> bool {
        let b = &self.config.bounds;
        self.networks().iter().enumerate().all(|(ch, n)| {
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
        self.networks.reset();
    }

    fn adaptation_within_bounds(&self) -> Option<bool> {
        Some(self.within_bounds())
    }
}
