//! cyclictest (rt-tests) beside suspd: the command line that measures the same period,
//! policy and priority, and its histogram output read back into the bench's figures.

use suspd::runtime::stats::{LogBins, Percentiles};

/// Longest latency cyclictest bins, µs; longer ones are counted as overflows at its max.
pub const HISTOGRAM_US: u32 = 20_000;

/// cyclictest's arguments: one thread, `period_us` apart, memory locked, for `loops` wake-ups, at
/// SCHED_FIFO `priority` or the default scheduler, on `cpu` when given (suspd's). `--laptop` keeps it from holding
/// /dev/cpu_dma_latency at 0, which would speed up every process's wake-up while it runs
/// and not while suspd runs alone.
pub fn args(period_us: u64, loops: u64, priority: Option<u8>, cpu: Option<usize>) -> Vec<String> {
    let mut args = vec![
        "--mlockall".to_string(),
        "--laptop".into(),
        "--quiet".into(),
        format!("--interval={period_us}"),
        format!("--loops={loops}"),
        format!("--histogram={HISTOGRAM_US}"),
    ];
    if let Some(p) = priority {
        args.push(format!("--priority={p}"));
        args.push("--policy=fifo".into());
    }
    if let Some(cpu) = cpu {
        args.push(format!("--affinity={cpu}"));
    }
    args
}

/// What a cyclictest run measured: its wake-up latency.
#[derive(Debug, Clone, PartialEq)]
pub struct Measured {
    /// Wake-up minus the timer's expiry.
    pub wake_up: Percentiles,
    /// The same in doubling bins.
    pub bins: LogBins,
    /// cyclictest's histogram: (µs, samples) for each non-empty µs, overflows at the max.
    pub counts_us: Vec<(u64, u64)>,
    /// Its largest latency, µs.
    pub max_us: u64,
}

/// Why cyclictest's output does not read.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum ParseError {
    /// No histogram lines.
    #[error("no histogram in cyclictest's output")]
    NoHistogram,
    /// No `# Max Latencies` line.
    #[error("no \"# Max Latencies\" line in cyclictest's output")]
    NoMax,
    /// A line that should hold numbers does not.
    #[error("cyclictest output line {0:?} does not read")]
    BadLine(String),
}

fn number_after(line: &str, prefix: &str) -> Option<Result<u64, ParseError>> {
    line.strip_prefix(prefix).map(|rest| {
        rest.split_whitespace()
            .next()
            .and_then(|v| v.parse().ok())
            .ok_or_else(|| ParseError::BadLine(line.to_string()))
    })
}

/// Reads `cyclictest --histogram` output (one thread).
pub fn parse(output: &str) -> Result<Measured, ParseError> {
    let mut counts: Vec<(u64, u64)> = Vec::new();
    let (mut max, mut overflows) = (None, 0u64);
    for line in output.lines().map(str::trim) {
        if let Some(v) = number_after(line, "# Max Latencies:") {
            max = Some(v?);
        } else if let Some(v) = number_after(line, "# Histogram Overflows:") {
            overflows = v?;
        } else if line.starts_with(|c: char| c.is_ascii_digit()) {
            let mut fields = line.split_whitespace().map(str::parse::<u64>);
            match (fields.next(), fields.next()) {
                (Some(Ok(us)), Some(Ok(n))) => counts.push((us, n)),
                _ => return Err(ParseError::BadLine(line.to_string())),
            }
        }
    }
    if counts.is_empty() {
        return Err(ParseError::NoHistogram);
    }
    let max = max.ok_or(ParseError::NoMax)?;
    if overflows > 0 {
        counts.push((max, overflows));
    }
    Ok(figures(counts, max))
}

/// Separate runs' histograms as one run's.
pub fn merged<'a>(runs: impl IntoIterator<Item = &'a Measured>) -> Option<Measured> {
    let mut counts = Vec::new();
    let mut max = None;
    for run in runs {
        counts.extend_from_slice(&run.counts_us);
        max = max.max(Some(run.max_us));
    }
    max.map(|max| figures(counts, max))
}

fn figures(mut counts: Vec<(u64, u64)>, max: u64) -> Measured {
    counts.sort_unstable();
    counts.dedup_by(|later, earlier| {
        let same = later.0 == earlier.0;
        if same {
            earlier.1 += later.1;
        }
        same
    });
    counts.retain(|(_, n)| *n > 0);
    let total: u64 = counts.iter().map(|(_, n)| n).sum();
    let at = |q: f64| -> f64 {
        let rank = ((q * total as f64).ceil() as u64).max(1);
        let mut seen = 0;
        for (us, n) in &counts {
            seen += n;
            if seen >= rank {
                return *us as f64;
            }
        }
        max as f64
    };
    let wake_up = Percentiles {
        count: total,
        p50_us: at(0.5),
        p99_us: at(0.99),
        p999_us: at(0.999),
        max_us: max as f64,
    };
    let mut bins = LogBins {
        upper_us: Vec::new(),
        counts: Vec::new(),
    };
    let mut upper = 1u64;
    loop {
        let lower = if upper == 1 { 0 } else { upper / 2 + 1 };
        bins.upper_us.push(upper as f64);
        bins.counts.push(
            counts
                .iter()
                .filter(|(us, _)| (lower..=upper).contains(us))
                .map(|(_, n)| n)
                .sum(),
        );
        if upper >= max {
            break;
        }
        upper *= 2;
    }
    Measured {
        wake_up,
        bins,
        counts_us: counts,
        max_us: max,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const OUTPUT: &str = "# /dev/cpu_dma_latency set to 0us\n# Histogram\n000003 000010\n000005 000080\n000009 000009\n000000 000000\n# Total: 000000100\n# Min Latencies: 00003\n# Avg Latencies: 00005\n# Max Latencies: 00040\n# Histogram Overflows: 00001\n";

    #[test]
    fn percentiles_and_doubling_bins_from_the_histogram_with_overflows_at_the_max() {
        let m = parse(OUTPUT).expect("reads");
        assert_eq!(m.wake_up.count, 100);
        assert_eq!(m.wake_up.p50_us, 5.0);
        assert_eq!(m.wake_up.p99_us, 9.0);
        assert_eq!(m.wake_up.p999_us, 40.0);
        assert_eq!(m.wake_up.max_us, 40.0);
        assert_eq!(m.bins.upper_us, [1.0, 2.0, 4.0, 8.0, 16.0, 32.0, 64.0]);
        assert_eq!(m.bins.counts, [0, 0, 10, 80, 9, 0, 1]);
    }

    #[test]
    fn runs_merged_read_as_one_run_over_all_their_samples() {
        let quiet = parse(OUTPUT).expect("reads");
        let busy = parse("# Histogram\n000009 000050\n000030 000050\n# Max Latencies: 00030\n")
            .expect("reads");
        let both = merged([&quiet, &busy]).expect("two runs");
        assert_eq!(both.wake_up.count, 200);
        assert_eq!(both.wake_up.p50_us, 9.0);
        assert_eq!(both.wake_up.p99_us, 30.0);
        assert_eq!(both.wake_up.max_us, 40.0);
        assert_eq!(
            both.counts_us,
            [(3, 10), (5, 80), (9, 59), (30, 50), (40, 1)]
        );
        assert_eq!(merged([&quiet]), Some(quiet));
        assert_eq!(merged([]), None);
    }

    #[test]
    fn output_without_a_histogram_or_a_max_is_an_error() {
        assert_eq!(
            parse("# Max Latencies: 00040\n"),
            Err(ParseError::NoHistogram)
        );
        assert_eq!(parse("000003 000010\n"), Err(ParseError::NoMax));
        assert!(matches!(
            parse("000003 x\n# Max Latencies: 1\n"),
            Err(ParseError::BadLine(_))
        ));
    }

    #[test]
    fn the_command_line_follows_the_plan() {
        let fifo = args(2000, 5, Some(80), Some(1));
        assert!(fifo.contains(&"--interval=2000".to_string()));
        assert!(fifo.contains(&"--loops=5".to_string()));
        assert!(fifo.contains(&"--priority=80".to_string()));
        assert!(fifo.contains(&"--affinity=1".to_string()));
        let plain = args(2000, 5, None, None);
        assert!(!plain
            .iter()
            .any(|a| a.starts_with("--priority") || a.starts_with("--affinity")));
    }
}
