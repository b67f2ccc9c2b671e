//! `plant-emulator run`: the car on a bus, paced by the wall clock (real time) or by the
//! controller's commands (lockstep), logging every frame in candump `-L` format and the
//! states and commands as CSV.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use canbus::{BusSpec, CanFrame};
use serde::{Deserialize, Serialize};
use suspension_dbc::secoc::FreshnessState;

use crate::arming::{arm, Armed, COMPUTE_MARGIN};
use crate::frames::CommandVerdict;
use crate::helper_thread::HelperThread;
use crate::metrics::Metrics;
use crate::node::PlantNode;
use crate::states_csv::{self, StateRow};
use crate::whole_lines::WholeLines;
use crate::wire_faults::{Delivery, WireFault, WirePlan};

/// How a run is set up.
#[derive(Debug, Clone)]
pub struct RunConfig {
    /// The bus.
    pub bus: BusSpec,
    /// Control cycles per second (STATE sets published per second).
    pub control_rate_hz: f64,
    /// Wait for each command before stepping.
    pub lockstep: bool,
    /// Where metrics.json, can.log and states.csv go.
    pub out: Option<PathBuf>,
    /// Give up waiting for a command in lockstep after this long.
    pub command_timeout: Duration,
    /// Real time: arm first ([`crate::arming`]), waiting at most this long, s.
    pub arm_timeout: Option<f64>,
    /// SCHED_FIFO priority of the cycle thread.
    pub fifo_priority: Option<u8>,
    /// CPU to pin the cycle thread to.
    pub cpu: Option<usize>,
    /// Real time: faults on the wire ([`crate::wire_faults`]).
    pub inject: Vec<WireFault>,
    /// SecOC on: where the actuators keep the newest freshness value they accepted (the
    /// floor of their next run), written at each resynchronisation and at the end.
    pub secoc_state: Option<suspension_dbc::secoc::StateFile>,
}

/// Why a run stopped short.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The bus failed.
    #[error(transparent)]
    Bus(#[from] canbus::BusError),
    /// The controller never came steadily into control before the road.
    #[error(transparent)]
    Arm(#[from] crate::arming::ArmError),
    /// `--arm-timeout` is not a positive number of seconds.
    #[error("--arm-timeout {0} must be a positive number of seconds")]
    BadArmTimeout(f64),
    /// Lockstep: the controller stopped answering.
    #[error("lockstep: no command for cycle {cycle} within {timeout:?}")]
    NoCommand {
        /// The cycle waited on.
        cycle: u64,
        /// How long.
        timeout: Duration,
    },
    /// An output file could not be written.
    #[error("cannot write {path}: {cause}")]
    Write {
        /// The file or directory.
        path: PathBuf,
        /// The OS error (in the message, so not also a source: a chain would say it twice).
        cause: std::io::Error,
    },
    /// A states.csv row could not be written.
    #[error("states.csv: {0}")]
    Csv(csv::Error),
    /// Lockstep with SecOC: the controller never answered the resynchronisation request.
    #[error("SecOC: no valid SECOC_SYNC_RESPONSE within {0:?}")]
    NoSync(Duration),
    /// The SecOC state file could not be written.
    #[error(transparent)]
    SecocState(#[from] suspension_dbc::secoc::StateFileError),
    /// A helper thread (notices, the SecOC floor's writer) could not be started.
    #[error("cannot start the {what} thread: {cause}")]
    Thread {
        /// Which.
        what: &'static str,
        /// The OS error (in the message, so not also a source).
        cause: std::io::Error,
    },
}

// The cause is in the message, so it is not also a source: `{e:#}` would say it twice.
impl From<csv::Error> for RunError {
    fn from(e: csv::Error) -> Self {
        RunError::Csv(e)
    }
}

fn write_error(path: &Path) -> impl FnOnce(std::io::Error) -> RunError + '_ {
    move |cause| RunError::Write {
        path: path.to_path_buf(),
        cause,
    }
}

/// What the run measured.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct RunSummary {
    /// Bus used.
    pub bus: String,
    /// Lockstep or real time.
    pub lockstep: bool,
    /// Control cycles.
    pub cycles: u64,
    /// Commands applied.
    pub commands: u64,
    /// COMMAND frames rejected.
    pub commands_rejected: u64,
    /// Times the actuator watchdog tripped (simulated time, s).
    pub watchdog_trips: Vec<f64>,
    /// For each trip: the last valid command before it, and when every actuator force had
    /// fallen below 1 % of its value at the trip (simulated time, s).
    pub watchdog_events: Vec<WatchdogEvent>,
    /// Times commands resumed after a trip (simulated time, s).
    pub commands_resumed: Vec<f64>,
    /// STATE set written to its first command received, on the emulator's monotonic clock.
    pub round_trip: RoundTripFigures,
    /// The round trip's non-empty buckets as (the bucket's highest value, ns; samples), so
    /// separate runs' round trips merge into one distribution.
    #[serde(default)]
    pub round_trip_recorded: Vec<(u64, u64)>,
    /// The SCHED_FIFO priority the cycle thread ran at, when one was asked for and granted.
    pub fifo_priority: Option<u8>,
    /// What arming saw, when the run was armed.
    pub armed: Option<Armed>,
    /// The wire faults injected (`--inject`), as given.
    #[serde(default)]
    pub injected: Vec<String>,
    /// Per injected fault, in order: the frames it spoilt, sent or dropped (for `delay` and
    /// `burst`, the sets it held back).
    #[serde(default)]
    pub injected_affected: Vec<u64>,
    /// SecOC on: the actuators' verdicts on authenticated commands, by kind (lower case:
    /// accepted, bad_mac, stale_freshness, replay, unauthenticated, unsynchronised).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub secoc: Option<std::collections::BTreeMap<String, u64>>,
    /// Performance indices.
    pub metrics: Metrics,
}

/// The round trip's distribution, µs.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct RoundTripFigures {
    /// Samples.
    pub count: u64,
    /// Median.
    pub p50_us: f64,
    /// 99th percentile.
    pub p99_us: f64,
    /// 99.9th percentile.
    pub p999_us: f64,
    /// Largest.
    pub max_us: f64,
}

/// One actuator watchdog trip.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
pub struct WatchdogEvent {
    /// Last valid command, s.
    pub last_command: f64,
    /// Trip, s.
    pub tripped: f64,
    /// The largest actuator force at the trip, N.
    #[serde(default)]
    pub force_at_trip_n: f64,
    /// Every force below 1 % of its value at the trip, s.
    pub below_one_percent: Option<f64>,
}

/// The frame log, candump `-L` lines.
struct CanLog {
    out: Option<WholeLines>,
    iface: String,
}

impl CanLog {
    fn line(&mut self, frame: &CanFrame) {
        let Some(out) = self.out.as_mut() else { return };
        let now = SystemTime::now()
            .duration_since(UNIX_EPOCH)
            .unwrap_or_default();
        let _ = writeln!(
            out,
            "{}",
            canbus::candump::format_line(now, &self.iface, frame)
        );
    }
}

fn sleep_until(deadline: Instant) {
    if let Some(wait) = deadline.checked_duration_since(Instant::now()) {
        std::thread::sleep(wait);
    }
}

/// Real time: waits, the car at rest, until the controller is steadily in control
/// ([`crate::arming`]); a scratch car on a flat road runs the step and CSV code meanwhile.
fn arm_before_the_road(
    bus: &mut dyn canbus::Transport,
    node: &mut PlantNode,
    period: Duration,
    timeout_s: f64,
    log: &mut CanLog,
    rehearsal: WholeLines,
) -> Result<Armed, RunError> {
    if !(timeout_s.is_finite() && timeout_s > 0.0) {
        return Err(RunError::BadArmTimeout(timeout_s));
    }
    lock_memory();
    // The road's CSV and file code runs on /dev/null, row and flush: the same path as the
    // road's, nothing kept. In the VM, code run for the first time on the road's first
    // cycle (a row of the real file's writer, both files' first flush) took 10-20 ms and
    // sent the second set late enough to trip the watchdog.
    let mut rows = states_csv::writer(rehearsal);
    let mut warm_up = |node: &PlantNode| {
        let _ = rows.serialize(StateRow::of(node.sim()));
        let _ = rows.flush();
    };
    let timeout = Duration::from_secs_f64(timeout_s);
    let armed = arm(
        bus,
        node,
        period,
        timeout,
        &mut |f| log.line(f),
        &mut warm_up,
    )?;
    eprintln!(
        "plant-emulator: armed after {:.3} s (controller failsafe entries so far: {})",
        armed.waited_s, armed.controller_failsafe_entries
    );
    Ok(armed)
}

/// Locks every page in memory, so no page fault (of code run for the first time, or of a
/// binary on a network file system) stalls the real-time loop; a warning when not allowed.
fn lock_memory() {
    use nix::sys::mman::{mlockall, MlockAllFlags};
    if let Err(e) = mlockall(MlockAllFlags::MCL_CURRENT | MlockAllFlags::MCL_FUTURE) {
        eprintln!(
            "plant-emulator: warning: mlockall failed ({}); page faults may stall the loop",
            e.desc()
        );
    }
}

fn create(dir: &Path, name: &str) -> Result<WholeLines, RunError> {
    let path = dir.join(name);
    WholeLines::create(&path).map_err(write_error(&path))
}

/// Set written to command received, ns, three significant digits.
struct RoundTrips(Option<hdrhistogram::Histogram<u64>>);

impl RoundTrips {
    fn new() -> Self {
        Self(hdrhistogram::Histogram::new(3).ok())
    }

    fn record(&mut self, elapsed: Duration) {
        if let Some(h) = self.0.as_mut() {
            let _ = h.record(u64::try_from(elapsed.as_nanos()).unwrap_or(u64::MAX));
        }
    }

    fn figures(&self) -> RoundTripFigures {
        match &self.0 {
            Some(h) if !h.is_empty() => {
                let us = |q: f64| h.value_at_quantile(q) as f64 / 1e3;
                RoundTripFigures {
                    count: h.len(),
                    p50_us: us(0.5),
                    p99_us: us(0.99),
                    p999_us: us(0.999),
                    max_us: h.max() as f64 / 1e3,
                }
            }
            _ => RoundTripFigures::default(),
        }
    }

    fn recorded(&self) -> Vec<(u64, u64)> {
        self.0.as_ref().map_or_else(Vec::new, |h| {
            h.iter_recorded()
                .map(|v| {
                    (
                        h.highest_equivalent(v.value_iterated_to()),
                        v.count_at_value(),
                    )
                })
                .collect()
        })
    }
}

/// Lines for stderr, written off the cycle thread.
type Notices = HelperThread<String, std::convert::Infallible>;

/// The notices' thread: a closed stderr loses a line, never the run.
fn notices() -> Result<Notices, RunError> {
    HelperThread::start("notices", |line: String| {
        let _ = writeln!(std::io::stderr(), "{line}");
        Ok(())
    })
    .map_err(|cause| RunError::Thread {
        what: "notices",
        cause,
    })
}

/// The actuators' freshness floor, written off the cycle thread.
type FloorWriter = HelperThread<FreshnessState, suspension_dbc::secoc::StateFileError>;

/// The floor's writer, when the run has a SecOC state file.
fn floor_writer(config: &RunConfig) -> Result<Option<FloorWriter>, RunError> {
    let Some(file) = config.secoc_state.clone() else {
        return Ok(None);
    };
    HelperThread::start("secoc-floor", move |state| file.save(state))
        .map(Some)
        .map_err(|cause| RunError::Thread {
            what: "SecOC floor",
            cause,
        })
}

/// The actuators' newest accepted freshness value, the floor of their next run.
fn floor_of(node: &PlantNode) -> Option<FreshnessState> {
    node.secoc_latest().map(|fv| FreshnessState {
        trip: suspension_dbc::secoc::freshness::trip_of(fv),
        message: fv as u32,
    })
}

/// Hands the floor to its writer, off the cycle thread.
fn persist_secoc(floor: Option<&FloorWriter>, node: &PlantNode) {
    if let (Some(floor), Some(state)) = (floor, floor_of(node)) {
        floor.hand(state);
    }
}

/// The first of `due`, `due` + `period`, `due` + 2 `period`... at or after `now`.
fn first_on_grid(due: Instant, period: Duration, now: Instant) -> Instant {
    let behind = now.saturating_duration_since(due);
    if behind.is_zero() || period.is_zero() {
        return due;
    }
    let periods = behind.as_nanos().div_ceil(period.as_nanos());
    due + period * u32::try_from(periods).unwrap_or(u32::MAX)
}

/// Lockstep with SecOC: the actuators' freshness window before the first set, asked for
/// every [`crate::secured_commands::SYNC_REQUEST_PERIOD_S`] for up to `timeout`.
fn resynchronise_before_the_road(
    bus: &mut dyn canbus::Transport,
    node: &mut PlantNode,
    timeout: Duration,
    log: &mut CanLog,
) -> Result<(), RunError> {
    let start = Instant::now();
    let pace = Duration::from_secs_f64(crate::secured_commands::SYNC_REQUEST_PERIOD_S);
    while start.elapsed() < timeout {
        let frames: Vec<CanFrame> = node
            .secoc_frames(false, || suspension_dbc::secoc::fresh_nonce().ok())
            .collect();
        bus.send_together(&frames)?;
        for f in &frames {
            log.line(f);
        }
        let until = Instant::now() + pace;
        while let Some(r) = bus.recv_timeout(until.saturating_duration_since(Instant::now()))? {
            let Some(f) = r.frame() else { continue };
            log.line(f);
            if let CommandVerdict::Resynchronised(_) = node.on_frame(f) {
                return Ok(());
            }
        }
        // Advances the request's pacing by the time waited.
        let _ = node.secoc_frames(false, || None).count();
    }
    Err(RunError::NoSync(timeout))
}

/// Runs the node until its road ends, or until `stop` is raised.
pub fn run(
    mut node: PlantNode,
    cycles: u64,
    config: &RunConfig,
    stop: Arc<AtomicBool>,
) -> Result<RunSummary, RunError> {
    let iface = match &config.bus {
        BusSpec::SocketCan(name) => name.clone(),
        BusSpec::Udp(_) => "udp0".to_string(),
    };
    // The files' writer threads first: they inherit the scheduling of this thread, and must
    // not take the cycle's CPU at its priority.
    let (mut log, mut csv) = match &config.out {
        Some(dir) => {
            std::fs::create_dir_all(dir).map_err(write_error(dir))?;
            let csv = states_csv::writer(create(dir, "states.csv")?);
            (
                CanLog {
                    out: Some(create(dir, "can.log")?),
                    iface,
                },
                Some(csv),
            )
        }
        None => (CanLog { out: None, iface }, None),
    };
    let notices = notices()?;
    let floor = floor_writer(config)?;
    let arming = config.arm_timeout.filter(|_| !config.lockstep);
    let rehearsal = match arming {
        Some(_) => {
            let null = Path::new("/dev/null");
            Some(WholeLines::create(null).map_err(write_error(null))?)
        }
        None => None,
    };
    if let Some(cpu) = config.cpu {
        if let Err(e) = canbus::rt::pin_to_cpu(cpu) {
            eprintln!("plant-emulator: warning: CPU affinity {cpu} not set ({e})");
        }
    }
    let fifo_priority = config.fifo_priority.and_then(|p| match canbus::rt::set_fifo_priority(p) {
        Ok(()) => Some(p),
        Err(e) => {
            eprintln!("plant-emulator: warning: SCHED_FIFO priority {p} not set ({e}); running at the default scheduler");
            None
        }
    });
    let mut bus = canbus::open(&config.bus)?;
    let period = Duration::from_secs_f64(1.0 / config.control_rate_hz);
    let armed = match (arming, rehearsal) {
        (Some(seconds), Some(rehearsal)) => Some(arm_before_the_road(
            bus.as_mut(),
            &mut node,
            period,
            seconds,
            &mut log,
            rehearsal,
        )?),
        _ => None,
    };
    if config.lockstep && node.secoc_counts().is_some() {
        resynchronise_before_the_road(bus.as_mut(), &mut node, Duration::from_secs(10), &mut log)?;
    }
    if let (Some(file), Some(state)) = (&config.secoc_state, floor_of(&node)) {
        file.save(state)?;
    }
    // The road's first set goes out on arming's grid, at its first point after the notice
    // and the floor's write: on a slow disk they took most of a 100 Hz cycle, and a first
    // set sent that late tripped the watchdog.
    let start = armed
        .and_then(|a| a.next_set_at)
        .map_or_else(Instant::now, |due| {
            first_on_grid(due, period, Instant::now())
        });
    // A histogram, not a list: a day-long run keeps the same few kilobytes.
    let mut round_trips = RoundTrips::new();
    let mut trips = Vec::new();
    let mut events: Vec<WatchdogEvent> = Vec::new();
    let mut resumed = Vec::new();
    let mut decaying: Option<(usize, f64)> = None;
    let mut sent_at;
    let mut awaiting;
    let mut wire = WirePlan::new(config.inject.clone());
    // Late sets, each with when it is due.
    let mut late: std::collections::VecDeque<(Instant, Vec<CanFrame>)> = Default::default();
    for cycle in 0..cycles {
        if stop.load(Ordering::Relaxed) {
            break;
        }
        if !config.lockstep {
            // Each set goes out on its cycle's wall-clock time.
            sleep_until(start + period.mul_f64(cycle as f64));
        }
        let mut frames: Vec<CanFrame> = node.measurement_frames().collect();
        let set = frames.len();
        let status_cycle = node.is_status_cycle(cycle);
        if status_cycle {
            frames.push(node.status_frame(false));
            frames.push(node.vehicle_speed_frame());
        }
        frames
            .extend(node.secoc_frames(status_cycle, || suspension_dbc::secoc::fresh_nonce().ok()));
        send_due(bus.as_mut(), &mut late, &mut log)?;
        sent_at = Instant::now();
        awaiting = true;
        // A link delivers in order: what follows a late set waits behind it.
        let behind = late.back().map(|(due, _)| *due);
        match wire.apply(node.sim().time(), frames, set, period) {
            Delivery::Now(frames) => match behind {
                Some(due) => late.push_back((due, frames)),
                None => {
                    bus.send_together(&frames)?;
                    for f in &frames {
                        log.line(f);
                    }
                }
            },
            Delivery::Late(frames, by) => {
                let due = (sent_at + by).max(behind.unwrap_or(sent_at));
                late.push_back((due, frames));
            }
            Delivery::Held => {}
        }
        if config.lockstep {
            let mut waited = Instant::now();
            let mut resends = 0;
            loop {
                if stop.load(Ordering::Relaxed) {
                    break;
                }
                let Some(r) = bus.recv_timeout(Duration::from_millis(20))? else {
                    if waited.elapsed() > config.command_timeout {
                        if cycle == 0 && resends < 50 {
                            // The controller may not have been listening yet: offer the set again.
                            let set: Vec<CanFrame> = node.measurement_frames().collect();
                            bus.send_together(&set)?;
                            for f in &set {
                                log.line(f);
                            }
                            resends += 1;
                            waited = Instant::now();
                            continue;
                        }
                        return Err(RunError::NoCommand {
                            cycle,
                            timeout: config.command_timeout,
                        });
                    }
                    continue;
                };
                let Some(f) = r.frame() else { continue };
                log.line(f);
                match node.on_frame(f) {
                    CommandVerdict::Command(_) => {
                        round_trips.record(sent_at.elapsed());
                        awaiting = false;
                        break;
                    }
                    CommandVerdict::Resynchronised(_) => persist_secoc(floor.as_ref(), &node),
                    _ => {}
                }
            }
        }
        // Real time: commands are read once, late in the cycle (the newest wins), then the
        // cycle's plant steps run at once, before the next set is due: the controller has
        // the whole cycle but a compute margin to answer. Lockstep: the command is already in.
        if !config.lockstep {
            // Commands are taken as they come until late in the cycle (the newest wins), so
            // the round trip is timed on arrival.
            let read_until = start + period.mul_f64(cycle as f64 + 1.0 - COMPUTE_MARGIN);
            loop {
                send_due(bus.as_mut(), &mut late, &mut log)?;
                let now = Instant::now();
                let left = read_until.saturating_duration_since(now);
                let next_late = late
                    .front()
                    .map(|(due, _)| due.saturating_duration_since(now));
                let Some(r) = bus.recv_timeout(next_late.map_or(left, |d| d.min(left)))? else {
                    if left.is_zero() {
                        break;
                    }
                    continue;
                };
                let Some(f) = r.frame() else { continue };
                log.line(f);
                let was_tripped = node.sim().watchdog() == crate::actuator::Watchdog::Tripped;
                let verdict = node.on_frame(f);
                if let CommandVerdict::Resynchronised(_) = verdict {
                    persist_secoc(floor.as_ref(), &node);
                }
                if let CommandVerdict::Command(_) = verdict {
                    if was_tripped {
                        let t = node.sim().time();
                        notices.hand(format!("plant-emulator: commands resumed at t = {t:.3} s"));
                        resumed.push(t);
                    }
                    if awaiting {
                        round_trips.record(sent_at.elapsed());
                        awaiting = false;
                    }
                }
            }
        }
        for _ in 0..node.steps_per_cycle() {
            if let Some(t) = node.step_once() {
                let last = node.sim().actuators().last_command_at().unwrap_or(0.0);
                notices.hand(format!(
                    "plant-emulator: actuator watchdog tripped at t = {t:.3} s, last valid command at t = {last:.3} s (timeout {} ms)",
                    (node.sim().car().params().actuator.watchdog_timeout * 1e3).round()
                ));
                trips.push(t);
                let peak = node
                    .sim()
                    .actuators()
                    .forces()
                    .iter()
                    .fold(0.0f64, |m, f| m.max(f.abs()));
                events.push(WatchdogEvent {
                    last_command: last,
                    tripped: t,
                    force_at_trip_n: peak,
                    below_one_percent: None,
                });
                decaying = Some((events.len() - 1, peak));
            }
            if let Some((i, peak)) = decaying {
                let now = node
                    .sim()
                    .actuators()
                    .forces()
                    .iter()
                    .fold(0.0f64, |m, f| m.max(f.abs()));
                if now <= 0.01 * peak {
                    let t = node.sim().time();
                    notices.hand(format!("plant-emulator: actuator forces below 1 % of their value at the trip at t = {t:.3} s"));
                    events[i].below_one_percent = Some(t);
                    decaying = None;
                }
            }
        }
        if let Some(csv) = csv.as_mut() {
            csv.serialize(StateRow::of(node.sim()))?;
        }
        // At the cycle's end both files take whole lines, none older than FLUSH_EVERY: a
        // killed emulator leaves them valid up to its last 100 ms.
        if let (Some(out), Some(dir)) = (log.out.as_mut(), &config.out) {
            if out.due() {
                out.flush().map_err(write_error(&dir.join("can.log")))?;
            }
        }
        if let (Some(csv), Some(dir)) = (csv.as_mut(), &config.out) {
            if csv.get_ref().due() {
                csv.flush().map_err(write_error(&dir.join("states.csv")))?;
            }
        }
    }
    let status = node.status_frame(true);
    bus.send_together(&[status])?;
    log.line(&status);
    persist_secoc(floor.as_ref(), &node);
    if let Some(floor) = floor {
        floor.finish()?;
    }
    let Ok(()) = notices.finish();
    if let (Some(out), Some(dir)) = (log.out.take(), &config.out) {
        out.finish().map_err(write_error(&dir.join("can.log")))?;
    }
    if let (Some(csv), Some(dir)) = (csv.take(), &config.out) {
        let path = dir.join("states.csv");
        let lines = csv
            .into_inner()
            .map_err(|e| write_error(&path)(e.into_error()))?;
        lines.finish().map_err(write_error(&path))?;
    }
    let summary = RunSummary {
        bus: config.bus.to_string(),
        lockstep: config.lockstep,
        cycles: node.sim().steps()
            / ((1.0 / config.control_rate_hz / node.sim().dt())
                .round()
                .max(1.0) as u64),
        commands: node.commands_applied(),
        commands_rejected: node.commands_rejected(),
        watchdog_trips: trips,
        watchdog_events: events,
        commands_resumed: resumed,
        fifo_priority,
        armed,
        injected: config.inject.iter().map(|f| f.to_string()).collect(),
        injected_affected: wire.affected().to_vec(),
        secoc: node.secoc_counts().map(|counts| {
            suspension_dbc::AuthVerdict::ALL
                .iter()
                .map(|v| (v.as_str().replace('-', "_"), counts[v.index()]))
                .collect()
        }),
        round_trip: round_trips.figures(),
        round_trip_recorded: round_trips.recorded(),
        metrics: node.metrics(),
    };
    if let Some(dir) = &config.out {
        write_json(&dir.join("metrics.json"), &summary.metrics)?;
        write_json(&dir.join("emulator.json"), &summary)?;
    }
    Ok(summary)
}

/// Sends the late sets that are due, those due together in one write.
fn send_due(
    bus: &mut dyn canbus::Transport,
    late: &mut std::collections::VecDeque<(Instant, Vec<CanFrame>)>,
    log: &mut CanLog,
) -> Result<(), RunError> {
    let now = Instant::now();
    let mut due = Vec::new();
    while late.front().is_some_and(|(at, _)| *at <= now) {
        if let Some((_, frames)) = late.pop_front() {
            due.extend(frames);
        }
    }
    if !due.is_empty() {
        bus.send_together(&due)?;
        for f in &due {
            log.line(f);
        }
    }
    Ok(())
}

fn write_json(path: &Path, value: &impl Serialize) -> Result<(), RunError> {
    let text = serde_json::to_string_pretty(value).map_err(|e| RunError::Write {
        path: path.to_path_buf(),
        cause: e.into(),
    })?;
    std::fs::write(path, text + "\n").map_err(write_error(path))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_road_starts_on_arming_s_grid_at_its_first_point_not_yet_past() {
        let due = Instant::now();
        let period = Duration::from_millis(10);
        assert_eq!(first_on_grid(due, period, due), due);
        assert_eq!(first_on_grid(due, period, due - period), due);
        let ms = Duration::from_millis;
        assert_eq!(first_on_grid(due, period, due + ms(1)), due + ms(10));
        assert_eq!(first_on_grid(due, period, due + ms(10)), due + ms(10));
        assert_eq!(first_on_grid(due, period, due + ms(27)), due + ms(30));
    }
}
