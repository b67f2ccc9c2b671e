//! Roads as functions of continuous time: the height under each wheel (FL, FR, RL, RR).
//!
//! Rear wheels follow the front ones on the same track, delayed by δ = (a + b)/V (paper
//! eq. 8). Profiles as users name them:
//!
//! | name | road |
//! |---|---|
//! | `paper-bumps` | the paper's bump sequence (see [`paper`]) |
//! | `iso8608:A` .. `iso8608:H` | random road of that ISO 8608 class, left and right independent |
//! | `sine:HZ:AMPLITUDE` | a sine in time on both tracks |
//! | `sweep:F0:F1:AMPLITUDE` | a linear sine sweep from F0 to F1 Hz over the run |
//! | `step:HEIGHT[:AT]` | a step up at time AT (default 0.5 s) on both tracks |
//! | `csv:PATH` | a CSV file `t,fl,fr,rl,rr` or `t,left,right` (rear delayed), interpolated |

pub mod csv;
pub mod iso8608;
pub mod paper;
pub mod signals;

use std::path::PathBuf;

/// Heights under the four wheels as a function of time.
pub trait Road: Send + Sync + std::fmt::Debug {
    /// Heights under FL, FR, RL, RR at time `t`, m.
    fn heights(&self, t: f64) -> [f64; 4];
}

/// A road by name, before it is built for a speed and wheelbase.
#[derive(Debug, Clone, PartialEq)]
pub enum RoadSpec {
    /// The paper's bump sequence.
    PaperBumps,
    /// ISO 8608 random road of class 'A'..='H'.
    Iso8608(char),
    /// Sine in time.
    Sine {
        /// Hz.
        hz: f64,
        /// m.
        amplitude: f64,
    },
    /// Linear sweep in time over the run.
    Sweep {
        /// Start, Hz.
        from_hz: f64,
        /// End, Hz.
        to_hz: f64,
        /// m.
        amplitude: f64,
    },
    /// Step up.
    Step {
        /// m.
        height: f64,
        /// s.
        at: f64,
    },
    /// Recorded profile.
    Csv(PathBuf),
}

/// How a road is driven.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Drive {
    /// Forward speed, m/s.
    pub speed: f64,
    /// Run length, s.
    pub duration: f64,
    /// Random-road seed.
    pub seed: u64,
}

/// A profile that cannot be used.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum RoadError {
    /// The name does not parse.
    #[error("unknown road profile {0:?}: expected paper-bumps, iso8608:A..H, sine:HZ:AMP, sweep:F0:F1:AMP, step:HEIGHT[:AT] or csv:PATH")]
    Unknown(String),
    /// A number in the name is wrong.
    #[error("road profile {profile:?}: {what}")]
    BadValue {
        /// The profile given.
        profile: String,
        /// What is wrong.
        what: String,
    },
    /// The speed or duration is unusable.
    #[error("{0}")]
    BadDrive(String),
    /// A CSV file that cannot be used.
    #[error("{path}: {what}")]
    Csv {
        /// File.
        path: String,
        /// What is wrong, with the line.
        what: String,
    },
}

fn number(profile: &str, text: &str, what: &str) -> Result<f64, RoadError> {
    text.parse::<f64>()
        .ok()
        .filter(|v| v.is_finite())
        .ok_or_else(|| RoadError::BadValue {
            profile: profile.to_string(),
            what: format!("{what} {text:?} is not a number"),
        })
}

impl std::str::FromStr for RoadSpec {
    type Err = RoadError;

    fn from_str(profile: &str) -> Result<Self, RoadError> {
        let parts: Vec<&str> = profile.split(':').collect();
        let bad = |what: &str| RoadError::BadValue {
            profile: profile.to_string(),
            what: what.to_string(),
        };
        match parts.as_slice() {
            ["paper-bumps"] => Ok(RoadSpec::PaperBumps),
            ["iso8608", class] => {
                let c = class.chars().next().map(|c| c.to_ascii_uppercase());
                match c {
                    Some(c @ 'A'..='H') if class.len() == 1 => Ok(RoadSpec::Iso8608(c)),
                    _ => Err(bad("class must be one letter A..H")),
                }
            }
            ["sine", hz, amp] => {
                let hz = number(profile, hz, "frequency")?;
                let amplitude = number(profile, amp, "amplitude")?;
                if hz <= 0.0 {
                    return Err(bad("frequency must be above zero"));
                }
                Ok(RoadSpec::Sine { hz, amplitude })
            }
            ["sweep", f0, f1, amp] => {
                let from_hz = number(profile, f0, "start frequency")?;
                let to_hz = number(profile, f1, "end frequency")?;
                let amplitude = number(profile, amp, "amplitude")?;
                if from_hz <= 0.0 || to_hz <= 0.0 {
                    return Err(bad("frequencies must be above zero"));
                }
                Ok(RoadSpec::Sweep {
                    from_hz,
                    to_hz,
                    amplitude,
                })
            }
            ["step", h] => Ok(RoadSpec::Step {
                height: number(profile, h, "height")?,
                at: 0.5,
            }),
            ["step", h, at] => {
                let at = number(profile, at, "time")?;
                if at < 0.0 {
                    return Err(bad("step time must be zero or later"));
                }
                Ok(RoadSpec::Step {
                    height: number(profile, h, "height")?,
                    at,
                })
            }
            ["csv", ..] if profile.len() > 4 => Ok(RoadSpec::Csv(PathBuf::from(&profile[4..]))),
            _ => Err(RoadError::Unknown(profile.to_string())),
        }
    }
}

impl std::fmt::Display for RoadSpec {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            RoadSpec::PaperBumps => write!(f, "paper-bumps"),
            RoadSpec::Iso8608(c) => write!(f, "iso8608:{c}"),
            RoadSpec::Sine { hz, amplitude } => write!(f, "sine:{hz}:{amplitude}"),
            RoadSpec::Sweep {
                from_hz,
                to_hz,
                amplitude,
            } => write!(f, "sweep:{from_hz}:{to_hz}:{amplitude}"),
            RoadSpec::Step { height, at } => write!(f, "step:{height}:{at}"),
            RoadSpec::Csv(p) => write!(f, "csv:{}", p.display()),
        }
    }
}

impl RoadSpec {
    /// The run length a user expects of this profile, s.
    fn default_duration(&self) -> Result<f64, RoadError> {
        Ok(match self {
            RoadSpec::PaperBumps => paper::DURATION,
            RoadSpec::Iso8608(_) => 60.0,
            // The file's own length; the delay does not change it.
            RoadSpec::Csv(path) => {
                let end = csv::CsvRoad::load(path, 0.0)?.end_time();
                if end <= 0.0 {
                    return Err(RoadError::Csv {
                        path: path.display().to_string(),
                        what: format!(
                            "its last row is at t = {end} s: no length to run; give --duration"
                        ),
                    });
                }
                end
            }
            _ => 10.0,
        })
    }

    /// The length of a drive: `given` when there is one, else the profile's own (24 s for
    /// paper-bumps, 60 s for iso8608, a CSV file's last time, 10 s for the rest). At most
    /// [`MAX_DURATION_S`].
    pub fn duration(&self, given: Option<f64>) -> Result<f64, RoadError> {
        let duration = match given {
            Some(d) => d,
            None => self.default_duration()?,
        };
        if !(duration.is_finite() && duration > 0.0 && duration <= MAX_DURATION_S) {
            return Err(RoadError::BadDrive(format!(
                "duration {duration} s must lie in (0, {MAX_DURATION_S}] s (24 h)"
            )));
        }
        Ok(duration)
    }

    /// Builds the road for a drive over a car with this wheelbase (a + b).
    pub fn build(&self, drive: Drive, wheelbase: f64) -> Result<Box<dyn Road>, RoadError> {
        if !(drive.speed.is_finite() && drive.speed > 0.0) {
            return Err(RoadError::BadDrive(format!(
                "speed {} m/s must be above zero",
                drive.speed
            )));
        }
        if !(drive.duration.is_finite() && drive.duration >= 0.0) {
            return Err(RoadError::BadDrive(format!(
                "duration {} s must be zero or more",
                drive.duration
            )));
        }
        let delay = wheelbase / drive.speed;
        Ok(match self {
            RoadSpec::PaperBumps => Box::new(Tracks::new(paper::PaperBumps, delay)),
            RoadSpec::Iso8608(class) => {
                Box::new(iso8608::Iso8608Road::new(*class, drive, wheelbase)?)
            }
            RoadSpec::Sine { hz, amplitude } => Box::new(Tracks::new(
                signals::Sine {
                    hz: *hz,
                    amplitude: *amplitude,
                },
                delay,
            )),
            RoadSpec::Sweep {
                from_hz,
                to_hz,
                amplitude,
            } => Box::new(Tracks::new(
                signals::Sweep {
                    from_hz: *from_hz,
                    to_hz: *to_hz,
                    amplitude: *amplitude,
                    duration: drive.duration.max(1e-9),
                },
                delay,
            )),
            RoadSpec::Step { height, at } => Box::new(Tracks::new(
                signals::Step {
                    height: *height,
                    at: *at,
                },
                delay,
            )),
            RoadSpec::Csv(path) => Box::new(csv::CsvRoad::load(path, delay)?),
        })
    }
}

/// The longest drive, s: a day of soak testing.
pub const MAX_DURATION_S: f64 = 86_400.0;

/// Heights of the left and right tracks at the front axle as a function of time.
pub trait TrackPair: Send + Sync + std::fmt::Debug {
    /// (left, right), m.
    fn at(&self, t: f64) -> (f64, f64);
}

/// A front-axle track pair, with the rear axle following after the wheelbase delay.
#[derive(Debug)]
pub struct Tracks<T> {
    tracks: T,
    delay: f64,
}

impl<T: TrackPair> Tracks<T> {
    /// The rear follows `delay` seconds behind.
    pub fn new(tracks: T, delay: f64) -> Self {
        Tracks { tracks, delay }
    }
}

impl<T: TrackPair> Road for Tracks<T> {
    fn heights(&self, t: f64) -> [f64; 4] {
        let (fl, fr) = self.tracks.at(t);
        let (rl, rr) = self.tracks.at(t - self.delay);
        [fl, fr, rl, rr]
    }
}
