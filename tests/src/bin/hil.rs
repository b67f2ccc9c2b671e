//! hil: the bench. `compare` runs every law on one road and writes Table I, JSON, plots and
//! a robustness table.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Mutex;

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use hil::compare::{
    robustness, robustness_markdown, run_all, run_without_seat_controller, sensor_state_markdown,
    table_json, table_markdown, Bench, LawResult, Provenance,
};
use hil::latency::LatencySpec;
use hil::load::{CpuHog, Load};
use hil::plot::{line_plot, Series};
use hil::progress::Progress;
use hil::realtime::RealtimePlan;
use plant_emulator::road::RoadSpec;
use suspd::config::Measurements;
use suspd::laws::LawName;

/// The hardware-in-the-loop bench for suspd and plant-emulator.
#[derive(Parser, Debug)]
#[command(version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Run every control law on the same road and car (in-process lockstep over real frames)
    /// and write DIR/table1.md, DIR/table1.json, DIR/robustness.md and SVG plots.
    Compare(CompareArgs),
    /// The HIL demo: start the real suspd and plant-emulator binaries as two processes on one
    /// bus (vcan0 when it is up, else CAN over UDP on loopback), drive the road, stop both,
    /// print metrics and latency, write DIR/report.json, the CAN log, the CSV and plots.
    Run(RunArgs),
    /// Latency on one bus, machine, period, policy and priority, in turn: cyclictest (beside
    /// the emulator driving an echo peer), the echo peer in suspd's place, suspd
    /// frame-triggered, suspd at its fixed rate; writes DIR/latency.json, latency.md and
    /// SVG histograms. Installs rt-tests (and stress-ng for --load cpu) when missing and root.
    Latency(LatencyArgs),
    /// Tune a law's gains on the training set (never on a road or car Table I or the
    /// validation tables report): writes DIR/LAW.toml, loadable with `hil compare --laws`,
    /// and DIR/LAW.json, the record. `--shard K/N` runs one slice; `hil tune merge DIR...`
    /// joins the slices.
    Tune(TuneArgs),
    /// What online adaptation is worth, on the validation set: each adaptive law against its
    /// fixed twin, and with every learning rate scaled by each factor; writes
    /// DIR/adaptation.md and DIR/adaptation.json.
    Adaptation(AdaptationArgs),
    /// Comfort against road holding on two validation roads: every law on its shipped gains
    /// and an LQR weight sweep; writes DIR/pareto.svg, pareto.md and pareto.json with the
    /// best trade-off found against the paper's reductions at tyre load ≤ 1.05 × passive.
    Pareto(ParetoArgs),
    /// Table I's laws (anfsmc, anfsmc-eq, lqr, skyhook, semi-active) on every validation case
    /// against the paper's reductions and passive's road holding; writes DIR/validation.md
    /// and DIR/validation.json.
    Validation(ValidationArgs),
    /// A long real-time run (the sensor path) on a random ISO 8608 road with random wire
    /// faults from `hil run --inject`'s kinds, both processes' RSS sampled once a second;
    /// writes DIR/soak.json (the schedule, each suspd counter against the frames its faults
    /// touched, failsafe entries and exits, overruns and their long streaks, watchdog trips,
    /// RSS, the host's stalls as a SCHED_FIFO probe saw them) and DIR/rss.svg beside `hil
    /// run`'s files. Fails when a fault went uncounted, RSS grew 1 MB after warm-up, more
    /// than two overruns came in a row with no host stall to explain them, or the host was
    /// stalled over 2 % of the run.
    Soak(SoakArgs),
}

#[derive(clap::Args, Debug)]
struct SoakArgs {
    /// Length of the road, s.
    #[arg(long, default_value_t = 1800.0)]
    duration: f64,
    /// Seed of the road and of the fault schedule.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Control law.
    #[arg(long, default_value = "anfsmc-eq")]
    controller: LawName,
    /// vcan0, can0, udp (loopback) or udp:LOCAL,PEER for suspd's side; default: vcan0 if up, else udp.
    #[arg(long)]
    bus: Option<String>,
    /// Output directory.
    #[arg(long, default_value = "out/soak")]
    out: PathBuf,
    /// Run both processes at the default scheduler.
    #[arg(long)]
    no_rt: bool,
}

#[derive(clap::Args, Debug)]
struct ValidationArgs {
    /// `sensor`: the laws run from the car's sensors through the observer; `state`: from
    /// its true state (the lab oracle).
    #[arg(long, value_parser = ["sensor", "state"], default_value = "sensor")]
    measurements: String,
    /// The observer's settings: a suspd config file, whose `[observer]` table is used
    /// (default: suspd's defaults).
    #[arg(long, value_name = "FILE")]
    observer: Option<PathBuf>,
    /// Output directory.
    #[arg(long, default_value = "out/validation")]
    out: PathBuf,
}

#[derive(clap::Args, Debug)]
struct ParetoArgs {
    /// `sensor`: the laws run from the car's sensors through the observer; `state`: from
    /// its true state (the lab oracle).
    #[arg(long, value_parser = ["sensor", "state"], default_value = "sensor")]
    measurements: String,
    /// Output directory.
    #[arg(long, default_value = "out/pareto")]
    out: PathBuf,
}

#[derive(clap::Args, Debug)]
struct AdaptationArgs {
    /// Learning-rate factors (comma-separated) the adaptive laws run at.
    #[arg(long, value_delimiter = ',', default_values_t = hil::adaptation::DEFAULT_SCALES)]
    scales: Vec<f64>,
    /// `sensor`: the laws run from the car's sensors through the observer; `state`: from
    /// its true state (the lab oracle).
    #[arg(long, value_parser = ["sensor", "state"], default_value = "sensor")]
    measurements: String,
    /// Output directory.
    #[arg(long, default_value = "out/adaptation")]
    out: PathBuf,
}

#[derive(clap::Args, Debug)]
#[command(args_conflicts_with_subcommands = true)]
struct TuneArgs {
    #[command(subcommand)]
    merge: Option<TuneCommand>,
    /// The law to tune (passive has no gains).
    #[arg(long)]
    law: Option<LawName>,
    /// Candidates scored in all, each one run of the law on every case of the set (on the
    /// training set about 5 s a candidate on two cores).
    #[arg(long, default_value_t = 360)]
    budget: usize,
    /// Independent starts the budget is split over (default: one per 100 candidates).
    #[arg(long)]
    starts: Option<usize>,
    /// `train`: 24 runs of 20 s a candidate; `test`: 2 runs of 2 s, for tests.
    #[arg(long, value_enum, default_value_t = hil::tune::sets::TuningSet::Train)]
    set: hil::tune::sets::TuningSet,
    /// Seed of the starts' random streams.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Run only slice K of N of the starts (K from 1); merge the slices with `hil tune merge`.
    #[arg(long, value_name = "K/N")]
    shard: Option<hil::tune::Shard>,
    /// `sensor`: the laws run from the car's sensors through the observer; `state`: from
    /// its true state (the lab oracle).
    #[arg(long, value_parser = ["sensor", "state"], default_value = "sensor")]
    measurements: String,
    /// Output directory.
    #[arg(long, default_value = "out/tune")]
    out: PathBuf,
}

#[derive(Subcommand, Debug)]
enum TuneCommand {
    /// Join the shard records (`LAW.shard-K-of-N.json`) in these directories into LAW.toml
    /// and LAW.json, as the unsharded tuning would have written them.
    Merge {
        /// Directories holding the shard records.
        #[arg(required = true)]
        dirs: Vec<PathBuf>,
        /// Output directory (default: the first directory).
        #[arg(long)]
        out: Option<PathBuf>,
    },
}

#[derive(clap::Args, Debug)]
struct LatencyArgs {
    /// vcan0, can0, udp (loopback) or udp:LOCAL,PEER; default: vcan0 if up, else udp.
    #[arg(long)]
    bus: Option<String>,
    /// Control rate (and cyclictest's rate), Hz.
    #[arg(long, default_value_t = 500.0)]
    rate: f64,
    /// Length of each of the four stages, s.
    #[arg(long, default_value_t = 30.0)]
    duration: f64,
    /// The stages take turns in slices of about this many seconds (a slice of each, then
    /// the next), so all four sample the same stretches of a shared machine's time; each
    /// stage's figures merge its slices. At least 1.
    #[arg(long, default_value_t = 1.0)]
    slice: f64,
    /// `cpu`: a CPU hog (stress-ng) on every core at the default scheduler throughout.
    #[arg(long, value_enum, default_value_t = Load::Off)]
    load: Load,
    /// Output directory.
    #[arg(long, default_value = "out/latency")]
    out: PathBuf,
    /// Every process at the default scheduler (by default SCHED_FIFO where permitted).
    #[arg(long)]
    no_rt: bool,
}

#[derive(clap::Args, Debug)]
struct RunArgs {
    /// Control law (default anfsmc-eq, the ANFSMC network on an equivalent control; anfsmc is
    /// the paper's law as printed; both on gains `hil tune` found on the training set)
    #[arg(long, default_value = "anfsmc-eq")]
    controller: LawName,
    #[command(flatten)]
    drive: DriveArgs,
    /// Wait for each command before stepping (as fast as the two processes go).
    #[arg(long)]
    lockstep: bool,
    /// `sensor`: the emulator publishes its sensors (noise on) and suspd runs its observer
    /// (what a car has); `state`: it publishes the car's full state and suspd's laws read
    /// it (a lab oracle).
    #[arg(long, value_parser = ["sensor", "state"], default_value = "sensor")]
    measurements: String,
    /// vcan0, can0, udp (loopback) or udp:LOCAL,PEER for suspd's side; default: vcan0 if up, else udp.
    #[arg(long)]
    bus: Option<String>,
    /// Output directory.
    #[arg(long, default_value = "out/run")]
    out: PathBuf,
    /// Run both processes at the default scheduler (by default their hot threads run at
    /// SCHED_FIFO where permitted, memory locked).
    #[arg(long)]
    no_rt: bool,
    /// `cpu`: a CPU hog (stress-ng, installed when missing and root) on every core at the
    /// default scheduler for the whole run.
    #[arg(long, value_enum, default_value_t = Load::Off)]
    load: Load,
    /// With `--measurements sensor`: a sensor fault the emulator injects,
    /// SENSOR:KIND@START[+DURATION] (repeatable; as `plant-emulator run --sensor-fault`),
    /// e.g. `ride_fr:stuck@3`. Sensors: ride_fl..ride_rr, hub_fl..hub_rr, body_accel,
    /// pitch_rate, roll_rate, seat_accel, seat_deflection; kinds: stuck, bias, gain, missing.
    #[arg(long, value_name = "FAULT")]
    sensor_fault: Vec<plant_emulator::sensor_faults::SensorFault>,
    /// Real time: a fault on the wire the emulator injects, KIND@START[+DURATION][:ARG]
    /// (repeatable; as `plant-emulator run --inject`): drop[:FRAME], bad-crc, stuck-counter,
    /// counter-jump, out-of-range, wrong-length, flood[:FRAMES_PER_S], delay:MS[:EVERY_MS],
    /// burst[:N], duplicate; e.g. `delay@0:5:50`. The report lists each beside what suspd
    /// counted.
    #[arg(long, value_name = "FAULT", conflicts_with = "lockstep")]
    inject: Vec<plant_emulator::wire_faults::WireFault>,
    /// suspd's configuration file (as `suspd --config`), e.g. a longer
    /// `daemon.sensor_timeout_cycles` for a bridged bus; bus, law, measurements, pacing and
    /// real time are this command's and override it.
    #[arg(long, value_name = "FILE")]
    suspd_config: Option<PathBuf>,
    /// Authenticated commands: suspd sends SUSP_CMD_AUTH (CAN FD, freshness value, truncated
    /// AES-128-CMAC) and the actuators accept nothing else. A key is made for the run
    /// (OUT/secoc.key, mode 0600) unless OUT has one, with each side's freshness state file
    /// beside it (a later run into OUT goes on with both sides' trip counters); the report
    /// counts the actuators' verdicts. CAN FD needs vcan0 with mtu 72.
    #[arg(long)]
    secoc: bool,
    /// Control rate, Hz: suspd's loop and the emulator's sensor sets (default: suspd's, 500;
    /// a slower machine, such as an emulated VM, may need 100).
    #[arg(long)]
    rate: Option<f64>,
}

#[derive(clap::Args, Debug)]
struct DriveArgs {
    /// paper-bumps, iso8608:A..H, sine:HZ:AMP, sweep:F0:F1:AMP, step:HEIGHT[:AT], csv:PATH.
    #[arg(long, default_value = "paper-bumps")]
    road: RoadSpec,
    /// Forward speed, m/s.
    #[arg(long, default_value_t = 20.0)]
    speed: f64,
    /// Random-road seed.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Run length, s (default: 24 s for paper-bumps, 60 s for iso8608, 10 s otherwise).
    #[arg(long)]
    duration: Option<f64>,
}

#[derive(clap::Args, Debug)]
struct CompareArgs {
    #[command(flatten)]
    drive: DriveArgs,
    /// Output directory (created if missing).
    #[arg(long, default_value = "out/compare")]
    out: PathBuf,
    /// Skip the robustness runs.
    #[arg(long)]
    no_robustness: bool,
    /// Law gains: the laws' tables as `hil tune` writes them (`[anfsmc]`, `[lqr]`; in suspd's
    /// config they sit under `[laws]`); what the file leaves out keeps the shipped gains.
    #[arg(long, value_name = "FILE")]
    laws: Option<PathBuf>,
    /// The plant's car (TOML, as `plant-emulator params` prints); default: built-in car.
    #[arg(long, value_name = "FILE")]
    car: Option<PathBuf>,
    /// The observer's settings: a suspd config file, whose `[observer]` table is used
    /// (default: suspd's defaults).
    #[arg(long, value_name = "FILE")]
    observer: Option<PathBuf>,
    /// `sensor`: the laws run from the car's sensors through the observer (what a car has,
    /// and what the shipped gains were tuned on); `state`: from its true state (the lab
    /// oracle); `both`: both, table1.json from the sensors and table1-state.json from the
    /// state, and table1.md shows both with the gap per figure.
    #[arg(long, value_parser = ["sensor", "state", "both"], default_value = "sensor")]
    measurements: String,
    /// From the state: `relative` gives the laws the body's positions relative to the
    /// road's slow mean, high-passed at the observer's corner (what they get from the
    /// sensors); `absolute` the plant's own, which no observer can give.
    #[arg(long, value_parser = ["relative", "absolute"], default_value = "relative")]
    state_positions: String,
    /// Only these laws (comma-separated; passive is always run as the reference).
    #[arg(long, value_delimiter = ',')]
    controllers: Vec<LawName>,
}

fn write(path: &Path, text: &str) -> Result<()> {
    std::fs::write(path, text).with_context(|| format!("cannot write {}", path.display()))
}

fn plots(dir: &Path, results: &[LawResult]) -> Result<()> {
    let shown: Vec<&LawResult> = results
        .iter()
        .filter(|r| {
            matches!(
                r.law,
                LawName::Passive | LawName::SemiActive | LawName::Anfsmc | LawName::AnfsmcEq
            )
        })
        .collect();
    type Pick = fn(&hil::lockstep::Trace) -> &[f64];
    let outputs: [(&str, &str, Pick); 4] = [
        ("seat", "seat displacement (m)", |t| &t.seat),
        ("heave", "body heave (m)", |t| &t.heave),
        ("pitch", "pitch angle (rad)", |t| &t.pitch),
        ("roll", "roll angle (rad)", |t| &t.roll),
    ];
    for (name, axis, pick) in outputs {
        let series: Vec<Series<'_>> = shown
            .iter()
            .map(|r| Series {
                label: r.law.as_str(),
                x: &r.trace.time,
                y: pick(&r.trace),
            })
            .collect();
        let svg = line_plot(
            &format!("{name}: passive, semi-active, ANFSMC and ANFSMC-EQ"),
            "time (s)",
            axis,
            &series,
        );
        write(&dir.join(format!("{name}.svg")), &svg)?;
    }
    Ok(())
}

/// `--measurements`, which clap has already checked is `sensor` or `state`.
fn measurements_named(name: &str) -> suspd::config::Measurements {
    match name {
        "state" => suspd::config::Measurements::State,
        _ => suspd::config::Measurements::Sensor,
    }
}

fn compare(args: &CompareArgs) -> Result<()> {
    let DriveArgs {
        road,
        speed,
        seed,
        duration,
    } = &args.drive;
    let (out, speed) = (args.out.as_path(), *speed);
    let mut bench = Bench::new(road.clone(), speed, *seed, *duration)?;
    if let Some(path) = &args.car {
        bench.car = plant_emulator::CarParams::from_file(path)?;
    }
    if let Some(path) = &args.observer {
        bench.observer = observer_from(path)?;
    }
    if args.state_positions == "absolute" {
        bench.state_positions = suspd::config::StatePositions::Absolute;
    }
    if let Some(path) = &args.laws {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("cannot read {}", path.display()))?;
        let table: toml::Table = toml::from_str(&text)
            .map_err(|e| anyhow::anyhow!("{}: {}", path.display(), e.message()))?;
        bench.laws = suspd::laws::LawConfig::from_toml_table(table)
            .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    }
    anyhow::ensure!(
        speed.is_finite() && speed > 0.0,
        "--speed {speed} must be above zero"
    );
    anyhow::ensure!(bench.drive.duration > 0.0, "--duration must be above zero");
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    let controllers = &args.controllers;
    let with_robustness = !args.no_robustness;
    let mut chosen: Vec<LawName> = LawName::ALL
        .iter()
        .copied()
        .filter(|l| controllers.is_empty() || *l == LawName::Passive || controllers.contains(l))
        .collect();
    chosen.dedup();
    let passes = match args.measurements.as_str() {
        "both" => vec![Measurements::Sensor, Measurements::State],
        other => vec![measurements_named(other)],
    };
    // Each law once as it is and once with the seat actuator off (Table I's "woc"), on
    // each pass.
    let total = 2.0 * (chosen.len() * passes.len()) as f64;
    let mut progress = Progress::on_stderr();
    let name = road.to_string();
    let provenance = Provenance::of(&bench, args.laws.as_deref());
    if let Some(warning) = provenance.warning() {
        eprintln!("hil compare: {warning}");
    }
    let mut tables = Vec::new();
    for (pass, measurements) in passes.iter().enumerate() {
        bench.measurements = *measurements;
        let offset = (2 * pass * chosen.len()) as f64;
        let results = run_all(&bench, &chosen, |law, done, f| {
            progress.update(law.as_str(), (offset + done as f64 + f) / total)
        })?;
        let offset = offset + chosen.len() as f64;
        let woc = run_without_seat_controller(&bench, &results, |law, done, f| {
            progress.update(
                &format!("{law}, seat actuator off"),
                (offset + done as f64 + f) / total,
            )
        })?;
        let md = table_markdown(&name, &bench, &provenance, &results, &woc);
        let json =
            serde_json::to_string_pretty(&table_json(&name, &bench, &provenance, &results, &woc))?;
        let file = match (passes.len(), measurements) {
            (2, Measurements::State) => "table1-state.json",
            _ => "table1.json",
        };
        write(&out.join(file), &(json + "\n"))?;
        tables.push((results, md));
    }
    let mut md = String::new();
    if let [(sensor, sensor_md), (state, state_md)] = &tables[..] {
        md += sensor_md;
        md += "\n";
        md += &sensor_state_markdown(sensor, state);
        md += state_md;
    } else if let [(_, only)] = &tables[..] {
        md += only;
    }
    write(&out.join("table1.md"), &md)?;
    bench.measurements = passes[0];
    let results = &tables[0].0;
    plots(out, results)?;
    progress.finish();
    if with_robustness {
        eprintln!("robustness on changed cars");
        let mut md = String::new();
        for law in [LawName::Anfsmc, LawName::AnfsmcEq] {
            let rows = robustness(&bench, law)?;
            md += &robustness_markdown(&name, law, &rows);
            md += "\n";
        }
        write(&out.join("robustness.md"), &md)?;
    }
    println!(
        "wrote {}/table1.md, table1.json{}, seat/heave/pitch/roll.svg{}",
        out.display(),
        if passes.len() == 2 {
            ", table1-state.json"
        } else {
            ""
        },
        if with_robustness {
            ", robustness.md"
        } else {
            ""
        }
    );
    Ok(())
}

fn hil_run(args: &RunArgs) -> Result<()> {
    if !args.sensor_fault.is_empty() && args.measurements != "sensor" {
        return Err(anyhow::anyhow!(
            "--sensor-fault needs --measurements sensor (the STATE group has no sensors)"
        ));
    }
    let spec = hil::hil_run::HilRun {
        controller: args.controller.as_str().to_string(),
        road: args.drive.road.to_string(),
        speed: args.drive.speed,
        seed: args.drive.seed,
        duration: args.drive.duration,
        lockstep: args.lockstep,
        frame_triggered: false,
        measurements: args.measurements.clone(),
        rate_hz: args.rate,
        sensor_faults: args.sensor_fault.iter().map(|f| f.to_string()).collect(),
        inject: args.inject.iter().map(|f| f.to_string()).collect(),
        suspd_config: args.suspd_config.clone(),
        secoc: args.secoc,
        bus: args.bus.clone(),
        out: args.out.clone(),
        bin_dir: hil::hil_run::sibling_binaries()?,
        realtime: if args.no_rt {
            RealtimePlan::off("--no-rt")
        } else {
            RealtimePlan::where_permitted()
        },
    };
    let bus = hil::hil_run::choose_bus(args.bus.as_deref())?;
    let described = bus.2.clone();
    let duration = args.drive.road.duration(args.drive.duration)?;
    eprintln!(
        "hil: {} on {} over `{}`, {} ({described})",
        args.controller,
        args.drive.road,
        args.out.display(),
        if args.lockstep {
            "lockstep"
        } else {
            "real time"
        }
    );
    eprintln!("hil: {}", spec.realtime.note);
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))?;
    let _hog = CpuHog::start(args.load, &args.out)?;
    if args.load == Load::Cpu {
        eprintln!("hil: CPU hog: stress-ng on every core at the default scheduler");
    }
    let mut progress = Progress::on_stderr();
    let report = hil::hil_run::run(&spec, bus, |running| {
        let elapsed = running.elapsed_s;
        if !args.lockstep && duration > 0.0 {
            progress.update(
                &format!("{elapsed:.1} s of {duration:.0} s"),
                elapsed / duration,
            );
        }
    })?;
    progress.finish();
    plots_from_csv(&args.out)?;
    let m = &report.metrics;
    println!(
        "{} on {} ({}), {} in {:.1} s",
        args.controller, args.drive.road, report.bus, report.mode, report.wall_seconds
    );
    println!(
        "{:<6} {:>10} {:>10} {:>10}",
        "", "peak", "RMS disp", "RMS acc"
    );
    for (o, v) in [
        ("seat", &m.seat),
        ("heave", &m.heave),
        ("pitch", &m.pitch),
        ("roll", &m.roll),
    ] {
        println!(
            "{o:<6} {:>10.4} {:>10.4} {:>10.4}",
            v.peak_disp, v.rms_disp, v.rms_acc
        );
    }
    println!(
        "travel peak {:.4} m, peak force {:.0} N, seat Wk RMS {:.4} m/s²",
        m.travel_peak, m.force_peak, m.seat_wk_rms
    );
    let l = &report.latency;
    let show = |name: &str, v: &suspd::runtime::stats::Percentiles| {
        println!(
            "{name:<22} p50 {:>8.1} µs  p99 {:>8.1} µs  max {:>8.1} µs",
            v.p50_us, v.p99_us, v.max_us
        );
    };
    if !args.lockstep {
        show("loop wake-up", &l.wake_up);
    }
    show("sensor-to-actuator", &l.sensor_to_actuator);
    let f = &report.faults;
    println!(
        "on the road: overruns {}, failsafe entries {}, watchdog trips {}",
        f.overruns,
        f.failsafe_entries,
        f.watchdog_trips_s.len()
    );
    if !f.injected.is_empty() {
        let counted: Vec<String> = f
            .rejected_by_kind
            .iter()
            .filter(|(_, n)| **n > 0)
            .map(|(kind, n)| format!("{kind} {n}"))
            .collect();
        println!(
            "injected on the wire: {}; suspd counted: {}",
            f.injected.join(", "),
            if counted.is_empty() {
                "nothing".to_string()
            } else {
                counted.join(", ")
            }
        );
    }
    if let Some(before) = &f.before_the_road {
        println!(
            "before it: suspd steadily active after {:.2} s (overruns {}, failsafe entries {})",
            before.armed_after_s, before.overruns, before.failsafe_entries
        );
    }
    if spec.measurements == "sensor" && report.estimation.is_none() {
        println!(
            "observer error: not scored, the drive is no longer than the filter's {} s start-up",
            hil::estimation::SCORED_FROM_S
        );
    }
    if let Some(e) = &report.estimation {
        let share = |name: &str| {
            e.states
                .iter()
                .find(|s| s.state == name)
                .map_or(f64::NAN, |s| s.percent_of_passive)
        };
        println!(
            "observer error, % of the passive car's RMS: heave rate {:.1}, pitch rate {:.1}, roll rate {:.1}, seat rate {:.1}; heave {:.0}, pitch {:.0}, roll {:.0}, seat {:.0}",
            share("heave_rate"),
            share("pitch_rate"),
            share("roll_rate"),
            share("seat_rate"),
            share("heave"),
            share("pitch"),
            share("roll"),
            share("seat"),
        );
        let d = e.deflection_rms_error_m.map(|m| m * 1e3);
        println!(
            "deflection error RMS FL {:.2} FR {:.2} RL {:.2} RR {:.2} mm ({} estimate rows, {} dropped)",
            d[0], d[1], d[2], d[3], e.rows, e.dropped
        );
    }
    println!(
        "wrote {}/report.json, can.log, states.csv{}, seat/heave/pitch/roll.svg",
        args.out.display(),
        if spec.measurements == "sensor" {
            ", estimates.csv"
        } else {
            ""
        }
    );
    Ok(())
}

fn latency(args: &LatencyArgs) -> Result<()> {
    let spec = LatencySpec {
        bus: args.bus.clone(),
        rate_hz: args.rate,
        duration_s: args.duration,
        slice_s: args.slice,
        load: args.load,
        out: args.out.clone(),
        realtime: if args.no_rt {
            RealtimePlan::off("--no-rt")
        } else {
            RealtimePlan::where_permitted()
        },
        bin_dir: hil::hil_run::sibling_binaries()?,
    };
    eprintln!("hil: {}", spec.realtime.note);
    let report = hil::latency::run(&spec, |line| eprintln!("hil latency: {line}"))?;
    print!("{}", hil::latency_markdown::markdown(&report));
    println!(
        "wrote {}/latency.json, latency.md and the *-wake-up.svg, *-sensor-to-actuator.svg histograms",
        args.out.display()
    );
    Ok(())
}

/// Plots of this run's motion from its states.csv.
fn plots_from_csv(dir: &Path) -> Result<()> {
    let path = dir.join("states.csv");
    let rows = plant_emulator::states_csv::read(&path)
        .with_context(|| format!("cannot read {}", path.display()))?;
    let column = |f: fn(&plant_emulator::states_csv::StateRow) -> f64| -> Vec<f64> {
        rows.iter().map(f).collect()
    };
    let t = column(|r| r.t);
    let columns = [
        column(|r| r.seat),
        column(|r| r.heave),
        column(|r| r.pitch),
        column(|r| r.roll),
    ];
    for ((name, axis), y) in [
        ("seat", "seat displacement (m)"),
        ("heave", "body heave (m)"),
        ("pitch", "pitch angle (rad)"),
        ("roll", "roll angle (rad)"),
    ]
    .into_iter()
    .zip(&columns)
    {
        let series = [Series {
            label: "this run",
            x: &t,
            y,
        }];
        write(
            &dir.join(format!("{name}.svg")),
            &line_plot(&format!("{name} over time"), "time (s)", axis, &series),
        )?;
    }
    Ok(())
}

/// The `[observer]` table of the suspd config file at `path`, checked.
fn observer_from(path: &Path) -> Result<suspd::observer::ObserverConfig> {
    let observer = suspd::config::Config::from_file(path)?.observer;
    observer
        .check()
        .map_err(|(key, value, rule)| suspd::observer::ObserverError::Invalid { key, value, rule })
        .with_context(|| path.display().to_string())?;
    Ok(observer)
}

fn validation(args: &ValidationArgs) -> Result<()> {
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))?;
    eprintln!("hil validation: Table I's laws on every validation case");
    let measurements = measurements_named(&args.measurements);
    let observer = match &args.observer {
        Some(path) => observer_from(path)?,
        None => suspd::observer::ObserverConfig::default(),
    };
    let rows = hil::validation::table(
        &hil::tune::sets::validation(),
        &suspd::laws::LawConfig::default(),
        &observer,
        measurements,
    )
    .map_err(|e| anyhow::anyhow!(e))?;
    write(
        &args.out.join("validation.md"),
        &hil::validation::markdown(&rows, measurements),
    )?;
    let json = serde_json::to_string_pretty(&rows)?;
    write(&args.out.join("validation.json"), &(json + "\n"))?;
    println!(
        "wrote {}/validation.md, validation.json",
        args.out.display()
    );
    Ok(())
}

fn pareto(args: &ParetoArgs) -> Result<()> {
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))?;
    eprintln!("hil pareto: every law and an LQR sweep on two validation roads");
    let front = hil::pareto::front(
        &hil::pareto::roads(),
        &suspd::laws::LawConfig::default(),
        measurements_named(&args.measurements),
    )
    .map_err(|e| anyhow::anyhow!(e))?;
    write(&args.out.join("pareto.svg"), &front.svg())?;
    let md = front.markdown();
    write(&args.out.join("pareto.md"), &md)?;
    let json = serde_json::to_string_pretty(&front)?;
    write(&args.out.join("pareto.json"), &(json + "\n"))?;
    if let Some(last) = md.lines().last() {
        println!("{last}");
    }
    println!(
        "wrote {}/pareto.svg, pareto.md, pareto.json",
        args.out.display()
    );
    Ok(())
}

fn adaptation(args: &AdaptationArgs) -> Result<()> {
    use hil::adaptation::study;
    for &f in &args.scales {
        anyhow::ensure!(
            f.is_finite() && f >= 0.0,
            "--scales: {f} is not a factor (at least 0)"
        );
    }
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))?;
    let cases = hil::tune::sets::validation();
    let progress = Mutex::new(Progress::on_stderr());
    let result = study(
        &cases,
        &args.scales,
        &suspd::laws::LawConfig::default(),
        measurements_named(&args.measurements),
        |done, total| {
            if let Ok(mut p) = progress.lock() {
                p.update(&format!("{done}/{total} runs"), done as f64 / total as f64);
            }
        },
    )
    .map_err(|e| anyhow::anyhow!(e))?;
    if let Ok(p) = progress.lock() {
        p.finish();
    }
    write(&args.out.join("adaptation.md"), &result.markdown())?;
    let json = serde_json::to_string_pretty(&result)?;
    write(&args.out.join("adaptation.json"), &(json + "\n"))?;
    for (adaptive, _) in hil::adaptation::PAIRS {
        println!(
            "{adaptive}: holds on every validation case at rate factors {:?}",
            result.factors_that_hold(adaptive)
        );
    }
    println!(
        "wrote {}/adaptation.md, adaptation.json",
        args.out.display()
    );
    Ok(())
}

fn tune(args: &TuneArgs) -> Result<()> {
    use hil::tune::{self, TuneSpec};
    if let Some(TuneCommand::Merge { dirs, out }) = &args.merge {
        let records = tune::read_shards(dirs)?;
        let mut laws: Vec<LawName> = Vec::new();
        for r in &records {
            if !laws.contains(&r.spec.law) {
                laws.push(r.spec.law);
            }
        }
        let out = out.as_ref().unwrap_or(&dirs[0]);
        for law in laws {
            let shards: Vec<_> = records
                .iter()
                .filter(|r| r.spec.law == law)
                .cloned()
                .collect();
            let merged = tune::merge(&shards)?;
            for path in tune::write_record(out, &merged)? {
                println!("wrote {}", path.display());
            }
        }
        return Ok(());
    }
    let law = args
        .law
        .ok_or_else(|| anyhow::anyhow!("--law is required (or `hil tune merge DIR...`)"))?;
    let measurements = measurements_named(&args.measurements);
    let spec = TuneSpec {
        law,
        budget: args.budget,
        starts: args.starts.unwrap_or(TuneSpec::default_starts(args.budget)),
        set: args.set,
        seed: args.seed,
        measurements,
    };
    let started = std::time::Instant::now();
    let progress = std::sync::Mutex::new(Progress::on_stderr());
    let record = tune::tune(&spec, args.shard, |done, total, best| {
        if let Ok(mut p) = progress.lock() {
            p.update(
                &format!("{law}: {done}/{total} candidates, best {best:.4}"),
                done as f64 / total.max(1) as f64,
            );
        }
    })?;
    if let Ok(p) = progress.lock() {
        p.finish();
    }
    match &record.best {
        Some(best) => eprintln!(
            "{law}: best objective {:.4} (start {}) after {} candidates in {:.0} s",
            best.objective,
            best.start,
            record.starts.iter().map(|s| s.evaluations).sum::<usize>(),
            started.elapsed().as_secs_f64()
        ),
        None => eprintln!("{law}: no candidate could be scored"),
    }
    for path in tune::write_record(&args.out, &record)? {
        println!("wrote {}", path.display());
    }
    Ok(())
}

fn soak(args: &SoakArgs) -> Result<()> {
    if !(args.duration.is_finite() && args.duration >= 10.0) {
        anyhow::bail!(
            "--duration {}: a soak needs at least 10 s of road",
            args.duration
        );
    }
    let spec = hil::soak::SoakSpec {
        duration_s: args.duration,
        seed: args.seed,
        controller: args.controller.as_str().to_string(),
        bus: args.bus.clone(),
        out: args.out.clone(),
        bin_dir: hil::hil_run::sibling_binaries()?,
        realtime: if args.no_rt {
            RealtimePlan::off("--no-rt")
        } else {
            RealtimePlan::where_permitted()
        },
    };
    let plan = hil::soak::plan(args.duration, args.seed);
    eprintln!(
        "hil: soak of {:.0} s on {} at {} m/s, {} wire faults, into `{}`",
        args.duration,
        plan.road,
        plan.speed,
        plan.faults.len(),
        args.out.display()
    );
    eprintln!("hil: {}", spec.realtime.note);
    let mut progress = Progress::on_stderr();
    let soak = hil::soak::soak(&spec, |elapsed| {
        progress.update(
            &format!("{elapsed:.0} s of {:.0} s", args.duration),
            elapsed / args.duration,
        )
    })?;
    progress.finish();
    println!(
        "failsafe: {} entries, {} exits; overruns: {} (at most {} in a row); watchdog trips: {}",
        soak.failsafe_entries,
        soak.failsafe_exits,
        soak.overruns,
        soak.longest_overrun_streak,
        soak.watchdog_trips_s.len()
    );
    let host = &soak.host_stalls;
    println!(
        "host stalls (a probe on CPU {:?} at {}): {} over 1 ms, {:.3} % of the run, longest {:.1} ms; streaks over {} overruns: {} with a host stall, {} without",
        host.cpus,
        host.fifo_priority
            .map_or_else(|| "the default scheduler".to_string(), |p| format!("SCHED_FIFO {p}")),
        host.stalls.len(),
        soak.host_stalled_share * 100.0,
        host.longest_ns() as f64 * 1e-6,
        hil::soak::OVERRUN_STREAK_LIMIT,
        soak.long_streaks.iter().filter(|s| s.host_stall_ms.is_some()).count(),
        soak.long_streaks.iter().filter(|s| s.host_stall_ms.is_none()).count()
    );
    for c in &soak.counters {
        println!(
            "{}: counted {} (at least {}) for {} faults touching {} frames",
            c.counter,
            c.counted,
            c.least,
            c.faults.len(),
            c.affected
        );
    }
    println!(
        "RSS growth after the {:.0} s warm-up: suspd {} kB, plant-emulator {} kB",
        soak.warm_up_s, soak.suspd_rss_growth_kb, soak.emulator_rss_growth_kb
    );
    println!(
        "wrote {}, {}",
        args.out.join("soak.json").display(),
        args.out.join("rss.svg").display()
    );
    let verdicts = soak.verdicts();
    if !verdicts.is_empty() {
        anyhow::bail!("the soak failed: {}", verdicts.join("; "));
    }
    Ok(())
}

fn try_main() -> Result<()> {
    match Cli::parse().command {
        Command::Compare(args) => compare(&args),
        Command::Run(args) => hil_run(&args),
        Command::Latency(args) => latency(&args),
        Command::Tune(args) => tune(&args),
        Command::Adaptation(args) => adaptation(&args),
        Command::Pareto(args) => pareto(&args),
        Command::Validation(args) => validation(&args),
        Command::Soak(args) => soak(&args),
    }
}

fn main() -> ExitCode {
    match try_main() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("hil: {e:#}");
            ExitCode::FAILURE
        }
    }
}
