//! Progress of a long bench command on stderr: a bar redrawn in place on a terminal
//! (indicatif, which also rate-limits the redraws), one plain line per tenth done when stderr
//! is a pipe or a file, so a log holds at most ten progress lines and no carriage returns.

use std::io::{IsTerminal, Write};

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

/// Per mille of the bar.
const STEPS: u64 = 1000;

/// A progress report.
#[derive(Debug)]
pub enum Progress {
    /// Redrawn in place.
    Bar(ProgressBar),
    /// A line per tenth; the last tenth printed.
    Lines(Option<u64>),
}

impl Progress {
    /// A bar on a terminal, lines elsewhere.
    pub fn on_stderr() -> Self {
        if std::io::stderr().is_terminal() {
            let bar = ProgressBar::with_draw_target(Some(STEPS), ProgressDrawTarget::stderr());
            if let Ok(style) = ProgressStyle::with_template("[{bar:30}] {percent:>3} % {msg}") {
                bar.set_style(style.progress_chars("#."));
            }
            Progress::Bar(bar)
        } else {
            Progress::Lines(None)
        }
    }

    /// `fraction` (0..=1) done, now at `label`.
    pub fn update(&mut self, label: &str, fraction: f64) {
        let fraction = if fraction.is_finite() {
            fraction.clamp(0.0, 1.0)
        } else {
            0.0
        };
        match self {
            Progress::Bar(bar) => {
                bar.set_position((fraction * STEPS as f64).round() as u64);
                bar.set_message(label.to_string());
            }
            Progress::Lines(shown) => {
                let tenth = (fraction * 10.0).floor() as u64;
                if *shown != Some(tenth) && shown.is_none_or(|s| tenth > s) {
                    *shown = Some(tenth);
                    let _ = writeln!(std::io::stderr(), "{:>3} % {label}", tenth * 10);
                }
            }
        }
    }

    /// Done: the bar is left on screen with its line ended.
    pub fn finish(&self) {
        if let Progress::Bar(bar) = self {
            bar.finish();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lines_come_once_per_tenth_and_never_go_back() {
        let mut p = Progress::Lines(None);
        let mut printed = Vec::new();
        for k in 0..=1000 {
            let before = match &p {
                Progress::Lines(s) => *s,
                Progress::Bar(_) => None,
            };
            // A progress that wobbles back now and then.
            let f = k as f64 / 1000.0 - if k % 7 == 0 { 0.05 } else { 0.0 };
            p.update("x", f);
            if let Progress::Lines(after) = &p {
                if *after != before {
                    printed.push(after.unwrap_or(99));
                }
            }
        }
        assert_eq!(printed, (0..=10).collect::<Vec<_>>());
    }
}
