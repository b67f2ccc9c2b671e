//! The daemon runtime: a receive thread, the control loop, a telemetry thread, signals.
//!
//! The receive thread blocks on the bus and hands every frame, with its RX timestamp
//! (kernel SO_TIMESTAMPNS on SocketCAN, else the receive time; both CLOCK_REALTIME), to the
//! control thread through a bounded crossbeam channel. The control thread runs the
//! [`ControllerCore`] on absolute deadlines (or when a STATE set is complete, for lockstep)
//! and writes the COMMAND frames. Telemetry goes to its own thread through a bounded
//! channel that drops rather than blocks. SIGTERM/SIGINT stop after a final zero-force
//! command; SIGHUP reloads the law gains; SIGUSR1 logs the statistics.

pub mod clock;
pub mod phase;
pub mod realtime;
pub mod stats;

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, SystemTime};

use canbus::{BusError, BusEvent, BusSpec, CanFrame, Transport};
use crossbeam_channel::{Receiver, RecvTimeoutError, Sender, TrySendError};
use serde::{Deserialize, Serialize};
use suspension_dbc::e2e::E2eConfig;

use crate::config::{Config, ConfigError, Pacing, Settings};
use crate::controller::{ControllerCore, CoreConfig, DaemonState};
use crate::frames::{FaultKind, Verdict};
use crate::laws;
use phase::PhaseLock;
use stats::{percentiles, record, LoopStats, Percentiles};
use suspension_dbc::{FrameGroup, Message};

/// Why the daemon could not run.
#[derive(Debug, thiserror::Error)]
pub enum RuntimeError {
    /// Bad configuration.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// The bus would not open or failed.
    #[error(transparent)]
    Bus(#[from] BusError),
    /// The LQR design failed.
    #[error(transparent)]
    Law(#[from] laws::lqr::LqrDesignError),
    /// The latency histograms could not be made.
    #[error("latency histograms: {0}")]
    Stats(#[from] hdrhistogram::CreationError),
    /// A thread could not start.
    #[error("cannot start the {0} thread: {1}")]
    Thread(&'static str, std::io::Error),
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
    /// RX timestamp of the last STATE frame used to commands written, CLOCK_REALTIME.
    pub sensor_to_actuator: Percentiles,
    /// Missed deadlines.
    pub overruns: u64,
    /// Entries into failsafe.
    pub failsafe_entries: u64,
    /// Rejected frames and timeouts by kind.
    pub faults: std::collections::BTreeMap<String, u64>,
    /// Frames the receive thread dropped because the control thread lagged.
    pub rx_dropped: u64,
    /// Real-time options that could not be applied.
    pub realtime_warnings: Vec<String>,
}

#[derive(Debug, Clone, Copy)]
struct Stamped {
    event: BusEvent,
    stamp: SystemTime,
    /// Receive time on CLOCK_MONOTONIC, for phase alignment.
    mono_ns: u64,
}

enum Telemetry {
    State(DaemonState, u64),
    Overrun(u64),
    BusError(String),
    /// SENSOR-group frames are on the bus; this daemon reads the STATE group.
    SensorGroupSeen(u16),
    /// A real-time option a thread could not apply.
    Realtime(String),
}

fn receive_loop(
    mut rx: Box<dyn Transport>,
    out: Sender<Stamped>,
    stop: Arc<AtomicBool>,
    dropped: Arc<AtomicU64>,
    telemetry: Sender<Telemetry>,
) {
    let mut last_error = String::new();
    let mut sensor_group_seen = false;
    while !stop.load(Ordering::Relaxed) {
        match rx.recv_timeout(Duration::from_millis(50)) {
            Ok(Some(r)) => {
                if let (false, Some(frame)) = (sensor_group_seen, r.frame()) {
                    if let Ok(m) = Message::from_frame(frame) {
                        if m.spec().group == FrameGroup::Sensor {
                            sensor_group_seen = true;
                            let _ = telemetry.try_send(Telemetry::SensorGroupSeen(m.spec().id));
                        }
                    }
                }
                // Frames and error frames alike go to the loop: it counts and judges both.
                let stamped = Stamped {
                    event: r.event,
                    stamp: r.kernel_timestamp.unwrap_or_else(SystemTime::now),
                    mono_ns: clock::monotonic_ns(),
                };
                if let Err(TrySendError::Full(_)) = out.try_send(stamped) {
                    dropped.fetch_add(1, Ordering::Relaxed);
                }
            }
            Ok(None) => {}
            Err(e) => {
                let text = e.to_string();
                if text != last_error {
                    let _ = telemetry.try_send(Telemetry::BusError(text.clone()));
                    last_error = text;
                }
                std::thread::sleep(Duration::from_millis(10));
            }
        }
    }
}

fn telemetry_loop(events: Receiver<Telemetry>) {
    for event in events {
        match event {
            Telemetry::State(state, cycle) => tracing::info!(?state, cycle, "state"),
            Telemetry::Overrun(total) => {
                tracing::warn!(total, "control cycle overran its deadline")
            }
            Telemetry::BusError(e) => tracing::error!(error = %e, "bus receive"),
            Telemetry::Realtime(warning) => tracing::warn!("{warning}"),
            Telemetry::SensorGroupSeen(id) => tracing::warn!(
                id = format!("{id:#05x}"),
                "SENSOR-group frames on the bus: this suspd reads the STATE group (start the emulator with --measurements state)"
            ),
        }
    }
}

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

fn send_all(tx: &mut dyn Transport, frames: &[CanFrame]) -> Result<(), BusError> {
    for f in frames {
        tx.send(f)?;
    }
    tx.flush()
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
    let rx = canbus::open(spec)?;
    let mut tx = rx.try_clone()?;
    let law = laws::build(law_name, &config.laws, &config.vehicle, dt)?;
    let mut core = ControllerCore::new(law, core_config(config));

    let (frame_tx, frame_rx) = crossbeam_channel::bounded::<Stamped>(4096);
    let (telemetry_tx, telemetry_rx) = crossbeam_channel::bounded::<Telemetry>(256);
    let dropped = Arc::new(AtomicU64::new(0));
    let receiver = {
        let (stop, dropped, telemetry) = (
            Arc::clone(&signals.stop),
            Arc::clone(&dropped),
            telemetry_tx.clone(),
        );
        let priority = settings.realtime.fifo_priority;
        std::thread::Builder::new()
            .name("suspd-rx".into())
            .spawn(move || {
                // The receive thread is on the hot path too: the same SCHED_FIFO priority as
                // the control thread, or a set waits behind ordinary work under load.
                if let Some(p) = priority {
                    if let Err(e) = realtime::set_fifo_priority(p) {
                        let _ = telemetry.try_send(Telemetry::Realtime(format!(
                            "receive thread: SCHED_FIFO priority {p} not set: {e}"
                        )));
                    }
                }
                receive_loop(rx, frame_tx, stop, dropped, telemetry)
            })
            .map_err(|e| RuntimeError::Thread("receive", e))?
    };
    let telemetry = std::thread::Builder::new()
        .name("suspd-telemetry".into())
        .spawn(move || telemetry_loop(telemetry_rx))
        .map_err(|e| RuntimeError::Thread("telemetry", e))?;

    let warnings = realtime::apply(&settings.realtime);
    for w in &warnings {
        tracing::warn!("{w}");
    }
    tracing::info!(bus = %spec, controller = %law_name, rate_hz = rate, pacing = ?config.daemon.pacing, "running");
    on_ready();

    let mut stats = LoopStats::new()?;
    let mut set_stamp = SystemTime::now();
    let mut set_mono_ns = 0u64;
    // The fixed-rate schedule follows the STATE sets' phase, so a cycle runs just after
    // each set arrives instead of up to a period later.
    let period_ns = period_ns_of(rate);
    let sensor_wait_ns = (period_ns as f64 * config.daemon.sensor_wait) as u64;
    let mut phase = PhaseLock::new(period_ns, sensor_wait_ns, 25);
    let mut last_state = core.state();
    let mut deadline = clock::monotonic_ns() + period_ns;
    let handle =
        |stamped: Stamped, core: &mut ControllerCore, set_stamp: &mut (SystemTime, u64)| {
            if let Verdict::Complete(_) = core.on_event(&stamped.event) {
                *set_stamp = (stamped.stamp, stamped.mono_ns);
            }
        };
    let mut stamp = (set_stamp, set_mono_ns);
    while !signals.stop.load(Ordering::Relaxed) {
        let cycle_start = match config.daemon.pacing {
            Pacing::FixedRate => {
                clock::sleep_until_ns(deadline);
                let woke = clock::monotonic_ns();
                record(&mut stats.wake, woke.saturating_sub(deadline));
                while let Ok(stamped) = frame_rx.try_recv() {
                    handle(stamped, &mut core, &mut stamp);
                }
                woke
            }
            Pacing::FrameTriggered => {
                match frame_rx.recv_timeout(Duration::from_millis(100)) {
                    Ok(stamped) => handle(stamped, &mut core, &mut stamp),
                    Err(RecvTimeoutError::Timeout) => continue,
                    Err(RecvTimeoutError::Disconnected) => break,
                }
                while !core.has_fresh_set() {
                    match frame_rx.try_recv() {
                        Ok(stamped) => handle(stamped, &mut core, &mut stamp),
                        Err(_) => break,
                    }
                }
                if !core.has_fresh_set() {
                    continue;
                }
                clock::monotonic_ns()
            }
        };
        (set_stamp, set_mono_ns) = stamp;
        let out = core.cycle(dt);
        let mut result = send_all(tx.as_mut(), &out.command_frames);
        if let (Ok(()), Some(status)) = (&result, out.status_frames) {
            result = send_all(tx.as_mut(), &status);
        }
        if let Err(e) = result {
            let _ = telemetry_tx.try_send(Telemetry::BusError(e.to_string()));
        }
        record(
            &mut stats.compute,
            clock::monotonic_ns().saturating_sub(cycle_start),
        );
        if out.fresh {
            let age = SystemTime::now()
                .duration_since(set_stamp)
                .unwrap_or_default();
            record(&mut stats.sensor_to_actuator, age.as_nanos() as u64);
        }
        if out.state != last_state {
            let _ = telemetry_tx.try_send(Telemetry::State(out.state, core.cycles()));
            last_state = out.state;
        }
        if config.daemon.pacing == Pacing::FixedRate {
            let shift = if out.fresh {
                phase.observe(deadline, set_mono_ns)
            } else {
                0
            };
            deadline = deadline.saturating_add_signed(period_ns as i64 + shift);
            let now = clock::monotonic_ns();
            if now > deadline {
                // Missed: skip the cycles that passed instead of bursting to catch up.
                let missed = (now - deadline) / period_ns + 1;
                deadline += missed * period_ns;
                stats.overruns += 1;
                stats.skipped += missed;
                core.note_overrun();
                let _ = telemetry_tx.try_send(Telemetry::Overrun(stats.overruns));
            }
        }
        if signals.reload.swap(false, Ordering::Relaxed) {
            reload(&config_path, law_name, dt, &mut core);
        }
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
    let final_command = core.shutdown();
    if let Err(e) = send_all(tx.as_mut(), &final_command) {
        tracing::error!(error = %e, "final zero-force command not sent");
    }
    tracing::info!(cycles = core.cycles(), "stopped after a zero-force command");
    signals.stop.store(true, Ordering::Relaxed);
    let _ = receiver.join();
    drop(telemetry_tx);
    let _ = telemetry.join();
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
        sensor_to_actuator: percentiles(&stats.sensor_to_actuator),
        overruns: stats.overruns,
        failsafe_entries: core.failsafe_entries(),
        faults,
        rx_dropped: dropped.load(Ordering::Relaxed),
        realtime_warnings: warnings,
    })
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
                tracing::info!(path = %path.display(), "SIGHUP: law gains and vehicle reloaded");
            }
            Err(e) => tracing::error!(error = %e, "SIGHUP: reload refused"),
        },
        Err(e) => tracing::error!(error = %e, "SIGHUP: reload refused"),
    }
}
