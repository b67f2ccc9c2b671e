//! `hil compare`: determinism, the paper's ordering, the reduction goal, no tuning to one
//! road, adaptation bounds and robustness. Figures are printed for the record.

#![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test

use std::path::{Path, PathBuf};
use std::process::Command;

use hil::compare::{robustness, Bench};
use hil::lockstep::run;
use plant_emulator::road::RoadSpec;
use suspd::laws::LawName;

const HIL: &str = env!("CARGO_BIN_EXE_hil");
const OUTPUTS: [&str; 4] = ["seat", "heave", "pitch", "roll"];

fn out_dir(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

fn compare(road: &str, dir: &Path, extra: &[&str]) -> serde_json::Value {
    let out = Command::new(HIL)
        .args(["compare", "--road", road, "--out", dir.to_str().unwrap()])
        .args(extra)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "hil compare: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_str(&std::fs::read_to_string(dir.join("table1.json")).unwrap()).unwrap()
}

fn reduction(table: &serde_json::Value, law: &str, output: &str, index: &str) -> f64 {
    let c = &table["controllers"];
    100.0
        * (1.0
            - c[law][output][index].as_f64().unwrap()
                / c["passive"][output][index].as_f64().unwrap())
}

#[test]
fn paper_bumps_table_is_deterministic_ordered_and_complete() {
    let (a, b) = (out_dir("compare-a"), out_dir("compare-b"));
    let table = compare("paper-bumps", &a, &["--no-robustness"]);
    compare("paper-bumps", &b, &["--no-robustness"]);
    assert_eq!(
        std::fs::read(a.join("table1.json")).unwrap(),
        std::fs::read(b.join("table1.json")).unwrap(),
        "two runs, byte-identical JSON"
    );
    for file in [
        "table1.md",
        "seat.svg",
        "heave.svg",
        "pitch.svg",
        "roll.svg",
    ] {
        assert!(a.join(file).exists(), "{file}");
    }
    let c = &table["controllers"];
    for law in LawName::ALL {
        let m = &c[law.as_str()];
        for key in [
            "travel_peak",
            "force_peak",
            "power_mean",
            "tyre_load_ratio",
            "seat_wk_rms",
            "seat_vdv",
        ] {
            assert!(m[key].is_number(), "{law} {key}");
        }
    }
    // Table I's "woc" rows: every law again with the seat actuator off; passive has no seat
    // controller to remove, and an active law's seat moves more without it.
    let woc = &table["seat_without_controller"];
    for law in LawName::ALL {
        assert!(woc[law.as_str()]["rms_acc"].is_number(), "{law} woc");
    }
    assert_eq!(woc["passive"], c["passive"]["seat"]);
    for law in ["anfsmc", "anfsmc-eq", "lqr"] {
        let (with, without) = (
            c[law]["seat"]["rms_acc"].as_f64().unwrap(),
            woc[law]["rms_acc"].as_f64().unwrap(),
        );
        eprintln!("{law} seat RMS acc: with its controller {with:.4}, without {without:.4}");
        assert!(without > with, "{law}: the seat actuator was not off");
    }
    // The paper's figures verbatim, not recomputed: its printed PI of roll semi-active is not
    // ½·RMS_acc² (0.2496).
    let paper = &table["paper"];
    assert_eq!(paper["table_i"]["roll"]["semi-active"]["pi"], 0.4993);
    assert_eq!(
        paper["seat_without_controller"]["anfsmc"]["rms_acc"],
        0.6317
    );
    assert_eq!(paper["peaks"]["heave"]["anfsmc"], 0.019);
    let md = std::fs::read_to_string(a.join("table1.md")).unwrap();
    for text in [
        "## seat (woc)",
        "| paper semi-active |",
        "tyre load vs passive (%)",
        "0.4993",
    ] {
        assert!(md.contains(text), "table1.md lacks {text:?}");
    }
    // The figures, printed for the record; the margins table counts, per law, the paper's
    // eight reductions it reaches, as recomputed here from the JSON.
    assert_eq!(table["road_set"], "validation");
    let goal = hil::validation::paper_goal();
    for law in LawName::ALL.iter().filter(|l| **l != LawName::Passive) {
        let mut met = 0;
        for (o, output) in OUTPUTS.iter().enumerate() {
            let (d, a) = (
                reduction(&table, law.as_str(), output, "rms_disp"),
                reduction(&table, law.as_str(), output, "rms_acc"),
            );
            eprintln!("{law} {output}: displacement {d:.1} %, acceleration {a:.1} %");
            met += usize::from(d >= goal[2 * o]) + usize::from(a >= goal[2 * o + 1]);
        }
        let row = md
            .lines()
            .filter(|l| l.starts_with(&format!("| {law} |")))
            .find(|l| l.ends_with("/8 |"))
            .unwrap_or_else(|| panic!("no margins row for {law}"));
        assert!(row.ends_with(&format!(" {met}/8 |")), "{row} vs {met}/8");
    }
}

#[test]
fn a_training_road_is_marked_and_a_validation_road_named() {
    let dir = out_dir("compare-training");
    let out = Command::new(HIL)
        .args([
            "compare",
            "--road",
            "iso8608:C",
            "--speed",
            "10",
            "--seed",
            "1",
        ])
        .args([
            "--duration",
            "3",
            "--controllers",
            "skyhook",
            "--no-robustness",
        ])
        .args(["--out", dir.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("TRAINING ROAD"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let md = std::fs::read_to_string(dir.join("table1.md")).unwrap();
    assert!(
        md.lines().nth(2).unwrap().starts_with("**TRAINING ROAD"),
        "{md:.400}"
    );
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("table1.json")).unwrap()).unwrap();
    assert_eq!(json["road_set"], "training");
    assert_eq!(json["gains"], "shipped");
    assert_eq!(json["measurements"], "sensor");
    let dir = out_dir("compare-validation");
    let table = compare(
        "iso8608:D",
        &dir,
        &[
            "--speed",
            "30",
            "--seed",
            "101",
            "--duration",
            "60",
            "--controllers",
            "skyhook",
            "--no-robustness",
        ],
    );
    assert_eq!(table["road_set"], "validation");
    let md = std::fs::read_to_string(dir.join("table1.md")).unwrap();
    assert!(!md.contains("TRAINING ROAD") && md.contains("Road set: **validation**"));
}

#[test]
fn the_same_gains_run_on_a_random_road() {
    let dir = out_dir("compare-iso");
    let table = compare(
        "iso8608:C",
        &dir,
        &[
            "--no-robustness",
            "--seed",
            "101",
            "--speed",
            "20",
            "--duration",
            "60",
        ],
    );
    assert_eq!(table["road"], "iso8608:C");
    for output in OUTPUTS {
        let d = reduction(&table, "anfsmc-eq", output, "rms_disp");
        let a = reduction(&table, "anfsmc-eq", output, "rms_acc");
        eprintln!("iso8608:C {output}: displacement {d:.1} %, acceleration {a:.1} %");
        // The gains put their weight on the seat; the body's accelerations stay near
        // passive's or below (roll's 0.7 % above it: the objective holds each figure to
        // passive's on the training roads, and this road is not one of them).
        assert!(
            a > -1.0,
            "anfsmc-eq makes {output} acceleration {a:.1} % worse than passive on a road it was not tuned on"
        );
        assert!(
            d > 0.0,
            "anfsmc-eq makes {output} displacement worse than passive"
        );
    }
    let seat = reduction(&table, "anfsmc-eq", "seat", "rms_acc");
    assert!(seat > 90.0, "seat acceleration {seat:.1} % below passive's");
}

#[test]
fn ten_minutes_of_adaptation_stay_finite_and_bounded() {
    let bench = Bench::new(
        "iso8608:C".parse::<RoadSpec>().unwrap(),
        20.0,
        1,
        Some(600.0),
    )
    .unwrap();
    for law in [LawName::Anfsmc, LawName::AnfsmcEq] {
        let outcome = run(&bench.spec(law), |_| {}).unwrap();
        assert_eq!(outcome.cycles, 300_000);
        assert_eq!(
            outcome.controller.law().adaptation_within_bounds(),
            Some(true),
            "{law}"
        );
        assert_eq!(outcome.controller.failsafe_entries(), 0, "{law}");
        let heave = &outcome.metrics.heave;
        assert!(heave.rms_disp.is_finite() && heave.peak_disp < 0.5, "{law}");
    }
}

#[test]
fn anfsmc_keeps_most_of_its_heave_reduction_on_changed_plants() {
    let bench = Bench::new(RoadSpec::PaperBumps, 20.0, 1, None).unwrap();
    let rows = robustness(&bench, LawName::AnfsmcEq).unwrap();
    eprint!(
        "{}",
        hil::compare::robustness_markdown("paper-bumps", LawName::AnfsmcEq, &rows)
    );
    // The nominal car and the validation set's three changed cars.
    assert_eq!(rows.len(), 4);
    for row in &rows {
        assert!(row.stable, "{}: unstable", row.perturbation);
        assert!(
            row.retained >= 80.0,
            "{}: kept {:.1} % of the nominal reduction",
            row.perturbation,
            row.retained
        );
    }
}

#[test]
fn both_measurements_give_each_table_and_the_gap_between_them() {
    let (both, sensor, state) = (
        out_dir("compare-both"),
        out_dir("compare-both-sensor"),
        out_dir("compare-both-state"),
    );
    let common = [
        "--controllers",
        "skyhook,lqr",
        "--duration",
        "6",
        "--no-robustness",
    ];
    let with = |m: &'static str| [&common[..], &["--measurements", m]].concat();
    compare("paper-bumps", &both, &with("both"));
    let from_sensors = compare("paper-bumps", &sensor, &with("sensor"));
    let from_state = compare("paper-bumps", &state, &with("state"));
    let read = |p: PathBuf| std::fs::read(p).unwrap();
    assert_eq!(
        read(both.join("table1.json")),
        read(sensor.join("table1.json"))
    );
    assert_eq!(
        read(both.join("table1-state.json")),
        read(state.join("table1.json"))
    );
    let md = std::fs::read_to_string(both.join("table1.md")).unwrap();
    let section = md
        .split("## From the sensors beside the full state")
        .nth(1)
        .expect("the gap section");
    assert!(md.contains("# Table I: paper-bumps, from the sensors"));
    assert!(section.contains("# Table I: paper-bumps, from the full state"));
    for law in ["skyhook", "lqr"] {
        let row = section
            .lines()
            .find(|l| l.starts_with(&format!("| {law} |")))
            .unwrap_or_else(|| panic!("no {law} row"));
        let cells: Vec<&str> = row.split('|').map(str::trim).collect();
        let mut k = 2;
        for output in OUTPUTS {
            for index in ["rms_disp", "rms_acc"] {
                // "sensor / state (gap)"
                let cell = cells[k].replace(['(', ')'], "");
                let v: Vec<f64> = cell
                    .split(['/', ' '])
                    .filter(|s| !s.is_empty())
                    .map(|s| s.parse().unwrap())
                    .collect();
                let (s, t) = (
                    reduction(&from_sensors, law, output, index),
                    reduction(&from_state, law, output, index),
                );
                assert!(
                    (v[0] - s).abs() <= 0.05,
                    "{law} {output} {index}: {cell} vs {s}"
                );
                assert!(
                    (v[1] - t).abs() <= 0.05,
                    "{law} {output} {index}: {cell} vs {t}"
                );
                assert!(
                    (v[2] - (s - t)).abs() <= 0.1,
                    "{law} {output} {index}: {cell}"
                );
                k += 1;
            }
        }
    }
}

#[test]
fn every_law_from_the_sensors_is_within_10_points_of_the_state_on_paper_bumps() {
    let dir = out_dir("compare-gaps");
    let from_sensors = compare(
        "paper-bumps",
        &dir,
        &["--measurements", "both", "--no-robustness"],
    );
    let from_state: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("table1-state.json")).unwrap())
            .unwrap();
    assert_eq!(from_state["state_positions"], "relative");
    let laws = from_sensors["controllers"].as_object().unwrap();
    assert_eq!(laws.len(), LawName::ALL.len());
    let mut wide = Vec::new();
    for law in laws.keys().filter(|l| *l != "passive") {
        let mut largest = (0.0f64, String::new());
        for output in OUTPUTS {
            for index in ["rms_disp", "rms_acc"] {
                let gap = reduction(&from_sensors, law, output, index)
                    - reduction(&from_state, law, output, index);
                if gap.abs() > largest.0.abs() {
                    largest = (gap, format!("{output} {index}"));
                }
                if gap.abs() > 10.0 {
                    wide.push(format!("{law} {output} {index}: {gap:+.1} points"));
                }
            }
        }
        eprintln!(
            "{law}: largest gap {:+.1} points ({})",
            largest.0, largest.1
        );
    }
    assert!(wide.is_empty(), "more than 10 points apart: {wide:?}");
}
