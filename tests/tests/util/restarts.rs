//! Either process killed mid-run and started again, on any bus: the survivor's view, the
//! files the killed one leaves, and how soon the new one is back in control. Shared by
//! `processes` (UDP, 500 Hz) and `vcan_hil` (vcan0 in the VM, at its rate).

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::Duration;

use hil::child::Reaped;
use hil::hil_run::{choose_bus, kill_term, sibling_binaries};
use hil::quiet_host::unless_the_host_explains;
use hil::realtime::RealtimePlan;
use suspension_dbc::Message;

use crate::sensor_faults;

/// Where and how fast a restart test runs.
pub struct Bench<'a> {
    /// `udp` or an interface, as `hil run --bus` takes it.
    pub bus: &'a str,
    /// suspd's and the emulator's rate, Hz.
    pub rate_hz: f64,
    /// The test's files go here.
    pub dir: &'a Path,
    /// Host stall episodes allowed to trip the actuator watchdog besides the kill's trip.
    pub other_trip_episodes: usize,
    /// From the end of the recovery run after a new emulator's first set to suspd's first
    /// force: resynchronisation (3 sets) and the cycles whose set came after them (one
    /// such cycle starts the 25-cycle run again).
    pub taken_back_within: Duration,
}

impl Bench<'_> {
    fn period(&self) -> Duration {
        Duration::from_secs_f64(1.0 / self.rate_hz)
    }

    fn rate_args(&self) -> [String; 2] {
        ["--rate".into(), self.rate_hz.to_string()]
    }

    /// suspd's 25-cycle run of good sets before it leaves failsafe.
    fn recovery_run(&self) -> Duration {
        self.period() * 25
    }

    /// From a fault's end to the first ACTIVE heartbeat: the first force's bound (the
    /// bench's `taken_back_within` and the recovery run) and the heartbeat's 20 ms period
    /// (or a cycle, if longer).
    fn back_in_control(&self) -> Duration {
        self.taken_back_within + self.recovery_run() + Duration::from_millis(20).max(self.period())
    }
}

/// The time of day, as a candump log stamps its lines.
fn now() -> Duration {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
}

/// The first ACTIVE heartbeat of a candump log at or after `since`.
fn first_active_heartbeat(lines: &[canbus::candump::LogLine], since: Duration) -> Option<Duration> {
    lines
        .iter()
        .filter(|l| l.timestamp >= since)
        .find(|l| match Message::from_frame(&l.frame) {
            Ok(Message::SuspdHeartbeat(hb)) => {
                hb.suspd_state_value() == Some(suspension_dbc::SuspdState::Active)
            }
            _ => false,
        })
        .map(|l| l.timestamp)
}

/// A `plant-emulator run` in real time over `bus`, its files in `dir`.
pub fn start_emulator(
    bench: &Bench,
    bus: &str,
    plan: &RealtimePlan,
    dir: &Path,
    duration: &str,
) -> Reaped {
    Reaped::new(
        Command::new(sibling_binaries().unwrap().join("plant-emulator"))
            .args(["run", "--bus", bus, "--road", "paper-bumps"])
            .args(["--duration", duration, "--arm-timeout", "30"])
            .args(bench.rate_args())
            .args(plan.emulator_args())
            .arg("--out")
            .arg(dir)
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap(),
    )
}

/// Every line of a candump log, parsed: a torn or garbled line fails the test.
pub fn whole_can_log(path: &Path) -> Vec<canbus::candump::LogLine> {
    let text = std::fs::read_to_string(path).unwrap();
    assert!(
        text.is_empty() || text.ends_with('\n'),
        "{}: torn last line",
        path.display()
    );
    text.lines()
        .enumerate()
        .map(|(i, l)| {
            canbus::candump::parse_line(l)
                .unwrap_or_else(|e| panic!("{}:{}: {e}", path.display(), i + 1))
        })
        .collect()
}

/// Every row of a CSV with the header's number of fields, all numbers but `text_columns`.
pub fn whole_csv(path: &Path, text_columns: &[&str]) -> usize {
    let text = std::fs::read_to_string(path).unwrap();
    assert!(text.ends_with('\n'), "{}: torn last line", path.display());
    let mut reader = csv::Reader::from_reader(text.as_bytes());
    let headers = reader.headers().unwrap().clone();
    let mut rows = 0;
    for (i, record) in reader.records().enumerate() {
        let record = record.unwrap_or_else(|e| panic!("{}: row {}: {e}", path.display(), i + 1));
        assert_eq!(
            record.len(),
            headers.len(),
            "{}: row {}",
            path.display(),
            i + 1
        );
        for (name, field) in headers.iter().zip(record.iter()) {
            if !text_columns.contains(&name) {
                assert!(
                    field.parse::<f64>().is_ok(),
                    "{}: row {}: {name} = {field:?}",
                    path.display(),
                    i + 1
                );
            }
        }
        rows += 1;
    }
    rows
}

/// The emulator SIGKILLed mid-road: its CAN log and CSV whole lines up to the kill; suspd
/// in failsafe; a new emulator taken back after resynchronisation and the recovery run,
/// within the bench's `taken_back_within` of that.
///
/// How soon the new emulator is taken back is a timing: a host stall longer than a cycle
/// can hold a set past its cycle and start the recovery run again, so such a run is the
/// host's ([`unless_the_host_explains`]).
pub fn killed_emulator_is_taken_back_after_a_restart(bench: &Bench) {
    let mut attempt = 0;
    unless_the_host_explains(
        "a killed and restarted emulator",
        &RealtimePlan::where_permitted(),
        bench.period(),
        hil::quiet_host::ATTEMPTS,
        || {
            attempt += 1;
            (
                (),
                killed_emulator_taken_back(bench, &bench.dir.join(format!("attempt-{attempt}"))),
            )
        },
    );
}

/// One kill and restart, its files in `dir`: what of its timing is off its bounds.
fn killed_emulator_taken_back(bench: &Bench, dir: &Path) -> Option<String> {
    let (first_dir, second_dir) = (dir.join("killed"), dir.join("restarted"));
    std::fs::create_dir_all(&first_dir).unwrap();
    let (daemon_bus, emulator_bus, _) = choose_bus(Some(bench.bus)).unwrap();
    let plan = RealtimePlan::where_permitted();
    let stats = first_dir.join("suspd.json");
    let mut extra = plan.suspd_args();
    extra.extend(bench.rate_args());
    extra.extend(["--measurements".into(), "sensor".into(), "--stats".into()]);
    extra.push(stats.display().to_string());
    let mut daemon =
        sensor_faults::start_suspd_with(&daemon_bus, "anfsmc-eq", &extra, Stdio::null());
    let mut first = start_emulator(bench, &emulator_bus, &plan, &first_dir, "5");
    // SIGKILL mid-road: no final status, no flush.
    std::thread::sleep(Duration::from_millis(2000));
    first.kill().unwrap();
    first.wait().unwrap();
    let killed_at = now();
    // The killed emulator's files: whole lines, the last within 100 ms of the kill (and a
    // cycle, and the kill's own latency).
    let lines = whole_can_log(&first_dir.join("can.log"));
    let last = lines.last().expect("a CAN log").timestamp;
    let rows = whole_csv(&first_dir.join("states.csv"), &[]);
    eprintln!(
        "killed: {} CAN log lines, the last {:?} before the kill; {rows} CSV rows",
        lines.len(),
        killed_at.saturating_sub(last)
    );
    assert!(killed_at.saturating_sub(last) < Duration::from_millis(100) + bench.period() * 10);
    // Half a second's rows of the road, at least, before the kill.
    assert!(
        rows as f64 > 0.5 * bench.rate_hz,
        "{rows} rows of states.csv"
    );

    std::thread::sleep(Duration::from_millis(300));
    let mut second = start_emulator(bench, &emulator_bus, &plan, &second_dir, "1");
    let out = second.wait_with_output().unwrap();
    eprint!("{}", String::from_utf8_lossy(&out.stderr));
    assert!(out.status.success());
    kill_term(&daemon);
    assert!(daemon.wait().unwrap().success());
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&stats).unwrap()).unwrap();
    assert!(
        summary["failsafe_entries"].as_u64().unwrap() >= 1,
        "the silence after the kill is a failsafe: {}",
        summary["faults"]
    );
    // The new emulator's log: its first set, suspd's first non-zero corner force (nothing
    // before resynchronisation, 3 sets, and the 25-cycle recovery run: no force computed
    // from the old car) and its first ACTIVE heartbeat.
    let lines = whole_can_log(&second_dir.join("can.log"));
    let first_set = lines
        .iter()
        .find(|l| {
            matches!(
                Message::from_frame(&l.frame),
                Ok(Message::SensorRideHeight(_))
            )
        })
        .expect("a set")
        .timestamp;
    let first_force = lines
        .iter()
        .find(|l| match Message::from_frame(&l.frame) {
            Ok(Message::SuspCmdCorners(c)) => [
                c.cmd_force_fl(),
                c.cmd_force_fr(),
                c.cmd_force_rl(),
                c.cmd_force_rr(),
            ]
            .into_iter()
            .flatten()
            .any(|f| f != 0.0),
            _ => false,
        })
        .expect("suspd in control again")
        .timestamp;
    let active = first_active_heartbeat(&lines, Duration::ZERO).expect("an ACTIVE heartbeat");
    let (force_after, active_after) = (first_force - first_set, active - first_set);
    eprintln!(
        "restarted: first force {force_after:?}, ACTIVE heartbeat {active_after:?} after the first set"
    );
    let recovery = bench.recovery_run();
    assert!(
        force_after >= recovery,
        "force {force_after:?} after the first set"
    );
    whole_csv(&second_dir.join("states.csv"), &[]);
    (force_after >= bench.taken_back_within + recovery || active_after >= bench.back_in_control())
        .then(|| {
            format!(
                "first force {force_after:?} (bound {:?}), ACTIVE {active_after:?} (bound {:?}) after the first set",
                bench.taken_back_within + recovery,
                bench.back_in_control()
            )
        })
}

/// suspd SIGKILLed while the actuators push hard: its estimate log whole rows, the
/// emulator's actuator watchdog trips within its timeout and the force decays as the
/// actuator allows; a new suspd is accepted.
pub fn killed_suspd_trips_the_watchdog_and_a_restarted_one_takes_control(bench: &Bench) {
    let dir = bench.dir;
    std::fs::create_dir_all(dir).unwrap();
    let (daemon_bus, emulator_bus, _) = choose_bus(Some(bench.bus)).unwrap();
    // Both at real-time priority where permitted, as `hil run` runs them: at the default
    // scheduler a host stall of suspd trips the watchdog besides the kill.
    let plan = RealtimePlan::where_permitted();
    // The sensor path with its estimate log: the killed suspd's must be whole rows.
    let start_daemon = |log: &str| {
        let mut extra = plan.suspd_args();
        extra.extend(bench.rate_args());
        extra.extend([
            "--measurements".into(),
            "sensor".into(),
            "--estimate-log".into(),
        ]);
        extra.push(dir.join(log).display().to_string());
        sensor_faults::start_suspd_with(&daemon_bus, "anfsmc", &extra, Stdio::null())
    };
    let mut daemon = start_daemon("killed.csv");
    // Armed first, so the road's clock starts when suspd is in control: in the VM both
    // take a good part of a second to start, and the kill would miss the bump.
    let mut emulator = start_emulator(bench, &emulator_bus, &plan, dir, "120");
    let (armed_tx, armed) = std::sync::mpsc::channel();
    let stderr = emulator.stderr.take().unwrap();
    let stderr_reader = std::thread::spawn(move || {
        let mut log = String::new();
        for line in std::io::BufRead::lines(std::io::BufReader::new(stderr)) {
            let line = line.unwrap();
            if line.contains("armed after") {
                let _ = armed_tx.send(());
            }
            log.push_str(&line);
            log.push('\n');
        }
        log
    });
    armed
        .recv_timeout(Duration::from_secs(30))
        .expect("the emulator armed");
    // Kill suspd during the first bump (1-2 s of the road), while the actuators push hard.
    std::thread::sleep(Duration::from_millis(1300));
    daemon.kill().unwrap(); // SIGKILL: no final command
    daemon.wait().unwrap();
    let rows = whole_csv(&dir.join("killed.csv"), &["status"]);
    // Half a second's rows of the 1.3 s.
    assert!(
        rows as f64 > 0.5 * bench.rate_hz,
        "{rows} estimate rows before the kill"
    );
    std::thread::sleep(Duration::from_millis(300));
    // Ready can take seconds in the VM: the road goes on until the new suspd has had two
    // seconds to take control, then stops on SIGTERM with its summary.
    let mut restarted = start_daemon("restarted.csv");
    let ready_at = now();
    std::thread::sleep(Duration::from_secs(2));
    kill_term(&emulator);
    let status = emulator.wait().unwrap();
    kill_term(&restarted);
    assert!(restarted.wait().unwrap().success());
    let log = stderr_reader.join().unwrap();
    eprint!("{log}");
    assert!(status.success());
    // The new suspd back in control from its ready: resynchronisation and the recovery run.
    let active = first_active_heartbeat(&whole_can_log(&dir.join("can.log")), ready_at)
        .expect("the restarted suspd ACTIVE");
    eprintln!(
        "restarted suspd: ACTIVE heartbeat {:?} after its ready",
        active - ready_at
    );
    assert!(active - ready_at < bench.back_in_control());
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("emulator.json")).unwrap()).unwrap();
    let events = summary["watchdog_events"].as_array().unwrap();
    // The kill came 1.3 s after the emulator armed: its trip is the one whose last command
    // was in [1.0, 1.6] s of simulated time. A host stall of suspd longer than the timeout
    // before or after it trips the watchdog too: a real-time fault of the machine, allowed
    // `other_trip_episodes` times, and each trip must be resumed from.
    let at_kill: Vec<_> = events
        .iter()
        .filter(|e| (1.0..1.6).contains(&e["last_command"].as_f64().unwrap()))
        .collect();
    assert_eq!(at_kill.len(), 1, "one trip at the kill: {events:?}");
    // One host stall can hold the VM back twice within a fraction of a second (two trips
    // 42 ms apart were seen): trips besides the kill's under 0.5 s apart are one episode.
    let mut others: Vec<f64> = events
        .iter()
        .filter(|e| !(1.0..1.6).contains(&e["last_command"].as_f64().unwrap()))
        .map(|e| e["tripped"].as_f64().unwrap())
        .collect();
    others.sort_by(f64::total_cmp);
    let episodes = others
        .iter()
        .zip(std::iter::once(&f64::NEG_INFINITY).chain(others.iter()))
        .filter(|(t, before)| *t - *before >= 0.5)
        .count();
    eprintln!("{episodes} stall episodes besides the kill's trip: {events:?}");
    assert!(
        episodes <= bench.other_trip_episodes,
        "at most {} stall episodes besides the kill's trip: {events:?}",
        bench.other_trip_episodes
    );
    let (last, tripped) = (
        at_kill[0]["last_command"].as_f64().unwrap(),
        at_kill[0]["tripped"].as_f64().unwrap(),
    );
    let below = at_kill[0]["below_one_percent"]
        .as_f64()
        .expect("the force decays");
    // The force decays through the actuator's lag (below 1 % after ln(100) time constants)
    // after a rate-limited ramp down to the force the lag's slope allows, and the emulator
    // looks once a cycle.
    let actuator = plant_emulator::params::CarParams::default().actuator;
    let force = at_kill[0]["force_at_trip_n"].as_f64().unwrap();
    let ramp =
        ((force - actuator.rate_limit * actuator.time_constant) / actuator.rate_limit).max(0.0);
    let cycle = bench.period().as_secs_f64();
    let decay_bound = ramp + actuator.time_constant * 100f64.ln() + cycle;
    eprintln!(
        "trip {:.1} ms after the last valid command; {force:.0} N below 1 % {:.1} ms after the trip (bound {:.1} ms)",
        1e3 * (tripped - last),
        1e3 * (below - tripped),
        1e3 * decay_bound
    );
    assert!(force > 100.0, "suspd was in control at the kill: {force} N");
    // The emulator's cycles fall on the timeout at either rate.
    assert!(
        tripped - last <= actuator.watchdog_timeout + 1e-9,
        "tripped {:.4} s after the last command",
        tripped - last
    );
    assert!(
        below - tripped <= decay_bound + 1e-9,
        "decayed {:.4} s after the trip",
        below - tripped
    );
    assert!(
        log.contains("actuator watchdog tripped"),
        "the trip is logged"
    );
    let resumed: Vec<f64> = summary["commands_resumed"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| t.as_f64().unwrap())
        .collect();
    assert_eq!(
        resumed.len(),
        events.len(),
        "every trip resumed from: {resumed:?}"
    );
    assert!(
        resumed.iter().any(|t| *t > tripped),
        "the restarted suspd was accepted: {resumed:?}"
    );
}
