//! Faults on the wire, on request: what a gateway's bus does to the measurement frames
//! (`--inject KIND@START[+DURATION][:ARG[:ARG]]`, times in simulated seconds, no duration:
//! to the end of the run). Each acts on the measurement set (STATE or SENSOR) of every
//! cycle while it lasts:
//!
//! | kind | what | args |
//! |---|---|---|
//! | `drop` | frame FRAME (0..3) of the set is not sent | FRAME, default 0 |
//! | `bad-crc` | the set's first frame goes out with a flipped CHECKSUM bit | |
//! | `stuck-counter` | its COUNTER stops where it was (CRC valid) | |
//! | `counter-jump` | its COUNTER jumps by 5, once, at START (CRC valid) | |
//! | `out-of-range` | a signal of it at its largest raw value, beyond the DBC range (CRC valid) | |
//! | `wrong-length` | it goes out 6 bytes long | |
//! | `flood` | frames of an unknown id (0x7AB) beside the set | FRAMES_PER_S, default 7400 |
//! | `delay` | the set goes out MS late, every set or one every EVERY_MS; the sets after it wait behind it (a link delivers in order) | MS[:EVERY_MS] |
//! | `burst` | sets are held and go out N at once | N, default 2 |
//! | `duplicate` | every frame of the set goes out twice | |

use std::time::Duration;

use canbus::{CanFrame, CanId};
use suspension_dbc::e2e::protect;
use suspension_dbc::Message;

/// What happens to the frames.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum WireFaultKind {
    /// Frame `0` of the set is not sent.
    Drop(usize),
    /// A flipped CHECKSUM bit.
    BadCrc,
    /// The COUNTER stops.
    StuckCounter,
    /// The COUNTER jumps by [`COUNTER_JUMP`] once.
    CounterJump,
    /// A signal beyond its range.
    OutOfRange,
    /// A short frame.
    WrongLength,
    /// Unknown-id frames per second.
    Flood(f64),
    /// Late by this much, every set or one every `every`.
    Delay {
        /// How late.
        late: Duration,
        /// One set in this interval is late; `None`: every set.
        every: Option<Duration>,
    },
    /// Sets go out this many at once.
    Burst(usize),
    /// Every frame twice.
    Duplicate,
}

/// The COUNTER step of a `counter-jump`: past the receivers' `max_delta` (2).
pub const COUNTER_JUMP: u8 = 5;
/// The id of a `flood`'s frames: not in the database.
pub const FLOOD_ID: u16 = 0x7AB;
/// A 1 Mbit/s bus's worth of shortest frames, about.
pub const FLOOD_DEFAULT_FPS: f64 = 7400.0;

impl WireFaultKind {
    /// Its name on the command line.
    pub fn name(&self) -> &'static str {
        match self {
            WireFaultKind::Drop(_) => "drop",
            WireFaultKind::BadCrc => "bad-crc",
            WireFaultKind::StuckCounter => "stuck-counter",
            WireFaultKind::CounterJump => "counter-jump",
            WireFaultKind::OutOfRange => "out-of-range",
            WireFaultKind::WrongLength => "wrong-length",
            WireFaultKind::Flood(_) => "flood",
            WireFaultKind::Delay { .. } => "delay",
            WireFaultKind::Burst(_) => "burst",
            WireFaultKind::Duplicate => "duplicate",
        }
    }
}

/// One fault over an interval of simulated time.
#[derive(Debug, Clone, PartialEq)]
pub struct WireFault {
    /// What happens.
    pub kind: WireFaultKind,
    /// s, simulated time it starts.
    pub start: f64,
    /// s, how long it lasts (to the end of the run when absent).
    pub duration: Option<f64>,
    /// As given on the command line.
    pub text: String,
}

impl WireFault {
    fn active(&self, time: f64) -> bool {
        time >= self.start && self.duration.is_none_or(|d| time < self.start + d)
    }
}

impl std::fmt::Display for WireFault {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.text)
    }
}

const KINDS: &str = "drop, bad-crc, stuck-counter, counter-jump, out-of-range, wrong-length, flood, delay, burst, duplicate";

impl std::str::FromStr for WireFault {
    type Err = String;

    fn from_str(text: &str) -> Result<Self, String> {
        let shape = "the form is KIND@START[+DURATION][:ARG[:ARG]], e.g. delay@2+10:5:50";
        let bad = |what: String| format!("--inject {text:?}: {what}");
        let (kind, rest) = text.split_once('@').ok_or_else(|| bad(shape.into()))?;
        let mut parts = rest.split(':');
        let when = parts.next().unwrap_or_default();
        let args: Vec<&str> = parts.collect();
        let (start, duration) = crate::sensor_faults::parse_interval(when).map_err(bad)?;
        let number = |v: &str, what: &str| -> Result<f64, String> {
            v.parse::<f64>()
                .ok()
                .filter(|x| x.is_finite() && *x >= 0.0)
                .ok_or_else(|| bad(format!("{what} {v:?} is not a number, zero or above")))
        };
        let arg = |i: usize| args.get(i).copied();
        let ms = |v: &str, what: &str| -> Result<Duration, String> {
            Ok(Duration::from_secs_f64(number(v, what)? / 1e3))
        };
        let kind = match kind {
            "drop" => {
                let frame = arg(0).map_or(Ok(0.0), |v| number(v, "frame"))? as usize;
                if frame > 3 {
                    return Err(bad(format!("frame {frame}: a set has frames 0..3")));
                }
                WireFaultKind::Drop(frame)
            }
            "bad-crc" => WireFaultKind::BadCrc,
            "stuck-counter" => WireFaultKind::StuckCounter,
            "counter-jump" => WireFaultKind::CounterJump,
            "out-of-range" => WireFaultKind::OutOfRange,
            "wrong-length" => WireFaultKind::WrongLength,
            "flood" => {
                let fps =
                    arg(0).map_or(Ok(FLOOD_DEFAULT_FPS), |v| number(v, "frames per second"))?;
                WireFaultKind::Flood(fps)
            }
            "delay" => {
                let late = ms(
                    arg(0).ok_or_else(|| bad("delay needs :MS".into()))?,
                    "delay (ms)",
                )?;
                let every = arg(1).map(|v| ms(v, "interval (ms)")).transpose()?;
                if every.is_some_and(|e| e.is_zero()) {
                    return Err(bad("the interval must be above zero".into()));
                }
                WireFaultKind::Delay { late, every }
            }
            "burst" => {
                let n = arg(0).map_or(Ok(2.0), |v| number(v, "sets"))? as usize;
                if !(2..=50).contains(&n) {
                    return Err(bad(format!("burst of {n} sets: 2..=50")));
                }
                WireFaultKind::Burst(n)
            }
            "duplicate" => WireFaultKind::Duplicate,
            other => return Err(bad(format!("no fault kind {other:?} (kinds: {KINDS})"))),
        };
        Ok(WireFault {
            kind,
            start,
            duration,
            text: text.to_string(),
        })
    }
}

/// When a cycle's frames go out.
#[derive(Debug, Clone, PartialEq)]
pub enum Delivery {
    /// Now.
    Now(Vec<CanFrame>),
    /// This much later.
    Late(Vec<CanFrame>, Duration),
    /// Not yet: held for a burst.
    Held,
}

/// The wire faults of a run.
#[derive(Debug, Clone, Default)]
pub struct WirePlan {
    faults: Vec<WireFault>,
    /// Per fault: the frames it spoilt, sent or dropped (sets, for delay and burst).
    affected: Vec<u64>,
    stuck_counter: Option<u8>,
    held: Vec<CanFrame>,
    held_sets: usize,
    flood_owed: f64,
    last_late_at: Option<f64>,
}

fn counter_of(frame: &CanFrame) -> u8 {
    frame.data().get(6).map_or(0, |b| b >> 4)
}

/// The frame with its payload changed by `change` and protected again with `counter`.
fn reprotected(
    frame: &CanFrame,
    counter: u8,
    change: impl FnOnce(&mut [u8; 8], &suspension_dbc::MessageSpec),
) -> CanFrame {
    let Ok(message) = Message::from_frame(frame) else {
        return *frame;
    };
    let spec = message.spec();
    let mut payload = [0u8; 8];
    let data = frame.data();
    payload[..data.len().min(8)].copy_from_slice(&data[..data.len().min(8)]);
    change(&mut payload, spec);
    protect(
        spec,
        &mut payload,
        counter % suspension_dbc::e2e::COUNTER_MODULUS,
    );
    CanFrame::new(frame.id(), &payload).unwrap_or(*frame)
}

impl WirePlan {
    /// A plan of these faults.
    pub fn new(faults: Vec<WireFault>) -> Self {
        WirePlan {
            affected: vec![0; faults.len()],
            faults,
            ..WirePlan::default()
        }
    }

    /// The faults.
    pub fn faults(&self) -> &[WireFault] {
        &self.faults
    }

    /// Per fault, in order: the frames it spoilt, sent or dropped so far (for `delay` and
    /// `burst`, the sets it held back).
    pub fn affected(&self) -> &[u64] {
        &self.affected
    }

    /// The faults active at `time` (s) applied to a cycle's frames, `set` of which (the
    /// first ones) are the measurement set; `period` is the control period.
    pub fn apply(
        &mut self,
        time: f64,
        mut frames: Vec<CanFrame>,
        set: usize,
        period: Duration,
    ) -> Delivery {
        let set = set.min(frames.len());
        let mut late = None;
        let mut burst = None;
        let mut stuck = false;
        let mut extra = Vec::new();
        let mut drop = [false; 4];
        let faults = self.faults.clone();
        for (index, fault) in faults.iter().enumerate().filter(|(_, f)| f.active(time)) {
            let touched = match fault.kind {
                WireFaultKind::Drop(i) if i < set => {
                    drop[i] = true;
                    1
                }
                WireFaultKind::BadCrc if set > 0 => {
                    let mut payload = frames[0].data().to_vec();
                    if let Some(checksum) = payload.get_mut(7) {
                        *checksum ^= 0x01;
                    }
                    if let Ok(f) = CanFrame::new(frames[0].id(), &payload) {
                        frames[0] = f;
                    }
                    1
                }
                WireFaultKind::StuckCounter if set > 0 => {
                    stuck = true;
                    let counter = *self.stuck_counter.get_or_insert(counter_of(&frames[0]));
                    frames[0] = reprotected(&frames[0], counter, |_, _| {});
                    1
                }
                // Once per fault: the first frame of its interval.
                WireFaultKind::CounterJump if set > 0 && self.affected[index] == 0 => {
                    let counter = counter_of(&frames[0]) + COUNTER_JUMP;
                    frames[0] = reprotected(&frames[0], counter, |_, _| {});
                    1
                }
                WireFaultKind::OutOfRange if set > 0 => {
                    let counter = counter_of(&frames[0]);
                    frames[0] = reprotected(&frames[0], counter, |payload, spec| {
                        let beyond = spec.signals.iter().find(|s| {
                            s.mux_value.is_none()
                                && !s.multiplexor
                                && !matches!(s.name, "COUNTER" | "CHECKSUM")
                                && s.raw_limits().1 as f64 * s.factor + s.offset > s.max
                        });
                        if let Some(s) = beyond {
                            s.set_raw_unchecked(payload, s.raw_limits().1);
                        }
                    });
                    1
                }
                WireFaultKind::WrongLength if set > 0 => {
                    let data = frames[0].data();
                    if let Ok(f) = CanFrame::new(frames[0].id(), &data[..data.len().min(6)]) {
                        frames[0] = f;
                    }
                    1
                }
                WireFaultKind::Flood(fps) => {
                    self.flood_owed += fps * period.as_secs_f64();
                    let before = extra.len();
                    while self.flood_owed >= 1.0 {
                        self.flood_owed -= 1.0;
                        if let Ok(f) = CanFrame::new(CanId::Standard(FLOOD_ID), &[0xA5; 8]) {
                            extra.push(f);
                        }
                    }
                    (extra.len() - before) as u64
                }
                WireFaultKind::Delay { late: by, every } => {
                    let due = match (every, self.last_late_at) {
                        (None, _) | (Some(_), None) => true,
                        (Some(e), Some(last)) => time - last >= e.as_secs_f64() - 1e-9,
                    };
                    if due {
                        self.last_late_at = Some(time);
                        late = Some(by);
                    }
                    u64::from(due)
                }
                WireFaultKind::Burst(n) => {
                    burst = Some(n);
                    1
                }
                WireFaultKind::Duplicate => {
                    let copies: Vec<CanFrame> = frames[..set].to_vec();
                    extra.extend(copies);
                    set as u64
                }
                _ => 0,
            };
            self.affected[index] += touched;
        }
        if !stuck {
            self.stuck_counter = None;
        }
        let mut out: Vec<CanFrame> = frames
            .iter()
            .enumerate()
            .filter(|(i, _)| *i >= set || !drop.get(*i).copied().unwrap_or(false))
            .map(|(_, f)| *f)
            .collect();
        out.extend(extra);
        if let Some(n) = burst {
            self.held.extend(out);
            self.held_sets += 1;
            if self.held_sets < n {
                return Delivery::Held;
            }
            self.held_sets = 0;
            out = std::mem::take(&mut self.held);
        } else if !self.held.is_empty() {
            // A burst ended: what it held goes out first.
            let mut all = std::mem::take(&mut self.held);
            self.held_sets = 0;
            all.extend(out);
            out = all;
        }
        match late {
            Some(by) => Delivery::Late(out, by),
            None => Delivery::Now(out),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use suspension_dbc::e2e::{E2eConfig, E2eReceiver};

    fn sets(n: usize) -> Vec<Vec<CanFrame>> {
        let mut encoder = crate::frames::StateEncoder::new();
        (0..n)
            .map(|_| encoder.encode(&[0.0; 16]).to_vec())
            .collect()
    }

    fn apply(plan: &mut WirePlan, time: f64, set: &[CanFrame]) -> Delivery {
        plan.apply(time, set.to_vec(), set.len(), Duration::from_millis(2))
    }

    #[test]
    fn every_kind_parses_and_a_bad_spec_names_the_form() {
        for text in [
            "drop@1",
            "drop@1+2:3",
            "bad-crc@0",
            "stuck-counter@1+0.1",
            "counter-jump@2",
            "out-of-range@1",
            "wrong-length@1",
            "flood@1+1",
            "flood@1:1000",
            "delay@0:5",
            "delay@0+24:5:50",
            "burst@0:2",
            "duplicate@3+1",
        ] {
            let fault: WireFault = text.parse().unwrap();
            assert_eq!(fault.to_string(), text);
        }
        for bad in [
            "drop",
            "drop@x",
            "drop@1:4",
            "nope@1",
            "delay@1",
            "burst@1:1",
            "delay@0:5:0",
        ] {
            assert!(bad.parse::<WireFault>().is_err(), "{bad}");
        }
    }

    #[test]
    fn outside_its_interval_a_fault_leaves_the_frames_alone() {
        let set = &sets(1)[0];
        let mut plan = WirePlan::new(vec!["bad-crc@1+1".parse().unwrap()]);
        assert_eq!(apply(&mut plan, 0.5, set), Delivery::Now(set.clone()));
        assert_ne!(apply(&mut plan, 1.5, set), Delivery::Now(set.clone()));
        assert_eq!(apply(&mut plan, 2.5, set), Delivery::Now(set.clone()));
    }

    #[test]
    fn counter_faults_keep_a_valid_checksum_and_break_the_sequence() {
        let spec = suspension_dbc::StateBodyPos::SPEC;
        let check = |plan: &mut WirePlan,
                     times: &[f64]|
         -> Vec<Result<u8, suspension_dbc::e2e::E2eError>> {
            let mut rx = E2eReceiver::new(E2eConfig::default());
            sets(times.len())
                .iter()
                .zip(times)
                .map(|(set, &t)| match apply(plan, t, set) {
                    Delivery::Now(out) => {
                        let mut p = [0u8; 8];
                        p.copy_from_slice(out[0].data());
                        rx.check(spec, &p)
                    }
                    other => panic!("{other:?}"),
                })
                .collect()
        };
        let mut jump = WirePlan::new(vec!["counter-jump@1".parse().unwrap()]);
        let got = check(&mut jump, &[0.0, 0.5, 1.0, 1.5]);
        assert!(got[1].is_ok() && got[2].is_err(), "{got:?}");
        assert_eq!(jump.affected(), [1]);
        // Each counter-jump fault jumps once, the first frame of its interval.
        let mut two = WirePlan::new(vec![
            "counter-jump@1+0.1".parse().unwrap(),
            "counter-jump@2+0.1".parse().unwrap(),
        ]);
        let got = check(&mut two, &[0.0, 1.0, 1.05, 1.5, 1.6, 1.7, 2.0, 2.05]);
        let failed: Vec<usize> = (0..got.len()).filter(|&i| got[i].is_err()).collect();
        assert!(failed.contains(&1) && failed.contains(&6), "{got:?}");
        assert_eq!(two.affected(), [1, 1]);
        let mut stuck = WirePlan::new(vec!["stuck-counter@1".parse().unwrap()]);
        let got = check(&mut stuck, &[0.0, 1.0, 1.1, 1.2]);
        assert!(
            got[1].is_ok() && got[2].is_err() && got[3].is_err(),
            "{got:?}"
        );
        assert_eq!(stuck.affected(), [3]);
    }

    #[test]
    fn burst_holds_sets_and_delay_marks_one_set_an_interval() {
        let all = sets(4);
        let mut plan = WirePlan::new(vec!["burst@0:2".parse().unwrap()]);
        assert_eq!(apply(&mut plan, 0.0, &all[0]), Delivery::Held);
        match apply(&mut plan, 0.002, &all[1]) {
            Delivery::Now(out) => assert_eq!(out, [all[0].clone(), all[1].clone()].concat()),
            other => panic!("{other:?}"),
        }
        let mut plan = WirePlan::new(vec!["delay@0:5:50".parse().unwrap()]);
        let late: Vec<bool> = (0..100)
            .map(|i| matches!(apply(&mut plan, i as f64 * 0.002, &all[0]), Delivery::Late(_, d) if d == Duration::from_millis(5)))
            .collect();
        assert_eq!(late.iter().filter(|l| **l).count(), 4, "{late:?}");
        assert_eq!(plan.affected(), [4]);
    }

    #[test]
    fn drop_flood_duplicate_and_wrong_length_shape_the_set() {
        let set = &sets(1)[0];
        let count = |plan: &mut WirePlan| match apply(plan, 1.0, set) {
            Delivery::Now(out) => out,
            other => panic!("{other:?}"),
        };
        assert_eq!(
            count(&mut WirePlan::new(vec!["drop@0:2".parse().unwrap()])).len(),
            3
        );
        assert_eq!(
            count(&mut WirePlan::new(vec!["duplicate@0".parse().unwrap()])).len(),
            8
        );
        let mut flooding = WirePlan::new(vec!["flood@0:5000".parse().unwrap()]);
        let flood = count(&mut flooding);
        assert_eq!(
            flood
                .iter()
                .filter(|f| f.id() == CanId::Standard(FLOOD_ID))
                .count(),
            10
        );
        assert_eq!(flooding.affected(), [10]);
        let short = count(&mut WirePlan::new(vec!["wrong-length@0".parse().unwrap()]));
        assert_eq!(short[0].data().len(), 6);
    }
}
