//! Running the bench's binaries as child processes, with everything printed on failure.

use std::io::{BufRead, BufReader, Read};
use std::net::SocketAddr;
use std::process::{ChildStdout, Command, Stdio};

use hil::child::Reaped;
use std::time::{Duration, Instant};

/// A child process whose command and output are printed when a test fails.
pub struct Peer {
    pub name: String,
    command: String,
    child: Reaped,
    stdout: BufReader<ChildStdout>,
    lines: Vec<String>,
}

impl Peer {
    pub fn spawn(name: &str, program: &str, args: &[String]) -> Peer {
        let command = format!("{program} {}", args.join(" "));
        let mut child = Reaped::new(
            Command::new(program)
                .args(args)
                .stdout(Stdio::piped())
                .stderr(Stdio::piped())
                .spawn()
                .unwrap_or_else(|e| panic!("{name}: cannot start {command}: {e}")),
        );
        let stdout = BufReader::new(child.stdout.take().expect("stdout is piped"));
        Peer {
            name: name.into(),
            command,
            child,
            stdout,
            lines: Vec::new(),
        }
    }

    /// Reads stdout lines until one equals `line`.
    pub fn wait_for_line(&mut self, line: &str) {
        loop {
            let mut got = String::new();
            let n = self.stdout.read_line(&mut got).expect("read child stdout");
            if n == 0 {
                self.fail(&format!("ended before printing {line:?}"));
            }
            self.lines.push(got.trim_end().to_string());
            if got.trim_end() == line {
                return;
            }
        }
    }

    /// Waits for exit (killing after `limit`) and returns the last stdout line as JSON.
    pub fn finish(mut self, limit: Duration) -> serde_json::Value {
        let start = Instant::now();
        let status = loop {
            if let Some(status) = self.child.try_wait().expect("wait for child") {
                break status;
            }
            if start.elapsed() > limit {
                let _ = self.child.kill();
                self.fail(&format!("still running after {limit:?}; killed"));
            }
            std::thread::sleep(Duration::from_millis(10));
        };
        let mut rest = String::new();
        self.stdout
            .read_to_string(&mut rest)
            .expect("read child stdout");
        self.lines.extend(rest.lines().map(str::to_string));
        if !status.success() {
            self.fail(&format!("exited with {status}"));
        }
        let last = self.lines.last().cloned().unwrap_or_default();
        serde_json::from_str(&last)
            .unwrap_or_else(|e| self.fail(&format!("last line is not JSON ({e}): {last:?}")))
    }

    fn fail(&mut self, what: &str) -> ! {
        let mut stderr = String::new();
        if let Some(mut e) = self.child.stderr.take() {
            let _ = e.read_to_string(&mut stderr);
        }
        panic!(
            "{}: {what}\ncommand: {}\nstdout:\n{}\nstderr:\n{stderr}",
            self.name,
            self.command,
            self.lines.join("\n")
        );
    }
}

/// Two free loopback UDP addresses.
pub fn free_udp_pair() -> (SocketAddr, SocketAddr) {
    hil::ports::loopback_udp_pair().expect("loopback UDP ports")
}
