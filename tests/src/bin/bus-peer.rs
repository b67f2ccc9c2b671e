//! bus-peer: sends, receives or echoes numbered frames on a bus and prints a JSON summary.

use std::io::Write;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use canbus::{BusSpec, Transport, UdpTransport};
use clap::{Parser, Subcommand};
use hil::numbered;

/// Sends, receives or echoes numbered CAN frames on a bus (vcan0, can0, udp:LOCAL,PEER).
#[derive(Parser, Debug)]
#[command(version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Send frames 0..COUNT, paced on absolute deadlines (or as fast as possible).
    Send {
        /// Bus to use.
        #[arg(long)]
        bus: BusSpec,
        /// Frames to send.
        #[arg(long)]
        count: u32,
        /// Frames per second; 0 sends as fast as the transport takes them.
        #[arg(long, default_value_t = 0.0)]
        rate: f64,
        /// After the main run, send this many more frames slowly, so the receiver sees where
        /// a flood ended.
        #[arg(long, default_value_t = 0)]
        tail: u32,
        /// Wait before the tail frames, ms.
        #[arg(long, default_value_t = 20)]
        tail_delay_ms: u64,
    },
    /// Receive numbered frames until COUNT arrived or the bus is idle; report order and loss.
    Recv {
        /// Bus to use.
        #[arg(long)]
        bus: BusSpec,
        /// Frames expected.
        #[arg(long)]
        count: u32,
        /// Give up after this long without a frame, ms.
        #[arg(long, default_value_t = 2000)]
        idle_ms: u64,
        /// UDP only: ask for this receive buffer size, bytes.
        #[arg(long)]
        rcvbuf: Option<usize>,
        /// Sleep this long after binding before reading, ms (lets a flood overrun the buffer).
        #[arg(long, default_value_t = 0)]
        start_delay_ms: u64,
    },
    /// Write every received frame straight back (the frame-latency anchor).
    Echo {
        /// Bus to use.
        #[arg(long)]
        bus: BusSpec,
        /// Stop after this long without a frame, ms.
        #[arg(long, default_value_t = 2000)]
        idle_ms: u64,
    },
}

fn open(bus: &BusSpec, rcvbuf: Option<usize>) -> Result<Box<dyn Transport>> {
    match (bus, rcvbuf) {
        (BusSpec::Udp(config), Some(bytes)) => {
            let mut config = *config;
            config.recv_buffer_bytes = Some(bytes);
            Ok(Box::new(UdpTransport::open(config)?))
        }
        (_, Some(_)) => bail!("--rcvbuf applies to udp: buses only"),
        (bus, None) => canbus::open(bus).with_context(|| format!("open {bus}")),
    }
}

fn say(line: &str) -> Result<()> {
    let mut out = std::io::stdout().lock();
    writeln!(out, "{line}")?;
    out.flush()?;
    Ok(())
}

fn send(bus: &BusSpec, count: u32, rate: f64, tail: u32, tail_delay: Duration) -> Result<()> {
    let mut transport = open(bus, None)?;
    let start = Instant::now();
    let period = (rate > 0.0).then(|| Duration::from_secs_f64(1.0 / rate));
    let mut refused = 0u64;
    for i in 0..count {
        if let Some(period) = period {
            let deadline = start + period * i;
            if let Some(wait) = deadline.checked_duration_since(Instant::now()) {
                std::thread::sleep(wait);
            }
        }
        // A flood may outrun the kernel's socket buffer; count and go on.
        if transport.send(&numbered::frame(i)).is_err() {
            refused += 1;
        }
    }
    transport.flush()?;
    let seconds = start.elapsed().as_secs_f64();
    std::thread::sleep(tail_delay);
    for i in count..count + tail {
        std::thread::sleep(Duration::from_millis(5));
        transport.send(&numbered::frame(i))?;
    }
    transport.flush()?;
    say(&serde_json::json!({
        "sent": count + tail, "refused": refused, "seconds": seconds,
    })
    .to_string())
}

fn recv(
    bus: &BusSpec,
    count: u32,
    idle: Duration,
    rcvbuf: Option<usize>,
    delay: Duration,
) -> Result<()> {
    let mut transport = open(bus, rcvbuf)?;
    say("ready")?;
    std::thread::sleep(delay);
    let mut received = 0u64;
    let mut next_expected = 0u32;
    let mut out_of_order = 0u64;
    let mut malformed = 0u64;
    let mut missing = 0u64;
    // Frames skipped before each in-order frame after the first: what a seq_no reader sees.
    let mut index_gaps: Vec<u32> = Vec::new();
    while received < u64::from(count) {
        let Some(r) = transport.recv_timeout(idle)? else {
            break;
        };
        let Some(frame) = r.frame() else { continue };
        match numbered::index_of(frame) {
            Some(i) if i >= next_expected => {
                missing += u64::from(i - next_expected);
                if received > 0 {
                    index_gaps.push(i - next_expected);
                }
                next_expected = i + 1;
            }
            Some(_) => out_of_order += 1,
            None => malformed += 1,
        }
        received += 1;
    }
    let stats = transport.stats();
    say(&serde_json::json!({
        "received": received,
        "missing": missing + u64::from(count.saturating_sub(next_expected)),
        "out_of_order": out_of_order,
        "malformed": malformed,
        "packets_lost": stats.packets_lost,
        "last_index": next_expected.checked_sub(1),
        "index_gaps": index_gaps,
    })
    .to_string())
}

fn echo(bus: &BusSpec, idle: Duration) -> Result<()> {
    let mut transport = open(bus, None)?;
    say("ready")?;
    let mut echoed = 0u64;
    while let Some(r) = transport.recv_timeout(idle)? {
        if let Some(frame) = r.frame() {
            transport.send(frame)?;
            transport.flush()?;
            echoed += 1;
        }
    }
    say(&serde_json::json!({ "echoed": echoed }).to_string())
}

fn try_main() -> Result<()> {
    match Cli::parse().command {
        Command::Send {
            bus,
            count,
            rate,
            tail,
            tail_delay_ms,
        } => send(
            &bus,
            count,
            rate,
            tail,
            Duration::from_millis(tail_delay_ms),
        ),
        Command::Recv {
            bus,
            count,
            idle_ms,
            rcvbuf,
            start_delay_ms,
        } => recv(
            &bus,
            count,
            Duration::from_millis(idle_ms),
            rcvbuf,
            Duration::from_millis(start_delay_ms),
        ),
        Command::Echo { bus, idle_ms } => echo(&bus, Duration::from_millis(idle_ms)),
    }
}

fn main() -> ExitCode {
    match try_main() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("bus-peer: {e:#}");
            ExitCode::FAILURE
        }
    }
}
