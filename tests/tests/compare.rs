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
    // The paper's ordering, ANFSMC before semi-active before passive, holds for anfsmc-eq
    // (gains searched on this road). The paper's law on its untuned gains is printed: it
    // does not hold it in heave acceleration.
    for output in OUTPUTS {
        for index in ["rms_disp", "rms_acc"] {
            let value = |law: &str| c[law][output][index].as_f64().unwrap();
            eprintln!(
                "{output} {index}: passive {:.4} semi-active {:.4} anfsmc {:.4} anfsmc-eq {:.4}",
                value("passive"),
                value("semi-active"),
                value("anfsmc"),
                value("anfsmc-eq")
            );
            assert!(
                value("anfsmc-eq") < value("semi-active")
                    && value("semi-active") < value("passive"),
                "{output} {index}"
            );
        }
    }
}

/// A regression check of a training figure: anfsmc-eq's gains were searched on this road
/// for these margins.
#[test]
fn anfsmc_eq_keeps_the_papers_reductions_it_was_tuned_for_within_the_rattle_space() {
    let dir = out_dir("compare-goal");
    let table = compare(
        "paper-bumps",
        &dir,
        &["--no-robustness", "--controllers", "anfsmc-eq"],
    );
    let paper = hil::paper::anfsmc_reductions();
    for (i, output) in OUTPUTS.iter().enumerate() {
        let (d, a) = (
            reduction(&table, "anfsmc-eq", output, "rms_disp"),
            reduction(&table, "anfsmc-eq", output, "rms_acc"),
        );
        eprintln!("{output}: displacement {d:.1} % (paper {:.1} %), acceleration {a:.1} % (paper {:.1} %)", paper[i].0, paper[i].1);
        assert!(
            d >= paper[i].0,
            "{output} RMS displacement reduction {d:.1} % < paper {:.1} %",
            paper[i].0
        );
        assert!(
            a >= paper[i].1,
            "{output} RMS acceleration reduction {a:.1} % < paper {:.1} %",
            paper[i].1
        );
    }
    let travel = table["controllers"]["anfsmc-eq"]["travel_peak"]
        .as_f64()
        .unwrap();
    eprintln!("travel peak {travel:.4} m");
    assert!(
        travel <= 0.15,
        "travel {travel} m beyond the 0.15 m rattle space"
    );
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
            "1",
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
        assert!(
            a > 0.0,
            "ANFSMC still improves {output} acceleration on a road it was not tuned on"
        );
    }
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
    assert_eq!(rows.len(), 7);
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
