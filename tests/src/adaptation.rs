//! `hil adaptation`: what online adaptation is worth, measured. Each adaptive law against its
//! fixed twin (the same gains, adaptation off) on every validation case, and the adaptive law
//! with every learning rate scaled by each of a range of factors: whether it stays stable,
//! inside the rattle space and no worse than passive in any of the eight Table I figures,
//! and how often the controller fell back to failsafe.

use std::fmt::Write as _;

use rayon::prelude::*;
use serde::Serialize;
use suspd::config::Measurements;
use suspd::laws::config::LearningRates;
use suspd::laws::{LawConfig, LawName};

use crate::lockstep::run;
use crate::tune::sets::Case;
use crate::validation::ratios;
use plant_emulator::metrics::Metrics;

/// The car's rattle space, m: travel beyond it is a bump-stop strike.
pub const RATTLE_SPACE: f64 = 0.15;

/// The learning-rate factors `hil adaptation` sweeps by default.
pub const DEFAULT_SCALES: [f64; 7] = [0.1, 0.3, 0.5, 1.0, 2.0, 5.0, 10.0];

/// The adaptive laws and their fixed twins.
pub const PAIRS: [(LawName, LawName); 2] = [
    (LawName::Anfsmc, LawName::AnfsmcFixed),
    (LawName::AnfsmcEq, LawName::AnfsmcEqFixed),
];

/// Every learning rate of `rates` times `factor`.
pub fn scaled(rates: &LearningRates, factor: f64) -> LearningRates {
    LearningRates {
        g: rates.g * factor,
        sigma: rates.sigma * factor,
        w: rates.w * factor,
        lambda: rates.lambda * factor,
        c: rates.c * factor,
        psi: rates.psi * factor,
    }
}

/// `laws` with the learning rates of `law`'s network times `factor`.
pub fn with_rates_scaled(laws: &LawConfig, law: LawName, factor: f64) -> LawConfig {
    let mut laws = laws.clone();
    let network = match law {
        LawName::AnfsmcEq | LawName::AnfsmcEqFixed => &mut laws.anfsmc_eq.network,
        _ => &mut laws.anfsmc,
    };
    network.rates = scaled(&network.rates, factor);
    laws
}

/// One law (at one rate factor) on one case.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Row {
    /// The case, as [`Case::label`] spells it.
    pub case: String,
    /// The law.
    pub law: String,
    /// The learning-rate factor (1 for the fixed twin, which does not learn).
    pub rate_factor: f64,
    /// The eight Table I figures over passive's: seat, heave, pitch, roll; RMS displacement
    /// then RMS acceleration.
    pub ratios: [f64; 8],
    /// Mean of the eight.
    pub mean_ratio: f64,
    /// Largest of the eight: above 1 is worse than passive in that figure.
    pub worst_ratio: f64,
    /// Peak suspension travel, m.
    pub travel_peak: f64,
    /// Dynamic tyre load over passive's.
    pub tyre_load_vs_passive: f64,
    /// Failsafe entries of the controller.
    pub failsafe_entries: u64,
    /// Every adapted parameter finite and within its bounds at the end.
    pub within_bounds: bool,
    /// Every figure finite, the body within a metre of rest and every adapted parameter
    /// within its bounds (a failsafe entry, the observer refusing a sensor set, is counted
    /// apart).
    pub stable: bool,
    /// Why the run could not be made, if it could not.
    pub error: Option<String>,
}

impl Row {
    /// Stable, inside the rattle space, and no worse than passive in any figure.
    pub fn holds(&self) -> bool {
        self.stable && self.travel_peak <= RATTLE_SPACE && self.worst_ratio <= 1.0
    }
}

fn one(
    case: &Case,
    passive: &Metrics,
    law: LawName,
    factor: f64,
    base: &LawConfig,
    measurements: Measurements,
) -> Row {
    let label = case.label();
    let failed = |e: String| Row {
        case: label.clone(),
        law: law.as_str().into(),
        rate_factor: factor,
        ratios: [f64::NAN; 8],
        mean_ratio: f64::NAN,
        worst_ratio: f64::INFINITY,
        travel_peak: f64::INFINITY,
        tyre_load_vs_passive: f64::NAN,
        failsafe_entries: 0,
        within_bounds: false,
        stable: false,
        error: Some(e),
    };
    let mut bench = match case.bench() {
        Ok(b) => b,
        Err(e) => return failed(e.to_string()),
    };
    bench.measurements = measurements;
    bench.laws = with_rates_scaled(base, law, factor);
    let outcome = match run(&bench.spec(law), |_| {}) {
        Ok(o) => o,
        Err(e) => return failed(e.to_string()),
    };
    let m = &outcome.metrics;
    let r = ratios(m, passive);
    let finite = r.iter().all(|x| x.is_finite()) && m.travel_peak.is_finite();
    let within = outcome
        .controller
        .law()
        .adaptation_within_bounds()
        .unwrap_or(true);
    Row {
        case: label,
        law: law.as_str().into(),
        rate_factor: factor,
        ratios: r,
        mean_ratio: r.iter().sum::<f64>() / 8.0,
        worst_ratio: r.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        travel_peak: m.travel_peak,
        tyre_load_vs_passive: m.tyre_load_ratio / passive.tyre_load_ratio,
        failsafe_entries: outcome.controller.failsafe_entries(),
        within_bounds: within,
        stable: finite && within && m.heave.peak_disp < 1.0,
        error: None,
    }
}

/// What was measured.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Study {
    /// The cases, labelled.
    pub cases: Vec<String>,
    /// The factors swept.
    pub scales: Vec<f64>,
    /// What the laws read.
    pub measurements: Measurements,
    /// Every run: each fixed twin once a case, each adaptive law once a case and factor.
    pub rows: Vec<Row>,
}

/// Runs the study on `cases` (in parallel over runs); `progress(done, total)`.
pub fn study(
    cases: &[Case],
    scales: &[f64],
    base: &LawConfig,
    measurements: Measurements,
    progress: impl Fn(usize, usize) + Sync,
) -> Result<Study, String> {
    let passive: Vec<Metrics> = cases
        .par_iter()
        .map(|case| {
            let mut bench = case.bench().map_err(|e| format!("{}: {e}", case.label()))?;
            bench.measurements = measurements;
            run(&bench.spec(LawName::Passive), |_| {})
                .map(|o| o.metrics)
                .map_err(|e| format!("passive on {}: {e}", case.label()))
        })
        .collect::<Result<_, String>>()?;
    let mut jobs: Vec<(usize, LawName, f64)> = Vec::new();
    for c in 0..cases.len() {
        for (adaptive, fixed) in PAIRS {
            jobs.push((c, fixed, 1.0));
            jobs.extend(scales.iter().map(|&f| (c, adaptive, f)));
        }
    }
    let done = std::sync::atomic::AtomicUsize::new(0);
    let rows = jobs
        .par_iter()
        .map(|&(c, law, f)| {
            let row = one(&cases[c], &passive[c], law, f, base, measurements);
            let n = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
            progress(n, jobs.len());
            row
        })
        .collect();
    Ok(Study {
        cases: cases.iter().map(Case::label).collect(),
        scales: scales.to_vec(),
        measurements,
        rows,
    })
}

impl Study {
    fn find(&self, case: &str, law: LawName, factor: f64) -> Option<&Row> {
        self.rows
            .iter()
            .find(|r| r.case == case && r.law == law.as_str() && r.rate_factor == factor)
    }

    /// The rate factors at which `law` holds on every case.
    pub fn factors_that_hold(&self, law: LawName) -> Vec<f64> {
        self.scales
            .iter()
            .copied()
            .filter(|&f| {
                self.cases
                    .iter()
                    .all(|c| self.find(c, law, f).is_some_and(Row::holds))
            })
            .collect()
    }

    /// `adaptation.md`.
    pub fn markdown(&self) -> String {
        let mut md = String::new();
        let _ = writeln!(md, "# What adaptation is worth\n");
        let _ = writeln!(md, "Validation cases only; the laws read {}; shipped gains. Ratio: the law's figure over passive's on the same case; mean of the eight Table I figures (seat, heave, pitch, roll; RMS displacement and acceleration), lower is better.\n", crate::compare::reads(self.measurements, suspd::config::StatePositions::Relative));
        for (adaptive, fixed) in PAIRS {
            let _ = writeln!(md, "## {adaptive} against {fixed}\n");
            let _ = writeln!(md, "| case | {fixed} mean | {adaptive} mean | adaptation's gain (points) | {fixed} worst | {adaptive} worst | {adaptive} travel (m) | failsafe entries (fixed / adaptive) |");
            let _ = writeln!(md, "|---|---|---|---|---|---|---|---|");
            for case in &self.cases {
                let (Some(f), Some(a)) =
                    (self.find(case, fixed, 1.0), self.find(case, adaptive, 1.0))
                else {
                    continue;
                };
                let _ = writeln!(
                    md,
                    "| {case} | {:.3} | {:.3} | {:+.1} | {:.3} | {:.3} | {:.4} | {} / {} |",
                    f.mean_ratio,
                    a.mean_ratio,
                    100.0 * (f.mean_ratio - a.mean_ratio),
                    f.worst_ratio,
                    a.worst_ratio,
                    a.travel_peak,
                    f.failsafe_entries,
                    a.failsafe_entries
                );
            }
            let _ = writeln!(md, "\n### {adaptive}, every learning rate scaled\n");
            let _ = writeln!(md, "Over all cases: the worst of the eight ratios (above 1: worse than passive in that figure), the largest travel against the {RATTLE_SPACE} m rattle space, the cases that were not stable (a non-finite figure, the body beyond a metre, an adapted parameter out of bounds), whether all three hold, and the failsafe entries (the observer refusing the sensors, or a lost frame) over all cases.\n");
            let _ = writeln!(md, "| rate factor | mean of means | worst ratio (case) | travel peak (m) | unstable cases | holds | failsafe entries |");
            let _ = writeln!(md, "|---|---|---|---|---|---|---|");
            for &f in &self.scales {
                let rows: Vec<&Row> = self
                    .cases
                    .iter()
                    .filter_map(|c| self.find(c, adaptive, f))
                    .collect();
                let mean =
                    rows.iter().map(|r| r.mean_ratio).sum::<f64>() / rows.len().max(1) as f64;
                let worst = rows
                    .iter()
                    .max_by(|a, b| a.worst_ratio.total_cmp(&b.worst_ratio));
                let travel = rows.iter().map(|r| r.travel_peak).fold(0.0, f64::max);
                let unstable = rows.iter().filter(|r| !r.stable).count();
                let holds = rows.iter().all(|r| r.holds());
                let failsafe: u64 = rows.iter().map(|r| r.failsafe_entries).sum();
                let _ = writeln!(
                    md,
                    "| ×{f} | {mean:.3} | {} | {travel:.4} | {unstable} | {} | {failsafe} |",
                    worst.map_or("-".into(), |w| format!("{:.3} ({})", w.worst_ratio, w.case)),
                    if holds { "yes" } else { "no" }
                );
            }
            let _ = writeln!(md);
        }
        md
    }
}
