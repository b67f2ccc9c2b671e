//! A variant database through `SUSPENSION_DBC`: both sides' encoders follow a changed layout
//! (cantools, reading the variant, decodes the values that were meant), and a renamed signal
//! fails the build naming it. The variant builds in its own target directory, so the
//! workspace's build is untouched.

#![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

#[path = "../../dbc/tests/util/cantools_venv.rs"]
mod cantools_venv;

const SHIPPED: &str = include_str!("../../dbc/suspension.dbc");

fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .unwrap()
        .to_path_buf()
}

fn variant_dir() -> PathBuf {
    Path::new(env!("CARGO_TARGET_TMPDIR")).join("dbc-variant")
}

/// The shipped database with `edits` applied, each of which must apply.
fn variant(name: &str, edits: &[(&str, &str)]) -> PathBuf {
    let mut text = SHIPPED.to_string();
    for (from, to) in edits {
        assert!(text.contains(from), "edit does not apply: {from}");
        text = text.replacen(from, to, 1);
    }
    std::fs::create_dir_all(variant_dir()).unwrap();
    let path = variant_dir().join(name);
    std::fs::write(&path, text).unwrap();
    path
}

/// `cargo build` of both encoders' examples against `dbc`.
fn build_against(dbc: &Path) -> Output {
    let out = Command::new(env!("CARGO"))
        .args([
            "build",
            "--quiet",
            "-p",
            "suspd",
            "-p",
            "plant-emulator",
            "--example",
            "encode_command",
            "--example",
            "encode_state",
        ])
        .env("SUSPENSION_DBC", dbc)
        .env("CARGO_TARGET_DIR", variant_dir().join("target"))
        .current_dir(workspace())
        .output()
        .unwrap();
    eprintln!(
        "cargo build against {}: {}\n{}",
        dbc.display(),
        out.status,
        String::from_utf8_lossy(&out.stderr)
            .lines()
            .take(40)
            .collect::<Vec<_>>()
            .join("\n")
    );
    out
}

fn example(name: &str, args: &[String]) -> Vec<String> {
    let out = Command::new(variant_dir().join("target/debug/examples").join(name))
        .args(args)
        .output()
        .unwrap();
    assert!(out.status.success(), "{name}: {out:?}");
    String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(str::to_string)
        .collect()
}

/// cantools reads `dbc` and checks each frame's named signals.
fn cantools_expect(dbc: &Path, lines: &[String]) {
    let mut child = Command::new(cantools_venv::python())
        .args(["-W", "error"])
        .arg(workspace().join("dbc/tests/cantools_check.py"))
        .arg(dbc)
        .arg("expect")
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    child
        .stdin
        .take()
        .unwrap()
        .write_all(lines.join("\n").as_bytes())
        .unwrap();
    let out = child.wait_with_output().unwrap();
    let said = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    eprintln!("{said}");
    assert!(out.status.success(), "{said}");
}

/// A frame line with the physical values meant for it.
fn with_expected(line: &str, expected: &[(&str, f64)]) -> String {
    let fields: Vec<String> = expected
        .iter()
        .map(|(name, v)| format!("\"{name}\": {v}"))
        .collect();
    format!(
        "{}, \"expected\": {{{}}}}}",
        line.trim_end().trim_end_matches('}'),
        fields.join(", ")
    )
}

#[test]
fn encoders_follow_swapped_start_bits_and_a_renamed_signal_fails_the_build() {
    // Two STATE signals and two COMMAND signals trade places.
    let swapped = variant(
        "swapped.dbc",
        &[
            ("SG_ BODY_HEAVE : 0|13@1-", "SG_ BODY_HEAVE : 13|13@1-"),
            ("SG_ BODY_PITCH : 13|13@1-", "SG_ BODY_PITCH : 0|13@1-"),
            (
                "SG_ CMD_FORCE_FL m0 : 4|12@1-",
                "SG_ CMD_FORCE_FL m0 : 16|12@1-",
            ),
            (
                "SG_ CMD_FORCE_FR m0 : 16|12@1-",
                "SG_ CMD_FORCE_FR m0 : 4|12@1-",
            ),
        ],
    );
    assert!(build_against(&swapped).status.success());

    let state = [
        0.011, 0.012, 0.013, 0.014, 0.05, 0.0123, -0.0045, 0.0067, 0.21, 0.22, 0.23, 0.24, 0.5,
        0.6, -0.7, 0.8,
    ];
    let frames = example(
        "encode_state",
        &state.iter().map(f64::to_string).collect::<Vec<_>>(),
    );
    assert_eq!(frames.len(), 4, "{frames:?}");
    let body_pos = with_expected(
        &frames[0],
        &[
            ("BODY_HEAVE", state[5]),
            ("BODY_PITCH", state[6]),
            ("BODY_ROLL", state[7]),
            ("SEAT_HEAVE", state[4]),
        ],
    );
    let commands = example(
        "encode_command",
        &["force", "1200", "-800", "300", "-40", "150"].map(String::from),
    );
    let corners = with_expected(
        &commands[0],
        &[
            ("CMD_FORCE_FL", 1200.0),
            ("CMD_FORCE_FR", -800.0),
            ("CMD_FORCE_RL", 300.0),
            ("CMD_FORCE_RR", -40.0),
        ],
    );
    // The variant build wrote other bytes than the shipped one would: the swap took effect.
    let shipped = plant_emulator::frames::StateEncoder::new().encode(&state);
    let shipped_hex: String = shipped[0]
        .data()
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect();
    assert!(
        !frames[0].contains(&shipped_hex),
        "{} vs {shipped_hex}",
        frames[0]
    );
    cantools_expect(&swapped, &[body_pos, corners]);

    let renamed = variant(
        "renamed.dbc",
        &[
            ("SG_ BODY_HEAVE : 0|13@1-", "SG_ BODY_HEAVE_CG : 0|13@1-"),
            ("CM_ SG_ 512 BODY_HEAVE \"", "CM_ SG_ 512 BODY_HEAVE_CG \""),
        ],
    );
    let out = build_against(&renamed);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        err.contains("set_body_heave_saturating") || err.contains("body_heave"),
        "{err}"
    );
}
