//! Gains and structure of every law. Each table's `Default` is its untuned value, derived
//! from the default car where it can be; the shipped gains lay `hil tune`'s output over
//! them ([`super::shipped`]). All channel arrays are in the order heave, pitch, roll, seat.

use serde::{Deserialize, Serialize};

/// Every law's settings. [`Default`] is the shipped gains ([`super::shipped`]); a file's
/// `[laws]` tables are read with [`LawConfig::from_toml_table`], over the shipped gains.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default = "LawConfig::untuned")]
pub struct LawConfig {
    /// Clipped continuous skyhook on variable dampers.
    pub semi_active: SemiActiveConfig,
    /// Active skyhook.
    pub skyhook: SkyhookConfig,
    /// PID per channel.
    pub pid: PidConfig,
    /// Sliding mode (both boundary layers).
    pub smc: SmcConfig,
    /// LQR.
    pub lqr: LqrConfig,
    /// ANFSMC, the paper's law as printed.
    pub anfsmc: AnfsmcConfig,
    /// ANFSMC-EQ: the same network on top of an equivalent control.
    pub anfsmc_eq: AnfsmcEqConfig,
}

impl Default for LawConfig {
    fn default() -> Self {
        super::shipped::shipped().clone()
    }
}

impl LawConfig {
    /// Every law's values before tuning: what `hil tune` starts from and what a law without
    /// a shipped tuning runs.
    pub fn untuned() -> Self {
        LawConfig {
            semi_active: SemiActiveConfig::default(),
            skyhook: SkyhookConfig::default(),
            pid: PidConfig::default(),
            smc: SmcConfig::default(),
            lqr: LqrConfig::default(),
            anfsmc: AnfsmcConfig::default(),
            anfsmc_eq: AnfsmcEqConfig::default(),
        }
    }

    /// The first learning rate of an adaptive law outside [`RATE_FACTORS`] times its
    /// shipped value: its dotted key, its value and the factor.
    pub fn rate_outside_range(&self) -> Option<(String, f64, f64)> {
        let shipped = Self::default();
        let networks = [
            ("anfsmc", &self.anfsmc.rates, &shipped.anfsmc.rates),
            (
                "anfsmc_eq.network",
                &self.anfsmc_eq.network.rates,
                &shipped.anfsmc_eq.network.rates,
            ),
        ];
        for (table, ours, theirs) in networks {
            for ((name, value), (_, reference)) in ours.named().into_iter().zip(theirs.named()) {
                let factor = value / reference;
                // A rate written as the range's end times the shipped one is inside it.
                let slack = 1e-9;
                if !(factor >= RATE_FACTORS.0 * (1.0 - slack)
                    && factor <= RATE_FACTORS.1 * (1.0 + slack))
                {
                    return Some((format!("laws.{table}.rates.{name}"), value, factor));
                }
            }
        }
        None
    }

    /// The shipped gains with `table` (a file's `[laws]` tables) laid over them.
    pub fn from_toml_table(table: toml::Table) -> Result<Self, super::shipped::OverlayError> {
        super::shipped::overlay(super::shipped::shipped(), table)
    }
}

/// Semi-active skyhook.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SemiActiveConfig {
    /// Skyhook damping per corner, N s/m: the damper is asked for −c_sky·v_body.
    pub skyhook_damping: f64,
    /// Softest setting the law uses in bump (compression), N s/m (at least the damper's own
    /// minimum): where the skyhook force cannot be made, the damper goes this soft.
    pub soft_damping: f64,
    /// Softest setting in rebound (extension), N s/m.
    pub soft_rebound_damping: f64,
}

impl Default for SemiActiveConfig {
    fn default() -> Self {
        SemiActiveConfig {
            skyhook_damping: 6000.0,
            soft_damping: 500.0,
            soft_rebound_damping: 1500.0,
        }
    }
}

/// Active skyhook: per channel F = −c·ẏ − k·y, plus cancelling part of the passive damper.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SkyhookConfig {
    /// Sky damping per channel (N s/m, N m s/rad).
    pub damping: [f64; 4],
    /// Sky spring per channel (N/m, N m/rad).
    pub stiffness: [f64; 4],
    /// Fraction of the nominal passive damper force cancelled.
    pub damper_cancel: f64,
}

impl Default for SkyhookConfig {
    fn default() -> Self {
        SkyhookConfig {
            damping: [12_000.0, 15_000.0, 5_000.0, 1_500.0],
            stiffness: [0.0; 4],
            damper_cancel: 0.8,
        }
    }
}

/// PID per channel on the output (reference zero).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PidConfig {
    /// Proportional gains.
    pub kp: [f64; 4],
    /// Integral gains.
    pub ki: [f64; 4],
    /// Derivative gains.
    pub kd: [f64; 4],
    /// Bound on each integrator's contribution, as a fraction of the channel's force reach.
    pub integral_limit: f64,
}

impl Default for PidConfig {
    fn default() -> Self {
        PidConfig {
            kp: [20_000.0, 20_000.0, 8_000.0, 3_000.0],
            ki: [0.0; 4],
            kd: [10_000.0, 12_000.0, 4_000.0, 1_200.0],
            integral_limit: 0.2,
        }
    }
}

/// Equivalent control shared by SMC and ANFSMC: cancel these fractions of the nominal passive
/// spring and damper forces on each channel.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EquivalentControl {
    /// Fraction of the spring force cancelled, per channel.
    pub spring_cancel: [f64; 4],
    /// Fraction of the damper force cancelled, per channel.
    pub damper_cancel: [f64; 4],
}

impl Default for EquivalentControl {
    fn default() -> Self {
        EquivalentControl {
            spring_cancel: [0.5, 0.5, 0.5, 0.5],
            damper_cancel: [0.9, 0.9, 0.9, 0.9],
        }
    }
}

/// Sliding mode: s = ė + λe, u = u_eq − M k sat(s/φ) (or tanh).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SmcConfig {
    /// Equivalent control.
    pub equivalent: EquivalentControl,
    /// Surface slope λ per channel, 1/s.
    pub lambda: [f64; 4],
    /// Switching gain per channel, as an acceleration (m/s², rad/s²).
    pub k: [f64; 4],
    /// Boundary layer width φ per channel (m/s, rad/s).
    pub boundary: [f64; 4],
}

impl Default for SmcConfig {
    fn default() -> Self {
        SmcConfig {
            equivalent: EquivalentControl::default(),
            lambda: [4.0, 4.0, 4.0, 4.0],
            k: [3.0, 3.0, 4.0, 3.0],
            boundary: [0.3, 0.3, 0.3, 0.3],
        }
    }
}

/// LQR weights on the design model; costs are per unit of each quantity squared.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LqrConfig {
    /// On heave, pitch, roll, seat displacement.
    pub displacement: [f64; 4],
    /// On their rates.
    pub velocity: [f64; 4],
    /// On their accelerations.
    pub acceleration: [f64; 4],
    /// On each suspension deflection.
    pub travel: f64,
    /// On each wheel's heave (tyre deflection with the road at zero).
    pub tyre: f64,
    /// On each corner force, per N².
    pub corner_force: f64,
    /// On the seat force, per N².
    pub seat_force: f64,
    /// Drop the feedback of absolute wheel heave: on a real road it is road height plus tyre
    /// deflection, and the design model (road at zero) would read the road as tyre load.
    pub ignore_wheel_position: bool,
}

impl Default for LqrConfig {
    fn default() -> Self {
        // Tuned on paper-bumps with the same sweep effort as the other laws; see README.
        LqrConfig {
            displacement: [1.0e6, 3.0e6, 3.0e6, 1.0e6],
            velocity: [3.0e5, 3.0e5, 3.0e4, 3.0e4],
            acceleration: [30.0, 30.0, 30.0, 30.0],
            travel: 1.0e4,
            tyre: 1.0e4,
            corner_force: 3.0e-5,
            seat_force: 3.0e-5,
            ignore_wheel_position: true,
        }
    }
}

/// ANFSMC's network: per channel, inputs e and ė with Gaussian sets, product firing
/// strengths, rule consequents w_l k tanh((ė + λ_l e + c_l)/ψ_l), weighted-average
/// defuzzification, online gradient descent on J = ½e² with ∂y/∂u ≈ r.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AnfsmcConfig {
    /// Gaussian sets per input (rules = sets²).
    pub sets: usize,
    /// Scale of e per channel (m, rad): the outer set centres sit at ±1 scale.
    pub error_scale: [f64; 4],
    /// Scale of ė per channel (m/s, rad/s).
    pub rate_scale: [f64; 4],
    /// Initial width of every set, in scale units.
    pub sigma: f64,
    /// Output gain k per channel, per unit of the channel's inertia (m/s², rad/s²): the
    /// paper's k is this times the body mass, pitch or roll inertia or seat mass, so one
    /// gain set fits cars of other masses.
    pub k: [f64; 4],
    /// Initial λ of every rule per channel, 1/s.
    pub lambda: [f64; 4],
    /// Initial ψ of every rule per channel (m/s, rad/s).
    pub psi: [f64; 4],
    /// Initial λ of the rules on the outer e sets, as a multiple of `lambda` (rules between
    /// scale linearly with the set centre): below 1, large excursions are regulated softly
    /// and leave rattle space for the road.
    pub outer_error_lambda: f64,
    /// Initial w of the rules on the outer ė sets (rules between scale linearly).
    pub outer_rate_weight: f64,
    /// Learning rates.
    pub rates: LearningRates,
    /// ∂y/∂u ≈ r, the plant's input sensitivity sign and size (per unit of normalised force).
    pub r: f64,
    /// Leakage pulling every parameter but c back to its initial value, 1/s.
    pub leakage: f64,
    /// Leakage pulling the surface offsets c back to 0, 1/s. With the car at rest (e = ė = 0)
    /// c is the only parameter that makes a force (sₗ = cₗ there) and the gradient is zero, so
    /// this is how fast a law that wound up against a car that stopped responding lets go.
    pub offset_leakage: f64,
    /// Adapted parameters stay within these bounds.
    pub bounds: AnfsmcBounds,
}

/// ANFSMC-EQ, this project's extension of the paper's law: u = u_eq + M k u_net. Untuned:
/// the network at its untuned values over the sliding mode's untuned equivalent control.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AnfsmcEqConfig {
    /// Equivalent control under the network.
    pub equivalent: EquivalentControl,
    /// The network on top.
    pub network: AnfsmcConfig,
}

/// Gradient step sizes per parameter group.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LearningRates {
    /// Set centres g.
    pub g: f64,
    /// Set widths σ.
    pub sigma: f64,
    /// Consequent weights w.
    pub w: f64,
    /// Surface slopes λ.
    pub lambda: f64,
    /// Surface offsets c.
    pub c: f64,
    /// Boundary widths ψ.
    pub psi: f64,
}

/// The learning-rate factors suspd accepts: each rate of an adaptive law over its shipped
/// value. On the validation set from the sensors (`hil adaptation`) both adaptive laws
/// stayed stable at every factor from ×0.1 to ×10 and inside the rattle space up to ×1
/// (travel 0.144 m at most), but at ×2 `anfsmc-eq` reached 0.168 m of travel and 1.49 times
/// passive's in one figure (3.9 times at ×10), and the paper's law 0.173 m at ×10.
pub const RATE_FACTORS: (f64, f64) = (0.1, 1.0);

impl LearningRates {
    /// Each rate by name.
    pub fn named(&self) -> [(&'static str, f64); 6] {
        [
            ("g", self.g),
            ("sigma", self.sigma),
            ("w", self.w),
            ("lambda", self.lambda),
            ("c", self.c),
            ("psi", self.psi),
        ]
    }
}

impl Default for LearningRates {
    fn default() -> Self {
        // The surface offset c learns slowly: fast, it biases the surface and costs
        // acceleration.
        LearningRates {
            g: 0.5,
            sigma: 0.5,
            w: 5.0,
            lambda: 10.0,
            c: 0.02,
            psi: 0.5,
        }
    }
}

/// Bounds of the adapted parameters (relative ones are multiples of the initial value).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AnfsmcBounds {
    /// Consequent weight w range.
    pub w: (f64, f64),
    /// λ range as multiples of the initial λ.
    pub lambda: (f64, f64),
    /// ψ range as multiples of the initial ψ.
    pub psi: (f64, f64),
    /// σ range, scale units.
    pub sigma: (f64, f64),
    /// |c| limit as a multiple of the initial ψ.
    pub c: f64,
    /// How far a set centre may move, scale units.
    pub g: f64,
}

impl Default for AnfsmcBounds {
    fn default() -> Self {
        AnfsmcBounds {
            w: (0.2, 3.0),
            lambda: (0.25, 4.0),
            psi: (0.25, 4.0),
            sigma: (0.2, 3.0),
            c: 0.5,
            g: 0.5,
        }
    }
}

impl Default for AnfsmcConfig {
    fn default() -> Self {
        // Not tuned on any road: every value follows from the default car. k puts the
        // network's full output (w = 1) at the channel's actuator reach (four corners at
        // 4 kN; the seat's 1 kN) over its inertia; λ is the channel's undamped natural
        // frequency on its springs (heave 7.6, pitch 7.7, roll 8.5, seat 12.9 rad/s); e is
        // scaled to a 2 cm (10 mrad) excursion, ė to λ times that, and ψ to the same rate.
        // Learning rates, leakage and bounds are the network's generic defaults.
        let car = crate::vehicle::Vehicle::default();
        let (reach, inertia) = (car.channel_reach(), car.channel_inertia());
        let lambda = [7.6, 7.7, 8.5, 12.9];
        let error_scale = [0.02, 0.01, 0.01, 0.02];
        let rate_scale = std::array::from_fn(|ch| lambda[ch] * error_scale[ch]);
        AnfsmcConfig {
            sets: 3,
            error_scale,
            rate_scale,
            sigma: 0.6,
            k: std::array::from_fn(|ch| reach[ch] / inertia[ch]),
            lambda,
            psi: rate_scale,
            outer_error_lambda: 1.0,
            outer_rate_weight: 1.0,
            rates: LearningRates::default(),
            r: 1.0,
            leakage: 0.05,
            offset_leakage: 2.0,
            bounds: AnfsmcBounds::default(),
        }
    }
}
