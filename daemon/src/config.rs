//! suspd's configuration: one TOML file, parsed once and checked once into [`Settings`],
//! the typed values the daemon runs with (bus, law, log format, real-time plan). `--check`
//! and start-up call the same [`Config::check`]. Every key is optional with a documented
//! default; an unknown key or a bad value is an error naming it.

use serde::{Deserialize, Serialize};

use crate::laws::{LawConfig, LawName};
use crate::vehicle::Vehicle;

/// How the control cycle is paced.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Pacing {
    /// Absolute deadlines at the control rate (the vehicle mode).
    FixedRate,
    /// A cycle when a set is complete; silent for `sensor_timeout_cycles` periods, a
    /// failsafe cycle every period on suspd's own clock until sets come again.
    FrameTriggered,
    /// Frame-triggered for a peer that waits for each command (the emulator's `--lockstep`):
    /// the car stands still until suspd answers, so a stall of the peer is not a fault and
    /// failsafe follows only after [`LOCKSTEP_SILENCE_MS`] of silence.
    Lockstep,
}

/// Silence after which a lockstep suspd goes to failsafe, ms.
pub const LOCKSTEP_SILENCE_MS: u64 = 1000;

/// Which measurement frames the laws run from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Measurements {
    /// The STATE group: the car's true full state (a lab oracle; no car sends it).
    State,
    /// The SENSOR group through the observer (what a car has).
    Sensor,
}

impl Measurements {
    /// Its name in a config file and on the command line.
    pub fn as_str(self) -> &'static str {
        match self {
            Measurements::State => "state",
            Measurements::Sensor => "sensor",
        }
    }
}

/// What the STATE group's positions are relative to, when the laws read it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum StatePositions {
    /// The road's slow mean, high-passed as the observer's positions are: the laws regulate
    /// the same quantities as from the sensors (see [`crate::relative_state`]).
    #[default]
    Relative,
    /// Static equilibrium on a level road: positions no sensor set can give.
    Absolute,
}

impl StatePositions {
    /// Its name in a config file and on the command line.
    pub fn as_str(self) -> &'static str {
        match self {
            StatePositions::Relative => "relative",
            StatePositions::Absolute => "absolute",
        }
    }
}

/// `[daemon]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DaemonSection {
    /// Bus: `vcan0`, `can0`, or `udp:LOCAL,PEER`.
    pub bus: String,
    /// Control law (`passive`, `semi-active`, `skyhook`, `pid`, `smc-sat`, `smc-tanh`, `lqr`,
    /// `anfsmc`, `anfsmc-fixed`, `anfsmc-eq`, `anfsmc-eq-fixed`).
    pub controller: String,
    /// Control cycles per second.
    pub control_rate_hz: f64,
    /// `fixed-rate`, `frame-triggered` or `lockstep`.
    pub pacing: Pacing,
    /// `sensor` (the SENSOR group through the observer, the default: what a car has) or
    /// `state` (the STATE group, the car's true state: a lab oracle).
    pub measurements: Measurements,
    /// With `measurements = "state"`: `relative` (the default) gives the laws the body's
    /// positions relative to the road's slow mean at the observer's corner
    /// (`observer.road_break` at the speed, or `observer.position_high_pass`), what they get
    /// from the sensors; `absolute` the emulator's positions as they are.
    pub state_positions: StatePositions,
    /// Fixed rate: how long after its STATE set arrives a cycle runs, as a share of the
    /// period. Longer tolerates more arrival jitter (a set that misses its cycle is a stale
    /// cycle); shorter answers sooner.
    pub sensor_wait: f64,
    /// Cycles without a complete valid STATE set before failsafe.
    pub sensor_timeout_cycles: u32,
    /// Consecutive good cycles before leaving failsafe.
    pub recovery_cycles: u32,
    /// Heartbeat period, ms.
    pub status_period_ms: f64,
    /// Largest accepted E2E counter step.
    pub e2e_max_delta: u8,
    /// Consecutive frames to accept a sender again after a counter fault.
    pub e2e_resync_frames: u8,
    /// A CAN interface missing or down at start: wait for it, saying so once (true), or
    /// exit with one line (false).
    pub wait_for_bus: bool,
}

impl Default for DaemonSection {
    fn default() -> Self {
        DaemonSection {
            bus: "vcan0".into(),
            controller: "anfsmc-eq".into(),
            control_rate_hz: 500.0,
            pacing: Pacing::FixedRate,
            measurements: Measurements::Sensor,
            state_positions: StatePositions::Relative,
            sensor_wait: 0.075,
            sensor_timeout_cycles: 3,
            recovery_cycles: 25,
            status_period_ms: 20.0,
            e2e_max_delta: 2,
            e2e_resync_frames: 3,
            wait_for_bus: false,
        }
    }
}

/// `[realtime]`: each option degrades with a warning when not permitted.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RealtimeSection {
    /// SCHED_FIFO priority of the control thread, 1..=99; 0 leaves the default scheduler.
    pub priority: u8,
    /// mlockall(MCL_CURRENT | MCL_FUTURE).
    pub lock_memory: bool,
    /// CPU to pin the daemon's threads to (receive, control, telemetry); none leaves them
    /// free.
    pub cpu: Option<usize>,
    /// Timer slack of the control thread, ns.
    pub timer_slack_ns: u64,
}

impl Default for RealtimeSection {
    fn default() -> Self {
        RealtimeSection {
            priority: 0,
            lock_memory: false,
            cpu: None,
            timer_slack_ns: 1,
        }
    }
}

/// `[secoc]`: authenticated commands (off by default).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SecocSection {
    /// Send `SUSP_CMD_AUTH` (CAN FD, AES-128-CMAC) instead of the plain COMMAND frames.
    pub enabled: bool,
    /// The 16-byte command key (raw, or 32 hex digits), owned by the service user, mode 0600.
    pub key_file: String,
    /// The freshness state file: the trip counter, advanced and fsync'd at every start.
    pub state_file: String,
}

impl Default for SecocSection {
    fn default() -> Self {
        SecocSection {
            enabled: false,
            key_file: "/etc/suspd/command.key".into(),
            state_file: "/var/lib/suspd/secoc-freshness".into(),
        }
    }
}

/// `[log]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LogSection {
    /// `text` or `json`.
    pub format: String,
    /// Filter: a level (`info`) or `target=level` pairs, comma-separated.
    pub filter: String,
}

impl Default for LogSection {
    fn default() -> Self {
        LogSection {
            format: "text".into(),
            filter: "info".into(),
        }
    }
}

/// The whole file.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Config {
    /// Bus, law, timing, fault handling.
    pub daemon: DaemonSection,
    /// Real-time options.
    pub realtime: RealtimeSection,
    /// Logging.
    pub log: LogSection,
    /// The controller's nominal vehicle.
    pub vehicle: Vehicle,
    /// Law gains.
    pub laws: LawConfig,
    /// The state observer (`measurements = "sensor"`).
    pub observer: crate::observer::ObserverConfig,
    /// Authenticated commands.
    pub secoc: SecocSection,
}

/// How log lines are written.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LogFormat {
    /// Human-readable lines.
    Text,
    /// One JSON object per line.
    Json,
}

/// The real-time options as the control thread will apply them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RealtimePlan {
    /// SCHED_FIFO at this priority (1..=99); `None` keeps the default scheduler.
    pub fifo_priority: Option<u8>,
    /// mlockall(MCL_CURRENT | MCL_FUTURE).
    pub lock_memory: bool,
    /// Pin the control thread to this CPU, one this process may run on.
    pub cpu: Option<usize>,
    /// Timer slack, ns (0 leaves the kernel's).
    pub timer_slack_ns: u64,
}

/// A checked configuration: the file as read, and the typed values taken from it.
#[derive(Debug, Clone)]
pub struct Settings {
    /// The file's sections, every value within its range.
    pub file: Config,
    /// `daemon.bus`.
    pub bus: canbus::BusSpec,
    /// `daemon.controller`.
    pub law: LawName,
    /// `log.format`.
    pub log_format: LogFormat,
    /// `[realtime]`.
    pub realtime: RealtimePlan,
    /// The observer, designed, when the laws run from the SENSOR group.
    pub observer: Option<crate::observer::Observer>,
    /// Where the observer's estimates are written (`--estimate-log`), if anywhere.
    pub estimate_log: Option<std::path::PathBuf>,
    /// With `[secoc] enabled`: the key, loaded and checked ([`Settings::load_secoc_key`]).
    pub secoc_key: Option<suspension_dbc::secoc::CommandKey>,
}

impl Settings {
    /// Loads `[secoc] key_file` when SecOC is on: a key file missing, of the wrong length,
    /// owned by another user or readable by others is an error of one line.
    pub fn load_secoc_key(&mut self) -> Result<(), suspension_dbc::secoc::KeyFileError> {
        if self.file.secoc.enabled {
            let path = std::path::Path::new(&self.file.secoc.key_file);
            self.secoc_key = Some(suspension_dbc::secoc::load_key(path)?);
        }
        Ok(())
    }
}

/// A configuration that cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("cannot read config {path}")]
    Read {
        /// Path.
        path: String,
        /// OS error.
        source: std::io::Error,
    },
    /// Bad TOML, an unknown key or a wrong type.
    #[error("config {origin}: {message}")]
    Parse {
        /// Path.
        origin: String,
        /// Which key, which line.
        message: String,
    },
    /// An observer configuration that cannot observe the car, or a bad value in it (in the
    /// message, so not also a source: `suspd: {e:#}` would say it twice).
    #[error("config: {0}")]
    Observer(crate::observer::ObserverError),
    /// A value the daemon cannot run with.
    #[error("config: {key} = {value}: {rule}")]
    Invalid {
        /// Dotted key.
        key: String,
        /// Value.
        value: String,
        /// What it must be.
        rule: String,
    },
}

impl From<crate::observer::ObserverError> for ConfigError {
    fn from(e: crate::observer::ObserverError) -> Self {
        ConfigError::Observer(e)
    }
}

fn invalid(key: &str, value: impl std::fmt::Display, rule: &str) -> ConfigError {
    ConfigError::Invalid {
        key: key.into(),
        value: value.to_string(),
        rule: rule.into(),
    }
}

impl Config {
    /// Parses TOML text.
    pub fn from_toml(text: &str, origin: &str) -> Result<Self, ConfigError> {
        let config: Config = toml::from_str(text).map_err(|e| {
            let line = e
                .span()
                .map(|s| text[..s.start.min(text.len())].matches('\n').count() + 1);
            ConfigError::Parse {
                origin: origin.into(),
                message: match line {
                    Some(l) => format!("line {l}: {}", e.message()),
                    None => e.message().to_string(),
                },
            }
        })?;
        // The strict parse above names the line of a bad key; the laws it read fill what the
        // file leaves out with untuned values, so they are read again over the shipped gains.
        let mut config = config;
        let mut table: toml::Table = toml::from_str(text).map_err(|e| ConfigError::Parse {
            origin: origin.into(),
            message: e.message().to_string(),
        })?;
        if let Some(toml::Value::Table(laws)) = table.remove("laws") {
            config.laws = LawConfig::from_toml_table(laws).map_err(|e| ConfigError::Parse {
                origin: origin.into(),
                message: format!("[laws]: {e}"),
            })?;
        }
        Ok(config)
    }

    /// Reads a file.
    pub fn from_file(path: &std::path::Path) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Read {
            path: path.display().to_string(),
            source,
        })?;
        Self::from_toml(&text, &path.display().to_string())
    }

    /// The control law named by `daemon.controller`.
    fn law(&self) -> Result<LawName, ConfigError> {
        self.daemon
            .controller
            .parse()
            .map_err(|e: crate::laws::UnknownLaw| {
                invalid(
                    "daemon.controller",
                    &self.daemon.controller,
                    &format!("unknown controller; expected one of {}", e.expected),
                )
            })
    }

    /// Checks every value and returns the typed settings; the first bad value is an error
    /// naming its key.
    pub fn check(self) -> Result<Settings, ConfigError> {
        let d = &self.daemon;
        let law = self.law()?;
        let bus = d
            .bus
            .parse::<canbus::BusSpec>()
            .map_err(|e| invalid("daemon.bus", &d.bus, &e.to_string()))?;
        if !(d.control_rate_hz.is_finite()
            && d.control_rate_hz > 0.0
            && d.control_rate_hz <= 10_000.0)
        {
            return Err(invalid(
                "daemon.control_rate_hz",
                d.control_rate_hz,
                "must lie in (0, 10000] Hz",
            ));
        }
        // The phase lock settles on any share of the period (see runtime::phase); 0.9 keeps
        // a tenth of it for the cycle's own work.
        if !(d.sensor_wait.is_finite() && d.sensor_wait > 0.0 && d.sensor_wait < 0.9) {
            return Err(invalid(
                "daemon.sensor_wait",
                d.sensor_wait,
                "must lie in (0, 0.9): a share of the control period",
            ));
        }
        if d.sensor_timeout_cycles == 0 {
            return Err(invalid(
                "daemon.sensor_timeout_cycles",
                0,
                "must be at least 1",
            ));
        }
        if !(d.status_period_ms.is_finite() && d.status_period_ms > 0.0) {
            return Err(invalid(
                "daemon.status_period_ms",
                d.status_period_ms,
                "must be above zero",
            ));
        }
        if d.e2e_max_delta == 0 || d.e2e_max_delta > 14 {
            return Err(invalid(
                "daemon.e2e_max_delta",
                d.e2e_max_delta,
                "must lie in 1..=14",
            ));
        }
        if let Some((key, value, factor)) = self.laws.rate_outside_range() {
            let (lo, hi) = crate::laws::config::RATE_FACTORS;
            return Err(invalid(
                &key,
                value,
                &format!("is {factor:.3} times the shipped rate; suspd accepts {lo} to {hi} times, the range measured on the validation set"),
            ));
        }
        let realtime = self.realtime_plan()?;
        let log_format = match self.log.format.as_str() {
            "text" => LogFormat::Text,
            "json" => LogFormat::Json,
            other => return Err(invalid("log.format", other, "must be text or json")),
        };
        self.vehicle
            .validate()
            .map_err(|(key, v)| invalid(&format!("vehicle.{key}"), v, "out of range"))?;
        // The observer is designed here once, so a set of sensors that cannot observe the
        // car is refused by `--check` and at start-up alike.
        let observer = match d.measurements {
            Measurements::Sensor => Some(crate::observer::Observer::new(
                &self.observer,
                &self.vehicle,
                1.0 / d.control_rate_hz,
            )?),
            Measurements::State => {
                // The relative state's corner comes from the observer's road settings.
                self.observer.check().map_err(|(key, value, rule)| {
                    ConfigError::Observer(crate::observer::ObserverError::Invalid {
                        key,
                        value,
                        rule,
                    })
                })?;
                None
            }
        };
        if self.secoc.enabled && self.daemon.control_rate_hz > 0.0 {
            for (key, value) in [
                ("secoc.key_file", &self.secoc.key_file),
                ("secoc.state_file", &self.secoc.state_file),
            ] {
                if value.is_empty() {
                    return Err(invalid(key, "\"\"", "must name a file"));
                }
            }
        }
        Ok(Settings {
            observer,
            estimate_log: None,
            secoc_key: None,
            file: self,
            bus,
            law,
            log_format,
            realtime,
        })
    }

    fn realtime_plan(&self) -> Result<RealtimePlan, ConfigError> {
        let r = &self.realtime;
        let fifo_priority = match r.priority {
            0 => None,
            p @ 1..=99 => Some(p),
            p => return Err(invalid("realtime.priority", p, "must lie in 0..=99")),
        };
        if let Some(cpu) = r.cpu {
            let allowed = crate::runtime::realtime::allowed_cpus();
            if !allowed.contains(&cpu) {
                let list: Vec<String> = allowed.iter().map(usize::to_string).collect();
                return Err(invalid(
                    "realtime.cpu",
                    cpu,
                    &format!(
                        "not a CPU this process may run on (allowed: {})",
                        list.join(", ")
                    ),
                ));
            }
        }
        Ok(RealtimePlan {
            fifo_priority,
            lock_memory: r.lock_memory,
            cpu: r.cpu,
            timer_slack_ns: r.timer_slack_ns,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn validated(text: &str) -> Result<(), String> {
        Config::from_toml(text, "test.toml")
            .and_then(Config::check)
            .map(|_| ())
            .map_err(|e| format!("{:#}", anyhow::Error::from(e)))
    }

    #[test]
    fn a_cpu_this_process_cannot_run_on_names_the_key() {
        for bad in ["5000", "1024", "100000000"] {
            let error = validated(&format!("[realtime]\ncpu = {bad}\n")).unwrap_err();
            assert!(
                error.contains("realtime.cpu") && error.contains("allowed"),
                "{bad}: {error}"
            );
        }
        let first = crate::runtime::realtime::allowed_cpus()[0];
        assert_eq!(validated(&format!("[realtime]\ncpu = {first}\n")), Ok(()));
    }

    #[test]
    fn typed_values_come_from_the_file() {
        let settings = Config::from_toml(
            "[daemon]\nbus = \"udp:127.0.0.1:1,127.0.0.1:2\"\ncontroller = \"smc-tanh\"\n[log]\nformat = \"json\"\n[realtime]\npriority = 80\n",
            "test.toml",
        )
        .and_then(Config::check)
        .unwrap();
        assert_eq!(settings.law, LawName::SmcTanh);
        assert_eq!(settings.log_format, LogFormat::Json);
        assert_eq!(settings.realtime.fifo_priority, Some(80));
        assert!(matches!(settings.bus, canbus::BusSpec::Udp(_)));
        for (text, key) in [
            ("[realtime]\npriority = 100\n", "realtime.priority"),
            ("[log]\nformat = \"xml\"\n", "log.format"),
            ("[daemon]\ncontroller = \"fuzzy\"\n", "daemon.controller"),
        ] {
            let error = validated(text).unwrap_err();
            assert!(error.contains(key), "{text}: {error}");
        }
    }

    #[test]
    fn the_sensor_path_designs_its_observer_at_check_and_names_what_is_wrong() {
        let sensor = "[daemon]\nmeasurements = \"sensor\"\n";
        let settings = Config::from_toml(sensor, "test.toml")
            .and_then(Config::check)
            .unwrap();
        assert!(settings.observer.is_some());
        assert!(validated("").is_ok());
        for (extra, says) in [
            (
                "[observer]\ngyro_noise = 0.0\n",
                "config: observer.gyro_noise = 0: must be a finite number above zero",
            ),
            (
                "[observer]\nsensors = [\"pitch_rate\", \"roll_rate\"]\n",
                "config: observer: at 5 m/s the Riccati iteration did not converge: these sensors and noise figures cannot observe the car",
            ),
            ("[observer]\nsensors = [\"radar\"]\n", "no sensor \"radar\""),
            ("[observer]\nroad_brake = 0.01\n", "unknown field `road_brake`"),
        ] {
            let error = validated(&format!("{sensor}{extra}")).unwrap_err();
            assert_eq!(error.matches(says).count(), 1, "{extra}: {error}");
            assert_eq!(error.matches("did not converge").count(), error.contains("Riccati") as usize, "{error}");
            assert!(!error.contains('\n'), "{error}");
        }
        let error = validated("[daemon]\nmeasurements = \"radar\"\n").unwrap_err();
        assert!(
            error.contains("line 2: unknown variant `radar`, expected `state` or `sensor`"),
            "{error}"
        );
    }

    #[test]
    fn the_state_path_s_positions_are_relative_by_default_and_checked_with_the_road_break() {
        let state = "[daemon]\nmeasurements = \"state\"\n";
        let config = Config::from_toml(state, "test.toml").unwrap();
        assert_eq!(config.daemon.state_positions, StatePositions::Relative);
        let absolute = format!("{state}state_positions = \"absolute\"\n");
        let config = Config::from_toml(&absolute, "test.toml").unwrap();
        assert_eq!(config.daemon.state_positions, StatePositions::Absolute);
        assert_eq!(validated(&absolute), Ok(()));
        let error = validated(&format!("{state}state_positions = \"sideways\"\n")).unwrap_err();
        assert!(
            error.contains("unknown variant `sideways`, expected `relative` or `absolute`"),
            "{error}"
        );
        let error = validated(&format!("{state}[observer]\nroad_break = -1.0\n")).unwrap_err();
        assert!(error.contains("observer.road_break = -1"), "{error}");
    }

    #[test]
    fn the_defaults_are_valid() {
        assert_eq!(validated(""), Ok(()));
    }

    #[test]
    fn a_sensor_wait_outside_the_period_names_the_key() {
        for bad in ["0.0", "0.95", "-0.1", "nan"] {
            let error = validated(&format!("[daemon]\nsensor_wait = {bad}\n")).unwrap_err();
            assert!(error.contains("daemon.sensor_wait"), "{bad}: {error}");
        }
        assert_eq!(validated("[daemon]\nsensor_wait = 0.3\n"), Ok(()));
    }
}
