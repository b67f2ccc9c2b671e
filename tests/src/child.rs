//! Child processes that never outlive their owner: a run that fails part way, or a test that
//! panics, leaves no daemon on the bus to answer the next one's frames.

use std::io::Read;
use std::ops::{Deref, DerefMut};
use std::process::{Child, Output};
use std::time::Duration;

use crate::hil_run::{kill_term, wait_with_limit};

/// A child stopped (SIGTERM, then SIGKILL after 3 s) and reaped when dropped, if it is still
/// running.
#[derive(Debug)]
pub struct Reaped(Child);

impl Reaped {
    /// Takes charge of a started child.
    pub fn new(child: Child) -> Self {
        Reaped(child)
    }
}

impl Reaped {
    /// Waits for the child to end, collecting its piped stdout and stderr (as
    /// `Child::wait_with_output`, which would take the child from its guard).
    pub fn wait_with_output(&mut self) -> std::io::Result<Output> {
        let stderr = self.0.stderr.take();
        let stderr_reader = std::thread::spawn(move || {
            let mut bytes = Vec::new();
            if let Some(mut pipe) = stderr {
                pipe.read_to_end(&mut bytes)?;
            }
            Ok::<_, std::io::Error>(bytes)
        });
        let mut stdout = Vec::new();
        if let Some(mut pipe) = self.0.stdout.take() {
            pipe.read_to_end(&mut stdout)?;
        }
        let stderr = stderr_reader
            .join()
            .map_err(|_| std::io::Error::other("the stderr reader panicked"))??;
        let status = self.0.wait()?;
        Ok(Output {
            status,
            stdout,
            stderr,
        })
    }
}

impl Deref for Reaped {
    type Target = Child;
    fn deref(&self) -> &Child {
        &self.0
    }
}

impl DerefMut for Reaped {
    fn deref_mut(&mut self) -> &mut Child {
        &mut self.0
    }
}

impl Drop for Reaped {
    fn drop(&mut self) {
        // Waited for already: its pid may belong to another process by now.
        if let Ok(Some(_)) = self.0.try_wait() {
            return;
        }
        kill_term(&self.0);
        if wait_with_limit(&mut self.0, Duration::from_secs(3)).is_err() {
            let _ = self.0.kill();
            let _ = self.0.wait();
        }
    }
}
