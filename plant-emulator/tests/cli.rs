//! The plant-emulator command: modes, road, params, and clear errors for bad input.

#![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test

use std::process::{Command, Output};

use plant_emulator::CarParams;

fn run(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_plant-emulator"))
        .args(args)
        .output()
        .unwrap()
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

#[test]
fn modes_json_lists_frequency_damping_and_label() {
    let out = run(&["modes", "--json"]);
    assert!(out.status.success(), "{}", stderr(&out));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let modes = v["modes"].as_array().unwrap();
    assert_eq!(modes.len(), 8);
    for m in modes {
        assert!(m["hz"].as_f64().unwrap() > 0.0);
        assert!((0.0..1.0).contains(&m["zeta"].as_f64().unwrap()));
        assert!(m["label"].is_string());
    }
    let seatless = run(&["modes", "--json", "--no-seat"]);
    let v: serde_json::Value = serde_json::from_slice(&seatless.stdout).unwrap();
    assert_eq!(v["modes"].as_array().unwrap().len(), 7);
}

#[test]
fn modes_lists_overdamped_modes_marked() {
    let dir = std::env::temp_dir().join(format!("plant-modes-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let stiff = dir.join("stiff.toml");
    let text = plant_emulator::params::DEFAULT_CAR_TOML.replacen(
        "damping = 2500.0",
        "damping = 5000.0",
        1,
    );
    assert_ne!(text, plant_emulator::params::DEFAULT_CAR_TOML);
    std::fs::write(&stiff, text).unwrap();
    let out = run(&["modes", "--json", "--params", stiff.to_str().unwrap()]);
    assert!(out.status.success(), "{}", stderr(&out));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let modes = v["modes"].as_array().unwrap();
    assert_eq!(modes.len(), 8, "{modes:?}");
    let overdamped: Vec<_> = modes
        .iter()
        .filter(|m| m["overdamped"].as_bool().unwrap())
        .collect();
    assert!(!overdamped.is_empty(), "{modes:?}");
    for m in &overdamped {
        assert!(m["zeta"].as_f64().unwrap() >= 1.0, "{m}");
    }
    for m in modes.iter().filter(|m| !m["overdamped"].as_bool().unwrap()) {
        assert!(m["zeta"].as_f64().unwrap() < 1.0, "{m}");
    }
    let table = run(&["modes", "--params", stiff.to_str().unwrap()]);
    let table = String::from_utf8(table.stdout).unwrap();
    assert_eq!(table.lines().count(), 1 + 8, "{table}");
    assert_eq!(
        table.matches("(overdamped)").count(),
        overdamped.len(),
        "{table}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_csv_road_runs_for_its_own_length() {
    let dir = std::env::temp_dir().join(format!("plant-csv-road-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let road = dir.join("road.csv");
    std::fs::write(&road, "t,left,right\n0,0,0\n0.5,0.01,0\n1.0,0,0\n").unwrap();
    let out = run(&[
        "run",
        "--bus",
        "udp:127.0.0.1:0,127.0.0.1:9",
        "--road",
        &format!("csv:{}", road.display()),
        "--rate",
        "100",
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let summary: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(summary["cycles"].as_u64(), Some(100), "{summary}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn road_writes_a_csv_per_wheel_that_reads_back_as_a_profile() {
    let dir = std::env::temp_dir().join(format!("plant-road-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let csv = dir.join("bumps.csv");
    let out = run(&[
        "road",
        "--profile",
        "paper-bumps",
        "--speed",
        "10",
        "--csv",
        csv.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let text = std::fs::read_to_string(&csv).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines[0], "t,fl,fr,rl,rr");
    assert_eq!(lines.len(), 1 + 24_001);
    let road = plant_emulator::road::csv::CsvRoad::parse(&text, 0.0).unwrap();
    use plant_emulator::road::Road;
    // At 10 m/s the rear axle is 0.26 s behind: its first bump peaks at 1.125 + 0.26 s.
    let h = road.heights(1.125 + 0.26);
    assert!((h[2] - 0.10).abs() < 1e-3, "{h:?}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn params_prints_a_file_that_loads() {
    let out = run(&["params"]);
    let text = String::from_utf8(out.stdout).unwrap();
    assert_eq!(
        CarParams::from_toml(&text, "printed").unwrap(),
        CarParams::default()
    );
}

#[test]
fn bad_input_is_one_clear_line_and_a_failure_exit() {
    let dir = std::env::temp_dir().join(format!("plant-bad-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let default = plant_emulator::params::DEFAULT_CAR_TOML;
    let cases: Vec<(String, Vec<String>, &str)> = vec![
        (
            "unknown profile".into(),
            vec![
                "road".into(),
                "--profile".into(),
                "cobbles".into(),
                "--csv".into(),
                "x.csv".into(),
            ],
            "unknown road profile \"cobbles\"",
        ),
        (
            "bad class".into(),
            vec![
                "road".into(),
                "--profile".into(),
                "iso8608:Q".into(),
                "--csv".into(),
                "x.csv".into(),
            ],
            "class must be one letter A..H",
        ),
        (
            "missing file".into(),
            vec![
                "modes".into(),
                "--params".into(),
                "/nonexistent/car.toml".into(),
            ],
            "cannot read /nonexistent/car.toml",
        ),
        (
            "unknown key".into(),
            vec![default.replace("mass = 1100.0", "mass = 1100.0\nmas = 3.0")],
            "unknown field `mas`",
        ),
        (
            "negative mass".into(),
            vec![default.replace("mass = 1100.0", "mass = -1100.0")],
            "body.mass = -1100: must be a finite number above zero",
        ),
        (
            "step too long".into(),
            vec![default.replace("plant_step = 0.001", "plant_step = 0.01")],
            "simulation.plant_step = 0.01",
        ),
        (
            "day-long duration exceeded".into(),
            vec![
                "run".into(),
                "--bus".into(),
                "udp:127.0.0.1:0,127.0.0.1:9".into(),
                "--duration".into(),
                "1e15".into(),
            ],
            "duration 1000000000000000 s must lie in (0, 86400] s",
        ),
        (
            "csv road without a length".into(),
            vec![
                "run".into(),
                "--bus".into(),
                "udp:127.0.0.1:0,127.0.0.1:9".into(),
                "--road".into(),
                format!("csv:{}", dir.join("one-row.csv").display()),
            ],
            "no length to run; give --duration",
        ),
        (
            "missing key".into(),
            vec![default.replace("rattle_space = 0.15", "")],
            "missing field `rattle_space`",
        ),
    ];
    std::fs::write(dir.join("one-row.csv"), "t,left,right\n0,0,0\n").unwrap();
    for (name, args, needle) in cases {
        let args: Vec<String> = if args.len() == 1 {
            let path = dir.join(format!("{}.toml", name.replace(' ', "-")));
            std::fs::write(&path, &args[0]).unwrap();
            vec![
                "modes".into(),
                "--params".into(),
                path.to_str().unwrap().into(),
            ]
        } else {
            args
        };
        let out = run(&args.iter().map(String::as_str).collect::<Vec<_>>());
        let err = stderr(&out);
        assert_eq!(
            out.status.code(),
            Some(if name.contains("profile") || name.contains("class") {
                2
            } else {
                1
            }),
            "{name}: {err}"
        );
        assert!(err.contains(needle), "{name}: {err}");
        assert!(!err.contains("panicked"), "{name}: {err}");
        if out.status.code() == Some(1) {
            // Ours (clap's usage errors add a hint line).
            assert_eq!(err.trim_end().lines().count(), 1, "{name}: {err}");
        }
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
