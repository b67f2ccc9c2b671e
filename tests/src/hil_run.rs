//! `hil run`: the real `suspd` and `plant-emulator` binaries as two OS processes on one bus.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use crate::report::Report;
use anyhow::{bail, Context, Result};

/// What to run.
#[derive(Debug, Clone)]
pub struct HilRun {
    /// Law name.
    pub controller: String,
    /// Road profile name.
    pub road: String,
    /// Speed, m/s.
    pub speed: f64,
    /// Seed.
    pub seed: u64,
    /// Run length override, s.
    pub duration: Option<f64>,
    /// Lockstep instead of real time.
    pub lockstep: bool,
    /// `vcan0`, `can0`, `udp` (loopback, free ports) or an explicit `udp:LOCAL,PEER`
    /// (suspd's side); none picks vcan0 when it is up, else UDP.
    pub bus: Option<String>,
    /// Output directory.
    pub out: PathBuf,
    /// Directory holding the `suspd` and `plant-emulator` binaries.
    pub bin_dir: PathBuf,
}

/// Which bus the two processes share: (suspd's spec, the emulator's spec, a description).
pub fn choose_bus(requested: Option<&str>) -> Result<(String, String, String)> {
    let udp = || -> Result<(String, String, String)> {
        let a = std::net::UdpSocket::bind("127.0.0.1:0")?;
        let b = std::net::UdpSocket::bind("127.0.0.1:0")?;
        let (a, b) = (a.local_addr()?, b.local_addr()?);
        Ok((
            format!("udp:{a},{b}"),
            format!("udp:{b},{a}"),
            format!("CAN over UDP on loopback ({a} <-> {b})"),
        ))
    };
    match requested {
        None => {
            if vcan0_is_up() {
                Ok(("vcan0".into(), "vcan0".into(), "SocketCAN vcan0".into()))
            } else {
                let (s, e, d) = udp()?;
                Ok((s, e, format!("{d}; vcan0 is not up here")))
            }
        }
        Some("udp") => udp(),
        Some(spec) if spec.starts_with("udp:") => {
            let parsed: canbus::BusSpec = spec.parse()?;
            let canbus::BusSpec::Udp(c) = parsed else {
                unreachable!("udp: prefix")
            };
            Ok((
                spec.to_string(),
                format!("udp:{},{}", c.peer, c.local),
                format!("CAN over UDP ({spec})"),
            ))
        }
        Some(iface) => {
            iface.parse::<canbus::BusSpec>()?;
            Ok((
                iface.to_string(),
                iface.to_string(),
                format!("SocketCAN {iface}"),
            ))
        }
    }
}

fn vcan0_is_up() -> bool {
    std::fs::read_to_string("/sys/class/net/vcan0/operstate")
        .map(|s| {
            let s = s.trim();
            s == "up" || s == "unknown"
        })
        .unwrap_or(false)
}

/// Both binaries next to the running `hil`.
pub fn sibling_binaries() -> Result<PathBuf> {
    let exe = std::env::current_exe().context("where is hil?")?;
    let dir = exe.parent().context("hil has no directory")?.to_path_buf();
    // Integration tests run from target/<profile>/deps.
    let dir = if dir.ends_with("deps") {
        dir.parent().map(Path::to_path_buf).unwrap_or(dir)
    } else {
        dir
    };
    for name in ["suspd", "plant-emulator"] {
        if !dir.join(name).exists() {
            bail!(
                "{} not found next to hil: build everything first (cargo build --release)",
                dir.join(name).display()
            );
        }
    }
    Ok(dir)
}

/// Sends SIGTERM to a child process.
pub fn kill_term(child: &Child) {
    // SAFETY: signalling a child we started, by its pid.
    unsafe {
        libc::kill(child.id() as libc::pid_t, libc::SIGTERM);
    }
}

/// Waits for a child to exit, killing it and failing after `limit`.
pub fn wait_with_limit(child: &mut Child, limit: Duration) -> Result<std::process::ExitStatus> {
    let start = Instant::now();
    loop {
        if let Some(status) = child.try_wait()? {
            return Ok(status);
        }
        if start.elapsed() > limit {
            let _ = child.kill();
            bail!(
                "process {} still running after {limit:?}; killed",
                child.id()
            );
        }
        std::thread::sleep(Duration::from_millis(5));
    }
}

fn log_file(dir: &Path, name: &str) -> Result<std::fs::File> {
    std::fs::File::create(dir.join(name))
        .with_context(|| format!("cannot create {}", dir.join(name).display()))
}

/// Runs both processes on the bus `choose_bus` picked and writes `report.json`; `progress`
/// sees elapsed seconds.
pub fn run(
    spec: &HilRun,
    bus: (String, String, String),
    mut progress: impl FnMut(f64),
) -> Result<Report> {
    std::fs::create_dir_all(&spec.out)
        .with_context(|| format!("cannot create {}", spec.out.display()))?;
    let (suspd_bus, emulator_bus, described) = bus;
    let mut suspd_cmd = Command::new(spec.bin_dir.join("suspd"));
    suspd_cmd
        .args(["--bus", &suspd_bus, "--controller", &spec.controller])
        .arg("--stats")
        .arg(spec.out.join("suspd.json"))
        .stdout(Stdio::piped())
        .stderr(log_file(&spec.out, "suspd.log")?);
    if spec.lockstep {
        suspd_cmd.arg("--frame-triggered");
    }
    let mut suspd = suspd_cmd.spawn().context("cannot start suspd")?;
    let mut ready = String::new();
    BufReader::new(suspd.stdout.take().context("suspd stdout")?).read_line(&mut ready)?;
    if ready.trim() != "ready" {
        let status = wait_with_limit(&mut suspd, Duration::from_secs(2))?;
        let log = std::fs::read_to_string(spec.out.join("suspd.log")).unwrap_or_default();
        bail!("suspd did not start ({status}): {}", log.trim());
    }
    let mut emulator_cmd = Command::new(spec.bin_dir.join("plant-emulator"));
    emulator_cmd
        .args([
            "run",
            "--bus",
            &emulator_bus,
            "--road",
            &spec.road,
            "--speed",
            &spec.speed.to_string(),
            "--seed",
            &spec.seed.to_string(),
        ])
        .arg("--out")
        .arg(&spec.out)
        .stdout(Stdio::null())
        .stderr(log_file(&spec.out, "emulator.log")?);
    if let Some(d) = spec.duration {
        emulator_cmd.args(["--duration", &d.to_string()]);
    }
    if spec.lockstep {
        emulator_cmd.arg("--lockstep");
    } else {
        // The road starts once suspd is steadily in control: start-up is not on the clock.
        emulator_cmd.args(["--arm-timeout", "30"]);
    }
    let started = Instant::now();
    let mut emulator = emulator_cmd
        .spawn()
        .context("cannot start plant-emulator")?;
    let emulator_status = loop {
        if let Some(status) = emulator.try_wait()? {
            break status;
        }
        progress(started.elapsed().as_secs_f64());
        std::thread::sleep(Duration::from_millis(20));
    };
    kill_term(&suspd);
    let suspd_status = wait_with_limit(&mut suspd, Duration::from_secs(5))?;
    if !emulator_status.success() {
        let log = std::fs::read_to_string(spec.out.join("emulator.log")).unwrap_or_default();
        bail!("plant-emulator failed ({emulator_status}): {}", log.trim());
    }
    if !suspd_status.success() {
        let log = std::fs::read_to_string(spec.out.join("suspd.log")).unwrap_or_default();
        bail!(
            "suspd failed ({suspd_status}): {}",
            log.lines().last().unwrap_or_default()
        );
    }
    fn read<T: serde::de::DeserializeOwned>(dir: &Path, name: &str) -> Result<T> {
        let path = dir.join(name);
        let text = std::fs::read_to_string(&path)
            .with_context(|| format!("cannot read {}", path.display()))?;
        serde_json::from_str(&text).with_context(|| format!("{}", path.display()))
    }
    let report = Report::of(
        described,
        spec.controller.clone(),
        spec.road.clone(),
        spec.lockstep,
        started.elapsed().as_secs_f64(),
        read(&spec.out, "suspd.json")?,
        read(&spec.out, "emulator.json")?,
    );
    std::fs::write(
        spec.out.join("report.json"),
        serde_json::to_string_pretty(&report)? + "\n",
    )?;
    Ok(report)
}
