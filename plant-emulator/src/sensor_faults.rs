//! Sensor faults on request, per sensor and start time: `SENSOR:KIND@START[+DURATION]`, e.g.
//! `hub_fl:stuck@5`, `pitch_rate:bias@3.5`, `ride_rr:gain@2+1`, `body_accel:missing@4+0.01`.
//!
//! Kinds: `stuck` holds the last reading before the start; `bias` adds a step of 10 σ (the
//! sensor's white-noise σ in the params file); `gain` multiplies the reading by 1.5 (a 50 %
//! gain error); `missing` withholds the SENSOR frame that carries the sensor. Without a
//! duration the fault lasts to the end of the run.

use crate::sensors::Sensed;

/// One chassis sensor.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Sensor {
    /// Ride height (suspension deflection) of corner FL, FR, RL, RR (0..4).
    RideHeight(usize),
    /// Hub accelerometer of corner FL, FR, RL, RR (0..4).
    HubAccel(usize),
    /// Body IMU vertical acceleration.
    BodyAccel,
    /// Body IMU pitch rate.
    PitchRate,
    /// Body IMU roll rate.
    RollRate,
    /// Seat accelerometer.
    SeatAccel,
    /// Seat deflection.
    SeatDeflection,
}

const CORNERS: [&str; 4] = ["fl", "fr", "rl", "rr"];

impl Sensor {
    /// Every sensor, in the order of the SENSOR group's signals.
    pub const ALL: [Sensor; 13] = [
        Sensor::RideHeight(0),
        Sensor::RideHeight(1),
        Sensor::RideHeight(2),
        Sensor::RideHeight(3),
        Sensor::HubAccel(0),
        Sensor::HubAccel(1),
        Sensor::HubAccel(2),
        Sensor::HubAccel(3),
        Sensor::BodyAccel,
        Sensor::PitchRate,
        Sensor::RollRate,
        Sensor::SeatAccel,
        Sensor::SeatDeflection,
    ];

    /// Its name on the command line: `ride_fl`, `hub_rr`, `body_accel`, `pitch_rate`,
    /// `roll_rate`, `seat_accel`, `seat_deflection`.
    pub fn name(self) -> String {
        match self {
            Sensor::RideHeight(c) => format!("ride_{}", CORNERS[c % 4]),
            Sensor::HubAccel(c) => format!("hub_{}", CORNERS[c % 4]),
            Sensor::BodyAccel => "body_accel".into(),
            Sensor::PitchRate => "pitch_rate".into(),
            Sensor::RollRate => "roll_rate".into(),
            Sensor::SeatAccel => "seat_accel".into(),
            Sensor::SeatDeflection => "seat_deflection".into(),
        }
    }

    /// The sensor of a name.
    pub fn parse(name: &str) -> Option<Sensor> {
        Sensor::ALL.into_iter().find(|s| s.name() == name)
    }

    /// Which SENSOR frame carries it: 0 ride height, 1 hub accelerations, 2 body motion
    /// (IMU and seat accelerometer), 3 seat deflection.
    pub fn frame(self) -> usize {
        match self {
            Sensor::RideHeight(_) => 0,
            Sensor::HubAccel(_) => 1,
            Sensor::BodyAccel | Sensor::PitchRate | Sensor::RollRate | Sensor::SeatAccel => 2,
            Sensor::SeatDeflection => 3,
        }
    }

    /// Its value in a reading.
    pub fn get(self, s: &Sensed) -> f64 {
        match self {
            Sensor::RideHeight(c) => s.deflection[c % 4],
            Sensor::HubAccel(c) => s.hub_accel[c % 4],
            Sensor::BodyAccel => s.body_accel,
            Sensor::PitchRate => s.pitch_rate,
            Sensor::RollRate => s.roll_rate,
            Sensor::SeatAccel => s.seat_accel,
            Sensor::SeatDeflection => s.seat_deflection,
        }
    }

    fn slot(self, s: &mut Sensed) -> &mut f64 {
        match self {
            Sensor::RideHeight(c) => &mut s.deflection[c % 4],
            Sensor::HubAccel(c) => &mut s.hub_accel[c % 4],
            Sensor::BodyAccel => &mut s.body_accel,
            Sensor::PitchRate => &mut s.pitch_rate,
            Sensor::RollRate => &mut s.roll_rate,
            Sensor::SeatAccel => &mut s.seat_accel,
            Sensor::SeatDeflection => &mut s.seat_deflection,
        }
    }
}

/// What goes wrong with a sensor.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SensorFaultKind {
    /// Holds the last reading before the fault.
    Stuck,
    /// A step of 10 σ.
    BiasStep,
    /// Reads 1.5 times the value.
    GainError,
    /// Its frame is not sent.
    Missing,
}

impl SensorFaultKind {
    /// Its name on the command line.
    pub fn name(self) -> &'static str {
        match self {
            SensorFaultKind::Stuck => "stuck",
            SensorFaultKind::BiasStep => "bias",
            SensorFaultKind::GainError => "gain",
            SensorFaultKind::Missing => "missing",
        }
    }
}

/// A bias step, in white-noise σ of the sensor.
pub const BIAS_STEP_SIGMAS: f64 = 10.0;
/// A gain error: the factor on the reading.
pub const GAIN_ERROR_FACTOR: f64 = 1.5;

/// One fault of one sensor over an interval of simulated time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorFault {
    /// Which sensor.
    pub sensor: Sensor,
    /// What goes wrong.
    pub kind: SensorFaultKind,
    /// s, simulated time it starts.
    pub start: f64,
    /// s, how long it lasts (to the end of the run when absent).
    pub duration: Option<f64>,
}

impl SensorFault {
    fn active(&self, time: f64) -> bool {
        time >= self.start && self.duration.is_none_or(|d| time < self.start + d)
    }
}

impl std::fmt::Display for SensorFault {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{}:{}@{}",
            self.sensor.name(),
            self.kind.name(),
            self.start
        )?;
        if let Some(d) = self.duration {
            write!(f, "+{d}")?;
        }
        Ok(())
    }
}

impl std::str::FromStr for SensorFault {
    type Err = String;

    fn from_str(text: &str) -> Result<Self, String> {
        let shape = "the form is SENSOR:KIND@START[+DURATION], e.g. hub_fl:stuck@5";
        let (sensor, rest) = text
            .split_once(':')
            .ok_or_else(|| format!("sensor fault {text:?}: {shape}"))?;
        let (kind, when) = rest
            .split_once('@')
            .ok_or_else(|| format!("sensor fault {text:?}: {shape}"))?;
        let sensor = Sensor::parse(sensor).ok_or_else(|| {
            let names: Vec<String> = Sensor::ALL.iter().map(|s| s.name()).collect();
            format!(
                "sensor fault {text:?}: no sensor {sensor:?} (sensors: {})",
                names.join(", ")
            )
        })?;
        let kind = [
            SensorFaultKind::Stuck,
            SensorFaultKind::BiasStep,
            SensorFaultKind::GainError,
            SensorFaultKind::Missing,
        ]
        .into_iter()
        .find(|k| k.name() == kind)
        .ok_or_else(|| {
            format!(
                "sensor fault {text:?}: no fault kind {kind:?} (kinds: stuck, bias, gain, missing)"
            )
        })?;
        let (start, duration) =
            parse_interval(when).map_err(|e| format!("sensor fault {text:?}: {e}"))?;
        Ok(SensorFault {
            sensor,
            kind,
            start,
            duration,
        })
    }
}

/// `START[+DURATION]` in seconds, each zero or above (shared by the wire faults).
pub(crate) fn parse_interval(when: &str) -> Result<(f64, Option<f64>), String> {
    let (start, duration) = match when.split_once('+') {
        Some((s, d)) => (s, Some(d)),
        None => (when, None),
    };
    let seconds = |v: &str, what: &str| -> Result<f64, String> {
        v.parse::<f64>()
            .ok()
            .filter(|x| x.is_finite() && *x >= 0.0)
            .ok_or_else(|| format!("{what} {v:?} is not a time in seconds, zero or above"))
    };
    Ok((
        seconds(start, "start")?,
        duration.map(|d| seconds(d, "duration")).transpose()?,
    ))
}

/// The faults of a run, with what a stuck sensor holds.
#[derive(Debug, Clone, Default)]
pub struct FaultPlan {
    faults: Vec<(SensorFault, Option<f64>)>,
}

impl FaultPlan {
    /// A plan of these faults.
    pub fn new(faults: Vec<SensorFault>) -> Self {
        FaultPlan {
            faults: faults.into_iter().map(|f| (f, None)).collect(),
        }
    }

    /// The faults.
    pub fn faults(&self) -> impl Iterator<Item = &SensorFault> {
        self.faults.iter().map(|(f, _)| f)
    }

    /// The faults active at `time` applied to a reading; `previous` is the last reading
    /// sent (what a sensor sticks at); `sigma` gives each sensor's noise σ.
    pub fn apply(
        &mut self,
        reading: &mut Sensed,
        previous: &Sensed,
        time: f64,
        sigma: impl Fn(Sensor) -> f64,
    ) {
        for (fault, held) in &mut self.faults {
            if !fault.active(time) {
                *held = None;
                continue;
            }
            let slot = fault.sensor.slot(reading);
            match fault.kind {
                SensorFaultKind::Stuck => {
                    *slot = *held.get_or_insert(fault.sensor.get(previous));
                }
                SensorFaultKind::BiasStep => *slot += BIAS_STEP_SIGMAS * sigma(fault.sensor),
                SensorFaultKind::GainError => *slot *= GAIN_ERROR_FACTOR,
                SensorFaultKind::Missing => {}
            }
        }
    }

    /// Which of the four SENSOR frames go out at `time`.
    pub fn frames_present(&self, time: f64) -> [bool; 4] {
        let mut present = [true; 4];
        for (fault, _) in &self.faults {
            if fault.kind == SensorFaultKind::Missing && fault.active(time) {
                present[fault.sensor.frame()] = false;
            }
        }
        present
    }
}
