//! Load beside a measurement: `--load cpu` runs stress-ng's CPU hog on every core at the
//! default scheduler, for as long as the [`CpuHog`] lives.

use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::Duration;

use serde::{Deserialize, Serialize};

use crate::hil_run::{io, kill_term, log_file, wait_with_limit, HilError};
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
pub struct CpuHog(Child);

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
        Ok(Some(CpuHog(child)))
    }
}

impl Drop for CpuHog {
    fn drop(&mut self) {
        kill_term(&self.0);
        if wait_with_limit(&mut self.0, Duration::from_secs(5)).is_err() {
            let _ = self.0.kill();
        }
    }
}
