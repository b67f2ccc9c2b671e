//! How a candidate is scored: comfort against passive on every case of the set, with road
//! holding and rattle space as constraints.
//!
//! Per case, comfort is the mean of the eight ratios to passive on the same case that the
//! paper's Table I reduces: RMS displacement and RMS acceleration of the seat and of body
//! heave, pitch and roll (1 is passive, lower is better). The constraints add a penalty: 10 per
//! unit of the relative excess of each of those eight ratios over 1 (no figure worse than
//! passive's: a mean alone buys the seat's comfort with the body's), of suspension travel over
//! 0.14 m and of dynamic tyre load over 1.05 × passive, and 10 for a run in which the
//! controller entered failsafe or an adapted parameter left its bounds. A
//! run that cannot be made (an LQR design that does not converge, a broken loop) or whose
//! figures are not finite scores infinity. The objective is the mean over the cases.

use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use suspd::laws::{LawConfig, LawName};

use super::sets::Case;
use crate::lockstep::{run, Bench, RunError};
use plant_emulator::metrics::Metrics;
use suspd::config::Measurements;

/// Suspension travel allowed, m (the car's rattle space is 0.15 m).
pub const TRAVEL_LIMIT: f64 = 0.14;
/// Dynamic tyre load allowed, as a multiple of passive's on the same case.
pub const TYRE_LOAD_LIMIT: f64 = 1.05;
/// Each Table I figure allowed, as a multiple of passive's on the same case.
pub const FIGURE_LIMIT: f64 = 1.0;
/// Penalty per unit of relative excess over a limit, and for a failsafe.
const PENALTY: f64 = 10.0;

/// One case's bench and passive's figures on it.
#[derive(Debug, Clone)]
pub struct Reference {
    /// The case.
    pub case: Case,
    bench: Bench,
    passive: Metrics,
}

/// Runs passive on every case (in parallel), the reference every candidate is scored against.
pub fn references(cases: &[Case], measurements: Measurements) -> Result<Vec<Reference>, String> {
    cases
        .par_iter()
        .map(|case| {
            let mut bench = case.bench().map_err(|e| format!("{}: {e}", case.label()))?;
            bench.measurements = measurements;
            let passive = run(&bench.spec(LawName::Passive), |_| {})
                .map_err(|e| format!("passive on {}: {e}", case.label()))?
                .metrics;
            Ok(Reference {
                case: case.clone(),
                bench,
                passive,
            })
        })
        .collect()
}

/// A candidate's figures on one case.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CaseScore {
    /// The case, as [`Case::label`] spells it.
    pub case: String,
    /// Mean of the eight Table I ratios to passive (seat, heave, pitch, roll; RMS
    /// displacement and acceleration).
    #[serde(with = "super::finite")]
    pub comfort: f64,
    /// The largest of those eight ratios (absent from records written before it was kept,
    /// and when the run could not be made).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub worst_figure: Option<f64>,
    /// Peak suspension travel, m.
    #[serde(with = "super::finite")]
    pub travel_peak: f64,
    /// Dynamic tyre load over passive's.
    #[serde(with = "super::finite")]
    pub tyre_load_vs_passive: f64,
    /// Failsafe entries of the controller.
    pub failsafe_entries: u64,
    /// Adapted parameters stayed within bounds (true for laws that do not adapt).
    pub within_bounds: bool,
    /// Comfort plus penalties; infinite (null in JSON) when the run could not be made.
    #[serde(with = "super::finite")]
    pub score: f64,
    /// Why the run could not be made, when it could not.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
}

fn ratio(ours: f64, passive: f64) -> f64 {
    if passive > 0.0 {
        ours / passive
    } else {
        f64::INFINITY
    }
}

fn excess(value: f64, limit: f64) -> f64 {
    (value / limit - 1.0).max(0.0)
}

/// Scores `law` with `laws` on one case.
pub fn score_case(law: LawName, laws: &LawConfig, reference: &Reference) -> CaseScore {
    let mut bench = reference.bench.clone();
    bench.laws = laws.clone();
    let label = reference.case.label();
    let outcome = match run(&bench.spec(law), |_| {}) {
        Ok(outcome) => outcome,
        Err(e) => return failed(label, &e),
    };
    let (m, p) = (&outcome.metrics, &reference.passive);
    let figures = [
        (&m.seat, &p.seat),
        (&m.heave, &p.heave),
        (&m.pitch, &p.pitch),
        (&m.roll, &p.roll),
    ]
    .map(|(ours, passive)| {
        [
            ratio(ours.rms_disp, passive.rms_disp),
            ratio(ours.rms_acc, passive.rms_acc),
        ]
    });
    let within_bounds = outcome
        .controller
        .law()
        .adaptation_within_bounds()
        .unwrap_or(true);
    scored(
        label,
        figures.as_flattened(),
        m.travel_peak,
        ratio(m.tyre_load_ratio, p.tyre_load_ratio),
        outcome.controller.failsafe_entries(),
        within_bounds,
    )
}

/// A case's score from its eight Table I ratios to passive, its peak travel, its dynamic tyre
/// load over passive's and whether it kept out of failsafe and its parameters in bounds.
fn scored(
    case: String,
    figures: &[f64],
    travel_peak: f64,
    tyre_load_vs_passive: f64,
    failsafe_entries: u64,
    within_bounds: bool,
) -> CaseScore {
    let comfort = figures.iter().sum::<f64>() / figures.len() as f64;
    let worst_figure = figures.iter().copied().fold(0.0, f64::max);
    let figures_excess: f64 = figures.iter().map(|&f| excess(f, FIGURE_LIMIT)).sum();
    let mut score = comfort
        + PENALTY * figures_excess
        + PENALTY * excess(travel_peak, TRAVEL_LIMIT)
        + PENALTY * excess(tyre_load_vs_passive, TYRE_LOAD_LIMIT);
    if failsafe_entries > 0 || !within_bounds {
        score += PENALTY;
    }
    if !score.is_finite() {
        score = f64::INFINITY;
    }
    CaseScore {
        case,
        comfort,
        worst_figure: Some(worst_figure),
        travel_peak,
        tyre_load_vs_passive,
        failsafe_entries,
        within_bounds,
        score,
        error: None,
    }
}

fn failed(case: String, e: &RunError) -> CaseScore {
    CaseScore {
        case,
        comfort: f64::INFINITY,
        worst_figure: None,
        travel_peak: f64::INFINITY,
        tyre_load_vs_passive: f64::INFINITY,
        failsafe_entries: 0,
        within_bounds: false,
        score: f64::INFINITY,
        error: Some(e.to_string()),
    }
}

/// A candidate on every case (in parallel), and the mean score, summed in case order so the
/// result does not depend on the thread count.
pub fn evaluate(law: LawName, laws: &LawConfig, references: &[Reference]) -> (f64, Vec<CaseScore>) {
    let cases: Vec<CaseScore> = references
        .par_iter()
        .map(|r| score_case(law, laws, r))
        .collect();
    let total: f64 = cases.iter().map(|c| c.score).sum();
    let mean = total / cases.len().max(1) as f64;
    (
        if mean.is_finite() {
            mean
        } else {
            f64::INFINITY
        },
        cases,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn score(figures: &[f64; 8], travel: f64, tyre: f64, failsafe: u64) -> f64 {
        scored(String::new(), figures, travel, tyre, failsafe, true).score
    }

    #[test]
    fn within_every_limit_the_score_is_the_mean_of_the_eight_ratios() {
        let figures = [0.2, 0.4, 0.6, 0.8, 1.0, 0.9, 0.7, 0.5];
        let case = scored(String::new(), &figures, 0.1, 1.0, 0, true);
        assert!((case.score - 0.6375).abs() < 1e-12, "{}", case.score);
        assert_eq!(case.worst_figure, Some(1.0));
    }

    #[test]
    fn each_figure_worse_than_passive_costs_ten_per_unit_of_its_excess() {
        let base = [0.5; 8];
        let mut one = base;
        one[7] = 1.1;
        let mut two = one;
        two[2] = 1.2;
        let (b, o, t) = (
            score(&base, 0.1, 1.0, 0),
            score(&one, 0.1, 1.0, 0),
            score(&two, 0.1, 1.0, 0),
        );
        // The mean moves by the figure's share; the penalty by ten times its excess.
        assert!((o - b - (0.6 / 8.0 + 1.0)).abs() < 1e-9, "{o} {b}");
        assert!((t - o - (0.7 / 8.0 + 2.0)).abs() < 1e-9, "{t} {o}");
    }

    #[test]
    fn travel_tyre_load_and_failsafe_are_penalised_past_their_limits() {
        let figures = [0.5; 8];
        let base = score(&figures, 0.14, 1.05, 0);
        assert!((base - 0.5).abs() < 1e-12);
        assert!((score(&figures, 0.154, 1.05, 0) - base - 1.0).abs() < 1e-9);
        assert!((score(&figures, 0.14, 1.155, 0) - base - 1.0).abs() < 1e-9);
        assert!((score(&figures, 0.14, 1.05, 1) - base - 10.0).abs() < 1e-9);
        assert_eq!(score(&[f64::NAN; 8], 0.1, 1.0, 0), f64::INFINITY);
    }
}
