//! The plant as a bus node, free of threads, clocks and sockets: it publishes its STATE (or
//! SENSOR) frames for the current step, takes COMMAND frames through the E2E checks into the
//! suspension devices, advances one control cycle of plant steps, and reports its status.
//! The `plant-emulator run` runtime and the in-process lockstep loop both drive this.

use crate::frames::{CommandDecoder, CommandVerdict, SensorEncoder, StateEncoder};
use crate::metrics::Metrics;
use crate::secured_commands::{AuthenticatedCommands, SecuredVerdict};
use crate::sensor_faults::FaultPlan;
use crate::sensor_noise::{SensorModel, SensorNoise};
use crate::sim::Simulation;
use canbus::CanFrame;
use suspension_dbc::e2e::{E2eConfig, E2eSender};
use suspension_dbc::{EmuMode, EmuRunState, EmuStatus, SensorGroup, VehicleSpeed};

/// What a cycle of plant steps saw.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CycleReport {
    /// The watchdog tripped at this simulated time, s.
    pub watchdog_tripped_at: Option<f64>,
}

/// Which measurement frames the node publishes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Measurements {
    /// The STATE group: the full 16-element state (what suspd's laws read).
    #[default]
    State,
    /// The SENSOR group: ride heights, hub accelerations, body IMU, seat sensors.
    Sensor,
}

/// The sensors' clock while the car stands before the road, s: long before any fault of a
/// plan (their start times are road times, 0 and after) is due.
const STANDING_CLOCK_S: f64 = -1.0e6;

/// The plant on a bus.
#[derive(Debug)]
pub struct PlantNode {
    sim: Simulation,
    /// While the car stands before the road: the road's simulation and sensors, not yet
    /// started.
    waiting_road: Option<(Simulation, SensorModel)>,
    states: StateEncoder,
    sensors: SensorEncoder,
    sensor_model: SensorModel,
    measurements: Measurements,
    commands: CommandDecoder,
    secoc: Option<AuthenticatedCommands>,
    secoc_refused: u64,
    status_e2e: E2eSender,
    vehicle_speed: f64,
    speed_e2e: E2eSender,
    steps_per_cycle: u64,
    lockstep: bool,
    commands_applied: u64,
}

impl PlantNode {
    /// A node stepping `sim` by `steps_per_cycle` plant steps per control cycle.
    pub fn new(sim: Simulation, steps_per_cycle: u64, lockstep: bool, e2e: E2eConfig) -> Self {
        let sensor_model = SensorModel::new(
            &sim.car().params().sensors,
            SensorNoise::On,
            FaultPlan::default(),
        );
        PlantNode {
            sim,
            waiting_road: None,
            states: StateEncoder::new(),
            sensors: SensorEncoder::new(),
            sensor_model,
            measurements: Measurements::State,
            commands: CommandDecoder::new(e2e),
            secoc: None,
            secoc_refused: 0,
            status_e2e: E2eSender::new(),
            vehicle_speed: 0.0,
            speed_e2e: E2eSender::new(),
            steps_per_cycle: steps_per_cycle.max(1),
            lockstep,
            commands_applied: 0,
        }
    }

    /// The simulation (while the car stands, the standing car's).
    pub fn sim(&self) -> &Simulation {
        &self.sim
    }

    /// The car stands at rest on a flat road before the road starts: published, stepped and
    /// commanded as on the road, on its own clock, so a controller in the loop meets a car
    /// that answers its commands and sensors whose noise is fresh every set. Its sets carry
    /// step 0 and are read before the road's clock (no fault of the plan is due yet).
    pub fn begin_standing(&mut self) {
        if self.waiting_road.is_some() {
            return;
        }
        let standing = Simulation::new(self.sim.car().clone(), Box::new(crate::arming::Flat));
        let road = std::mem::replace(&mut self.sim, standing);
        self.waiting_road = Some((road, self.sensor_model.clone()));
    }

    /// The road starts with the car as it stood: its state and devices carry over, the
    /// road's clock starts at 0 and the sensors' one period before. The sensors read on the
    /// road as though the car had not stood (their draws, biases and faults as they were
    /// before it), so a seed gives the same readings on the road however long arming took.
    pub fn end_standing(&mut self) {
        let Some((road, sensors)) = self.waiting_road.take() else {
            return;
        };
        let standing = std::mem::replace(&mut self.sim, road);
        self.sim.continue_from(standing);
        self.sensor_model = sensors;
        let period = self.sim.dt() * self.steps_per_cycle as f64;
        self.sensor_model.restart_clock(self.sim.time() - period);
    }

    /// Whether the car stands before the road.
    pub fn standing(&self) -> bool {
        self.waiting_road.is_some()
    }

    /// Commands applied so far.
    pub fn commands_applied(&self) -> u64 {
        self.commands_applied
    }

    /// COMMAND frames rejected so far (with SecOC on, refused ones included).
    pub fn commands_rejected(&self) -> u64 {
        self.commands.rejected() + self.secoc_refused
    }

    /// The actuators accept only authenticated commands (SecOC): `SUSP_CMD_AUTH` that
    /// verifies at a fresh freshness value; plain COMMAND frames are refused.
    pub fn with_secoc(mut self, commands: AuthenticatedCommands) -> Self {
        self.secoc = Some(commands);
        self
    }

    /// SecOC's verdict counts, when it is on.
    pub fn secoc_counts(&self) -> Option<suspension_dbc::secoc::VerdictCounts> {
        self.secoc.as_ref().map(|s| *s.counts())
    }

    /// Whether commands can be taken: SecOC off, or its freshness window open (before it
    /// is, every authenticated command is refused as unsynchronised).
    pub fn takes_commands(&self) -> bool {
        self.secoc.is_none() || self.secoc_latest().is_some()
    }

    /// SecOC: the newest freshness value accepted, when synchronised.
    pub fn secoc_latest(&self) -> Option<u64> {
        self.secoc.as_ref().and_then(AuthenticatedCommands::latest)
    }

    /// Whether `cycle` (counted from 0) sends the status frames (EMU_STATUS, VEHICLE_SPEED,
    /// SECOC_COUNTS): every VEHICLE_SPEED cycle time of the DBC (20 ms) at any rate, or
    /// every cycle when a cycle is longer.
    pub fn is_status_cycle(&self, cycle: u64) -> bool {
        let period = self.sim.dt() * self.steps_per_cycle as f64;
        let status_period = f64::from(VehicleSpeed::SPEC.cycle_time_ms) * 1e-3;
        let every = ((status_period / period).round() as u64).max(1);
        cycle % every == 0
    }

    /// SecOC: the frames of this cycle besides the set: a resynchronisation request when
    /// one is due (`nonce` is asked for only then), and on status cycles the next
    /// SECOC_COUNTS frame.
    pub fn secoc_frames(
        &mut self,
        status_cycle: bool,
        nonce: impl FnOnce() -> Option<u64>,
    ) -> impl Iterator<Item = CanFrame> {
        let period = self.sim.dt() * self.steps_per_cycle as f64;
        let (request, counts) = match self.secoc.as_mut() {
            Some(s) => (
                s.sync_request(period, nonce),
                status_cycle.then(|| s.counts_frame()),
            ),
            None => (None, None),
        };
        request.into_iter().chain(counts)
    }

    /// The STATE frames of the current step.
    pub fn state_frames(&mut self) -> [CanFrame; 4] {
        self.states.encode(self.sim.state())
    }

    /// Publish the SENSOR group instead of STATE (or back).
    pub fn with_measurements(mut self, measurements: Measurements) -> Self {
        self.measurements = measurements;
        self
    }

    /// The sensors the SENSOR group reads (noise, offsets, faults); by default the car's
    /// `[sensors]` parameters with noise on and no faults.
    pub fn with_sensor_model(mut self, model: SensorModel) -> Self {
        self.sensor_model = model;
        self
    }

    /// The speed over ground the VEHICLE_SPEED frame reports, m/s (the drive's).
    pub fn with_vehicle_speed(mut self, speed: f64) -> Self {
        self.vehicle_speed = speed;
        self
    }

    /// The VEHICLE_SPEED frame (on a car the brake or ESC module sends it).
    pub fn vehicle_speed_frame(&mut self) -> CanFrame {
        let mut frame = VehicleSpeed::new();
        frame.set_vehicle_speed_saturating(self.vehicle_speed);
        self.speed_e2e
            .protect(VehicleSpeed::SPEC, frame.bytes_mut());
        frame.to_frame()
    }

    /// The sensors.
    pub fn sensor_model(&self) -> &SensorModel {
        &self.sensor_model
    }

    /// The measurement frames of the current step: STATE or SENSOR, as configured. A SENSOR
    /// frame withheld by a `missing` fault is encoded (its counter advances, as a frame lost
    /// on the bus leaves it) but not returned.
    pub fn measurement_frames(&mut self) -> impl Iterator<Item = CanFrame> {
        let standing = self.standing();
        let time = if standing {
            STANDING_CLOCK_S + self.sim.time()
        } else {
            self.sim.time()
        };
        let (frames, present) = match self.measurements {
            Measurements::State => (self.state_frames(), [true; 4]),
            Measurements::Sensor => {
                let ideal = crate::sensors::sense(&self.sim);
                let reading = self.sensor_model.read(&ideal, time);
                // Wraps at 2^32, as the signal does.
                let step = if standing {
                    0
                } else {
                    (self.sim.steps() / self.steps_per_cycle) as u32
                };
                (
                    self.sensors.encode(&reading, step),
                    self.sensor_model.frames_present(time),
                )
            }
        };
        frames
            .into_iter()
            .zip(present)
            .filter_map(|(frame, sent)| sent.then_some(frame))
    }

    /// A received frame: a complete valid command is applied at once.
    pub fn on_frame(&mut self, frame: &CanFrame) -> CommandVerdict {
        let verdict = match self.secoc.as_mut() {
            None => self.commands.accept(frame),
            Some(secoc) => match secoc.accept(frame) {
                SecuredVerdict::Command(c) => CommandVerdict::Command(c),
                SecuredVerdict::Resynchronised(fv) => CommandVerdict::Resynchronised(fv),
                SecuredVerdict::Refused(_) | SecuredVerdict::Rejected => {
                    self.secoc_refused += 1;
                    CommandVerdict::Rejected
                }
                SecuredVerdict::Ignored => CommandVerdict::Ignored,
            },
        };
        if let CommandVerdict::Command(c) = verdict {
            self.sim.command(c);
            self.commands_applied += 1;
        }
        verdict
    }

    /// Plant steps per control cycle.
    pub fn steps_per_cycle(&self) -> u64 {
        self.steps_per_cycle
    }

    /// One plant step; the time the watchdog tripped, if it did.
    pub fn step_once(&mut self) -> Option<f64> {
        let start = self.sim.time();
        self.sim.step().watchdog_tripped.then_some(start)
    }

    /// One control cycle of plant steps.
    pub fn advance(&mut self) -> CycleReport {
        let mut report = CycleReport::default();
        for _ in 0..self.steps_per_cycle {
            if let Some(t) = self.step_once() {
                report.watchdog_tripped_at = Some(t);
            }
        }
        report
    }

    /// The emulator's status frame.
    pub fn status_frame(&mut self, finished: bool) -> CanFrame {
        let mut status = EmuStatus::new();
        status.set_sim_step_saturating(
            ((self.sim.steps() / self.steps_per_cycle) % (1 << 32)) as f64,
        );
        status.set_actuator_watchdog_value(self.sim.watchdog());
        status.set_emu_mode_value(if self.lockstep {
            EmuMode::Lockstep
        } else {
            EmuMode::Realtime
        });
        status.set_sensor_group_value(match self.measurements {
            Measurements::State => SensorGroup::State,
            Measurements::Sensor => SensorGroup::Sensor,
        });
        status.set_emu_run_state_value(if finished {
            EmuRunState::Finished
        } else {
            EmuRunState::Running
        });
        self.status_e2e.protect(EmuStatus::SPEC, status.bytes_mut());
        status.to_frame()
    }

    /// The indices so far.
    pub fn metrics(&self) -> Metrics {
        self.sim.metrics()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::Car;
    use crate::params::CarParams;
    use crate::road::{Drive, RoadSpec};

    /// A node whose cycles are `steps_per_cycle` plant steps.
    fn node(steps_per_cycle: u64) -> PlantNode {
        let params = CarParams::default();
        let drive = Drive {
            speed: 20.0,
            duration: 1.0,
            seed: 1,
        };
        let road = RoadSpec::PaperBumps.build(drive, 2.5).unwrap();
        PlantNode::new(
            Simulation::new(Car::new(params), road),
            steps_per_cycle,
            false,
            E2eConfig::default(),
        )
    }

    #[test]
    fn status_frames_go_out_every_20_ms_at_any_rate_and_every_cycle_when_a_cycle_is_longer() {
        let dt = CarParams::default().simulation.plant_step;
        for rate_hz in [500.0, 100.0, 50.0, 25.0] {
            let steps = (1.0 / rate_hz / dt).round() as u64;
            let node = node(steps);
            let every = (1..=20).find(|c| node.is_status_cycle(*c)).unwrap();
            let expected = ((0.020 * rate_hz).round() as u64).max(1);
            assert_eq!(every, expected, "at {rate_hz} Hz");
            assert!(node.is_status_cycle(0));
            assert!(node.is_status_cycle(3 * every));
        }
    }
}
