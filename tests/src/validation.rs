//! `hil validation`: the laws Table I compares, on every case of the validation set, against
//! the paper's eight reductions and passive's road holding.

use std::fmt::Write as _;

use rayon::prelude::*;
use serde::Serialize;
use suspd::config::Measurements;
use suspd::laws::{LawConfig, LawName};
use suspd::observer::ObserverConfig;

use crate::lockstep::run;
use crate::paper::{self, PaperLaw};
use crate::tune::sets::Case;
use plant_emulator::metrics::Metrics;

/// The laws the tables report: the paper's law, this project's extension and the baselines
/// the paper's Table I stands beside.
pub const LAWS: [LawName; 5] = [
    LawName::Anfsmc,
    LawName::AnfsmcEq,
    LawName::Lqr,
    LawName::Skyhook,
    LawName::SemiActive,
];

/// One law on one case.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Row {
    /// The case, labelled.
    pub case: String,
    /// The law.
    pub law: String,
    /// RMS reductions against passive, %: seat, heave, pitch, roll; displacement then
    /// acceleration.
    pub reductions: [f64; 8],
    /// Of the eight, how many reach the paper's ANFSMC reduction.
    pub paper_figures_met: usize,
    /// Dynamic tyre load against passive's, % (positive: worse road holding).
    pub tyre_load_change: f64,
    /// Peak suspension travel, m.
    pub travel_peak: f64,
    /// Failsafe entries.
    pub failsafe_entries: u64,
}

/// The eight Table I figures over passive's: seat, heave, pitch, roll; RMS displacement then
/// RMS acceleration.
pub fn ratios(m: &Metrics, p: &Metrics) -> [f64; 8] {
    let pairs = [
        (&m.seat, &p.seat),
        (&m.heave, &p.heave),
        (&m.pitch, &p.pitch),
        (&m.roll, &p.roll),
    ];
    let mut out = [0.0; 8];
    for (i, (ours, passive)) in pairs.iter().enumerate() {
        out[2 * i] = ours.rms_disp / passive.rms_disp;
        out[2 * i + 1] = ours.rms_acc / passive.rms_acc;
    }
    out
}

/// Reductions against passive of the eight Table I figures, %, in [`ratios`] order.
pub fn reductions(m: &Metrics, p: &Metrics) -> [f64; 8] {
    ratios(m, p).map(|r| 100.0 * (1.0 - r))
}

/// The paper's eight ANFSMC reductions, in [`reductions`] order.
pub fn paper_goal() -> [f64; 8] {
    let mut out = [0.0; 8];
    for (i, (d, a)) in paper::reductions(PaperLaw::Anfsmc).into_iter().enumerate() {
        out[2 * i] = d;
        out[2 * i + 1] = a;
    }
    out
}

/// Every law of [`LAWS`] on every case (in parallel), the observer's settings `observer`.
pub fn table(
    cases: &[Case],
    laws: &LawConfig,
    observer: &ObserverConfig,
    measurements: Measurements,
) -> Result<Vec<Row>, String> {
    let goal = paper_goal();
    let per_case: Vec<Vec<Row>> = cases
        .par_iter()
        .map(|case| {
            let mut bench = case.bench().map_err(|e| format!("{}: {e}", case.label()))?;
            bench.measurements = measurements;
            bench.laws = laws.clone();
            bench.observer = observer.clone();
            let passive = run(&bench.spec(LawName::Passive), |_| {})
                .map_err(|e| format!("passive on {}: {e}", case.label()))?
                .metrics;
            LAWS.par_iter()
                .map(|&law| {
                    let outcome = run(&bench.spec(law), |_| {})
                        .map_err(|e| format!("{law} on {}: {e}", case.label()))?;
                    let m = &outcome.metrics;
                    let r = reductions(m, &passive);
                    Ok(Row {
                        case: case.label(),
                        law: law.as_str().into(),
                        reductions: r,
                        paper_figures_met: r.iter().zip(goal).filter(|(o, g)| **o >= *g).count(),
                        tyre_load_change: 100.0
                            * (m.tyre_load_ratio / passive.tyre_load_ratio - 1.0),
                        travel_peak: m.travel_peak,
                        failsafe_entries: outcome.controller.failsafe_entries(),
                    })
                })
                .collect()
        })
        .collect::<Result<_, String>>()?;
    Ok(per_case.into_iter().flatten().collect())
}

/// `validation.md`.
pub fn markdown(rows: &[Row], measurements: Measurements) -> String {
    let mut md = String::new();
    let _ = writeln!(md, "# The validation set\n");
    let _ = writeln!(md, "Shipped gains, tuned on none of these roads and cars; the laws read {}. RMS reductions against passive on the same case, % (displacement / acceleration); `paper` counts the paper's eight ANFSMC reductions reached; tyre load: dynamic tyre load against passive's (positive is worse road holding).\n", crate::compare::reads(measurements, suspd::config::StatePositions::Relative));
    let goal = paper_goal();
    let _ = writeln!(
        md,
        "| case | law | seat | heave | pitch | roll | paper | tyre load | travel (m) | failsafe |"
    );
    let _ = writeln!(md, "|---|---|---|---|---|---|---|---|---|---|");
    let _ = writeln!(
        md,
        "| (the paper, paper road) | ANFSMC | {:.1} / {:.1} | {:.1} / {:.1} | {:.1} / {:.1} | {:.1} / {:.1} | | | | |",
        goal[0], goal[1], goal[2], goal[3], goal[4], goal[5], goal[6], goal[7]
    );
    for r in rows {
        let x = &r.reductions;
        let _ = writeln!(
            md,
            "| {} | {} | {:.1} / {:.1} | {:.1} / {:.1} | {:.1} / {:.1} | {:.1} / {:.1} | {}/8 | {:+.1} % | {:.4} | {} |",
            r.case, r.law, x[0], x[1], x[2], x[3], x[4], x[5], x[6], x[7], r.paper_figures_met, r.tyre_load_change, r.travel_peak, r.failsafe_entries
        );
    }
    md
}
