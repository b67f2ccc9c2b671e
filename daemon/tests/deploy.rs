//! The gateway deployment in `deploy/`: the systemd unit verifies clean against the built
//! binary and keeps its hardening, the gateway's config passes `--check`, and suspd speaks
//! the notification protocol the unit's `Type=notify` and `WatchdogSec=` rely on.

#![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test

use std::os::unix::net::UnixDatagram;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn deploy(file: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../deploy")
        .join(file)
}

fn tmp(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("deploy");
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

fn unit_text() -> String {
    std::fs::read_to_string(deploy("suspd.service")).unwrap()
}

#[test]
fn the_unit_verifies_clean_with_exec_start_at_the_built_binary() {
    let unit = unit_text().replace("/usr/local/bin/suspd", env!("CARGO_BIN_EXE_suspd"));
    assert!(unit.contains(env!("CARGO_BIN_EXE_suspd")));
    let path = tmp("suspd.service");
    std::fs::write(&path, unit).unwrap();
    let out = Command::new("systemd-analyze")
        .arg("verify")
        .arg(&path)
        .output()
        .expect("systemd-analyze (Debian's systemd; tests/run-all installs it)");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    // Unknown keys and bad values are warnings with exit 0: none may name the unit.
    let about_ours: Vec<&str> = stderr
        .lines()
        .filter(|l| l.contains("suspd.service"))
        .collect();
    assert!(about_ours.is_empty(), "{about_ours:#?}");
}

#[test]
fn the_unit_keeps_least_privilege() {
    let unit = unit_text();
    let value = |key: &str| -> Option<String> {
        unit.lines()
            .find_map(|l| l.strip_prefix(&format!("{key}=")))
            .map(str::to_string)
    };
    let capabilities = "CAP_NET_RAW CAP_SYS_NICE CAP_IPC_LOCK";
    for (key, expected) in [
        ("Type", "notify"),
        ("User", "suspd"),
        ("NoNewPrivileges", "yes"),
        ("ProtectSystem", "strict"),
        ("ProtectHome", "yes"),
        ("PrivateTmp", "yes"),
        (
            "RestrictAddressFamilies",
            "AF_CAN AF_UNIX AF_INET AF_NETLINK",
        ),
        ("CapabilityBoundingSet", capabilities),
        ("AmbientCapabilities", capabilities),
        ("Restart", "on-failure"),
        ("LimitMEMLOCK", "infinity"),
    ] {
        assert_eq!(value(key).as_deref(), Some(expected), "{key}");
    }
    for key in [
        "WatchdogSec",
        "LimitRTPRIO",
        "StartLimitBurst",
        "StartLimitIntervalSec",
    ] {
        assert!(value(key).is_some(), "{key} missing");
    }
}

#[test]
fn the_gateway_config_passes_check() {
    let out = Command::new(env!("CARGO_BIN_EXE_suspd"))
        .arg("--check")
        .arg("--config")
        .arg(deploy("suspd.toml"))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(String::from_utf8_lossy(&out.stdout).trim(), "config ok");
}

#[test]
fn suspd_notifies_ready_keeps_the_watchdog_alive_and_says_when_it_stops() {
    let path = tmp(&format!("notify-{}.sock", std::process::id()));
    let _ = std::fs::remove_file(&path);
    let socket = UnixDatagram::bind(&path).unwrap();
    socket
        .set_read_timeout(Some(Duration::from_millis(100)))
        .unwrap();
    let mut daemon = Command::new(env!("CARGO_BIN_EXE_suspd"))
        .args([
            "--bus",
            "udp:127.0.0.1:0,127.0.0.1:9",
            "--measurements",
            "state",
        ])
        .args(["--controller", "passive", "--no-rt"])
        .env("NOTIFY_SOCKET", &path)
        // A keep-alive due every 100 ms.
        .env("WATCHDOG_USEC", "200000")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut messages = Vec::new();
    let mut buf = [0u8; 64];
    let listened = Instant::now();
    while listened.elapsed() < Duration::from_secs(2) {
        if let Ok(n) = socket.recv(&mut buf) {
            messages.push(String::from_utf8_lossy(&buf[..n]).to_string());
        }
    }
    unsafe { libc::kill(daemon.id() as libc::pid_t, libc::SIGTERM) };
    let status = daemon.wait().unwrap();
    while let Ok(n) = socket.recv(&mut buf) {
        messages.push(String::from_utf8_lossy(&buf[..n]).to_string());
    }
    assert!(status.success());
    assert_eq!(
        messages.first().map(String::as_str),
        Some("READY=1"),
        "{messages:?}"
    );
    let keep_alives = messages.iter().filter(|m| *m == "WATCHDOG=1").count();
    // About 20 in the 2 s; a loaded machine may start late, not skip many.
    assert!(keep_alives >= 10, "{keep_alives} keep-alives: {messages:?}");
    assert_eq!(
        messages.last().map(String::as_str),
        Some("STOPPING=1"),
        "{messages:?}"
    );
    let _ = std::fs::remove_file(&path);
}
