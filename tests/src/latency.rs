//! `hil latency`: on one bus, machine, period, policy and priority, in turn:
//!
//! 1. `cyclictest` while the emulator drives the echo peer (the machine's load is that of
//!    the other stages);
//! 2. the echo peer alone in suspd's place, driven by the emulator;
//! 3. suspd (default law, STATE path) frame-triggered, driven by the emulator;
//! 4. suspd at its fixed rate.
//!
//! The four take turns slice by slice (a slice of each, then the next slice of each), and
//! each stage's figures come from its slices' histograms merged: on a shared machine the
//! latency moves from one ten seconds to the next, and stages run one after the other
//! whole would compare different stretches of it.
//!
//! Then `latency.json`, `latency.md` and SVG histograms of wake-up and sensor-to-actuator
//! latency per stage. With `--load cpu` a CPU hog runs on every core at the default
//! scheduler through all four.

use std::collections::BTreeMap;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Duration;

use plant_emulator::runtime::RunSummary;
use serde::{Deserialize, Serialize};
use suspd::runtime::stats::{self, log_bins, percentiles, ComputeSplit, LogBins, Percentiles};
use suspd::runtime::{LatencyBins, Summary};

use crate::child::Reaped;
use crate::cyclictest;
use crate::echo::EchoSummary;
use crate::hil_run::{self, io, kill_term, log_file, wait_with_limit, HilError, HilRun};
use crate::histogram_plot::histogram_plot;
use crate::load::{CpuHog, Load, LoadError};
use crate::realtime::RealtimePlan;
use crate::report::{Memory, Report};
use crate::tools::{self, MissingTool};

/// Which clock each figure is on.
pub const CLOCKS: &str = "wake_up: timer expiry to wake-up, CLOCK_MONOTONIC (cyclictest's and suspd's own); compute: suspd's cycle start to commands written, CLOCK_MONOTONIC; sensor_to_actuator: RX timestamp of a set's last frame (kernel SO_TIMESTAMPNS on SocketCAN, receive time on UDP) to the command written, CLOCK_REALTIME, the same code path for the echo peer and suspd; round_trip: set written to its first command received, on the emulator's CLOCK_MONOTONIC";

/// Why a latency run could not be made.
#[derive(Debug, thiserror::Error)]
pub enum LatencyError {
    /// A process of a stage failed.
    #[error(transparent)]
    Hil(#[from] HilError),
    /// cyclictest is missing.
    #[error(transparent)]
    Tool(#[from] MissingTool),
    /// The load would not start.
    #[error(transparent)]
    Load(#[from] LoadError),
    /// cyclictest's output does not read.
    #[error("cyclictest: {0}")]
    Cyclictest(cyclictest::ParseError),
    /// A bad option.
    #[error("{0}")]
    Usage(String),
    /// The histogram the slices merge into could not be made.
    #[error("cannot make a histogram: {0}")]
    Histogram(hdrhistogram::CreationError),
}

// The cause is in the message, so it is not also a source: `{e:#}` would say it twice.
impl From<hdrhistogram::CreationError> for LatencyError {
    fn from(e: hdrhistogram::CreationError) -> Self {
        LatencyError::Histogram(e)
    }
}

// The cause is in the message, so it is not also a source: `{e:#}` would say it twice.
impl From<cyclictest::ParseError> for LatencyError {
    fn from(e: cyclictest::ParseError) -> Self {
        LatencyError::Cyclictest(e)
    }
}

type Result<T, E = LatencyError> = std::result::Result<T, E>;

/// What to measure.
#[derive(Debug, Clone)]
pub struct LatencySpec {
    /// As `hil run --bus`; none picks vcan0 when up, else UDP.
    pub bus: Option<String>,
    /// Control rate, Hz.
    pub rate_hz: f64,
    /// Length of each stage, s.
    pub duration_s: f64,
    /// About how long each stage runs before the next takes its turn, s.
    pub slice_s: f64,
    /// Load beside it.
    pub load: Load,
    /// Output directory.
    pub out: PathBuf,
    /// Scheduling of every process.
    pub realtime: RealtimePlan,
    /// Directory of the suspd, plant-emulator and echo-peer binaries.
    pub bin_dir: PathBuf,
}

/// How the stages take turns: each runs `slices` slices of `slice_s`, a slice of every
/// stage before the next slice of any.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Slicing {
    /// Slices a stage.
    pub slices: u32,
    /// Length of each, s.
    pub slice_s: f64,
}

impl Slicing {
    /// `duration_s` cut evenly into slices as near `slice_s` long as fit.
    pub fn of(duration_s: f64, slice_s: f64) -> Slicing {
        let slices = (duration_s / slice_s)
            .round()
            .clamp(1.0, f64::from(u32::MAX)) as u32;
        Slicing {
            slices,
            slice_s: duration_s / f64::from(slices),
        }
    }
}

/// One stage's figures; each present where it applies.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct Stage {
    /// Timer expiry to wake-up.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub wake_up: Option<Percentiles>,
    /// suspd's cycle start to commands written.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub compute: Option<Percentiles>,
    /// RX timestamp to command written.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sensor_to_actuator: Option<Percentiles>,
    /// Set written to command received, at the emulator.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub round_trip: Option<Percentiles>,
}

/// The four stages.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct Stages {
    /// cyclictest beside the emulator and echo peer.
    pub cyclictest: Stage,
    /// The echo peer in suspd's place.
    pub echo: Stage,
    /// suspd, a cycle per set.
    pub suspd_triggered: Stage,
    /// suspd at its fixed rate.
    pub suspd_fixed: Stage,
}

/// Ratios between stages.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Ratios {
    /// suspd_fixed's wake-up p99 over cyclictest's.
    pub wake_up_p99_suspd_over_cyclictest: Option<f64>,
}

/// Differences between stages, µs.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Differences {
    /// suspd_triggered minus echo, sensor-to-actuator p99.
    pub sensor_to_actuator_p99_us: Option<f64>,
    /// suspd_triggered minus echo, round-trip p99.
    pub round_trip_p99_us: Option<f64>,
}

/// The machine measured on.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Machine {
    /// CPU model.
    pub cpu: String,
    /// CPUs this process may use.
    pub cpus: usize,
    /// Kernel release.
    pub kernel: String,
}

/// How suspd's stages went besides their latency.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct SuspdRun {
    /// Overruns on the road.
    pub overruns: u64,
    /// Failsafe entries on the road.
    pub failsafe_entries: u64,
    /// Actuator watchdog trips, simulated s.
    pub watchdog_trips_s: Vec<f64>,
    /// Compute time by part.
    pub compute_split: ComputeSplit<Percentiles>,
    /// Memory and allocations.
    pub memory: Memory,
}

/// `latency.json`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct LatencyReport {
    /// The machine.
    pub machine: Machine,
    /// The bus, described.
    pub bus: String,
    /// Control rate, Hz.
    pub rate_hz: f64,
    /// Length of each stage, s.
    pub duration_s: f64,
    /// How the stages took turns.
    pub slicing: Slicing,
    /// Load beside the measurement.
    pub load: Load,
    /// `SCHED_FIFO` or `SCHED_OTHER`.
    pub policy: String,
    /// SCHED_FIFO priority of the measured thread in every stage.
    pub priority: Option<u8>,
    /// The emulator's.
    pub emulator_priority: Option<u8>,
    /// The CPU every measured process was pinned to.
    pub cpu: Option<usize>,
    /// [`CLOCKS`].
    pub clocks: String,
    /// suspd_fixed's `daemon.sensor_wait`: each cycle aims to run this share of a period
    /// after its set arrives.
    pub suspd_fixed_sensor_wait: f64,
    /// Per stage.
    pub stages: Stages,
    /// Between stages.
    pub ratios: Ratios,
    /// Between stages.
    pub differences: Differences,
    /// The two suspd stages' faults, compute split and memory.
    pub suspd: BTreeMap<String, SuspdRun>,
}

fn machine() -> Machine {
    let cpuinfo = std::fs::read_to_string("/proc/cpuinfo").unwrap_or_default();
    let cpu = cpuinfo
        .lines()
        .find(|l| l.starts_with("model name"))
        .and_then(|l| l.split(':').nth(1))
        .map_or_else(|| "unknown".to_string(), |m| m.trim().to_string());
    Machine {
        cpu,
        cpus: suspd::runtime::realtime::allowed_cpus().len(),
        kernel: std::fs::read_to_string("/proc/sys/kernel/osrelease")
            .map(|s| s.trim().to_string())
            .unwrap_or_default(),
    }
}

fn present(p: Percentiles) -> Option<Percentiles> {
    (p.count > 0).then_some(p)
}

fn spawn(cmd: &mut Command, what: &str) -> Result<Reaped> {
    Ok(Reaped::new(
        cmd.spawn().map_err(io(format!("cannot start {what}")))?,
    ))
}

fn read_json<T: serde::de::DeserializeOwned>(path: &Path) -> Result<T> {
    let text =
        std::fs::read_to_string(path).map_err(io(format!("cannot read {}", path.display())))?;
    serde_json::from_str(&text).map_err(|error| {
        HilError::Summary {
            path: path.to_path_buf(),
            error,
        }
        .into()
    })
}

/// What an echo stage measured.
struct EchoStage {
    echo: EchoSummary,
    emulator: RunSummary,
    cyclictest: Option<cyclictest::Measured>,
    bus: String,
}

/// The emulator drives the echo peer for `seconds`; cyclictest beside them when given.
fn echo_stage(
    spec: &LatencySpec,
    dir: &Path,
    seconds: f64,
    cyclictest_bin: Option<&Path>,
) -> Result<EchoStage> {
    std::fs::create_dir_all(dir).map_err(io(format!("cannot create {}", dir.display())))?;
    let (peer_bus, emulator_bus, described) = hil_run::choose_bus(spec.bus.as_deref())?;
    let mut peer_cmd = Command::new(spec.bin_dir.join("echo-peer"));
    peer_cmd
        .args(["--bus", &peer_bus])
        .arg("--stats")
        .arg(dir.join("echo.json"))
        .stdout(Stdio::piped())
        .stderr(log_file(dir, "echo-peer.log")?);
    peer_cmd.args(spec.realtime.echo_args());
    let mut peer = spawn(&mut peer_cmd, "echo-peer")?;
    let mut ready = String::new();
    if let Some(stdout) = peer.stdout.take() {
        BufReader::new(stdout)
            .read_line(&mut ready)
            .map_err(io("echo-peer's stdout"))?;
    }
    if ready.trim() != "ready" {
        let status = wait_with_limit(&mut peer, Duration::from_secs(2))?;
        return Err(HilError::Process {
            name: "echo-peer",
            what: "did not start",
            status,
            log: std::fs::read_to_string(dir.join("echo-peer.log")).unwrap_or_default(),
        }
        .into());
    }
    let limit = Duration::from_secs_f64(seconds) + Duration::from_secs(60);
    let period_us = (1e6 / spec.rate_hz).round() as u64;
    let loops = (seconds * spec.rate_hz).round().max(1.0) as u64;
    let cyclictest_run = match cyclictest_bin {
        Some(bin) => {
            let out = std::fs::File::create(dir.join("cyclictest.txt"))
                .map_err(io("cannot create cyclictest.txt"))?;
            let mut cmd = Command::new(bin);
            cmd.args(cyclictest::args(
                period_us,
                loops,
                spec.realtime.suspd_priority,
                spec.realtime.cpu,
            ))
            .stdout(out)
            .stderr(log_file(dir, "cyclictest.log")?);
            Some(spawn(&mut cmd, "cyclictest")?)
        }
        None => None,
    };
    let mut emulator_cmd = Command::new(spec.bin_dir.join("plant-emulator"));
    emulator_cmd
        .args(["run", "--bus", &emulator_bus, "--road", "paper-bumps"])
        // The echo peer answers STATE sets, as suspd does in its stages.
        .args(["--measurements", "state"])
        .args(["--duration", &seconds.to_string()])
        .args(["--rate", &spec.rate_hz.to_string()])
        .args(spec.realtime.emulator_args())
        .arg("--out")
        .arg(dir)
        .stdout(Stdio::null())
        .stderr(log_file(dir, "emulator.log")?);
    let mut emulator = spawn(&mut emulator_cmd, "plant-emulator")?;
    let status = wait_with_limit(&mut emulator, limit)?;
    if !status.success() {
        return Err(HilError::Process {
            name: "plant-emulator",
            what: "failed",
            status,
            log: std::fs::read_to_string(dir.join("emulator.log")).unwrap_or_default(),
        }
        .into());
    }
    kill_term(&peer);
    wait_with_limit(&mut peer, Duration::from_secs(5))?;
    let cyclictest = match cyclictest_run {
        Some(mut run) => {
            wait_with_limit(&mut run, limit)?;
            let text = std::fs::read_to_string(dir.join("cyclictest.txt"))
                .map_err(io("cannot read cyclictest.txt"))?;
            Some(cyclictest::parse(&text)?)
        }
        None => None,
    };
    Ok(EchoStage {
        echo: read_json(&dir.join("echo.json"))?,
        emulator: read_json(&dir.join("emulator.json"))?,
        cyclictest,
        bus: described,
    })
}

/// What a slice of a suspd stage measured.
struct SuspdSlice {
    report: Report,
    suspd: Summary,
    emulator: RunSummary,
}

fn suspd_stage(
    spec: &LatencySpec,
    dir: &Path,
    seconds: f64,
    frame_triggered: bool,
) -> Result<SuspdSlice> {
    let run = HilRun {
        measurements: "state".into(),
        controller: suspd::config::Config::default().daemon.controller,
        road: "paper-bumps".into(),
        speed: 20.0,
        seed: 1,
        duration: Some(seconds),
        rate_hz: Some(spec.rate_hz),
        lockstep: false,
        frame_triggered,
        bus: spec.bus.clone(),
        out: dir.to_path_buf(),
        bin_dir: spec.bin_dir.clone(),
        realtime: spec.realtime.clone(),
        sensor_faults: Vec::new(),
        inject: Vec::new(),
        suspd_config: None,
        secoc: false,
    };
    let report = hil_run::run(&run, hil_run::choose_bus(spec.bus.as_deref())?, |_| {})?;
    Ok(SuspdSlice {
        report,
        suspd: read_json(&dir.join("suspd.json"))?,
        emulator: read_json(&dir.join("emulator.json"))?,
    })
}

/// Buckets of separate slices as one distribution: its percentiles (none without samples)
/// and its doubling bins.
fn merged<'a>(
    parts: impl IntoIterator<Item = &'a stats::Recorded>,
) -> Result<(Option<Percentiles>, LogBins)> {
    let h = stats::merged(parts)?;
    Ok((present(percentiles(&h)), log_bins(&h)))
}

fn round_trip(emulators: &[&RunSummary]) -> Result<Option<Percentiles>> {
    Ok(merged(emulators.iter().map(|e| &e.round_trip_recorded))?.0)
}

/// A suspd stage's slices as one run: latencies merged, faults summed, watchdog trips on
/// the stage's time (each slice's after the slices before it), memory at its worst.
fn suspd_merged(slices: &[SuspdSlice], slice_s: f64) -> Result<(Stage, SuspdRun, LatencyBins)> {
    let of = |pick: fn(&Summary) -> &stats::Recorded| merged(slices.iter().map(|s| pick(&s.suspd)));
    let (wake_up, wake_up_bins) = of(|s| &s.recorded.wake_up)?;
    let (compute, _) = of(|s| &s.recorded.compute)?;
    let (sensor_to_actuator, s2a_bins) = of(|s| &s.recorded.sensor_to_actuator)?;
    let part = |pick: fn(&Summary) -> &stats::Recorded| -> Result<Percentiles> {
        Ok(percentiles(&stats::merged(
            slices.iter().map(|s| pick(&s.suspd)),
        )?))
    };
    let compute_split = ComputeSplit {
        receive: part(|s| &s.recorded.compute_split.receive)?,
        law: part(|s| &s.recorded.compute_split.law)?,
        encode: part(|s| &s.recorded.compute_split.encode)?,
        send: part(|s| &s.recorded.compute_split.send)?,
    };
    let emulators: Vec<&RunSummary> = slices.iter().map(|s| &s.emulator).collect();
    let stage = Stage {
        wake_up,
        compute,
        sensor_to_actuator,
        round_trip: round_trip(&emulators)?,
    };
    let cycles: u64 = slices.iter().map(|s| s.suspd.cycles).sum();
    let allocations: Option<u64> = slices
        .iter()
        .map(|s| s.report.memory.control_thread_allocations)
        .sum();
    let run = SuspdRun {
        overruns: slices.iter().map(|s| s.report.faults.overruns).sum(),
        failsafe_entries: slices
            .iter()
            .map(|s| s.report.faults.failsafe_entries)
            .sum(),
        watchdog_trips_s: slices
            .iter()
            .enumerate()
            .flat_map(|(k, s)| {
                let before = k as f64 * slice_s;
                s.report
                    .faults
                    .watchdog_trips_s
                    .iter()
                    .map(move |t| t + before)
            })
            .collect(),
        compute_split,
        memory: Memory {
            peak_rss_bytes: slices
                .iter()
                .filter_map(|s| s.report.memory.peak_rss_bytes)
                .max(),
            control_thread_allocations: allocations,
            allocations_per_cycle: allocations.map(|n| n as f64 / cycles.max(1) as f64),
        },
    };
    Ok((
        stage,
        run,
        LatencyBins {
            wake_up: wake_up_bins,
            sensor_to_actuator: s2a_bins,
        },
    ))
}

/// The four stages.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum StageKind {
    Cyclictest,
    Echo,
    SuspdTriggered,
    SuspdFixed,
}

impl StageKind {
    /// Its key in `latency.json` and its directory.
    fn name(self) -> &'static str {
        match self {
            StageKind::Cyclictest => "cyclictest",
            StageKind::Echo => "echo",
            StageKind::SuspdTriggered => "suspd_triggered",
            StageKind::SuspdFixed => "suspd_fixed",
        }
    }
}

/// The order of the stages in slice `k` (from 1): the two each comparison pairs
/// (cyclictest with suspd_fixed, the echo peer with suspd_triggered) run back to back, and
/// which of a pair goes first alternates from slice to slice, so a drift of the machine's
/// latency across a slice favours neither.
fn turn(k: u32) -> [StageKind; 4] {
    use StageKind::*;
    if k % 2 == 1 {
        [Cyclictest, SuspdFixed, Echo, SuspdTriggered]
    } else {
        [SuspdFixed, Cyclictest, SuspdTriggered, Echo]
    }
}

/// Every slice of the four stages.
#[derive(Default)]
struct Slices {
    cyclictest: Vec<EchoStage>,
    echo: Vec<EchoStage>,
    triggered: Vec<SuspdSlice>,
    fixed: Vec<SuspdSlice>,
}

/// Runs the four stages and writes `latency.json`, `latency.md` and the histograms;
/// `say` hears a line as each slice starts.
pub fn run(spec: &LatencySpec, mut say: impl FnMut(&str)) -> Result<LatencyReport> {
    if !(spec.rate_hz.is_finite() && spec.rate_hz > 0.0 && spec.rate_hz <= 1000.0) {
        return Err(LatencyError::Usage(format!(
            "--rate {} must lie in (0, 1000] Hz",
            spec.rate_hz
        )));
    }
    if !(spec.duration_s.is_finite() && spec.duration_s >= 1.0 && spec.duration_s <= 86_400.0) {
        return Err(LatencyError::Usage(format!(
            "--duration {} must lie in [1, 86400] s",
            spec.duration_s
        )));
    }
    if !(spec.slice_s.is_finite() && spec.slice_s >= 1.0) {
        return Err(LatencyError::Usage(format!(
            "--slice {} must be at least 1 s (each slice starts its processes afresh)",
            spec.slice_s
        )));
    }
    let slicing = Slicing::of(spec.duration_s, spec.slice_s);
    let out = &spec.out;
    std::fs::create_dir_all(out).map_err(io(format!("cannot create {}", out.display())))?;
    let cyclictest_bin = tools::ensure("cyclictest", "rt-tests")?;
    let _hog = CpuHog::start(spec.load, out)?;
    if spec.load == Load::Cpu {
        say("CPU hog: stress-ng --cpu 0 (every core), default scheduler, for all stages");
    }
    say(&format!(
        "four stages taking turns, {} slices of {:.2} s each: cyclictest (beside the emulator driving the echo peer) and suspd at its fixed rate back to back, then the echo peer and suspd frame-triggered, the first of each pair alternating",
        slicing.slices, slicing.slice_s
    ));
    let mut slices = Slices::default();
    let seconds = slicing.slice_s;
    for k in 1..=slicing.slices {
        say(&format!("slice {k}/{}", slicing.slices));
        let name = k.to_string();
        for stage in turn(k) {
            let dir = out.join(stage.name()).join(&name);
            match stage {
                StageKind::Cyclictest => {
                    slices
                        .cyclictest
                        .push(echo_stage(spec, &dir, seconds, Some(&cyclictest_bin))?)
                }
                StageKind::Echo => slices.echo.push(echo_stage(spec, &dir, seconds, None)?),
                StageKind::SuspdTriggered => slices
                    .triggered
                    .push(suspd_stage(spec, &dir, seconds, true)?),
                StageKind::SuspdFixed => {
                    slices.fixed.push(suspd_stage(spec, &dir, seconds, false)?)
                }
            }
        }
    }

    let mut stages = Stages::default();
    let mut bins: Vec<(&str, &str, LogBins)> = Vec::new();
    if let Some(c) = cyclictest::merged(
        slices
            .cyclictest
            .iter()
            .filter_map(|s| s.cyclictest.as_ref()),
    ) {
        stages.cyclictest.wake_up = present(c.wake_up);
        bins.push(("cyclictest", "wake-up", c.bins));
    }
    let (echo_s2a, echo_bins) = merged(
        slices
            .echo
            .iter()
            .map(|s| &s.echo.sensor_to_actuator_recorded),
    )?;
    stages.echo.sensor_to_actuator = echo_s2a;
    stages.echo.round_trip =
        round_trip(&slices.echo.iter().map(|s| &s.emulator).collect::<Vec<_>>())?;
    bins.push(("echo", "sensor-to-actuator", echo_bins));

    let mut suspd = BTreeMap::new();
    let (stage, run, triggered_bins) = suspd_merged(&slices.triggered, seconds)?;
    stages.suspd_triggered = stage;
    suspd.insert("suspd_triggered".to_string(), run);
    bins.push((
        "suspd_triggered",
        "sensor-to-actuator",
        triggered_bins.sensor_to_actuator,
    ));
    let (stage, run, fixed_bins) = suspd_merged(&slices.fixed, seconds)?;
    stages.suspd_fixed = stage;
    suspd.insert("suspd_fixed".to_string(), run);
    bins.push(("suspd_fixed", "wake-up", fixed_bins.wake_up));
    bins.push((
        "suspd_fixed",
        "sensor-to-actuator",
        fixed_bins.sensor_to_actuator,
    ));
    let bus = slices
        .echo
        .first()
        .map_or_else(String::new, |s| s.bus.clone());

    let p99 = |s: &Option<Percentiles>| s.map(|p| p.p99_us);
    let ratio = match (
        p99(&stages.suspd_fixed.wake_up),
        p99(&stages.cyclictest.wake_up),
    ) {
        (Some(a), Some(b)) if b > 0.0 => Some(a / b),
        _ => None,
    };
    let diff =
        |a: &Option<Percentiles>, b: &Option<Percentiles>| p99(a).zip(p99(b)).map(|(a, b)| a - b);
    let report = LatencyReport {
        machine: machine(),
        bus,
        rate_hz: spec.rate_hz,
        duration_s: spec.duration_s,
        slicing,
        load: spec.load,
        policy: if spec.realtime.suspd_priority.is_some() {
            "SCHED_FIFO"
        } else {
            "SCHED_OTHER"
        }
        .into(),
        priority: spec.realtime.suspd_priority,
        emulator_priority: spec.realtime.emulator_priority,
        cpu: spec.realtime.cpu,
        clocks: CLOCKS.into(),
        suspd_fixed_sensor_wait: suspd::config::Config::default().daemon.sensor_wait,
        ratios: Ratios {
            wake_up_p99_suspd_over_cyclictest: ratio,
        },
        differences: Differences {
            sensor_to_actuator_p99_us: diff(
                &stages.suspd_triggered.sensor_to_actuator,
                &stages.echo.sensor_to_actuator,
            ),
            round_trip_p99_us: diff(&stages.suspd_triggered.round_trip, &stages.echo.round_trip),
        },
        stages,
        suspd,
    };
    write(out, "latency.json", &json(&report)?)?;
    write(
        out,
        "latency.md",
        &crate::latency_markdown::markdown(&report),
    )?;
    for (stage, what, b) in &bins {
        let svg = histogram_plot(
            &format!("{stage}: {what} latency"),
            "µs (bin upper edge)",
            b,
        );
        write(out, &format!("{stage}-{what}.svg"), &svg)?;
    }
    Ok(report)
}

fn json(report: &LatencyReport) -> Result<String> {
    serde_json::to_string_pretty(report)
        .map(|s| s + "\n")
        .map_err(|error| {
            HilError::Summary {
                path: PathBuf::from("latency.json"),
                error,
            }
            .into()
        })
}

fn write(dir: &Path, name: &str, text: &str) -> Result<()> {
    let path = dir.join(name);
    std::fs::write(&path, text).map_err(io(format!("cannot write {}", path.display())))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_slice_runs_every_stage_once_with_each_compared_pair_back_to_back_and_alternating() {
        let pairs = [
            (StageKind::Cyclictest, StageKind::SuspdFixed),
            (StageKind::Echo, StageKind::SuspdTriggered),
        ];
        let first_of_pair = |k: u32, (a, b): (StageKind, StageKind)| {
            let order = turn(k);
            let at = |s: StageKind| order.iter().position(|o| *o == s);
            let (a_at, b_at) = (at(a).expect("every stage"), at(b).expect("every stage"));
            assert_eq!(a_at.abs_diff(b_at), 1, "slice {k}: {order:?}");
            if a_at < b_at {
                a
            } else {
                b
            }
        };
        for k in 1..=6 {
            for pair in pairs {
                assert_ne!(
                    first_of_pair(k, pair),
                    first_of_pair(k + 1, pair),
                    "slice {k}"
                );
            }
        }
    }

    #[test]
    fn a_stage_is_cut_into_even_slices_near_the_length_asked() {
        assert_eq!(
            Slicing::of(10.0, 1.0),
            Slicing {
                slices: 10,
                slice_s: 1.0
            }
        );
        assert_eq!(
            Slicing::of(10.0, 3.0),
            Slicing {
                slices: 3,
                slice_s: 10.0 / 3.0
            }
        );
        assert_eq!(
            Slicing::of(2.0, 5.0),
            Slicing {
                slices: 1,
                slice_s: 2.0
            }
        );
    }
}
