//! The closed loop in one process, in lockstep: the plant's step code and the daemon's
//! control code exchanging real encoded CAN frames (codec and E2E included) over the
//! in-process bus, one control cycle per sensor set.

use std::time::Duration;

use canbus::{InProcessBus, Transport};
use plant_emulator::frames::CommandVerdict;
use plant_emulator::metrics::Metrics;
use plant_emulator::model::{HEAVE, PITCH, ROLL, SEAT};
use plant_emulator::node::PlantNode;
use plant_emulator::road::{Drive, RoadSpec};
use plant_emulator::sim::Simulation;
use plant_emulator::{Car, CarParams};
use suspd::config::{Measurements, StatePositions};
use suspd::controller::{ControllerCore, CoreConfig};
use suspd::frames::Verdict;
use suspd::laws::{self, LawConfig, LawName};
use suspd::observer::{Observer, ObserverConfig};
use suspd::relative_state::RelativeState;
use suspd::Vehicle;
use suspension_dbc::e2e::E2eConfig;

/// What every run of a comparison shares.
#[derive(Debug, Clone)]
pub struct Bench {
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
    /// Control rate, Hz.
    pub control_rate_hz: f64,
    /// The STATE group, or the SENSOR group (the car's `[sensors]`, noise on) through
    /// suspd's observer, as `hil run --measurements` runs them.
    pub measurements: Measurements,
    /// suspd's observer, when the laws read the sensors (and its road settings, when they
    /// read the STATE group's positions relative to the road's slow mean).
    pub observer: ObserverConfig,
    /// What the STATE group's positions are relative to.
    pub state_positions: StatePositions,
    /// Authenticated commands (SecOC) with this key: suspd seals, the actuators verify.
    pub secoc_key: Option<[u8; 16]>,
}

impl Bench {
    /// The default car, vehicle and gains at 500 Hz on a road, for `duration` or the road's
    /// own length.
    pub fn new(
        road: RoadSpec,
        speed: f64,
        seed: u64,
        duration: Option<f64>,
    ) -> Result<Self, plant_emulator::road::RoadError> {
        let duration = road.duration(duration)?;
        Ok(Bench {
            road,
            drive: Drive {
                speed,
                duration,
                seed,
            },
            car: CarParams::default(),
            vehicle: Vehicle::default(),
            laws: LawConfig::default(),
            control_rate_hz: 500.0,
            measurements: Measurements::State,
            observer: ObserverConfig::default(),
            state_positions: StatePositions::Relative,
            secoc_key: None,
        })
    }

    /// The run of one law.
    pub fn spec(&self, law: LawName) -> RunSpec {
        RunSpec {
            law,
            bench: self.clone(),
        }
    }
}

/// Everything one run needs: a law on a bench.
#[derive(Debug, Clone)]
pub struct RunSpec {
    /// The law.
    pub law: LawName,
    /// Road, car, controller model, gains, rate.
    pub bench: Bench,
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
    /// The controller at the end of the run (its law, faults, state).
    pub controller: ControllerCore,
    /// Control cycles run.
    pub cycles: u64,
    /// The actuators' SecOC verdict counts, when SecOC was on.
    pub secoc_counts: Option<suspension_dbc::secoc::VerdictCounts>,
}

/// A run that could not be set up or broke down.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The road cannot be built.
    #[error(transparent)]
    Road(#[from] plant_emulator::road::RoadError),
    /// The law cannot be designed.
    #[error(transparent)]
    Law(#[from] laws::BuildError),
    /// The observer cannot be designed.
    #[error(transparent)]
    Observer(#[from] suspd::observer::ObserverError),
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
    let (law_name, spec) = (spec.law, &spec.bench);
    let car = Car::new(spec.car.clone());
    let g = &spec.car.geometry;
    let road = spec
        .road
        .build(spec.drive, g.cg_to_front_axle + g.cg_to_rear_axle)?;
    let sim = Simulation::new(car, road);
    let dt = 1.0 / spec.control_rate_hz;
    let steps_per_cycle = (dt / sim.dt()).round().max(1.0) as u64;
    let mut plant = PlantNode::new(sim, steps_per_cycle, true, E2eConfig::default())
        .with_vehicle_speed(spec.drive.speed);
    let law = laws::build(law_name, &spec.laws, &spec.vehicle, dt)?;
    let mut controller = ControllerCore::new(law, CoreConfig::default());
    if spec.measurements == Measurements::Sensor {
        plant = plant.with_measurements(plant_emulator::node::Measurements::Sensor);
        controller = controller.with_observer(Observer::new(&spec.observer, &spec.vehicle, dt)?);
    } else if spec.state_positions == StatePositions::Relative {
        controller =
            controller.with_relative_state(RelativeState::new(&spec.vehicle, &spec.observer, dt));
    }
    if let Some(key) = spec.secoc_key {
        use suspension_dbc::secoc::{CommandKey, CommandSigner, CommandVerifier};
        let verifier = CommandVerifier::new(CommandKey::new(key), 0);
        plant = plant.with_secoc(
            plant_emulator::secured_commands::AuthenticatedCommands::new(
                verifier,
                E2eConfig::default(),
            ),
        );
        let signer = CommandSigner::new(CommandKey::new(key), 1);
        controller =
            controller.with_secoc(suspd::secured_commands::SecuredCommandEncoder::new(signer));
    }
    let bus = InProcessBus::new();
    let (mut plant_port, mut controller_port) = (bus.port(), bus.port());
    let cycles = (spec.drive.duration / dt).round() as u64;
    let mut trace = Trace::default();
    for cycle in 0..cycles {
        let x = *plant.sim().state();
        trace.time.push(plant.sim().time());
        trace.seat.push(x[SEAT]);
        trace.heave.push(x[HEAVE]);
        trace.pitch.push(x[PITCH]);
        trace.roll.push(x[ROLL]);
        // SecOC: a resynchronisation request while the actuators have no window, before
        // the set (so it is answered before the set's command), and the verdict counts.
        let nonce = || suspension_dbc::secoc::fresh_nonce().ok();
        let status_cycle = plant.is_status_cycle(cycle);
        for frame in plant.secoc_frames(status_cycle, nonce) {
            plant_port.send(&frame)?;
        }
        for frame in plant.measurement_frames() {
            plant_port.send(&frame)?;
        }
        // As the emulator does: the vehicle speed on status cycles, after the set (so the
        // controller reads it before the next one).
        if status_cycle {
            plant_port.send(&plant.vehicle_speed_frame())?;
        }
        while !controller.has_fresh_set() {
            let Some(received) = controller_port.recv_timeout(WAIT)? else {
                return Err(RunError::Lockstep {
                    cycle,
                    what: "no complete measurement set".into(),
                });
            };
            let Some(frame) = received.frame() else {
                continue;
            };
            if let Verdict::Rejected(kind) = controller.on_frame(frame) {
                return Err(RunError::Lockstep {
                    cycle,
                    what: format!("measurement frame rejected: {kind:?}"),
                });
            }
        }
        let out = controller.cycle(dt);
        if let Some(response) = out.sync_response {
            controller_port.send(&response)?;
        }
        for frame in out.command_frames {
            controller_port.send(&frame)?;
        }
        loop {
            let Some(received) = plant_port.recv_timeout(WAIT)? else {
                return Err(RunError::Lockstep {
                    cycle,
                    what: "no complete COMMAND".into(),
                });
            };
            let Some(frame) = received.frame() else {
                continue;
            };
            match plant.on_frame(frame) {
                CommandVerdict::Command(_) => break,
                CommandVerdict::Rejected => {
                    return Err(RunError::Lockstep {
                        cycle,
                        what: "COMMAND frame rejected".into(),
                    })
                }
                CommandVerdict::Partial
                | CommandVerdict::Ignored
                | CommandVerdict::Resynchronised(_) => {}
            }
        }
        plant.advance();
        if cycle % 500 == 0 {
            progress(cycle as f64 / cycles as f64);
        }
    }
    progress(1.0);
    Ok(RunOutcome {
        metrics: plant.metrics(),
        trace,
        controller,
        cycles,
        secoc_counts: plant.secoc_counts(),
    })
}
