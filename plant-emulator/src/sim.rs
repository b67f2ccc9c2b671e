//! Fixed-step RK4 integration of the car over a road, with its suspension devices and the
//! metrics recorder. The plant step is independent of the bus rate; the road is evaluated at
//! the RK4 stage times; device forces move linearly over a step from the devices' state at
//! its start to their state at its end, so what the sensors read at a step's start (the
//! devices' state then) is the force acting on the car.

use crate::actuator::{ActuatorCommand, Actuators, Watchdog};
use crate::metrics::{Metrics, MetricsRecorder};
use crate::model::{Car, DeviceForces, Internals, State, STATES};
use crate::road::Road;

/// One RK4 step of length `h` from time `t`, the devices' forces constant.
pub fn rk4_step(
    car: &Car,
    road: &dyn Road,
    x: &State,
    t: f64,
    h: f64,
    devices: &DeviceForces,
) -> State {
    rk4_step_ramped(car, road, x, t, h, devices, devices)
}

/// One RK4 step of length `h` from time `t` with the devices' forces moving linearly from
/// `from` to `to` over the step, as a real actuator's force moves (continuously).
pub fn rk4_step_ramped(
    car: &Car,
    road: &dyn Road,
    x: &State,
    t: f64,
    h: f64,
    from: &DeviceForces,
    to: &DeviceForces,
) -> State {
    let mid = from.halfway_to(to);
    let f = |t: f64, x: &State, d: &DeviceForces| car.derivative(x, &road.heights(t), d).0;
    let axpy = |x: &State, k: &State, a: f64| -> State { std::array::from_fn(|i| x[i] + a * k[i]) };
    let k1 = f(t, x, from);
    let k2 = f(t + 0.5 * h, &axpy(x, &k1, 0.5 * h), &mid);
    let k3 = f(t + 0.5 * h, &axpy(x, &k2, 0.5 * h), &mid);
    let k4 = f(t + h, &axpy(x, &k3, h), to);
    std::array::from_fn(|i| x[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]))
}

/// What happened in one plant step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepReport {
    /// The actuator watchdog tripped during this step.
    pub watchdog_tripped: bool,
    /// Forces and deflections at the start of the step.
    pub internals: Internals,
}

/// A car on a road.
#[derive(Debug)]
pub struct Simulation {
    car: Car,
    road: Box<dyn Road>,
    actuators: Actuators,
    state: State,
    time: f64,
    step: u64,
    dt: f64,
    metrics: MetricsRecorder,
}

impl Simulation {
    /// The car at rest in static equilibrium at t = 0.
    pub fn new(car: Car, road: Box<dyn Road>) -> Self {
        let dt = car.params().simulation.plant_step;
        let actuators = Actuators::new(car.params());
        let metrics = MetricsRecorder::new(&car, dt);
        Simulation {
            car,
            road,
            actuators,
            state: [0.0; STATES],
            time: 0.0,
            step: 0,
            dt,
            metrics,
        }
    }

    /// Starts from another state (for tests of free motion).
    pub fn with_state(mut self, state: State) -> Self {
        self.state = state;
        self
    }

    /// Takes over the car `standing` left, on this simulation's road and clock: its state
    /// and its devices, their watchdog's clock moved to this one.
    pub fn continue_from(&mut self, standing: Simulation) {
        self.state = standing.state;
        self.actuators = standing.actuators.clock_shifted(standing.time - self.time);
    }

    /// The car.
    pub fn car(&self) -> &Car {
        &self.car
    }

    /// The state.
    pub fn state(&self) -> &State {
        &self.state
    }

    /// Simulated time, s.
    pub fn time(&self) -> f64 {
        self.time
    }

    /// Plant steps taken.
    pub fn steps(&self) -> u64 {
        self.step
    }

    /// Plant step, s.
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// The road heights now.
    pub fn road_now(&self) -> [f64; 4] {
        self.road.heights(self.time)
    }

    /// The devices.
    pub fn actuators(&self) -> &Actuators {
        &self.actuators
    }

    /// The actuator watchdog.
    pub fn watchdog(&self) -> Watchdog {
        self.actuators.watchdog()
    }

    /// A valid command arrives now.
    pub fn command(&mut self, command: ActuatorCommand) {
        self.actuators.command(command, self.time);
    }

    /// One plant step.
    pub fn step(&mut self) -> StepReport {
        let from = self.actuators.devices();
        let (devices, watchdog_tripped) = self.actuators.advance(self.time, self.dt);
        let road = self.road.heights(self.time);
        let (derivative, internals) = self.car.derivative(&self.state, &road, &from);
        self.metrics.record(&self.state, &derivative, &internals);
        self.state = rk4_step_ramped(
            &self.car,
            self.road.as_ref(),
            &self.state,
            self.time,
            self.dt,
            &from,
            &devices,
        );
        self.step += 1;
        self.time = self.step as f64 * self.dt;
        StepReport {
            watchdog_tripped,
            internals,
        }
    }

    /// Steps until the simulated time reaches `t` (within half a step).
    pub fn run_until(&mut self, t: f64) {
        while self.time + 0.5 * self.dt < t {
            self.step();
        }
    }

    /// The performance indices of the run so far.
    pub fn metrics(&self) -> Metrics {
        self.metrics.finish()
    }
}
