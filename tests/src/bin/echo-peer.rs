//! echo-peer: the latency anchor in suspd's place. It reads STATE frames and, the moment a
//! set of four is in, writes a zero-force COMMAND pair: no decode, no checks, no law, one
//! thread. What suspd adds on top of this is suspd's own cost.

use std::io::Write;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, SystemTime};

use anyhow::{Context, Result};
use canbus::BusSpec;
use clap::Parser;
use hil::echo::EchoSummary;
use suspd::frames::CommandEncoder;
use suspd::runtime::stats::{histogram, log_bins, percentiles, record, recorded};
use suspd::Command;
use suspension_dbc::{FrameGroup, Message};

/// Answers every STATE set with a zero-force command at once; prints a JSON summary.
#[derive(Parser, Debug)]
#[command(version, about)]
struct Cli {
    /// Bus: vcan0, can0, or udp:LOCAL_ADDR:PORT,PEER_ADDR:PORT.
    #[arg(long)]
    bus: BusSpec,
    /// SCHED_FIFO priority (1..=99); refused, it is a warning and the peer runs on.
    #[arg(long, value_parser = clap::value_parser!(u8).range(1..=99))]
    priority: Option<u8>,
    /// Pin the peer to this CPU.
    #[arg(long, value_name = "CPU")]
    cpu: Option<usize>,
    /// Stop after this long without a frame, ms (or on SIGTERM).
    #[arg(long, default_value_t = 5000)]
    idle_ms: u64,
    /// Write the summary here instead of to stdout.
    #[arg(long, value_name = "FILE")]
    stats: Option<std::path::PathBuf>,
}

fn try_main() -> Result<()> {
    let cli = Cli::parse();
    let stop = Arc::new(AtomicBool::new(false));
    signal_hook::flag::register(signal_hook::consts::SIGTERM, Arc::clone(&stop))?;
    signal_hook::flag::register(signal_hook::consts::SIGINT, Arc::clone(&stop))?;
    if let Some(cpu) = cli.cpu {
        if let Err(e) = canbus::rt::pin_to_cpu(cpu) {
            eprintln!("echo-peer: warning: CPU affinity {cpu} not set ({e})");
        }
    }
    let fifo_priority = cli
        .priority
        .and_then(|p| match canbus::rt::set_fifo_priority(p) {
            Ok(()) => Some(p),
            Err(e) => {
                eprintln!("echo-peer: warning: SCHED_FIFO priority {p} not set ({e})");
                None
            }
        });
    // Memory locked as suspd's is, so neither pays page faults the other does not.
    if let Err(e) = nix::sys::mman::mlockall(
        nix::sys::mman::MlockAllFlags::MCL_CURRENT | nix::sys::mman::MlockAllFlags::MCL_FUTURE,
    ) {
        eprintln!("echo-peer: warning: mlockall failed ({})", e.desc());
    }
    let mut bus = canbus::open(&cli.bus).with_context(|| format!("open {}", cli.bus))?;
    let mut encoder = CommandEncoder::new();
    let mut latency = histogram()?;
    let mut seen = 0u8;
    let mut answered = 0u64;
    let mut idle = Duration::ZERO;
    let mut stdout = std::io::stdout();
    writeln!(stdout, "ready").and_then(|()| stdout.flush())?;
    while !stop.load(Ordering::Relaxed) && idle < Duration::from_millis(cli.idle_ms) {
        let received = match bus.recv_timeout(Duration::from_millis(50)) {
            // SIGTERM interrupts the wait: the stop flag ends the loop.
            Err(_) if stop.load(Ordering::Relaxed) => break,
            other => other?,
        };
        let Some(r) = received else {
            idle += Duration::from_millis(50);
            continue;
        };
        // Stamped on receipt, as suspd's receive thread does.
        let stamp = r.kernel_timestamp.unwrap_or_else(SystemTime::now);
        idle = Duration::ZERO;
        let Some(frame) = r.frame() else { continue };
        let Ok(m) = Message::from_frame(frame) else {
            continue;
        };
        if m.spec().group != FrameGroup::State {
            continue;
        }
        seen |= 1 << (m.spec().id & 3);
        if seen != 0b1111 {
            continue;
        }
        seen = 0;
        bus.send_together(&encoder.encode(&Command::ZERO_FORCE))?;
        let age = SystemTime::now().duration_since(stamp).unwrap_or_default();
        record(&mut latency, age.as_nanos() as u64);
        answered += 1;
    }
    let summary = EchoSummary {
        bus: cli.bus.to_string(),
        fifo_priority,
        sets_answered: answered,
        sensor_to_actuator: percentiles(&latency),
        sensor_to_actuator_bins: log_bins(&latency),
        sensor_to_actuator_recorded: recorded(&latency),
    };
    let json = serde_json::to_string_pretty(&summary)? + "\n";
    match &cli.stats {
        Some(path) => std::fs::write(path, json)
            .with_context(|| format!("cannot write {}", path.display()))?,
        // A reader that has gone (a closed pipe) is an error, not a panic.
        None => std::io::stdout()
            .write_all(json.as_bytes())
            .context("cannot write the summary to stdout")?,
    }
    Ok(())
}

fn main() -> ExitCode {
    match try_main() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("echo-peer: {e:#}");
            ExitCode::FAILURE
        }
    }
}
