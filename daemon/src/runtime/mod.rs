//! The daemon runtime: the control loop, a receive thread at a fixed rate, a telemetry
//! thread, signals.
//!
//! At a fixed rate the receive thread blocks on the bus and hands every frame, with its RX
//! timestamp (kernel SO_TIMESTAMPNS on SocketCAN, else the receive time; both
//! CLOCK_REALTIME), to the control thread through a bounded crossbeam channel, and the
//! control thread runs the [`ControllerCore`] on absolute deadlines. Frame-triggered, the
//! control thread reads the bus itself and runs a cycle as each set completes, or a period
//! after the last cycle when none has (so silence means failsafe in either pacing). Either
//! way it writes the COMMAND frames. Telemetry goes to its own thread through a bounded
//! channel that drops rather than blocks. SIGTERM/SIGINT stop after a final zero-force
//! command; SIGHUP reloads the law gains; SIGUSR1 logs the statistics.

pub mod clock;
pub mod estimate_writer;
pub mod memory;
pub mod notify;
pub mod outage;
pub mod phase;
pub mod realtime;
mod receive;
pub mod schedule;
pub mod stats;

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, SystemTime};

use canbus::{BusError, BusSpec};
use crossbeam_channel::Receiver;
use serde::{Deserialize, Serialize};
use suspension_dbc::e2e::E2eConfig;
use suspension_dbc::FrameGroup;

use crate::alloc_count;
use crate::config::{
    Config, ConfigError, Measurements, Pacing, Settings, StatePositions, LOCKSTEP_SILENCE_MS,
};
use crate::controller::{ControllerCore, CoreConfig, DaemonState, SpeedSource};
use crate::frames::{FaultKind, Verdict};
use crate::laws;
use crate::observer::innovation::Change;
use crate::observer::model::sensor;
use crate::relative_state::RelativeState;
use estimate_writer::{EstimateLogSummary, EstimateWriter};
use outage::{Direction, Outage, OutageEvent};
use receive::{receive_loop, BusReader, Stamped};
use schedule::{Clock, Monotonic, Schedule};
use stats::{
    log_bins, percentiles, record, recorded, ComputeSplit, LogBins, LoopStats, OverrunStreak,
    Percentiles, Recorded,
};

/// Why the daemon could not run.
#[derive(Debug, thiserror::Error)]
pub enum RuntimeError {
    /// Bad configuration.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// The bus would not open or failed.
    #[error(transparent)]
    Bus(#[from] BusError),
    /// The law cannot be made for this vehicle and these gains.
    #[error(transparent)]
    Law(#[from] laws::BuildError),
    /// The latency histograms could not be made.
    #[error("latency histograms: {0}")]
    Stats(hdrhistogram::CreationError),
    /// A thread could not start.
    #[error("cannot start the {0} thread: {1}")]
    Thread(&'static str, std::io::Error),
    /// Stopped by a signal while waiting for the bus (`daemon.wait_for_bus`).
    #[error("stopped while waiting for the bus")]
    StoppedWaitingForBus,
    /// The estimate log could not be created.
    #[error("--estimate-log {0}: {1}")]
    EstimateLog(PathBuf, std::io::Error),
    /// The SecOC freshness state file is corrupt or cannot be written.
    #[error(transparent)]
    Secoc(suspension_dbc::secoc::StateFileError),
}

// The cause is in the message, so it is not also a source: `{e:#}` would say it twice.
impl From<hdrhistogram::CreationError> for RuntimeError {
    fn from(e: hdrhistogram::CreationError) -> Self {
        RuntimeError::Stats(e)
    }
}

/// Signals the loop watches.
#[derive(Debug, Clone, Default)]
pub struct Signals {
    /// SIGTERM or SIGINT.
    pub stop: Arc<AtomicBool>,
    /// SIGHUP.
    pub reload: Arc<AtomicBool>,
    /// SIGUSR1.
    pub dump_stats: Arc<AtomicBool>,
}

impl Signals {
    /// Registers SIGTERM, SIGINT, SIGHUP and SIGUSR1.
    pub fn register() -> std::io::Result<Self> {
        use signal_hook::consts::{SIGHUP, SIGINT, SIGTERM, SIGUSR1};
        let s = Signals::default();
        signal_hook::flag::register(SIGTERM, Arc::clone(&s.stop))?;
        signal_hook::flag::register(SIGINT, Arc::clone(&s.stop))?;
        signal_hook::flag::register(SIGHUP, Arc::clone(&s.reload))?;
        signal_hook::flag::register(SIGUSR1, Arc::clone(&s.dump_stats))?;
        Ok(s)
    }
}

/// What the run did, for `--stats` and the bench's report.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Summary {
    /// Bus used.
    pub bus: String,
    /// Law.
    pub controller: String,
    /// Control cycles run.
    pub cycles: u64,
    /// Loop wake-up minus deadline, CLOCK_MONOTONIC.
    pub wake_up: Percentiles,
    /// Cycle start to commands written, CLOCK_MONOTONIC.
    pub compute: Percentiles,
    /// The compute time by part.
    pub compute_split: ComputeSplit<Percentiles>,
    /// RX timestamp of the last STATE frame used to commands written, CLOCK_REALTIME.
    pub sensor_to_actuator: Percentiles,
    /// Wake-up and sensor-to-actuator in doubling bins, for histograms.
    pub bins: LatencyBins,
    /// Every latency's buckets, so separate runs merge.
    pub recorded: RecordedLatency,
    /// Missed deadlines.
    pub overruns: u64,
    /// The most missed deadlines in a row.
    #[serde(default)]
    pub longest_overrun_streak: u64,
    /// Streaks of three or more missed deadlines, CLOCK_MONOTONIC (the first 256).
    #[serde(default)]
    pub long_overrun_streaks: Vec<OverrunStreak>,
    /// Long streaks past the first 256, counted only.
    #[serde(default)]
    pub long_overrun_streaks_not_kept: u64,
    /// Entries into failsafe.
    pub failsafe_entries: u64,
    /// Recoveries from failsafe to ACTIVE.
    #[serde(default)]
    pub failsafe_exits: u64,
    /// Rejected frames and timeouts by kind.
    pub faults: std::collections::BTreeMap<String, u64>,
    /// Frames the receive thread dropped because the control thread lagged.
    pub rx_dropped: u64,
    /// Spells when the bus refused COMMAND or status frames (a link down, say).
    pub send_outages: u64,
    /// Real-time options that could not be applied.
    pub realtime_warnings: Vec<String>,
    /// The real-time settings the control thread asked for.
    pub realtime: RealtimeReport,
    /// Heap allocations the control thread made in its loop, all cycles together (none
    /// when the counting allocator is not installed, as in a library user's process).
    pub control_thread_allocations: Option<u64>,
    /// Peak resident set size of the process at exit, bytes.
    pub peak_rss_bytes: Option<u64>,
    /// The observer's estimates, when `--estimate-log` asked for them.
    pub estimate_log: Option<EstimateLogSummary>,
}

/// The distributions of the two latencies a user compares.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct LatencyBins {
    /// Loop wake-up minus deadline.
    pub wake_up: LogBins,
    /// RX timestamp to commands written.
    pub sensor_to_actuator: LogBins,
}

/// A run's latencies bucket by bucket ([`stats::Recorded`]).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct RecordedLatency {
    /// Loop wake-up minus deadline.
    pub wake_up: Recorded,
    /// Cycle start to commands written.
    pub compute: Recorded,
    /// The compute time by part.
    pub compute_split: ComputeSplit<Recorded>,
    /// RX timestamp to commands written.
    pub sensor_to_actuator: Recorded,
}

/// The receive thread's SCHED_FIFO priority: one above the control thread's (at most 99).
/// A set that woke it while the control thread's timer was also due, as after a stall of
/// the CPU both share, is queued before the cycle looks; at equal priority the control
/// thread, woken first, ran first and found no set (1-4 % of cycles on an idle VM, 0.03 %
/// one above).
pub fn receive_priority(control: u8) -> u8 {
    control.saturating_add(1).min(99)
}

/// The real-time settings of a run.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct RealtimeReport {
    /// SCHED_FIFO priority the control thread runs at, when asked for and granted (the
    /// receive thread's own refusal, if any, is among the warnings).
    pub fifo_priority: Option<u8>,
    /// Whether mlockall was asked for.
    pub lock_memory: bool,
}

pub(crate) enum Telemetry {
    State(DaemonState, u64),
    Overrun(u64),
    /// The bus stopped or started again taking or giving frames.
    Outage(OutageEvent),
    /// SENSOR-group frames are on the bus; this daemon reads the STATE group.
    UnreadGroupSeen(u16, FrameGroup),
    /// A real-time option a thread could not apply.
    Realtime(String),
    /// The observer's innovation tests flagged (or cleared) a sensor.
    SensorTest(Change),
    /// The observer's speed now comes from here.
    Speed(SpeedSource),
    /// The interface came back after it went away, and the socket is bound to it again.
    Rebound,
}

/// Where the control thread takes its frames from.
enum Source {
    /// Fixed rate: the receive thread's queue.
    Queue {
        frames: Receiver<Stamped>,
        thread: std::thread::JoinHandle<()>,
    },
    /// Frame-triggered: the bus itself, read on the control thread.
    Direct(BusReader),
}

/// Frames handed to the core between two cycles.
struct Intake {
    /// The newest complete set: its RX timestamp, and its arrival on CLOCK_MONOTONIC.
    newest_set: (SystemTime, u64),
    /// Time spent decoding and checking them.
    receive_ns: u64,
}

impl Intake {
    fn new() -> Self {
        Self {
            newest_set: (SystemTime::now(), 0),
            receive_ns: 0,
        }
    }

    fn take(&mut self, stamped: Stamped, core: &mut ControllerCore, clock: &impl Clock) {
        let start = clock.now_ns();
        if let Verdict::Complete = core.on_event(&stamped.event) {
            self.newest_set = (stamped.stamp, stamped.mono_ns);
        }
        self.receive_ns += clock.now_ns().saturating_sub(start);
    }
}

fn telemetry_loop(events: Receiver<Telemetry>) {
    for event in events {
        match event {
            Telemetry::State(state, cycle) => tracing::info!(?state, cycle, "state"),
            Telemetry::Overrun(total) => {
                tracing::warn!(total, "control cycle overran its deadline")
            }
            Telemetry::Outage(OutageEvent::Started { direction, error }) => tracing::error!(
                %error,
                "{} failing: an outage (logged again when it ends)",
                direction.as_str()
            ),
            Telemetry::Outage(OutageEvent::Ended {
                direction,
                lasted_ms,
                failures,
            }) => tracing::warn!(
                lasted_ms,
                failures,
                "{} working again after the outage",
                direction.as_str()
            ),
            Telemetry::Realtime(warning) => tracing::warn!("{warning}"),
            Telemetry::SensorTest(Change::Flagged(i)) => tracing::warn!(
                sensor = sensor::NAMES[i],
                "sensor flagged by its innovation test: left out of the observer's update"
            ),
            Telemetry::SensorTest(Change::Frozen(i)) => tracing::warn!(
                sensor = sensor::NAMES[i],
                "sensor stuck (its reading frozen while the car moves): left out of the observer's update"
            ),
            Telemetry::SensorTest(Change::Inconsistent(i)) => tracing::warn!(
                sensor = sensor::NAMES[i],
                "sensor flagged by the kinematic parity test (it disagrees with the others' rigid-body relations): left out of the observer's update"
            ),
            Telemetry::SensorTest(Change::Cleared(i)) => tracing::info!(
                sensor = sensor::NAMES[i],
                "sensor cleared: used by the observer again"
            ),
            Telemetry::SensorTest(Change::None) => {}
            Telemetry::Speed(SpeedSource::Bus(speed)) => tracing::info!(
                speed,
                "VEHICLE_SPEED on the bus: what depends on the speed follows it (the observer's gains, the state path's road break)"
            ),
            Telemetry::Speed(SpeedSource::Fallback(speed)) => tracing::warn!(
                speed,
                "no VEHICLE_SPEED frame for 5 status periods: observer.fallback_speed is assumed"
            ),
            Telemetry::UnreadGroupSeen(id, FrameGroup::Sensor) => tracing::warn!(
                id = format!("{id:#05x}"),
                "SENSOR-group frames on the bus: this suspd reads the STATE group (start the emulator with --measurements state, or suspd with measurements = \"sensor\")"
            ),
            Telemetry::UnreadGroupSeen(id, _) => tracing::warn!(
                id = format!("{id:#05x}"),
                "STATE-group frames on the bus: this suspd reads the SENSOR group (start the emulator with --measurements sensor, or suspd with measurements = \"state\")"
            ),
            Telemetry::Rebound => {
                tracing::info!("the interface is back: bound to it again")
            }
        }
    }
}

/// Frames queued from the receive thread to the control thread: 170 ms of a 500 Hz bus
/// carrying seven frames a cycle, allocated once at start.
const FRAME_QUEUE: usize = 1024;

/// Stack of the receive and telemetry threads: ample for what they run, and small, since
/// locked memory holds a thread's whole stack.
const HOT_THREAD_STACK: usize = 256 * 1024;

fn period_ns_of(rate_hz: f64) -> u64 {
    (1e9 / rate_hz).round() as u64
}

fn core_config(config: &Config) -> CoreConfig {
    let d = &config.daemon;
    CoreConfig {
        sensor_timeout_cycles: d.sensor_timeout_cycles,
        recovery_cycles: d.recovery_cycles,
        status_period_cycles: ((d.status_period_ms / 1000.0 * d.control_rate_hz).round() as u32)
            .max(1),
        e2e: E2eConfig {
            max_delta: d.e2e_max_delta,
            resync_frames: d.e2e_resync_frames,
        },
    }
}

/// Runs the daemon until `signals.stop` is raised; `config_path` is re-read on SIGHUP.
/// `on_ready` is called once the bus is open and the loop is about to start.
pub fn run(
    settings: Settings,
    config_path: Option<PathBuf>,
    signals: Signals,
    on_ready: impl FnOnce(),
) -> Result<Summary, RuntimeError> {
    let config = &settings.file;
    let law_name = settings.law;
    let rate = config.daemon.control_rate_hz;
    let dt = 1.0 / rate;
    let spec: &BusSpec = &settings.bus;
    let rx = open_bus(spec, config.daemon.wait_for_bus, &signals)?;
    let mut tx = rx.try_clone()?;
    let law = laws::build(law_name, &config.laws, &config.vehicle, dt)?;
    let mut core = ControllerCore::new(law, core_config(config));
    if let Some(observer) = settings.observer.clone() {
        core = core.with_observer(observer);
    } else if config.daemon.state_positions == StatePositions::Relative {
        core = core.with_relative_state(RelativeState::new(&config.vehicle, &config.observer, dt));
    }
    if let Some(key) = settings.secoc_key.clone() {
        // Written and fsync'd before the first command carries it.
        let state = suspension_dbc::secoc::StateFile::new(&config.secoc.state_file);
        let trip = state.begin_trip().map_err(RuntimeError::Secoc)?;
        tracing::info!(trip, state_file = %config.secoc.state_file, "authenticated commands (SecOC), trip counter advanced");
        let signer = suspension_dbc::secoc::CommandSigner::new(key, trip);
        core = core.with_secoc(crate::secured_commands::SecuredCommandEncoder::new(signer));
    }
    let estimate_writer = match &settings.estimate_log {
        Some(path) => {
            let (writer, sink) = EstimateWriter::start(path)
                .map_err(|e| RuntimeError::EstimateLog(path.clone(), e))?;
            core.log_estimates(sink);
            Some(writer)
        }
        None => None,
    };

    // Pinned first: every thread started below inherits the CPU.
    let pin_warning = realtime::pin(&settings.realtime);
    let (telemetry_tx, telemetry_rx) = crossbeam_channel::bounded::<Telemetry>(256);
    let dropped = Arc::new(AtomicU64::new(0));
    let read_group = match config.daemon.measurements {
        Measurements::Sensor => FrameGroup::Sensor,
        Measurements::State => FrameGroup::State,
    };
    let reader = BusReader::new(rx, telemetry_tx.clone(), read_group);
    let mut source = match config.daemon.pacing {
        Pacing::FrameTriggered | Pacing::Lockstep => Source::Direct(reader),
        Pacing::FixedRate => {
            let (frame_tx, frames) = crossbeam_channel::bounded::<Stamped>(FRAME_QUEUE);
            let (stop, dropped, refused) = (
                Arc::clone(&signals.stop),
                Arc::clone(&dropped),
                telemetry_tx.clone(),
            );
            // The receive thread is on the hot path too: SCHED_FIFO, or a set waits behind
            // ordinary work under load.
            let priority = settings.realtime.fifo_priority.map(receive_priority);
            let thread = canbus::rt::spawn_hot(
                "suspd-rx",
                HOT_THREAD_STACK,
                priority,
                move |e| {
                    let _ = refused.try_send(Telemetry::Realtime(format!(
                        "receive thread: SCHED_FIFO priority {} not set: {e}",
                        priority.unwrap_or_default()
                    )));
                },
                move || receive_loop(reader, frame_tx, stop, dropped),
            )
            .map_err(|e| RuntimeError::Thread("receive", e))?;
            Source::Queue { frames, thread }
        }
    };
    let telemetry = std::thread::Builder::new()
        .name("suspd-telemetry".into())
        .stack_size(HOT_THREAD_STACK)
        .spawn(move || telemetry_loop(telemetry_rx))
        .map_err(|e| RuntimeError::Thread("telemetry", e))?;

    let mut warnings: Vec<String> = pin_warning.into_iter().collect();
    let applied = realtime::apply(&settings.realtime);
    warnings.extend(applied.warnings);
    for w in &warnings {
        tracing::warn!("{w}");
    }
    let (mut notifier, notify_warning) = notify::Notifier::from_env();
    if let Some(w) = notify_warning {
        tracing::warn!("{w}");
    }
    tracing::info!(bus = %spec, controller = %law_name, rate_hz = rate, pacing = ?config.daemon.pacing, watchdog_keep_alive = ?notifier.keep_alive(), "running");
    on_ready();
    notifier.ready();

    let mut stats = LoopStats::new()?;
    let clock = Monotonic;
    // The fixed-rate schedule follows the STATE sets' phase, so a cycle runs just after
    // each set arrives instead of up to a period later.
    let period_ns = period_ns_of(rate);
    let sensor_wait_ns = (period_ns as f64 * config.daemon.sensor_wait) as u64;
    let mut schedule = Schedule::new(clock.now_ns(), period_ns, sensor_wait_ns);
    let mut last_state = core.state();
    let mut intake = Intake::new();
    let mut last_cycle_ns = clock.now_ns();
    // Frame-triggered: periods without a set before a cycle runs without one.
    let silence_periods = match config.daemon.pacing {
        Pacing::Lockstep => (LOCKSTEP_SILENCE_MS * 1_000_000 / period_ns).max(1) as u32,
        _ => config.daemon.sensor_timeout_cycles,
    };
    let mut silent = false;
    let mut send_outage = Outage::new(Direction::Send);
    let allocations_before = alloc_count::thread_allocations();
    while !signals.stop.load(Ordering::Relaxed) {
        let cycle_start = match &mut source {
            Source::Queue { frames, .. } => {
                let (woke, late) = schedule.wait(&clock);
                record(&mut stats.wake, late);
                while let Ok(stamped) = frames.try_recv() {
                    intake.take(stamped, &mut core, &clock);
                }
                woke
            }
            Source::Direct(reader) => {
                // A cycle as each set completes; when none has for the silence allowed, a
                // cycle without one (failsafe), then one a period on suspd's own clock. A
                // lockstep peer pairs each command with its set, so a waiting lockstep suspd
                // (before the first set, after the road) sends nothing unasked.
                let waited_periods = if silent { 1 } else { silence_periods };
                let deadline = (config.daemon.pacing != Pacing::Lockstep
                    || core.state() != DaemonState::WaitingForSensors)
                    .then(|| {
                        last_cycle_ns + u64::from(waited_periods) * period_ns + sensor_wait_ns
                    });
                let now = loop {
                    let now = clock.now_ns();
                    if core.has_fresh_set() || deadline.is_some_and(|d| now >= d) {
                        break Some(now);
                    }
                    if signals.stop.load(Ordering::Relaxed) {
                        break None;
                    }
                    let wait = deadline.map_or(Duration::from_millis(100), |d| {
                        Duration::from_nanos(d - now)
                    });
                    if let Some(stamped) = reader.next(wait) {
                        intake.take(stamped, &mut core, &clock);
                        // A resynchronisation request is answered without waiting for a
                        // set: a lockstep peer asks before its first one.
                        if let Some(response) = core.take_sync_response() {
                            if let Err(e) = tx.send(&response) {
                                tracing::warn!(error = %e, "SECOC_SYNC_RESPONSE not sent");
                            }
                        }
                    }
                };
                let Some(now) = now else {
                    continue;
                };
                silent = !core.has_fresh_set();
                if silent {
                    core.note_silent_periods(waited_periods);
                }
                now
            }
        };
        last_cycle_ns = cycle_start;
        let (set_rx_stamp, set_mono_ns) = intake.newest_set;
        record(
            &mut stats.split.receive,
            std::mem::take(&mut intake.receive_ns),
        );
        let decided = clock.now_ns();
        let decision = core.decide(dt);
        let encoded = clock.now_ns();
        record(&mut stats.split.law, encoded.saturating_sub(decided));
        let out = core.emit(decision);
        let sending = clock.now_ns();
        record(&mut stats.split.encode, sending.saturating_sub(encoded));
        // An answer to the actuators' resynchronisation request goes first: they refuse the
        // command until they have it.
        let answered = out
            .sync_response
            .and_then(|response| tx.send(&response).err());
        let commands_sent = tx.send_together_counted(&out.command_frames);
        // The commands are out: the figures stop here, before the status frames.
        let sent = clock.now_ns();
        if out.fresh {
            let age = SystemTime::now()
                .duration_since(set_rx_stamp)
                .unwrap_or_default();
            record(&mut stats.sensor_to_actuator, age.as_nanos() as u64);
        }
        record(&mut stats.split.send, sent.saturating_sub(sending));
        record(&mut stats.compute, sent.saturating_sub(cycle_start));
        // A frame that did not go out takes its E2E counter back.
        let failure = match (commands_sent, out.status_frames) {
            (Ok(()), Some(status)) => tx.send_together_counted(&status).err().map(|(n, e)| {
                core.status_not_sent(status.len() - n);
                e
            }),
            (Ok(()), None) => answered,
            (Err((n, e)), status) => {
                core.commands_not_sent(out.command_frames.len() - n);
                if let Some(status) = status {
                    core.status_not_sent(status.len());
                }
                Some(e)
            }
        };
        let outage_event = match failure {
            Some(e) => send_outage.failed(sent, &e),
            None => send_outage.worked(sent),
        };
        if let Some(event) = outage_event {
            let _ = telemetry_tx.try_send(Telemetry::Outage(event));
        }
        if let Some(source) = core.take_speed_change() {
            let _ = telemetry_tx.try_send(Telemetry::Speed(source));
        }
        let change = core.take_observer_change();
        if change != Change::None {
            let _ = telemetry_tx.try_send(Telemetry::SensorTest(change));
        }
        if out.state != last_state {
            let _ = telemetry_tx.try_send(Telemetry::State(out.state, core.cycles()));
            last_state = out.state;
        }
        if config.daemon.pacing == Pacing::FixedRate {
            let arrival = out.fresh.then_some(set_mono_ns);
            let now = clock.now_ns();
            if let Some(overrun) = schedule.advance(now, arrival) {
                // Missed: the periods that passed are skipped, not burst through.
                stats.overrun(overrun.skipped, cycle_start, now);
                core.note_overrun();
                let _ = telemetry_tx.try_send(Telemetry::Overrun(stats.overruns));
            } else {
                stats.on_time();
            }
        }
        if signals.reload.swap(false, Ordering::Relaxed) {
            reload(&config_path, law_name, dt, &mut core);
        }
        notifier.cycle(clock.now_ns());
        if signals.dump_stats.swap(false, Ordering::Relaxed) {
            tracing::info!(
                cycles = core.cycles(),
                overruns = stats.overruns,
                wake_p99_us = percentiles(&stats.wake).p99_us,
                s2a_p99_us = percentiles(&stats.sensor_to_actuator).p99_us,
                "statistics"
            );
        }
    }
    stats.finish();
    let allocations = allocations_before
        .zip(alloc_count::thread_allocations())
        .map(|(before, after)| after - before);
    notifier.stopping();
    let final_command = core.shutdown();
    if let Err(e) = tx.send_together(&final_command) {
        tracing::error!(error = %e, "final zero-force command not sent");
    }
    tracing::info!(cycles = core.cycles(), "stopped after a zero-force command");
    signals.stop.store(true, Ordering::Relaxed);
    // Every telemetry sender goes before the telemetry thread is joined: the reader too.
    match source {
        Source::Queue { thread, frames } => {
            drop(frames);
            let _ = thread.join();
        }
        Source::Direct(reader) => drop(reader),
    }
    drop(telemetry_tx);
    let _ = telemetry.join();
    let estimate_log = match (estimate_writer, core.take_estimate_sink()) {
        (Some(writer), Some(sink)) => {
            let summary = writer.finish(sink);
            if summary.dropped > 0 || summary.error.is_some() {
                tracing::warn!(
                    path = %summary.path.display(),
                    rows = summary.rows,
                    dropped = summary.dropped,
                    error = summary.error.as_deref().unwrap_or(""),
                    "the estimate log is not whole"
                );
            }
            Some(summary)
        }
        _ => None,
    };
    let faults = FaultKind::ALL
        .iter()
        .map(|k| (format!("{k:?}"), core.faults().get(*k)))
        .collect();
    Ok(Summary {
        bus: spec.to_string(),
        controller: law_name.to_string(),
        cycles: core.cycles(),
        wake_up: percentiles(&stats.wake),
        compute: percentiles(&stats.compute),
        compute_split: stats.split.percentiles(),
        bins: LatencyBins {
            wake_up: log_bins(&stats.wake),
            sensor_to_actuator: log_bins(&stats.sensor_to_actuator),
        },
        sensor_to_actuator: percentiles(&stats.sensor_to_actuator),
        recorded: RecordedLatency {
            wake_up: recorded(&stats.wake),
            compute: recorded(&stats.compute),
            compute_split: stats.split.recorded(),
            sensor_to_actuator: recorded(&stats.sensor_to_actuator),
        },
        overruns: stats.overruns,
        longest_overrun_streak: stats.longest_overrun_streak,
        long_overrun_streaks: stats.long_streaks.clone(),
        long_overrun_streaks_not_kept: stats.long_streaks_not_kept,
        failsafe_entries: core.failsafe_entries(),
        failsafe_exits: core.failsafe_exits(),
        faults,
        rx_dropped: dropped.load(Ordering::Relaxed),
        send_outages: send_outage.count(),
        realtime_warnings: warnings,
        realtime: RealtimeReport {
            fifo_priority: applied.fifo_priority,
            lock_memory: settings.realtime.lock_memory,
        },
        control_thread_allocations: allocations,
        peak_rss_bytes: memory::peak_rss_bytes(),
        estimate_log,
    })
}

/// How often a missing or down interface is looked at again.
const BUS_WAIT_POLL: Duration = Duration::from_millis(100);

/// The bus, up. An interface missing or down is an error, or with `wait` a wait (said once,
/// and again when it ends) until it is there and up, or a stop signal.
fn open_bus(
    spec: &BusSpec,
    wait: bool,
    signals: &Signals,
) -> Result<Box<dyn canbus::Transport>, RuntimeError> {
    let mut waiting_since: Option<std::time::Instant> = None;
    loop {
        match canbus::open_up(spec) {
            Ok(bus) => {
                if let Some(since) = waiting_since {
                    tracing::info!(
                        bus = %spec,
                        waited_s = since.elapsed().as_secs_f64(),
                        "the bus is there and up"
                    );
                }
                return Ok(bus);
            }
            Err(e @ (BusError::NoSuchInterface { .. } | BusError::LinkDown { .. })) if wait => {
                if waiting_since.is_none() {
                    tracing::warn!(error = %e, "waiting for the bus (daemon.wait_for_bus)");
                    waiting_since = Some(std::time::Instant::now());
                }
                if signals.stop.load(Ordering::Relaxed) {
                    return Err(RuntimeError::StoppedWaitingForBus);
                }
                std::thread::sleep(BUS_WAIT_POLL);
            }
            Err(e) => return Err(e.into()),
        }
    }
}

fn reload(path: &Option<PathBuf>, law: laws::LawName, dt: f64, core: &mut ControllerCore) {
    let Some(path) = path else {
        tracing::warn!("SIGHUP: no config file to reload");
        return;
    };
    match Config::from_file(path).and_then(Config::check) {
        Ok(fresh) => match laws::build(law, &fresh.file.laws, &fresh.file.vehicle, dt) {
            Ok(new_law) => {
                core.replace_law(new_law);
                // The observer the check designed from the new file (its estimate restarts).
                if let (Some(observer), true) = (fresh.observer, core.observer().is_some()) {
                    core.replace_observer(observer);
                }
                tracing::info!(path = %path.display(), "SIGHUP: law gains, vehicle and observer reloaded");
            }
            Err(e) => tracing::error!(error = %e, "SIGHUP: reload refused"),
        },
        Err(e) => tracing::error!(error = %e, "SIGHUP: reload refused"),
    }
}
