//! What `hil tune` may change of each law: named gains with ranges, searched in the unit
//! cube (a log scale for gains that span decades). Structure (sets, rules), learning rates,
//! leakage and bounds are not tuned.

use suspd::laws::{LawConfig, LawName};
use suspd::Vehicle;

/// A gain inside a [`LawConfig`].
type Field = Box<dyn for<'a> Fn(&'a mut LawConfig) -> &'a mut f64 + Send + Sync>;

fn field(f: impl for<'a> Fn(&'a mut LawConfig) -> &'a mut f64 + Send + Sync + 'static) -> Field {
    Box::new(f)
}

/// One tuned gain.
pub struct Dim {
    /// `skyhook.damping[heave]`.
    pub name: String,
    /// Lowest value searched.
    pub lo: f64,
    /// Highest value searched.
    pub hi: f64,
    /// Searched on a log scale.
    pub log: bool,
    field: Field,
}

impl std::fmt::Debug for Dim {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Dim")
            .field("name", &self.name)
            .field("lo", &self.lo)
            .field("hi", &self.hi)
            .field("log", &self.log)
            .finish()
    }
}

impl Dim {
    /// The value at `u` in [0, 1].
    pub fn value(&self, u: f64) -> f64 {
        let u = u.clamp(0.0, 1.0);
        if self.log {
            self.lo * (self.hi / self.lo).powf(u)
        } else {
            self.lo + (self.hi - self.lo) * u
        }
    }

    /// Where `value` sits in [0, 1] (clamped to the range).
    pub fn unit(&self, value: f64) -> f64 {
        let u = if self.log {
            (value / self.lo).ln() / (self.hi / self.lo).ln()
        } else {
            (value - self.lo) / (self.hi - self.lo)
        };
        if u.is_finite() {
            u.clamp(0.0, 1.0)
        } else {
            0.5
        }
    }
}

const CHANNELS: [&str; 4] = ["heave", "pitch", "roll", "seat"];

/// The gains of one law that a tuning searches.
#[derive(Debug)]
pub struct Space {
    /// The law tuned.
    pub law: LawName,
    /// Its `[laws]` table, which `--laws` files carry.
    pub table: &'static str,
    /// The gains.
    pub dims: Vec<Dim>,
}

struct Builder(Vec<Dim>);

impl Builder {
    fn one(&mut self, name: &str, (lo, hi): (f64, f64), log: bool, f: Field) {
        self.0.push(Dim {
            name: name.to_string(),
            lo,
            hi,
            log,
            field: f,
        });
    }

    /// Four gains, one a channel, each with its own range.
    fn channels(
        &mut self,
        name: &str,
        ranges: [(f64, f64); 4],
        log: bool,
        get: fn(&mut LawConfig) -> &mut [f64; 4],
    ) {
        for (ch, range) in ranges.into_iter().enumerate() {
            self.one(
                &format!("{name}[{}]", CHANNELS[ch]),
                range,
                log,
                field(move |c| &mut get(c)[ch]),
            );
        }
    }
}

/// How much of each channel's nominal spring an equivalent control may cancel: at most half,
/// so a car whose springs are anything down to half as stiff as the model's keeps some
/// stiffness of its own in every channel (cancelling 71 % of roll left a car with springs
/// −30 % almost none, and its travel past the rattle space).
const SPRING_CANCEL: (f64, f64) = (0.0, 0.5);

fn same(range: (f64, f64)) -> [(f64, f64); 4] {
    [range; 4]
}

/// `factor` either side of each channel's value.
fn around(values: [f64; 4], factor: f64) -> [(f64, f64); 4] {
    values.map(|v| (v / factor, v * factor))
}

impl Space {
    /// The tunable gains of `law`, or `None` for passive (nothing to tune).
    pub fn of(law: LawName) -> Option<Space> {
        let vehicle = Vehicle::default();
        let reach_over_inertia: [f64; 4] = {
            let (reach, inertia) = (vehicle.channel_reach(), vehicle.channel_inertia());
            std::array::from_fn(|ch| reach[ch] / inertia[ch])
        };
        let mut b = Builder(Vec::new());
        let table = match law {
            LawName::Passive => return None,
            LawName::SemiActive => {
                let soft = (vehicle.min_damping, vehicle.max_damping);
                b.one(
                    "semi_active.skyhook_damping",
                    (300.0, 30_000.0),
                    true,
                    field(|c| &mut c.semi_active.skyhook_damping),
                );
                b.one(
                    "semi_active.soft_damping",
                    soft,
                    true,
                    field(|c| &mut c.semi_active.soft_damping),
                );
                b.one(
                    "semi_active.soft_rebound_damping",
                    soft,
                    true,
                    field(|c| &mut c.semi_active.soft_rebound_damping),
                );
                "semi_active"
            }
            LawName::Skyhook => {
                let body = (300.0, 100_000.0);
                b.channels(
                    "skyhook.damping",
                    [body, body, body, (30.0, 10_000.0)],
                    true,
                    |c| &mut c.skyhook.damping,
                );
                b.one(
                    "skyhook.damper_cancel",
                    (0.0, 1.0),
                    false,
                    field(|c| &mut c.skyhook.damper_cancel),
                );
                "skyhook"
            }
            LawName::Pid => {
                let (body, seat) = ((100.0, 100_000.0), (10.0, 10_000.0));
                b.channels("pid.kp", [body, body, body, seat], true, |c| &mut c.pid.kp);
                b.channels("pid.kd", [body, body, body, seat], true, |c| &mut c.pid.kd);
                "pid"
            }
            // The two boundary layers share one table.
            LawName::SmcSat | LawName::SmcTanh => {
                b.channels("smc.lambda", same((0.5, 30.0)), true, |c| &mut c.smc.lambda);
                b.channels("smc.k", same((0.1, 30.0)), true, |c| &mut c.smc.k);
                b.channels("smc.boundary", same((0.01, 3.0)), true, |c| {
                    &mut c.smc.boundary
                });
                b.channels(
                    "smc.equivalent.spring_cancel",
                    same(SPRING_CANCEL),
                    false,
                    |c| &mut c.smc.equivalent.spring_cancel,
                );
                b.channels(
                    "smc.equivalent.damper_cancel",
                    same((0.0, 1.0)),
                    false,
                    |c| &mut c.smc.equivalent.damper_cancel,
                );
                "smc"
            }
            LawName::Lqr => {
                b.channels("lqr.displacement", same((1e3, 1e9)), true, |c| {
                    &mut c.lqr.displacement
                });
                b.channels("lqr.velocity", same((1e2, 1e8)), true, |c| {
                    &mut c.lqr.velocity
                });
                b.channels("lqr.acceleration", same((0.1, 1e4)), true, |c| {
                    &mut c.lqr.acceleration
                });
                b.one("lqr.travel", (1.0, 1e8), true, field(|c| &mut c.lqr.travel));
                b.one("lqr.tyre", (1.0, 1e8), true, field(|c| &mut c.lqr.tyre));
                b.one(
                    "lqr.corner_force",
                    (1e-7, 1e-3),
                    true,
                    field(|c| &mut c.lqr.corner_force),
                );
                b.one(
                    "lqr.seat_force",
                    (1e-7, 1e-3),
                    true,
                    field(|c| &mut c.lqr.seat_force),
                );
                "lqr"
            }
            // The fixed variant runs the adaptive law's gains with adaptation off.
            LawName::Anfsmc | LawName::AnfsmcFixed => {
                network(&mut b, "anfsmc", reach_over_inertia, |c| &mut c.anfsmc);
                "anfsmc"
            }
            LawName::AnfsmcEq | LawName::AnfsmcEqFixed => {
                network(&mut b, "anfsmc_eq.network", reach_over_inertia, |c| {
                    &mut c.anfsmc_eq.network
                });
                b.channels(
                    "anfsmc_eq.equivalent.spring_cancel",
                    same(SPRING_CANCEL),
                    false,
                    |c| &mut c.anfsmc_eq.equivalent.spring_cancel,
                );
                b.channels(
                    "anfsmc_eq.equivalent.damper_cancel",
                    same((0.0, 1.0)),
                    false,
                    |c| &mut c.anfsmc_eq.equivalent.damper_cancel,
                );
                "anfsmc_eq"
            }
        };
        Some(Space {
            law,
            table,
            dims: b.0,
        })
    }

    /// `base` with the gains at `u` (one value in [0, 1] a dimension).
    pub fn config(&self, base: &LawConfig, u: &[f64]) -> LawConfig {
        let mut config = base.clone();
        for (dim, &u) in self.dims.iter().zip(u) {
            *(dim.field)(&mut config) = dim.value(u);
        }
        config
    }

    /// Where `config`'s gains sit in the unit cube.
    pub fn unit_of(&self, config: &LawConfig) -> Vec<f64> {
        let mut config = config.clone();
        self.dims
            .iter()
            .map(|dim| dim.unit(*(dim.field)(&mut config)))
            .collect()
    }

    /// Each gain's name and value in `config`.
    pub fn values(&self, config: &LawConfig) -> Vec<(String, f64)> {
        let mut config = config.clone();
        self.dims
            .iter()
            .map(|dim| (dim.name.clone(), *(dim.field)(&mut config)))
            .collect()
    }
}

/// The gains of an ANFSMC network, ranges around the values the default car gives.
fn network(
    b: &mut Builder,
    prefix: &'static str,
    reach_over_inertia: [f64; 4],
    get: fn(&mut LawConfig) -> &mut suspd::laws::config::AnfsmcConfig,
) {
    macro_rules! lanes {
        ($name:literal, $ranges:expr, $field:ident) => {
            for (ch, range) in $ranges.into_iter().enumerate() {
                b.one(
                    &format!("{prefix}.{}[{}]", $name, CHANNELS[ch]),
                    range,
                    true,
                    field(move |c| &mut get(c).$field[ch]),
                );
            }
        };
    }
    lanes!("k", around(reach_over_inertia, 10.0), k);
    lanes!("lambda", same((0.5, 30.0)), lambda);
    lanes!("error_scale", same((0.002, 0.2)), error_scale);
    lanes!("rate_scale", same((0.01, 2.0)), rate_scale);
    lanes!("psi", same((0.01, 2.0)), psi);
    b.one(
        &format!("{prefix}.outer_error_lambda"),
        (0.25, 4.0),
        true,
        field(move |c| &mut get(c).outer_error_lambda),
    );
    b.one(
        &format!("{prefix}.outer_rate_weight"),
        (0.25, 4.0),
        true,
        field(move |c| &mut get(c).outer_rate_weight),
    );
}
