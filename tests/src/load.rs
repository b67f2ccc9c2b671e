//! Load beside a measurement: `--load cpu` runs stress-ng's CPU hog on every core at the
//! default scheduler, for as long as the [`CpuHog`] lives.

use std::path::Path;
use std::process::{Command, Stdio};

use serde::{Deserialize, Serialize};

use crate::child::Reaped;
use crate::hil_run::{io, log_file, HilError};
use crate::tools::{self, MissingTool};

/// Load beside the measurement.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Load {
    /// Nothing else.
    Off,
    /// stress-ng's CPU hog on every core, default scheduler.
    Cpu,
}

/// Why the load could not be started.
#[derive(Debug, thiserror::Error)]
pub enum LoadError {
    /// stress-ng is missing.
    #[error(transparent)]
    Tool(#[from] MissingTool),
    /// It would not start.
    #[error(transparent)]
    Start(#[from] HilError),
}

/// A running stress-ng, stopped when dropped.
#[derive(Debug)]
pub struct CpuHog {
    _stress_ng: Reaped,
}

impl CpuHog {
    /// Starts the load `load` names (none for [`Load::Off`]); its log goes to `dir`.
    pub fn start(load: Load, dir: &Path) -> Result<Option<Self>, LoadError> {
        if load == Load::Off {
            return Ok(None);
        }
        let stress = tools::ensure("stress-ng", "stress-ng")?;
        let child = Command::new(stress)
            // 0 workers: one per online CPU.
            .args(["--cpu", "0", "--quiet"])
            .stdout(Stdio::null())
            .stderr(log_file(dir, "stress-ng.log")?)
            .spawn()
            .map_err(io("cannot start stress-ng"))?;
        Ok(Some(CpuHog {
            _stress_ng: Reaped::new(child),
        }))
    }
}
