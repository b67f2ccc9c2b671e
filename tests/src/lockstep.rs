//! The closed loop in one process, in lockstep: the plant's step code and the daemon's
//! control code exchanging real encoded CAN frames (codec and E2E included) over the
//! in-process bus, one control cycle per sensor set.

use std::time::Duration;

use canbus::{InProcessBus, Transport};
use plant_emulator::actuator::ActuatorCommand;
use plant_emulator::frames::{CommandDecoder, CommandVerdict, StateEncoder};
use plant_emulator::metrics::Metrics;
use plant_emulator::model::{HEAVE, PITCH, ROLL, SEAT};
use plant_emulator::road::{Drive, RoadSpec};
use plant_emulator::sim::Simulation;
use plant_emulator::{Car, CarParams};
use suspd::frames::{CommandEncoder, StateAssembler, Verdict};
use suspd::laws::{self, ControlLaw, LawConfig, LawName};
use suspd::Vehicle;
use suspension_dbc::e2e::E2eConfig;

/// Everything one run needs.
#[derive(Debug, Clone)]
pub struct RunSpec {
    /// The law.
    pub law: LawName,
    /// The road.
    pub road: RoadSpec,
    /// Speed, duration, seed.
    pub drive: Drive,
    /// The plant's car.
    pub car: CarParams,
    /// The controller's nominal vehicle.
    pub vehicle: Vehicle,
    /// Law gains.
    pub laws: LawConfig,
    /// Control cycles per second.
    pub control_rate_hz: f64,
}

/// Body and seat motion at each control cycle, for plots.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Trace {
    /// s.
    pub time: Vec<f64>,
    /// Seat heave, m.
    pub seat: Vec<f64>,
    /// Body heave, m.
    pub heave: Vec<f64>,
    /// Pitch, rad.
    pub pitch: Vec<f64>,
    /// Roll, rad.
    pub roll: Vec<f64>,
}

/// What a run produced.
#[derive(Debug)]
pub struct RunOutcome {
    /// Performance indices.
    pub metrics: Metrics,
    /// Motion over time.
    pub trace: Trace,
    /// The law at the end of the run (for inspecting adaptation).
    pub law: Box<dyn ControlLaw>,
    /// Control cycles run.
    pub cycles: u64,
}

/// A run that could not be set up or broke down.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The road cannot be built.
    #[error(transparent)]
    Road(#[from] plant_emulator::road::RoadError),
    /// The law cannot be designed.
    #[error(transparent)]
    Law(#[from] laws::lqr::LqrDesignError),
    /// A frame went missing on the in-process bus.
    #[error("lockstep broke at cycle {cycle}: {what}")]
    Lockstep {
        /// Cycle.
        cycle: u64,
        /// What was missing.
        what: String,
    },
    /// Bus failure.
    #[error(transparent)]
    Bus(#[from] canbus::BusError),
}

const WAIT: Duration = Duration::from_secs(1);

/// Runs the closed loop over the whole road; `progress` sees the fraction done.
pub fn run(spec: &RunSpec, mut progress: impl FnMut(f64)) -> Result<RunOutcome, RunError> {
    let car = Car::new(spec.car.clone());
    let g = &spec.car.geometry;
    let road = spec
        .road
        .build(spec.drive, g.cg_to_front_axle + g.cg_to_rear_axle)?;
    let mut sim = Simulation::new(car, road);
    let dt = 1.0 / spec.control_rate_hz;
    let steps_per_cycle = (dt / sim.dt()).round().max(1.0) as u64;
    let mut law = laws::build(spec.law, &spec.laws, &spec.vehicle, dt)?;
    let bus = InProcessBus::new();
    let (mut plant_port, mut controller_port) = (bus.port(), bus.port());
    let mut states = StateEncoder::new();
    let mut commands = CommandDecoder::new(E2eConfig::default());
    let mut assembler = StateAssembler::new(E2eConfig::default());
    let mut encoder = CommandEncoder::new();
    let cycles = (spec.drive.duration / dt).round() as u64;
    let mut trace = Trace::default();
    for cycle in 0..cycles {
        let x = *sim.state();
        trace.time.push(sim.time());
        trace.seat.push(x[SEAT]);
        trace.heave.push(x[HEAVE]);
        trace.pitch.push(x[PITCH]);
        trace.roll.push(x[ROLL]);
        for frame in states.encode(&x) {
            plant_port.send(&frame)?;
        }
        let measurement = loop {
            let Some(received) = controller_port.recv_timeout(WAIT)? else {
                return Err(RunError::Lockstep {
                    cycle,
                    what: "no complete STATE set".into(),
                });
            };
            let Some(frame) = received.frame() else {
                continue;
            };
            match assembler.accept(frame.id().raw() as u16, frame.data()) {
                Verdict::Complete(m) => break m,
                Verdict::Rejected(kind) => {
                    return Err(RunError::Lockstep {
                        cycle,
                        what: format!("STATE frame rejected: {kind:?}"),
                    })
                }
                Verdict::Accepted | Verdict::Ignored => {}
            }
        };
        let command = law.step(&measurement, dt);
        for frame in encoder.encode(&command) {
            controller_port.send(&frame)?;
        }
        let applied: ActuatorCommand = loop {
            let Some(received) = plant_port.recv_timeout(WAIT)? else {
                return Err(RunError::Lockstep {
                    cycle,
                    what: "no complete COMMAND".into(),
                });
            };
            let Some(frame) = received.frame() else {
                continue;
            };
            match commands.accept(frame.id().raw() as u16, frame.data()) {
                CommandVerdict::Command(c) => break c,
                CommandVerdict::Rejected => {
                    return Err(RunError::Lockstep {
                        cycle,
                        what: "COMMAND frame rejected".into(),
                    })
                }
                CommandVerdict::Partial | CommandVerdict::Ignored => {}
            }
        };
        sim.command(applied);
        for _ in 0..steps_per_cycle {
            sim.step();
        }
        if cycle % 500 == 0 {
            progress(cycle as f64 / cycles as f64);
        }
    }
    progress(1.0);
    Ok(RunOutcome {
        metrics: sim.metrics(),
        trace,
        law,
        cycles,
    })
}
