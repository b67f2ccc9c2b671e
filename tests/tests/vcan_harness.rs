//! The vcan harness itself: each path forced, outputs and exit status passed back, and every
//! failure a non-zero exit with one line saying what happened.
//!
//! Each test boots a VM (or tries to), so they are ignored in a plain `cargo test` and run by
//! `tests/run-all`, serialised, with `--ignored`.

#![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn checkout() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .unwrap()
        .to_path_buf()
}

fn harness() -> PathBuf {
    checkout().join("tests/vcan-harness")
}

fn run(env: &[(&str, &str)], cwd: &Path, command: &[&str]) -> Output {
    let out = Command::new(harness())
        .arg("--")
        .args(command)
        .envs(env.iter().copied())
        .env_remove("VCAN_HARNESS_INSIDE_VM")
        .current_dir(cwd)
        .output()
        .unwrap();
    eprintln!(
        "$ {env:?} vcan-harness -- {command:?}\n-> {}\nstdout:\n{}stderr:\n{}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

fn stdout(out: &Output) -> String {
    String::from_utf8_lossy(&out.stdout).into_owned()
}

fn last_stderr_line(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr)
        .lines()
        .last()
        .unwrap_or_default()
        .to_string()
}

#[test]
#[ignore = "boots a VM: run by tests/run-all"]
fn the_vm_path_runs_in_the_callers_directory_with_the_checkout_writable_and_passes_status_back() {
    let marker = checkout().join("target/tmp/vcan-harness-wrote-this");
    let _ = std::fs::remove_file(&marker);
    let cwd = checkout().join("tests");
    let script = format!(
        "pwd; ip -br link show vcan0; echo to-stdout; echo to-stderr >&2; echo from-the-vm > {}; exit 7",
        marker.display()
    );
    let out = run(&[("VCAN_HARNESS", "vm")], &cwd, &["sh", "-c", &script]);
    assert_eq!(out.status.code(), Some(7));
    let text = stdout(&out);
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(
        lines[0],
        cwd.display().to_string(),
        "runs in the caller's directory"
    );
    assert!(
        lines[1].starts_with("vcan0") && lines[1].contains("UP"),
        "a real, up vcan0: {}",
        lines[1]
    );
    assert!(text.contains("to-stdout") && text.contains("to-stderr"));
    assert_eq!(
        std::fs::read_to_string(&marker).unwrap(),
        "from-the-vm\n",
        "outputs land on the host"
    );
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("running in a VM") && stderr.contains("forced by VCAN_HARNESS=vm"),
        "{stderr}"
    );
    assert_eq!(
        last_stderr_line(&out),
        format!("vcan-harness: command failed inside the VM with exit status 7: sh -c {script}")
    );
}

#[test]
#[ignore = "boots a VM: run by tests/run-all"]
fn the_native_path_works_on_a_kernel_with_vcan() {
    // The VM's kernel has vcan: delete the vcan0 its init made and let the harness, forced
    // native, create and raise it itself.
    let out = run(
        &[("VCAN_HARNESS", "vm")],
        &checkout(),
        &[
            "sh",
            "-c",
            "ip link del vcan0 && VCAN_HARNESS=native tests/vcan-harness -- ip -br link show vcan0",
        ],
    );
    assert!(out.status.success());
    let text = stdout(&out);
    assert!(
        text.contains("vcan-harness: running natively on vcan0 (kernel 6.")
            && text.contains("(forced by VCAN_HARNESS=native)"),
        "{text}"
    );
    assert!(
        text.lines()
            .any(|l| l.starts_with("vcan0") && l.contains("UP")),
        "{text}"
    );
}

fn host_has_vcan() -> bool {
    let exists = Command::new("ip")
        .args(["link", "show", "vcan0"])
        .output()
        .is_ok_and(|o| o.status.success());
    let loadable = Command::new("modprobe")
        .args(["-n", "vcan"])
        .output()
        .is_ok_and(|o| o.status.success());
    exists || loadable
}

#[test]
#[ignore = "boots a VM: run by tests/run-all"]
fn forcing_native_here_works_or_fails_in_one_line() {
    let out = run(
        &[("VCAN_HARNESS", "native")],
        &checkout(),
        &["ip", "-br", "link", "show", "vcan0"],
    );
    if host_has_vcan() {
        assert!(out.status.success());
        assert!(stdout(&out).starts_with("vcan0"));
    } else {
        assert_eq!(out.status.code(), Some(1));
        let line = last_stderr_line(&out);
        assert!(
            line.starts_with("vcan-harness: VCAN_HARNESS=native but ")
                && line.contains("use VCAN_HARNESS=vm"),
            "{line}"
        );
        assert_eq!(String::from_utf8_lossy(&out.stderr).lines().count(), 1);
    }
}

#[test]
#[ignore = "boots a VM: run by tests/run-all"]
fn auto_says_which_path_it_took() {
    let out = run(&[], &checkout(), &["true"]);
    assert!(out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    let native = stderr.contains("running natively on vcan0");
    let vm = stderr.contains("running in a VM");
    assert!(native ^ vm, "{stderr}");
    assert_eq!(vm, !host_has_vcan() || not_root());
}

fn not_root() -> bool {
    Command::new("id")
        .arg("-u")
        .output()
        .is_ok_and(|o| String::from_utf8_lossy(&o.stdout).trim() != "0")
}

#[test]
#[ignore = "boots a VM: run by tests/run-all"]
fn no_qemu_and_not_root_says_what_to_install() {
    let mut command = if not_root() {
        Command::new(harness())
    } else {
        // `nobody` may not reach the checkout (a clone in a 0700 home or mktemp -d): it runs
        // a copy of the harness from a directory anyone may read.
        let copy = Path::new("/tmp").join(format!("vcan-harness-as-nobody-{}", std::process::id()));
        std::fs::create_dir_all(copy.join("tests")).unwrap();
        let script = copy.join("tests/vcan-harness");
        std::fs::copy(harness(), &script).unwrap();
        use std::os::unix::fs::PermissionsExt;
        for path in [&copy, &copy.join("tests"), &script] {
            std::fs::set_permissions(path, std::fs::Permissions::from_mode(0o755)).unwrap();
        }
        let mut c = Command::new("setpriv");
        c.args(["--reuid=65534", "--regid=65534", "--clear-groups"])
            .arg(script);
        c
    };
    let out = command
        .args(["--", "true"])
        .env("VCAN_HARNESS", "vm")
        .env("VCAN_HARNESS_QEMU", "qemu-that-is-not-installed")
        .current_dir("/")
        .output()
        .unwrap();
    let _ = std::fs::remove_dir_all(
        Path::new("/tmp").join(format!("vcan-harness-as-nobody-{}", std::process::id())),
    );
    let line = last_stderr_line(&out);
    eprintln!("{line}");
    assert_eq!(out.status.code(), Some(1), "{line}");
    assert!(
        line.contains("the VM needs: qemu-system-x86")
            && line.contains("apt-get install qemu-system-x86"),
        "{line}"
    );
}

#[test]
#[ignore = "boots a VM: run by tests/run-all"]
fn a_missing_kernel_package_is_named() {
    let cache = Path::new(env!("CARGO_TARGET_TMPDIR")).join("vcan-harness-empty-cache");
    let _ = std::fs::remove_dir_all(&cache);
    let out = run(
        &[
            ("VCAN_HARNESS", "vm"),
            ("VCAN_HARNESS_CACHE", cache.to_str().unwrap()),
            (
                "VCAN_HARNESS_KERNEL_PACKAGE",
                "linux-image-0.0.0-none-amd64",
            ),
        ],
        &checkout(),
        &["true"],
    );
    assert_eq!(out.status.code(), Some(1));
    let line = last_stderr_line(&out);
    assert!(
        line.contains("kernel package linux-image-0.0.0-none-amd64 could not be downloaded"),
        "{line}"
    );
}

#[test]
#[ignore = "boots a VM: run by tests/run-all"]
fn a_vm_that_does_not_boot_in_time_is_reported() {
    let out = run(
        &[("VCAN_HARNESS", "vm"), ("VCAN_HARNESS_BOOT_TIMEOUT", "1")],
        &checkout(),
        &["true"],
    );
    assert_eq!(out.status.code(), Some(1));
    let line = last_stderr_line(&out);
    assert!(
        line.starts_with("vcan-harness: the VM did not boot within 1 s"),
        "{line}"
    );
}
