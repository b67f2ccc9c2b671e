//! Every law on the same road and car: the paper's Table I and beyond, robustness to plant
//! changes, and the plots of the paper's figures.

use std::fmt::Write as _;

use plant_emulator::metrics::{Metrics, OutputMetrics};
use plant_emulator::CarParams;
use suspd::laws::LawName;

pub use crate::lockstep::Bench;
use crate::lockstep::{run, RunError, Trace};
use crate::paper::{self, PaperLaw};

/// One law's result.
#[derive(Debug)]
pub struct LawResult {
    /// The law.
    pub law: LawName,
    /// Its indices.
    pub metrics: Metrics,
    /// Its motion.
    pub trace: Trace,
}

/// Runs the laws in order; `progress(law, runs_done, fraction_of_this_one)`.
pub fn run_all(
    bench: &Bench,
    laws: &[LawName],
    mut progress: impl FnMut(LawName, usize, f64),
) -> Result<Vec<LawResult>, RunError> {
    laws.iter()
        .enumerate()
        .map(|(i, &law)| {
            let outcome = run(&bench.spec(law), |f| progress(law, i, f))?;
            Ok(LawResult {
                law,
                metrics: outcome.metrics,
                trace: outcome.trace,
            })
        })
        .collect()
}

fn outputs(m: &Metrics) -> [OutputMetrics; 4] {
    [m.seat, m.heave, m.pitch, m.roll]
}

/// A law's seat without the seat's own controller: the same law on the same road with the
/// car's seat actuator limit at 0 (Table I's "woc" rows).
#[derive(Debug, Clone, Copy)]
pub struct SeatWithoutController {
    /// The law.
    pub law: LawName,
    /// The seat's indices.
    pub seat: OutputMetrics,
}

/// Runs each law again with the seat actuator off; passive's seat has no controller to
/// remove, so its row is its own.
pub fn run_without_seat_controller(
    bench: &Bench,
    results: &[LawResult],
    mut progress: impl FnMut(LawName, usize, f64),
) -> Result<Vec<SeatWithoutController>, RunError> {
    let mut off = bench.clone();
    off.car.actuator.seat_force_limit = 0.0;
    results
        .iter()
        .enumerate()
        .map(|(i, r)| {
            let seat = if r.law == LawName::Passive {
                r.metrics.seat
            } else {
                run(&off.spec(r.law), |f| progress(r.law, i, f))?
                    .metrics
                    .seat
            };
            Ok(SeatWithoutController { law: r.law, seat })
        })
        .collect()
}

/// The row of the paper's Table I that `law` is compared with.
fn paper_law(law: LawName) -> Option<PaperLaw> {
    match law {
        LawName::Passive => Some(PaperLaw::Passive),
        LawName::SemiActive => Some(PaperLaw::SemiActive),
        LawName::Anfsmc => Some(PaperLaw::Anfsmc),
        _ => None,
    }
}

/// `table1.json`: `{"road", "controllers": {"<law>": metrics}, "seat_without_controller":
/// {"<law>": seat metrics}, "paper": {"table_i": {"<output>": {"<law>": row}},
/// "seat_without_controller": {"<law>": row}, "peaks": {"<output>": {"passive", "anfsmc"}}}}`.
pub fn table_json(
    road: &str,
    results: &[LawResult],
    woc: &[SeatWithoutController],
) -> serde_json::Value {
    let mut controllers = serde_json::Map::new();
    for r in results {
        controllers.insert(
            r.law.as_str().to_string(),
            serde_json::to_value(r.metrics).unwrap_or_default(),
        );
    }
    let mut seat_woc = serde_json::Map::new();
    for w in woc {
        seat_woc.insert(
            w.law.as_str().to_string(),
            serde_json::to_value(w.seat).unwrap_or_default(),
        );
    }
    let by_law = |rows: &[paper::PaperRow; 3]| {
        let mut m = serde_json::Map::new();
        for (law, row) in PaperLaw::ALL.iter().zip(rows) {
            m.insert(
                law.key().to_string(),
                serde_json::to_value(row).unwrap_or_default(),
            );
        }
        serde_json::Value::Object(m)
    };
    let mut table_i = serde_json::Map::new();
    let mut peaks = serde_json::Map::new();
    for (o, output) in paper::OUTPUTS.iter().enumerate() {
        table_i.insert(output.to_string(), by_law(&paper::TABLE_I[o]));
        let (passive, anfsmc) = paper::PEAKS[o];
        peaks.insert(
            output.to_string(),
            serde_json::json!({ "passive": passive, "anfsmc": anfsmc }),
        );
    }
    serde_json::json!({
        "road": road,
        "controllers": controllers,
        "seat_without_controller": seat_woc,
        "paper": {
            "table_i": table_i,
            "seat_without_controller": by_law(&paper::SEAT_WITHOUT_CONTROLLER),
            "peaks": peaks,
        },
    })
}

fn reduction(ours: f64, passive: f64) -> f64 {
    100.0 * (1.0 - ours / passive)
}

/// One output's table: our rows, each beside the paper's row of the same law (verbatim).
fn output_table(
    md: &mut String,
    title: &str,
    unit: &str,
    rows: &[(LawName, OutputMetrics)],
    paper_rows: impl Fn(PaperLaw) -> (Option<f64>, paper::PaperRow),
) {
    let _ = writeln!(md, "## {title}\n");
    let _ = writeln!(md, "| law | peak ({unit}) | RMS disp ({unit}) | RMS acc ({unit}/s²) | PI | paper peak | paper RMS disp | paper RMS acc | paper PI |");
    let _ = writeln!(md, "|---|---|---|---|---|---|---|---|---|");
    for (law, v) in rows {
        let paper_cols = paper_law(*law).map_or("| | | | ".to_string(), |p| {
            let (peak, row) = paper_rows(p);
            let peak = peak.map_or(String::new(), |x| format!("{x}"));
            format!(
                "| {peak} | {} | {} | {} ",
                row.rms_disp, row.rms_acc, row.pi
            )
        });
        let _ = writeln!(
            md,
            "| {law} | {:.4} | {:.4} | {:.4} | {:.4} {paper_cols}|",
            v.peak_disp, v.rms_disp, v.rms_acc, v.pi
        );
    }
    let _ = writeln!(md);
}

/// `table1.md`: the paper's Table I layout with the paper's printed figures beside ours.
pub fn table_markdown(
    road: &str,
    bench: &Bench,
    results: &[LawResult],
    woc: &[SeatWithoutController],
) -> String {
    let mut md = String::new();
    let _ = writeln!(md, "# Table I: {road}\n");
    let _ = writeln!(
        md,
        "Road `{road}` at {} m/s for {} s (seed {}), plant step {} ms, control rate {} Hz, lockstep over the in-process bus with real frames. Our car's parameters are not the paper's, so absolute values differ; the reductions against passive are the comparable figures. The paper's columns are its Table I as printed (PI included; peaks from its text, for passive and ANFSMC only), beside our passive, semi-active and `anfsmc`. `anfsmc` is the paper's law as printed (eq. 19 alone), its gains worked out from the default car and tuned on no road; `anfsmc-eq` adds an equivalent control and its gains were searched on paper-bumps, so on paper-bumps its row is a training figure, not a result. Seat (woc): the same laws with the car's seat actuator limit at 0.\n",
        bench.drive.speed, bench.drive.duration, bench.drive.seed, 1e3 * bench.car.simulation.plant_step, bench.control_rate_hz
    );
    let Some(passive) = results.iter().find(|r| r.law == LawName::Passive) else {
        return md;
    };
    let passive_out = outputs(&passive.metrics);
    for (o, name) in paper::OUTPUTS.iter().enumerate() {
        let unit = if o >= 2 { "rad" } else { "m" };
        let rows: Vec<(LawName, OutputMetrics)> = results
            .iter()
            .map(|r| (r.law, outputs(&r.metrics)[o]))
            .collect();
        let title = if o == 0 { "seat (wc)" } else { name };
        output_table(&mut md, title, unit, &rows, |p| {
            (paper::peak(p, o), paper::figures(p, o))
        });
        if o == 0 && !woc.is_empty() {
            let rows: Vec<(LawName, OutputMetrics)> = woc.iter().map(|w| (w.law, w.seat)).collect();
            output_table(&mut md, "seat (woc)", unit, &rows, |p| {
                (None, paper::SEAT_WITHOUT_CONTROLLER[p as usize])
            });
        }
    }
    let _ = writeln!(
        md,
        "## RMS reductions against passive (%), with road holding\n"
    );
    let _ = writeln!(md, "Travel peak against the ±{} m rattle space; dynamic tyre load (RMS / static) as a change from passive's {:.3}: positive is worse road holding.\n", bench.car.suspension.rattle_space, passive.metrics.tyre_load_ratio);
    let _ = writeln!(md, "| law | seat disp | seat acc | heave disp | heave acc | pitch disp | pitch acc | roll disp | roll acc | travel peak (m) | tyre load vs passive (%) |");
    let _ = writeln!(md, "|---|---|---|---|---|---|---|---|---|---|---|");
    for r in results {
        let mut row = format!("| {} |", r.law);
        for (v, p) in outputs(&r.metrics).iter().zip(&passive_out) {
            let _ = write!(
                row,
                " {:.1} | {:.1} |",
                reduction(v.rms_disp, p.rms_disp),
                reduction(v.rms_acc, p.rms_acc)
            );
        }
        let _ = write!(
            row,
            " {:.4} | {:+.1} |",
            r.metrics.travel_peak,
            -reduction(r.metrics.tyre_load_ratio, passive.metrics.tyre_load_ratio)
        );
        let _ = writeln!(md, "{row}");
    }
    for law in [PaperLaw::SemiActive, PaperLaw::Anfsmc] {
        let mut row = format!("| paper {} |", law.printed());
        for (d, a) in paper::reductions(law) {
            let _ = write!(row, " {d:.1} | {a:.1} |");
        }
        let _ = writeln!(md, "{row} | |");
    }
    let _ = writeln!(md, "\n## Beyond the paper\n");
    let _ = writeln!(
        md,
        "Rattle space ±{} m. Device force: the active force, or the variable damper's force.\n",
        bench.car.suspension.rattle_space
    );
    let _ = writeln!(md, "| law | travel peak (m) | tyre load RMS / static | peak device force (N) | mean device power (W) | seat Wk RMS (m/s²) | seat VDV (m/s^1.75) |");
    let _ = writeln!(md, "|---|---|---|---|---|---|---|");
    for r in results {
        let m = &r.metrics;
        let _ = writeln!(
            md,
            "| {} | {:.4} | {:.3} | {:.0} | {:.0} | {:.4} | {:.4} |",
            r.law,
            m.travel_peak,
            m.tyre_load_ratio,
            m.force_peak,
            m.power_mean,
            m.seat_wk_rms,
            m.seat_vdv
        );
    }
    md
}

/// One plant perturbation and how a law fared on it.
#[derive(Debug, Clone, PartialEq)]
pub struct RobustnessRow {
    /// What changed.
    pub perturbation: String,
    /// Passive RMS heave on the changed car, m.
    pub passive_rms_heave: f64,
    /// The law's RMS heave on the changed car, m.
    pub law_rms_heave: f64,
    /// RMS heave reduction, %.
    pub reduction: f64,
    /// That reduction as a share of the nominal car's, %.
    pub retained: f64,
    /// Every index finite and the body never beyond a metre.
    pub stable: bool,
}

/// A named change to the plant's parameters.
pub type Perturbation = (String, Box<dyn Fn(&mut CarParams)>);

/// The perturbations: body mass ±20 %, damper rates ±30 %, spring rates ±30 %.
pub fn perturbations() -> Vec<Perturbation> {
    let mut out: Vec<Perturbation> = vec![("nominal".into(), Box::new(|_: &mut CarParams| {}))];
    for f in [1.2, 0.8] {
        out.push((
            format!("body mass {:+.0} %", 100.0 * (f - 1.0)),
            Box::new(move |p: &mut CarParams| p.body.mass *= f),
        ));
    }
    for f in [1.3, 0.7] {
        out.push((
            format!("damper rates {:+.0} %", 100.0 * (f - 1.0)),
            Box::new(move |p: &mut CarParams| p.suspension.damping *= f),
        ));
        out.push((
            format!("spring rates {:+.0} %", 100.0 * (f - 1.0)),
            Box::new(move |p: &mut CarParams| {
                p.suspension.front_stiffness *= f;
                p.suspension.rear_stiffness *= f;
            }),
        ));
    }
    out
}

/// Runs passive and `law` on each perturbed plant, the law's gains those of the nominal car.
pub fn robustness(bench: &Bench, law: LawName) -> Result<Vec<RobustnessRow>, RunError> {
    let mut rows: Vec<RobustnessRow> = Vec::new();
    for (name, perturb) in perturbations() {
        let mut b = bench.clone();
        perturb(&mut b.car);
        let passive = run(&b.spec(LawName::Passive), |_| {})?.metrics;
        let active = run(&b.spec(law), |_| {})?.metrics;
        let reduction = reduction(active.heave.rms_disp, passive.heave.rms_disp);
        let nominal = rows.first().map_or(reduction, |r| r.reduction);
        let finite = serde_json::to_value(active)
            .map(|v| v.to_string())
            .is_ok_and(|s| !s.contains("null"));
        rows.push(RobustnessRow {
            perturbation: name,
            passive_rms_heave: passive.heave.rms_disp,
            law_rms_heave: active.heave.rms_disp,
            reduction,
            retained: 100.0 * reduction / nominal,
            stable: finite && active.heave.peak_disp < 1.0,
        });
    }
    Ok(rows)
}

/// `robustness.md`.
pub fn robustness_markdown(road: &str, law: LawName, rows: &[RobustnessRow]) -> String {
    let mut md = format!(
        "# Robustness: {law} with the nominal car's gains, on changed plants ({road})\n\n| plant | passive RMS heave (m) | {law} RMS heave (m) | reduction (%) | of nominal reduction (%) | stable |\n|---|---|---|---|---|---|\n"
    );
    for r in rows {
        let _ = writeln!(
            md,
            "| {} | {:.5} | {:.5} | {:.1} | {:.1} | {} |",
            r.perturbation,
            r.passive_rms_heave,
            r.law_rms_heave,
            r.reduction,
            r.retained,
            if r.stable { "yes" } else { "no" }
        );
    }
    md
}
