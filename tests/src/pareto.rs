//! `hil pareto`: comfort against road holding. Seat Wk RMS acceleration against dynamic tyre
//! load, both over passive's, on two validation roads, for every law on its shipped gains and
//! for an LQR weight sweep (the shipped LQR with its tyre and acceleration weights scaled);
//! and the best trade-off found against the goal: the paper's eight reductions on
//! paper-bumps with dynamic tyre load at most 5 % above passive's on both roads.

use std::fmt::Write as _;

use rayon::prelude::*;
use serde::Serialize;
use suspd::config::Measurements;
use suspd::laws::{LawConfig, LawName};

use crate::lockstep::run;
use crate::scatter_plot::{scatter, Group};
use crate::tune::sets::{CarChange, Case};
use crate::validation::{paper_goal, reductions};
use plant_emulator::metrics::Metrics;

/// Dynamic tyre load allowed by the goal, over passive's.
pub const TYRE_GOAL: f64 = 1.05;

/// The LQR tyre-weight factors of the sweep.
pub const TYRE_FACTORS: [f64; 6] = [0.01, 0.1, 1.0, 10.0, 100.0, 1000.0];
/// The LQR acceleration-weight factors of the sweep.
pub const ACCELERATION_FACTORS: [f64; 3] = [0.1, 1.0, 10.0];

/// The two roads: paper-bumps and an ISO 8608 class C road, both validation cases.
pub fn roads() -> [Case; 2] {
    let case = |road: &str, seed: u64, duration: f64| Case {
        road: road.into(),
        speed: 20.0,
        seed,
        duration,
        car: CarChange::Nominal,
    };
    [case("paper-bumps", 1, 24.0), case("iso8608:C", 101, 60.0)]
}

/// One controller: a law on its shipped gains, or one LQR of the sweep.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Candidate {
    /// `lqr` or `lqr tyre ×10 acc ×0.1`.
    pub name: String,
    /// The law.
    pub law: String,
    /// Its figures on each road, in [`roads`] order.
    pub roads: Vec<Point>,
    /// The paper's eight reductions met on paper-bumps.
    pub paper_figures_met: usize,
    /// Dynamic tyre load at most [`TYRE_GOAL`] over passive's on both roads.
    pub road_holding_met: bool,
}

/// A controller on one road.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Point {
    /// Seat Wk RMS over passive's.
    pub comfort: f64,
    /// Dynamic tyre load over passive's.
    pub tyre_load: f64,
    /// The eight reductions against passive, %: seat, heave, pitch, roll; displacement then
    /// acceleration.
    pub reductions: [f64; 8],
    /// Peak suspension travel, m.
    pub travel_peak: f64,
}

fn point(m: &Metrics, p: &Metrics) -> Point {
    Point {
        comfort: m.seat_wk_rms / p.seat_wk_rms,
        tyre_load: m.tyre_load_ratio / p.tyre_load_ratio,
        reductions: reductions(m, p),
        travel_peak: m.travel_peak,
    }
}

/// Everything `hil pareto` measured.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Front {
    /// The roads, labelled.
    pub roads: Vec<String>,
    /// What the laws read.
    pub measurements: Measurements,
    /// Every controller.
    pub candidates: Vec<Candidate>,
}

fn controllers(shipped: &LawConfig) -> Vec<(String, LawName, LawConfig)> {
    let mut out: Vec<(String, LawName, LawConfig)> = LawName::ALL
        .iter()
        .filter(|l| **l != LawName::Passive)
        .map(|&l| (l.as_str().to_string(), l, shipped.clone()))
        .collect();
    for tyre in TYRE_FACTORS {
        for acc in ACCELERATION_FACTORS {
            if tyre == 1.0 && acc == 1.0 {
                continue;
            }
            let mut laws = shipped.clone();
            laws.lqr.tyre *= tyre;
            for a in &mut laws.lqr.acceleration {
                *a *= acc;
            }
            out.push((format!("lqr tyre ×{tyre} acc ×{acc}"), LawName::Lqr, laws));
        }
    }
    out
}

/// Runs every controller on each road (in parallel); the first road is the one the paper's
/// reductions are counted on, and `hil pareto` drives [`roads`].
pub fn front(
    roads: &[Case],
    shipped: &LawConfig,
    measurements: Measurements,
) -> Result<Front, String> {
    let benches = roads
        .iter()
        .map(|case| {
            let mut bench = case.bench().map_err(|e| format!("{}: {e}", case.label()))?;
            bench.measurements = measurements;
            let passive = run(&bench.spec(LawName::Passive), |_| {})
                .map_err(|e| format!("passive on {}: {e}", case.label()))?
                .metrics;
            Ok((bench, passive))
        })
        .collect::<Result<Vec<_>, String>>()?;
    let goal = paper_goal();
    let candidates = controllers(shipped)
        .into_par_iter()
        .map(|(name, law, laws)| {
            let points = benches
                .iter()
                .map(|(bench, passive)| {
                    let mut bench = bench.clone();
                    bench.laws = laws.clone();
                    run(&bench.spec(law), |_| {})
                        .map(|o| point(&o.metrics, passive))
                        .map_err(|e| format!("{name}: {e}"))
                })
                .collect::<Result<Vec<Point>, String>>()?;
            let paper_figures_met = points[0]
                .reductions
                .iter()
                .zip(goal)
                .filter(|(ours, paper)| **ours >= *paper)
                .count();
            let road_holding_met = points.iter().all(|p| p.tyre_load <= TYRE_GOAL);
            Ok(Candidate {
                name,
                law: law.as_str().into(),
                roads: points,
                paper_figures_met,
                road_holding_met,
            })
        })
        .collect::<Result<Vec<_>, String>>()?;
    Ok(Front {
        roads: roads.iter().map(Case::label).collect(),
        measurements,
        candidates,
    })
}

impl Front {
    /// The best trade-off: among the controllers within the road-holding goal on both roads,
    /// the one meeting most of the paper's figures (then the best comfort on paper-bumps);
    /// `None` when none keeps road holding.
    pub fn best(&self) -> Option<&Candidate> {
        self.candidates
            .iter()
            .filter(|c| c.road_holding_met)
            .max_by(|a, b| {
                a.paper_figures_met
                    .cmp(&b.paper_figures_met)
                    .then(b.roads[0].comfort.total_cmp(&a.roads[0].comfort))
            })
    }

    /// `pareto.svg`.
    pub fn svg(&self) -> String {
        let mut groups = Vec::new();
        for (r, road) in self.roads.iter().enumerate() {
            let short = road.split(',').next().unwrap_or(road);
            let (laws, sweep): (Vec<&Candidate>, Vec<&Candidate>) =
                self.candidates.iter().partition(|c| c.name == c.law);
            groups.push(Group {
                label: format!("laws, {}", short.split(' ').next().unwrap_or(short)),
                points: laws
                    .iter()
                    .map(|c| (c.roads[r].tyre_load, c.roads[r].comfort, c.name.clone()))
                    .collect(),
                square: r == 1,
            });
            groups.push(Group {
                label: format!("LQR sweep, {}", short.split(' ').next().unwrap_or(short)),
                points: sweep
                    .iter()
                    .map(|c| (c.roads[r].tyre_load, c.roads[r].comfort, String::new()))
                    .collect(),
                square: r == 1,
            });
        }
        scatter(
            &format!(
                "Comfort against road holding ({} measurements; passive is 1, 1)",
                self.measurements.as_str()
            ),
            "dynamic tyre load over passive's",
            "seat Wk RMS acceleration over passive's",
            &groups,
            &[(1.0, "passive"), (TYRE_GOAL, "goal")],
        )
    }

    /// `pareto.md`.
    pub fn markdown(&self) -> String {
        let short: Vec<&str> = self
            .roads
            .iter()
            .map(|r| r.split(' ').next().unwrap_or(r))
            .collect();
        let mut md = String::new();
        let _ = writeln!(md, "# Comfort against road holding\n");
        let _ = writeln!(md, "Roads: {}. The laws read {}. Seat Wk and tyre load over passive's on the same road; `paper` counts the paper's eight ANFSMC reductions met on {}. Goal: all eight, with dynamic tyre load at most {TYRE_GOAL} × passive's on every road.\n", self.roads.join("; "), crate::compare::reads(self.measurements, suspd::config::StatePositions::Relative), short.first().unwrap_or(&"-"));
        let mut head = "| controller |".to_string();
        for s in &short {
            let _ = write!(head, " seat Wk, {s} | tyre load, {s} |");
        }
        let _ = writeln!(md, "{head} travel peak (m) | paper | road holding |");
        let _ = writeln!(md, "|---|{}---|---|---|", "---|---|".repeat(short.len()));
        for c in &self.candidates {
            let mut row = format!("| {} |", c.name);
            for p in &c.roads {
                let _ = write!(row, " {:.3} | {:.3} |", p.comfort, p.tyre_load);
            }
            let travel = c.roads.iter().map(|p| p.travel_peak).fold(0.0, f64::max);
            let _ = writeln!(
                md,
                "{row} {travel:.4} | {}/8 | {} |",
                c.paper_figures_met,
                if c.road_holding_met { "yes" } else { "no" }
            );
        }
        let _ = writeln!(md);
        match self.best() {
            Some(b) => {
                let figures: Vec<String> = b
                    .roads
                    .iter()
                    .zip(&short)
                    .map(|(p, s)| {
                        format!(
                            "{s}: seat Wk {:.3}, tyre load {:.3}",
                            p.comfort, p.tyre_load
                        )
                    })
                    .collect();
                let _ = writeln!(md, "Best trade-off within the road-holding goal: **{}**, {} of the paper's eight figures ({}). {}", b.name, b.paper_figures_met, figures.join("; "), if b.paper_figures_met == 8 { "The goal is met." } else { "The goal is not met." });
            }
            None => {
                let _ = writeln!(md, "No controller keeps dynamic tyre load within {TYRE_GOAL} × passive's on every road: the goal is not met.");
            }
        }
        md
    }
}
