//! `hil run`: the real `suspd` and `plant-emulator` binaries as two OS processes on one bus.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use crate::child::Reaped;
use crate::realtime::RealtimePlan;
use crate::report::Report;

/// Why a bench run could not be made.
#[derive(Debug, thiserror::Error)]
pub enum HilError {
    /// The bus asked for does not parse.
    #[error(transparent)]
    Bus(#[from] canbus::BusError),
    /// A file or directory could not be read or written, a process not started.
    #[error("{what}: {error}")]
    Io {
        /// What was being done.
        what: String,
        /// The OS error (in the message, not chained, so it is printed once).
        error: std::io::Error,
    },
    /// A binary the bench runs is missing.
    #[error("{0} not found next to hil: build everything first (cargo build --release)")]
    MissingBinary(PathBuf),
    /// A process did not start, or ended badly; its log's last words.
    #[error("{name} {what} ({status}): {log}")]
    Process {
        /// `suspd` or `plant-emulator`.
        name: &'static str,
        /// `did not start` or `failed`.
        what: &'static str,
        /// How it ended.
        status: std::process::ExitStatus,
        /// From its log.
        log: String,
    },
    /// A process outlived its time and was killed.
    #[error("process {pid} still running after {limit:?}; killed")]
    Hung {
        /// Its pid.
        pid: u32,
        /// The time it had.
        limit: Duration,
    },
    /// The observer's estimates could not be scored against the car.
    #[error("estimation: {0}")]
    Estimation(crate::estimation::EstimationError),
    /// A summary a process wrote does not read back.
    #[error("{path}: {error}")]
    Summary {
        /// The file.
        path: PathBuf,
        /// What is wrong (in the message, not chained).
        error: serde_json::Error,
    },
}

// The cause is in the message, so it is not also a source: `{e:#}` would say it twice.
impl From<crate::estimation::EstimationError> for HilError {
    fn from(e: crate::estimation::EstimationError) -> Self {
        HilError::Estimation(e)
    }
}

type Result<T, E = HilError> = std::result::Result<T, E>;

pub(crate) fn io(what: impl Into<String>) -> impl FnOnce(std::io::Error) -> HilError {
    let what = what.into();
    move |error| HilError::Io { what, error }
}

/// suspd's estimate log in the run's directory (sensor path).
pub const ESTIMATE_LOG: &str = "estimates.csv";

/// Both processes' control rate when the run does not set one, Hz.
pub const DEFAULT_RATE_HZ: f64 = 500.0;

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
    /// Control rate of both processes, Hz (default: their own, 500).
    pub rate_hz: Option<f64>,
    /// Lockstep instead of real time.
    pub lockstep: bool,
    /// Real time, but suspd runs a cycle as each set completes instead of on its fixed
    /// rate (lockstep implies it).
    pub frame_triggered: bool,
    /// `state` or `sensor`: the measurement group the emulator publishes and suspd reads.
    pub measurements: String,
    /// `vcan0`, `can0`, `udp` (loopback, free ports) or an explicit `udp:LOCAL,PEER`
    /// (suspd's side); none picks vcan0 when it is up, else UDP.
    pub bus: Option<String>,
    /// Output directory.
    pub out: PathBuf,
    /// Directory holding the `suspd` and `plant-emulator` binaries.
    pub bin_dir: PathBuf,
    /// Scheduling of both processes.
    pub realtime: RealtimePlan,
    /// Sensor faults the emulator injects, as `plant-emulator run --sensor-fault` takes them
    /// (SENSOR:KIND@START[+DURATION]; the sensor path only).
    pub sensor_faults: Vec<String>,
    /// Real time: wire faults the emulator injects (`plant-emulator run --inject`).
    pub inject: Vec<String>,
    /// suspd's configuration file (`suspd --config`); the flags above override its keys.
    pub suspd_config: Option<PathBuf>,
    /// Authenticated commands (SecOC) on both sides, with a key made for the run.
    pub secoc: bool,
}

/// The run's SecOC files: a random key (mode 0600), made unless the output directory has one
/// (a run after it then goes on with its key and each side's trip counter), and each side's
/// state file.
struct SecocFiles {
    key: PathBuf,
    suspd_state: PathBuf,
    actuators_state: PathBuf,
}

impl SecocFiles {
    fn make(dir: &Path) -> Result<Self> {
        use std::io::Write as _;
        use std::os::unix::fs::OpenOptionsExt as _;
        let key = dir.join("secoc.key");
        let files = Self {
            suspd_state: dir.join("suspd-secoc.fv"),
            actuators_state: dir.join("actuators-secoc.fv"),
            key,
        };
        if files.key.exists() {
            return Ok(files);
        }
        let key = files.key.clone();
        let mut bytes = [0u8; 16];
        for chunk in bytes.chunks_mut(6) {
            let nonce = suspension_dbc::secoc::fresh_nonce().map_err(|e| HilError::Io {
                what: "no randomness for the SecOC key".into(),
                error: std::io::Error::other(e.to_string()),
            })?;
            chunk.copy_from_slice(&nonce.to_le_bytes()[..chunk.len()]);
        }
        std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .mode(0o600)
            .open(&key)
            .and_then(|mut f| f.write_all(&bytes))
            .map_err(io(format!("cannot write {}", key.display())))?;
        Ok(files)
    }

    fn args<'a>(&'a self, state: &'a Path) -> [&'a std::ffi::OsStr; 5] {
        [
            "--secoc".as_ref(),
            "--secoc-key".as_ref(),
            self.key.as_os_str(),
            "--secoc-state".as_ref(),
            state.as_os_str(),
        ]
    }
}

/// Which bus the two processes share: (suspd's spec, the emulator's spec, a description).
pub fn choose_bus(requested: Option<&str>) -> Result<(String, String, String)> {
    let udp = || -> Result<(String, String, String)> {
        let (a, b) =
            crate::ports::loopback_udp_pair().map_err(io("cannot take loopback UDP ports"))?;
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
        Some(spec) if spec.starts_with("udp:") => match spec.parse()? {
            canbus::BusSpec::Udp(c) => Ok((
                spec.to_string(),
                format!("udp:{},{}", c.peer, c.local),
                format!("CAN over UDP ({spec})"),
            )),
            other => Err(HilError::Bus(canbus::BusError::BadSpec {
                spec: spec.to_string(),
                reason: format!("reads as {other}, not a UDP pair"),
            })),
        },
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
    let exe = std::env::current_exe().map_err(io("where is hil?"))?;
    let dir = exe.parent().map(Path::to_path_buf).unwrap_or_default();
    // Integration tests run from target/<profile>/deps.
    let dir = if dir.ends_with("deps") {
        dir.parent().map(Path::to_path_buf).unwrap_or(dir)
    } else {
        dir
    };
    for name in ["suspd", "plant-emulator"] {
        if !dir.join(name).exists() {
            return Err(HilError::MissingBinary(dir.join(name)));
        }
    }
    Ok(dir)
}

/// Sends SIGTERM to a child process (one that has exited already is no error).
pub fn kill_term(child: &Child) {
    if let Ok(pid) = i32::try_from(child.id()) {
        let _ = nix::sys::signal::kill(
            nix::unistd::Pid::from_raw(pid),
            nix::sys::signal::Signal::SIGTERM,
        );
    }
}

/// Waits for a child to exit, killing it and failing after `limit`.
pub fn wait_with_limit(child: &mut Child, limit: Duration) -> Result<std::process::ExitStatus> {
    let start = Instant::now();
    loop {
        if let Some(status) = child.try_wait().map_err(io("cannot wait for a child"))? {
            return Ok(status);
        }
        if start.elapsed() > limit {
            let _ = child.kill();
            return Err(HilError::Hung {
                pid: child.id(),
                limit,
            });
        }
        std::thread::sleep(Duration::from_millis(5));
    }
}

pub(crate) fn log_file(dir: &Path, name: &str) -> Result<std::fs::File> {
    std::fs::File::create(dir.join(name))
        .map_err(io(format!("cannot create {}", dir.join(name).display())))
}

/// Both processes while a run goes on, as `run`'s `progress` sees them.
#[derive(Debug, Clone, Copy)]
pub struct Running {
    /// Since the emulator started, s.
    pub elapsed_s: f64,
    /// suspd's process id.
    pub suspd_pid: u32,
    /// The emulator's process id.
    pub emulator_pid: u32,
}

/// Runs both processes on the bus `choose_bus` picked and writes `report.json`; `progress`
/// is called every 20 ms while they run.
pub fn run(
    spec: &HilRun,
    bus: (String, String, String),
    mut progress: impl FnMut(&Running),
) -> Result<Report> {
    std::fs::create_dir_all(&spec.out)
        .map_err(io(format!("cannot create {}", spec.out.display())))?;
    let (suspd_bus, emulator_bus, described) = bus;
    let secoc = spec
        .secoc
        .then(|| SecocFiles::make(&spec.out))
        .transpose()?;
    let mut suspd_cmd = Command::new(spec.bin_dir.join("suspd"));
    if let Some(files) = &secoc {
        suspd_cmd.args(files.args(&files.suspd_state));
    }
    suspd_cmd
        .args(["--bus", &suspd_bus, "--controller", &spec.controller])
        .args(["--measurements", &spec.measurements])
        .args(spec.realtime.suspd_args())
        .arg("--stats")
        .arg(spec.out.join("suspd.json"))
        .stdout(Stdio::piped())
        .stderr(log_file(&spec.out, "suspd.log")?);
    if spec.lockstep {
        suspd_cmd.arg("--lockstep");
    } else if spec.frame_triggered {
        suspd_cmd.arg("--frame-triggered");
    }
    let sensor_path = spec.measurements == "sensor";
    if sensor_path {
        suspd_cmd
            .arg("--estimate-log")
            .arg(spec.out.join(ESTIMATE_LOG));
    }
    if let Some(rate) = spec.rate_hz {
        suspd_cmd.args(["--rate", &rate.to_string()]);
    }
    if let Some(config) = &spec.suspd_config {
        suspd_cmd.arg("--config").arg(config);
    }
    let mut suspd = Reaped::new(suspd_cmd.spawn().map_err(io("cannot start suspd"))?);
    let mut ready = String::new();
    if let Some(stdout) = suspd.stdout.take() {
        BufReader::new(stdout)
            .read_line(&mut ready)
            .map_err(io("suspd's stdout"))?;
    }
    if ready.trim() != "ready" {
        let status = wait_with_limit(&mut suspd, Duration::from_secs(2))?;
        let log = std::fs::read_to_string(spec.out.join("suspd.log")).unwrap_or_default();
        return Err(HilError::Process {
            name: "suspd",
            what: "did not start",
            status,
            log: log.trim().to_string(),
        });
    }
    let mut emulator_cmd = Command::new(spec.bin_dir.join("plant-emulator"));
    emulator_cmd.arg("run");
    if let Some(files) = &secoc {
        emulator_cmd.args(files.args(&files.actuators_state));
    }
    emulator_cmd
        .args([
            "--bus",
            &emulator_bus,
            "--road",
            &spec.road,
            "--speed",
            &spec.speed.to_string(),
            "--seed",
            &spec.seed.to_string(),
            "--measurements",
            &spec.measurements,
        ])
        .args(spec.realtime.emulator_args())
        .arg("--out")
        .arg(&spec.out)
        .stdout(Stdio::null())
        .stderr(log_file(&spec.out, "emulator.log")?);
    if let Some(d) = spec.duration {
        emulator_cmd.args(["--duration", &d.to_string()]);
    }
    if let Some(rate) = spec.rate_hz {
        emulator_cmd.args(["--rate", &rate.to_string()]);
    }
    for fault in &spec.sensor_faults {
        emulator_cmd.args(["--sensor-fault", fault]);
    }
    for fault in &spec.inject {
        emulator_cmd.args(["--inject", fault]);
    }
    if spec.lockstep {
        emulator_cmd.arg("--lockstep");
    } else {
        // The road starts once suspd is steadily in control: start-up is not on the clock.
        emulator_cmd.args(["--arm-timeout", "30"]);
    }
    let started = Instant::now();
    let mut emulator = Reaped::new(
        emulator_cmd
            .spawn()
            .map_err(io("cannot start plant-emulator"))?,
    );
    let emulator_status = loop {
        if let Some(status) = emulator
            .try_wait()
            .map_err(io("cannot wait for plant-emulator"))?
        {
            break status;
        }
        progress(&Running {
            elapsed_s: started.elapsed().as_secs_f64(),
            suspd_pid: suspd.id(),
            emulator_pid: emulator.id(),
        });
        std::thread::sleep(Duration::from_millis(20));
    };
    kill_term(&suspd);
    let suspd_status = wait_with_limit(&mut suspd, Duration::from_secs(5))?;
    let wall_seconds = started.elapsed().as_secs_f64();
    if !emulator_status.success() {
        let log = std::fs::read_to_string(spec.out.join("emulator.log")).unwrap_or_default();
        return Err(HilError::Process {
            name: "plant-emulator",
            what: "failed",
            status: emulator_status,
            log: log.trim().to_string(),
        });
    }
    if !suspd_status.success() {
        let log = std::fs::read_to_string(spec.out.join("suspd.log")).unwrap_or_default();
        return Err(HilError::Process {
            name: "suspd",
            what: "failed",
            status: suspd_status,
            log: log.lines().last().unwrap_or_default().to_string(),
        });
    }
    fn read<T: serde::de::DeserializeOwned>(dir: &Path, name: &str) -> Result<T> {
        let path = dir.join(name);
        let text = std::fs::read_to_string(&path)
            .map_err(io(format!("cannot read {}", path.display())))?;
        serde_json::from_str(&text).map_err(|error| HilError::Summary { path, error })
    }
    let suspd_summary: suspd::runtime::Summary = read(&spec.out, "suspd.json")?;
    let emulator_summary: plant_emulator::runtime::RunSummary = read(&spec.out, "emulator.json")?;
    let dt = 1.0 / spec.rate_hz.unwrap_or(DEFAULT_RATE_HZ);
    let driven_s = emulator_summary.cycles as f64 * dt;
    // A drive no longer than the filter's start-up has nothing to score.
    let scored = driven_s > crate::estimation::SCORED_FROM_S;
    let estimation = match (sensor_path && scored, &suspd_summary.estimate_log) {
        (true, Some(log)) => Some(crate::estimation::estimate(
            &spec.out.join(ESTIMATE_LOG),
            &spec.out.join("states.csv"),
            crate::estimation::RunOf {
                road: &spec.road,
                speed: spec.speed,
                seed: spec.seed,
                duration: driven_s,
                dt,
            },
            log.dropped,
        )?),
        _ => None,
    };
    let mut report = Report::of(
        spec,
        described,
        wall_seconds,
        suspd_summary,
        emulator_summary,
    );
    report.estimation = estimation;
    let path = spec.out.join("report.json");
    let text = serde_json::to_string_pretty(&report).map_err(|error| HilError::Summary {
        path: path.clone(),
        error,
    })?;
    std::fs::write(&path, text + "\n").map_err(io(format!("cannot write {}", path.display())))?;
    Ok(report)
}
