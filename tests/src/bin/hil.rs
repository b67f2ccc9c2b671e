//! hil: the bench. `compare` runs every law on one road and writes Table I, JSON, plots and
//! a robustness table.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use hil::compare::{
    robustness, robustness_markdown, run_all, table_json, table_markdown, Bench, LawResult,
};
use hil::plot::{line_plot, Series};
use plant_emulator::road::RoadSpec;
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
}

#[derive(clap::Args, Debug)]
struct CompareArgs {
    /// paper-bumps, iso8608:A..H, sine:HZ:AMP, sweep:F0:F1:AMP, step:HEIGHT[:AT], csv:PATH.
    #[arg(long, default_value = "paper-bumps")]
    road: RoadSpec,
    /// Output directory (created if missing).
    #[arg(long, default_value = "out/compare")]
    out: PathBuf,
    /// Forward speed, m/s.
    #[arg(long, default_value_t = 20.0)]
    speed: f64,
    /// Random-road seed.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Run length, s (default: 24 s for paper-bumps, 60 s for iso8608, 10 s otherwise).
    #[arg(long)]
    duration: Option<f64>,
    /// Skip the robustness runs.
    #[arg(long)]
    no_robustness: bool,
    /// Law gains (TOML, the [laws] tables of suspd's config); default: built-in gains.
    #[arg(long, value_name = "FILE")]
    laws: Option<PathBuf>,
    /// The plant's car (TOML, as `plant-emulator params` prints); default: built-in car.
    #[arg(long, value_name = "FILE")]
    car: Option<PathBuf>,
    /// Only these laws (comma-separated; passive is always run as the reference).
    #[arg(long, value_delimiter = ',')]
    controllers: Vec<LawName>,
}

fn progress_bar(label: &str, fraction: f64) {
    use std::sync::atomic::{AtomicU32, Ordering};
    // Redraw only when the percentage moves.
    static SHOWN: AtomicU32 = AtomicU32::new(u32::MAX);
    let percent = (100.0 * fraction.clamp(0.0, 1.0)).round() as u32;
    if SHOWN.swap(percent, Ordering::Relaxed) == percent {
        return;
    }
    let width = 30;
    let filled = ((fraction.clamp(0.0, 1.0)) * width as f64).round() as usize;
    let mut err = std::io::stderr().lock();
    let _ = write!(
        err,
        "\r[{}{}] {:>3.0} % {label:<40}",
        "#".repeat(filled),
        ".".repeat(width - filled),
        100.0 * fraction
    );
    let _ = err.flush();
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
                LawName::Passive | LawName::SemiActive | LawName::Anfsmc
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
            &format!("{name}: passive, semi-active and ANFSMC"),
            "time (s)",
            axis,
            &series,
        );
        write(&dir.join(format!("{name}.svg")), &svg)?;
    }
    Ok(())
}

fn compare(args: &CompareArgs) -> Result<()> {
    let CompareArgs {
        road,
        out,
        speed,
        seed,
        duration,
        ..
    } = args;
    let (out, speed) = (out.as_path(), *speed);
    let mut bench = Bench::new(road.clone(), speed, *seed, *duration);
    if let Some(path) = &args.car {
        bench.car = plant_emulator::CarParams::from_file(path)?;
    }
    if let Some(path) = &args.laws {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("cannot read {}", path.display()))?;
        bench.laws = toml::from_str(&text)
            .map_err(|e| anyhow::anyhow!("{}: {}", path.display(), e.message()))?;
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
    let total = chosen.len() as f64;
    let results = run_all(&bench, &chosen, |law, done, f| {
        progress_bar(law.as_str(), (done as f64 + f) / total)
    })?;
    let name = road.to_string();
    write(
        &out.join("table1.md"),
        &table_markdown(&name, &bench, &results),
    )?;
    let json = serde_json::to_string_pretty(&table_json(&name, &results))?;
    write(&out.join("table1.json"), &(json + "\n"))?;
    plots(out, &results)?;
    if with_robustness {
        progress_bar("robustness", 1.0);
        let rows = robustness(&bench)?;
        write(
            &out.join("robustness.md"),
            &robustness_markdown(&name, &rows),
        )?;
    }
    eprintln!();
    println!(
        "wrote {}/table1.md, table1.json, seat/heave/pitch/roll.svg{}",
        out.display(),
        if with_robustness {
            ", robustness.md"
        } else {
            ""
        }
    );
    Ok(())
}

fn try_main() -> Result<()> {
    match Cli::parse().command {
        Command::Compare(args) => compare(&args),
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
