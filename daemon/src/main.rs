//! suspd: the active suspension controller daemon.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::Parser;
use suspd::alloc_count::CountingAllocator;
use suspd::config::{Config, LogFormat, Measurements, Pacing, Settings};
use suspd::runtime::{run, RuntimeError, Signals};

// Counts each thread's allocations, so the run reports the control thread's.
#[global_allocator]
static ALLOCATOR: CountingAllocator = CountingAllocator;

/// Active suspension controller: reads the chassis' STATE frames, or its SENSOR frames
/// through a state observer, from a CAN bus, runs a control law at a fixed rate and writes
/// actuator COMMAND frames.
#[derive(Parser, Debug)]
#[command(version, about)]
struct Cli {
    /// Configuration file (TOML; every key optional, see the README's config reference).
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// Bus: vcan0, can0, or udp:LOCAL_ADDR:PORT,PEER_ADDR:PORT (overrides daemon.bus).
    #[arg(long)]
    bus: Option<String>,
    /// Control law (overrides daemon.controller): passive, semi-active, skyhook, pid,
    /// smc-sat, smc-tanh, lqr, anfsmc (the paper's), anfsmc-fixed, anfsmc-eq, anfsmc-eq-fixed.
    #[arg(long)]
    controller: Option<String>,
    /// Control rate, Hz (overrides daemon.control_rate_hz).
    #[arg(long)]
    rate: Option<f64>,
    /// Run a cycle when each set is complete instead of on a fixed rate; silence still
    /// means failsafe after daemon.sensor_timeout_cycles periods.
    #[arg(long, conflicts_with = "lockstep")]
    frame_triggered: bool,
    /// Frame-triggered for a peer that waits for each command (`plant-emulator run
    /// --lockstep`): failsafe only after 1 s of silence, since the car waits for suspd.
    #[arg(long)]
    lockstep: bool,
    /// Measurement frames the laws run from (overrides daemon.measurements, default
    /// `sensor`): `sensor` (ride heights, hub accelerometers, body IMU and seat sensors
    /// through the observer) or `state` (the car's full state, a lab oracle).
    #[arg(long, value_name = "GROUP", value_parser = ["state", "sensor"])]
    measurements: Option<String>,
    /// Log as JSON lines.
    #[arg(long)]
    log_json: bool,
    /// Write the run's statistics (latency, faults) as JSON here on exit.
    #[arg(long, value_name = "FILE")]
    stats: Option<PathBuf>,
    /// Write the observer's estimate of every sensor set here as CSV (step, status, the
    /// sixteen states); sensor path only. Rows the writer could not keep up with are
    /// counted in the statistics, never waited for.
    #[arg(long, value_name = "FILE")]
    estimate_log: Option<PathBuf>,
    /// SCHED_FIFO priority (1..=99) of the control thread, the receive thread one above (overrides
    /// realtime.priority; 0 leaves the default scheduler). Needs CAP_SYS_NICE or an rtprio
    /// limit; refused, it is a warning and the daemon runs on.
    #[arg(long, value_name = "N", conflicts_with = "no_rt")]
    priority: Option<u8>,
    /// Lock all memory with mlockall (overrides realtime.lock_memory).
    #[arg(long, conflicts_with = "no_rt")]
    lock_memory: bool,
    /// Pin the daemon's threads to this CPU (overrides realtime.cpu).
    #[arg(long, value_name = "CPU")]
    cpu: Option<usize>,
    /// No real-time priority and no locked memory, whatever the configuration says.
    #[arg(long)]
    no_rt: bool,
    /// Authenticated commands (overrides secoc.enabled): SUSP_CMD_AUTH, CAN FD, with a
    /// freshness value and a truncated AES-128-CMAC, in place of the plain COMMAND frames.
    #[arg(long)]
    secoc: bool,
    /// The SecOC command key file (overrides secoc.key_file): 16 bytes or 32 hex digits,
    /// owned by the user suspd runs as, mode 0600.
    #[arg(long, value_name = "FILE")]
    secoc_key: Option<PathBuf>,
    /// The SecOC freshness state file (overrides secoc.state_file): the trip counter,
    /// advanced and fsync'd before use at every start.
    #[arg(long, value_name = "FILE")]
    secoc_state: Option<PathBuf>,
    /// Check the configuration (and with SecOC the key file) and exit.
    #[arg(long)]
    check: bool,
}

fn init_logging(settings: &Settings) -> Result<()> {
    use tracing_subscriber::filter::Targets;
    use tracing_subscriber::prelude::*;
    let spec = std::env::var("SUSPD_LOG").unwrap_or_else(|_| settings.file.log.filter.clone());
    let filter: Targets = spec
        .parse()
        .with_context(|| format!("log filter {spec:?}"))?;
    let registry = tracing_subscriber::registry().with(filter);
    if settings.log_format == LogFormat::Json {
        registry
            .with(
                tracing_subscriber::fmt::layer()
                    .json()
                    .with_writer(std::io::stderr),
            )
            .init();
    } else {
        registry
            .with(
                tracing_subscriber::fmt::layer()
                    .with_ansi(false)
                    .with_writer(std::io::stderr),
            )
            .init();
    }
    Ok(())
}

fn try_main() -> Result<()> {
    let cli = Cli::parse();
    let mut config = match &cli.config {
        Some(path) => Config::from_file(path)?,
        None => Config::default(),
    };
    if let Some(bus) = &cli.bus {
        config.daemon.bus = bus.clone();
    }
    if let Some(law) = &cli.controller {
        config.daemon.controller = law.clone();
    }
    if let Some(rate) = cli.rate {
        config.daemon.control_rate_hz = rate;
    }
    if cli.frame_triggered {
        config.daemon.pacing = Pacing::FrameTriggered;
    }
    if cli.lockstep {
        config.daemon.pacing = Pacing::Lockstep;
    }
    match cli.measurements.as_deref() {
        Some("sensor") => config.daemon.measurements = Measurements::Sensor,
        Some(_) => config.daemon.measurements = Measurements::State,
        None => {}
    }
    if let Some(priority) = cli.priority {
        config.realtime.priority = priority;
    }
    if let Some(cpu) = cli.cpu {
        config.realtime.cpu = Some(cpu);
    }
    if cli.lock_memory {
        config.realtime.lock_memory = true;
    }
    if cli.no_rt {
        config.realtime.priority = 0;
        config.realtime.lock_memory = false;
    }
    if cli.log_json {
        config.log.format = "json".into();
    }
    if cli.secoc {
        config.secoc.enabled = true;
    }
    if let Some(path) = &cli.secoc_key {
        config.secoc.key_file = path.display().to_string();
    }
    if let Some(path) = &cli.secoc_state {
        config.secoc.state_file = path.display().to_string();
    }
    let mut settings = config.check()?;
    settings.load_secoc_key()?;
    if cli.estimate_log.is_some() && settings.observer.is_none() {
        anyhow::bail!(
            "--estimate-log: the STATE group has no estimate to log (run with --measurements sensor)"
        );
    }
    settings.estimate_log = cli.estimate_log.clone();
    if cli.check {
        println!("config ok");
        return Ok(());
    }
    init_logging(&settings)?;
    let signals = Signals::register().context("cannot register signal handlers")?;
    // The bench and service managers wait for this line on stdout.
    let summary = match run(settings, cli.config.clone(), signals, || println!("ready")) {
        Err(RuntimeError::StoppedWaitingForBus) => {
            tracing::info!("stopped while waiting for the bus");
            return Ok(());
        }
        other => other?,
    };
    if let Some(path) = &cli.stats {
        let json = serde_json::to_string_pretty(&summary)?;
        std::fs::write(path, json + "\n")
            .with_context(|| format!("cannot write {}", path.display()))?;
    }
    Ok(())
}

fn main() -> ExitCode {
    match try_main() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("suspd: {e:#}");
            ExitCode::FAILURE
        }
    }
}
