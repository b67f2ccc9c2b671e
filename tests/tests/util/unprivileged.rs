//! suspd as the systemd unit runs it: an unprivileged user holding only the unit's
//! capabilities (`setpriv`, as `AmbientCapabilities=` does), on the gateway's config.

use std::io::BufRead;
use std::os::unix::fs::PermissionsExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Duration;

use hil::child::Reaped;
use hil::hil_run::{kill_term, sibling_binaries, wait_with_limit};

/// The user the daemon runs as (nobody: no home, no groups, no files of its own).
pub const NOBODY: u32 = 65534;

/// Each thread of a process: (name, scheduling policy, real-time priority) from /proc.
pub fn thread_policies(pid: u32) -> Vec<(String, u32, u32)> {
    let mut threads = Vec::new();
    for task in std::fs::read_dir(format!("/proc/{pid}/task")).unwrap() {
        let dir = task.unwrap().path();
        let name = std::fs::read_to_string(dir.join("comm")).unwrap();
        let stat = std::fs::read_to_string(dir.join("stat")).unwrap();
        // Fields after the parenthesised name: state is field 3, rt_priority 40, policy 41.
        let after = &stat[stat.rfind(')').unwrap() + 2..];
        let fields: Vec<&str> = after.split_whitespace().collect();
        let field = |n: usize| fields[n - 3].parse::<u32>().unwrap();
        threads.push((name.trim().to_string(), field(41), field(40)));
    }
    threads.sort();
    threads
}

/// The capabilities `deploy/suspd.service` grants (`AmbientCapabilities=`), as setpriv
/// names them: `net_raw`, ...
pub fn units_capabilities() -> Vec<String> {
    let unit = Path::new(env!("CARGO_MANIFEST_DIR")).join("../deploy/suspd.service");
    let text = std::fs::read_to_string(&unit).unwrap();
    let line = text
        .lines()
        .find_map(|l| l.strip_prefix("AmbientCapabilities="))
        .expect("the unit grants ambient capabilities");
    line.split_whitespace()
        .map(|c| c.trim_start_matches("CAP_").to_lowercase())
        .collect()
}

/// What an unprivileged suspd did.
#[derive(Debug)]
pub struct Unprivileged {
    /// Its threads while it ran, as [`thread_policies`].
    pub threads: Vec<(String, u32, u32)>,
    /// Its `/proc/PID/status` while it ran.
    pub status: String,
    /// Its log.
    pub log: String,
    /// Its `--stats`.
    pub stats: serde_json::Value,
}

/// Runs suspd on `deploy/suspd.toml` (the bus, and `extra` flags, given here) as nobody
/// holding only `caps`, for half a second; it must say ready and exit 0 on SIGTERM.
pub fn suspd_as_nobody(bus: &str, caps: &[String], extra: &[&str]) -> Unprivileged {
    // Everything nobody reads or writes, outside the checkout (which may sit under a
    // directory only its owner can enter, as a clone in a home directory does).
    let dir = PathBuf::from(format!("/tmp/suspd-unprivileged-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o1777)).unwrap();
    let binary = dir.join("suspd");
    std::fs::copy(sibling_binaries().unwrap().join("suspd"), &binary).unwrap();
    std::fs::set_permissions(&binary, std::fs::Permissions::from_mode(0o755)).unwrap();
    let config = dir.join("suspd.toml");
    std::fs::copy(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../deploy/suspd.toml"),
        &config,
    )
    .unwrap();
    std::fs::set_permissions(&config, std::fs::Permissions::from_mode(0o644)).unwrap();
    let stats = dir.join("stats.json");
    let list = |caps: &[String]| {
        std::iter::once("-all".to_string())
            .chain(caps.iter().map(|c| format!("+{c}")))
            .collect::<Vec<_>>()
            .join(",")
    };
    let caps = list(caps);
    let mut suspd = Reaped::new(
        Command::new("setpriv")
            .args([
                format!("--reuid={NOBODY}"),
                format!("--regid={NOBODY}"),
                "--clear-groups".into(),
                format!("--inh-caps={caps}"),
                format!("--ambient-caps={caps}"),
                format!("--bounding-set={caps}"),
            ])
            .arg(&binary)
            .arg("--config")
            .arg(&config)
            .args(["--bus", bus, "--stats"])
            .arg(&stats)
            .args(extra)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("setpriv (util-linux) starts"),
    );
    let mut ready = String::new();
    std::io::BufReader::new(suspd.stdout.take().unwrap())
        .read_line(&mut ready)
        .unwrap();
    std::thread::sleep(Duration::from_millis(500));
    let threads = thread_policies(suspd.id());
    let status = std::fs::read_to_string(format!("/proc/{}/status", suspd.id())).unwrap();
    kill_term(&suspd);
    let exit = wait_with_limit(&mut suspd, Duration::from_secs(10)).unwrap();
    let mut log = String::new();
    std::io::Read::read_to_string(&mut suspd.stderr.take().unwrap(), &mut log).unwrap();
    assert_eq!(ready.trim(), "ready", "{log}");
    assert!(exit.success(), "{exit}: {log}");
    let stats = serde_json::from_str(&std::fs::read_to_string(&stats).unwrap()).unwrap();
    let _ = std::fs::remove_dir_all(&dir);
    Unprivileged {
        threads,
        status,
        log,
        stats,
    }
}

/// The status line `key:` of `/proc/PID/status`, its fields.
pub fn status_field<'a>(status: &'a str, key: &str) -> Vec<&'a str> {
    status
        .lines()
        .find_map(|l| l.strip_prefix(key))
        .map(|v| v.split_whitespace().collect())
        .unwrap_or_default()
}

/// The unit's capabilities give the receive and control threads SCHED_FIFO 70 (the
/// gateway config's) as nobody; without CAP_SYS_NICE suspd warns and runs at the default
/// scheduler. Both run their loop and stop cleanly.
pub fn with_the_units_capabilities_fifo_and_without_sys_nice_a_warning(bus: &str, extra: &[&str]) {
    const SCHED_FIFO: u32 = 1;
    let caps = units_capabilities();
    assert!(caps.contains(&"sys_nice".to_string()), "{caps:?}");
    let run = suspd_as_nobody(bus, &caps, extra);
    eprintln!("{:?}\n{}", run.threads, run.log);
    assert_eq!(
        status_field(&run.status, "Uid:"),
        vec![NOBODY.to_string(); 4],
        "runs as nobody"
    );
    // CapEff as hex: exactly the unit's three (net_raw 13, ipc_lock 14, sys_nice 23).
    assert_eq!(status_field(&run.status, "CapEff:"), ["0000000000806000"]);
    let policy = |threads: &[(String, u32, u32)], name: &str| {
        threads
            .iter()
            .find(|t| t.0 == name)
            .map(|t| (t.1, t.2))
            .unwrap_or_else(|| panic!("no thread {name}: {threads:?}"))
    };
    assert_eq!(policy(&run.threads, "suspd"), (SCHED_FIFO, 70));
    // One above the control thread, so a set that has arrived is queued before a cycle looks.
    assert_eq!(policy(&run.threads, "suspd-rx"), (SCHED_FIFO, 71));
    assert!(!run.log.contains("not set"), "{}", run.log);
    assert_eq!(run.stats["realtime"]["fifo_priority"], 70);
    assert!(run.stats["cycles"].as_u64().unwrap() > 10, "{}", run.stats);

    let without: Vec<String> = caps.into_iter().filter(|c| c != "sys_nice").collect();
    let run = suspd_as_nobody(bus, &without, extra);
    eprintln!("{:?}\n{}", run.threads, run.log);
    assert!(
        run.log.contains("SCHED_FIFO priority 70 not set"),
        "no warning: {}",
        run.log
    );
    assert!(
        run.log
            .contains("receive thread: SCHED_FIFO priority 71 not set"),
        "no warning from the receive thread: {}",
        run.log
    );
    assert_eq!(policy(&run.threads, "suspd").0, 0, "default scheduler");
    assert_eq!(policy(&run.threads, "suspd-rx").0, 0, "default scheduler");
    assert!(run.stats["realtime"]["fifo_priority"].is_null());
    assert!(run.stats["cycles"].as_u64().unwrap() > 10, "{}", run.stats);
}
