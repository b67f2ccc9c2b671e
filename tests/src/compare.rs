//! Every law on the same road and car: the paper's Table I and beyond, robustness to plant
//! changes, and the plots of the paper's figures.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use plant_emulator::metrics::{Metrics, OutputMetrics};
use plant_emulator::CarParams;
use suspd::laws::{shipped, LawName};

pub use crate::lockstep::Bench;
use crate::lockstep::{run, RunError, Trace};
use crate::paper::{self, PaperLaw};
use crate::tune::sets::{classify, RoadSet, VALIDATION_CARS};

/// What a table's figures are worth: the drive against the set the shipped gains were
/// tuned on, and where the gains came from.
#[derive(Debug, Clone, PartialEq)]
pub struct Provenance {
    /// Training, validation or neither.
    pub set: RoadSet,
    /// The `--laws` file, when the gains are not the shipped ones.
    pub gains_file: Option<PathBuf>,
}

impl Provenance {
    /// The provenance of a bench's figures.
    pub fn of(bench: &Bench, gains_file: Option<&Path>) -> Self {
        let d = &bench.drive;
        Provenance {
            set: classify(&bench.road, d.speed, d.seed, d.duration, &bench.car),
            gains_file: gains_file.map(Path::to_path_buf),
        }
    }

    /// What a reader must be told before the figures, if anything.
    pub fn warning(&self) -> Option<String> {
        let mut said = Vec::new();
        if self.set == RoadSet::Training {
            said.push("TRAINING ROAD: this road or car is one the shipped gains were tuned on (`hil tune --set train`), so these are training figures, not results".to_string());
        }
        if let Some(file) = &self.gains_file {
            said.push(format!("gains from {}: where they were tuned is not known here, and the road set below is the shipped gains'", file.display()));
        }
        (!said.is_empty()).then(|| said.join("; "))
    }

    /// "`json` names".
    fn gains(&self) -> String {
        match &self.gains_file {
            Some(file) => file.display().to_string(),
            None => "shipped".into(),
        }
    }
}

/// What the laws read, in words.
pub fn reads(
    measurements: suspd::config::Measurements,
    positions: suspd::config::StatePositions,
) -> &'static str {
    use suspd::config::{Measurements, StatePositions};
    match (measurements, positions) {
        (Measurements::Sensor, _) => "the car's sensors through suspd's observer",
        (Measurements::State, StatePositions::Relative) => {
            "the car's true state (the lab oracle), its positions relative to the road's slow mean as the observer's are"
        }
        (Measurements::State, StatePositions::Absolute) => {
            "the car's true state (the lab oracle), its positions absolute (no observer can give them)"
        }
    }
}

/// Which shipped laws run tuned gains, and which their untuned values, in words.
fn gains_sentence() -> String {
    let (tuned, untuned): (Vec<LawName>, Vec<LawName>) = LawName::ALL
        .iter()
        .copied()
        .filter(|l| *l != LawName::Passive)
        .partition(|l| shipped::tuned_by(*l).is_some());
    let names = |v: &[LawName]| {
        v.iter()
            .map(|l| format!("`{l}`"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let mut s = format!(
        "Shipped gains from `hil tune` on the training set (ISO 8608 B-D at 10 and 30 m/s, seeds 1-2, nominal car and body mass +20 %): {}.",
        names(&tuned)
    );
    if !untuned.is_empty() {
        let _ = write!(
            s,
            " Untuned values (derived from the car, not searched): {}.",
            names(&untuned)
        );
    }
    s
}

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

/// `table1.json`: `{"road", "road_set": "training" | "validation" | "other", "gains":
/// "shipped" or the `--laws` file, "measurements": "sensor" | "state", "state_positions":
/// "relative" | "absolute" (null from the sensors), "controllers": {"<law>": metrics}, "seat_without_controller":
/// {"<law>": seat metrics}, "paper": {"table_i": {"<output>": {"<law>": row}},
/// "seat_without_controller": {"<law>": row}, "peaks": {"<output>": {"passive", "anfsmc"}}}}`.
pub fn table_json(
    road: &str,
    bench: &Bench,
    provenance: &Provenance,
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
        "road_set": provenance.set.as_str(),
        "gains": provenance.gains(),
        "measurements": bench.measurements.as_str(),
        "state_positions": match bench.measurements {
            suspd::config::Measurements::State => Some(bench.state_positions.as_str()),
            suspd::config::Measurements::Sensor => None,
        },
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
    provenance: &Provenance,
    results: &[LawResult],
    woc: &[SeatWithoutController],
) -> String {
    let mut md = String::new();
    let _ = writeln!(
        md,
        "# Table I: {road}{}\n",
        match bench.measurements {
            suspd::config::Measurements::Sensor => ", from the sensors",
            suspd::config::Measurements::State => ", from the full state",
        }
    );
    if let Some(warning) = provenance.warning() {
        let _ = writeln!(md, "**{warning}.**\n");
    }
    let _ = writeln!(
        md,
        "Road `{road}` at {} m/s for {} s (seed {}), plant step {} ms, control rate {} Hz, lockstep over the in-process bus with real frames; the laws read {}. Road set: **{}** (training: the shipped gains were tuned on it; validation: a case of the validation set; other: neither). Gains: {}. {} Our car's parameters are not the paper's, so absolute values differ; the reductions against passive are the comparable figures. The paper's columns are its Table I as printed (PI included; peaks from its text, for passive and ANFSMC only), beside our passive, semi-active and `anfsmc`. `anfsmc` is the paper's law as printed (eq. 19 alone); `anfsmc-eq` adds an equivalent control. Seat (woc): the same laws with the car's seat actuator limit at 0.\n",
        bench.drive.speed, bench.drive.duration, bench.drive.seed, 1e3 * bench.car.simulation.plant_step, bench.control_rate_hz,
        reads(bench.measurements, bench.state_positions),
        provenance.set.as_str(),
        provenance.gains(),
        gains_sentence(),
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
    let _ = writeln!(
        md,
        "\n## Margins to the paper's ANFSMC reductions (points)\n\nOur reduction minus the paper's, per output and index: negative is short of the paper. `meets` counts the eight figures at or above the paper's.\n"
    );
    let _ = writeln!(md, "| law | seat disp | seat acc | heave disp | heave acc | pitch disp | pitch acc | roll disp | roll acc | meets |");
    let _ = writeln!(md, "|---|---|---|---|---|---|---|---|---|---|");
    let paper_goal = paper::reductions(PaperLaw::Anfsmc);
    for r in results.iter().filter(|r| r.law != LawName::Passive) {
        let mut row = format!("| {} |", r.law);
        let mut meets = 0;
        for ((v, p), (d, a)) in outputs(&r.metrics).iter().zip(&passive_out).zip(paper_goal) {
            let margins = [
                reduction(v.rms_disp, p.rms_disp) - d,
                reduction(v.rms_acc, p.rms_acc) - a,
            ];
            meets += margins.iter().filter(|m| **m >= 0.0).count();
            let _ = write!(row, " {:+.1} | {:+.1} |", margins[0], margins[1]);
        }
        let _ = writeln!(md, "{row} {meets}/8 |");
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

/// The eight Table I reductions against passive (%), in the table's order: seat, heave,
/// pitch, roll; RMS displacement then RMS acceleration.
pub fn reductions(metrics: &Metrics, passive: &Metrics) -> [f64; 8] {
    let (ours, theirs) = (outputs(metrics), outputs(passive));
    std::array::from_fn(|i| {
        let (v, p) = (&ours[i / 2], &theirs[i / 2]);
        if i % 2 == 0 {
            reduction(v.rms_disp, p.rms_disp)
        } else {
            reduction(v.rms_acc, p.rms_acc)
        }
    })
}

/// The section of `table1.md` that sets each law's reductions from the sensors beside its
/// reductions from the full state: `sensor / state (gap)` per figure, and the largest gap.
pub fn sensor_state_markdown(sensor: &[LawResult], state: &[LawResult]) -> String {
    let mut md = String::new();
    let passive = |results: &[LawResult]| {
        results
            .iter()
            .find(|r| r.law == LawName::Passive)
            .map(|r| r.metrics)
    };
    let (Some(p_sensor), Some(p_state)) = (passive(sensor), passive(state)) else {
        return md;
    };
    let _ = writeln!(
        md,
        "## From the sensors beside the full state

Each law's RMS reductions against passive (%) as `sensor / state (gap)`: the laws reading the car's sensors through suspd's observer, and the same laws reading its true state (the lab oracle, positions as the state table below says); the gap is sensor minus state, in points.
"
    );
    let _ = writeln!(md, "| law | seat disp | seat acc | heave disp | heave acc | pitch disp | pitch acc | roll disp | roll acc | largest gap |");
    let _ = writeln!(md, "|---|---|---|---|---|---|---|---|---|---|");
    for r in sensor.iter().filter(|r| r.law != LawName::Passive) {
        let Some(s) = state.iter().find(|s| s.law == r.law) else {
            continue;
        };
        let (a, b) = (
            reductions(&r.metrics, &p_sensor),
            reductions(&s.metrics, &p_state),
        );
        let mut row = format!("| {} |", r.law);
        let mut largest = 0.0f64;
        for (x, y) in a.iter().zip(&b) {
            let gap = x - y;
            if gap.abs() > largest.abs() {
                largest = gap;
            }
            let _ = write!(row, " {x:.1} / {y:.1} ({gap:+.1}) |");
        }
        let _ = writeln!(md, "{row} {largest:+.1} |");
    }
    let _ = writeln!(md);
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

/// The perturbations: the nominal car, then the validation set's changed cars (body mass
/// +30 %, springs −30 %, dampers +30 %); the training set's changed car is not among them.
pub fn perturbations() -> Vec<Perturbation> {
    let mut out: Vec<Perturbation> = vec![("nominal".into(), Box::new(|_: &mut CarParams| {}))];
    for change in VALIDATION_CARS {
        out.push((
            change.label(),
            Box::new(move |p: &mut CarParams| change.apply(p)),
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
        "# Robustness: {law} with the nominal car's gains, on the validation set's changed cars ({road})\n\n| plant | passive RMS heave (m) | {law} RMS heave (m) | reduction (%) | of nominal reduction (%) | stable |\n|---|---|---|---|---|---|\n"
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
