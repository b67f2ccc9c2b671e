//! Suspension devices as the car has them: force actuators (first-order lag, rate and force
//! limits) or variable dampers (lag, damping range), both behind an actuator-side command
//! watchdog.
//!
//! Commands are held between arrivals. When no valid command has arrived for the watchdog
//! timeout, the force target drops to zero (so the force decays through the lag) and the
//! variable dampers go to their failsafe coefficient.

use crate::model::DeviceForces;
use crate::params::CarParams;

/// What the corners are commanded to be (the COMMAND frame's `CMD_MODE` table): force
/// actuators in parallel with the passive dampers (N), or variable dampers replacing them
/// (N s/m).
pub use suspension_dbc::CmdMode as CornerMode;

/// One command for all devices.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ActuatorCommand {
    /// How to read `corners`.
    pub mode: CornerMode,
    /// FL, FR, RL, RR.
    pub corners: [f64; 4],
    /// Seat force, N.
    pub seat: f64,
}

impl ActuatorCommand {
    /// Zero force everywhere.
    pub const ZERO_FORCE: ActuatorCommand = ActuatorCommand {
        mode: CornerMode::Force,
        corners: [0.0; 4],
        seat: 0.0,
    };
}

/// The actuator-side watchdog (the emulator status's `ACTUATOR_WATCHDOG` table): waiting
/// for a first command (passive), commands arriving in time, or tripped (no command within
/// the timeout).
pub use suspension_dbc::ActuatorWatchdog as Watchdog;

/// The five devices' internal states.
#[derive(Debug, Clone)]
pub struct Actuators {
    corner_limit: f64,
    seat_limit: f64,
    force_tau: f64,
    rate_limit: f64,
    timeout: f64,
    damping_range: (f64, f64),
    damping_tau: f64,
    failsafe_damping: f64,
    command: ActuatorCommand,
    last_command_at: Option<f64>,
    watchdog: Watchdog,
    force: [f64; 5],
    damping: [f64; 4],
}

fn lag(current: f64, target: f64, tau: f64, dt: f64) -> f64 {
    if tau <= 0.0 {
        target
    } else {
        current + (target - current) * (1.0 - (-dt / tau).exp())
    }
}

impl Actuators {
    /// Devices at rest, waiting for a first command.
    pub fn new(params: &CarParams) -> Self {
        let a = &params.actuator;
        let v = &params.variable_damper;
        Actuators {
            corner_limit: a.corner_force_limit,
            seat_limit: a.seat_force_limit,
            force_tau: a.time_constant,
            rate_limit: a.rate_limit,
            timeout: a.watchdog_timeout,
            damping_range: (v.min_damping, v.max_damping),
            damping_tau: v.time_constant,
            failsafe_damping: v.failsafe_damping,
            command: ActuatorCommand::ZERO_FORCE,
            last_command_at: None,
            watchdog: Watchdog::Waiting,
            force: [0.0; 5],
            damping: [v.failsafe_damping; 4],
        }
    }

    /// The same devices on a clock that reads `by` s less (the car's clock restarted).
    pub fn clock_shifted(mut self, by: f64) -> Self {
        self.last_command_at = self.last_command_at.map(|t| t - by);
        self
    }

    /// A valid command arrived at time `t`.
    pub fn command(&mut self, command: ActuatorCommand, t: f64) {
        self.command = command;
        self.last_command_at = Some(t);
        self.watchdog = Watchdog::Ok;
    }

    /// The watchdog's state.
    pub fn watchdog(&self) -> Watchdog {
        self.watchdog
    }

    /// Time of the last valid command.
    pub fn last_command_at(&self) -> Option<f64> {
        self.last_command_at
    }

    /// Current actuator forces: FL, FR, RL, RR, seat.
    pub fn forces(&self) -> [f64; 5] {
        self.force
    }

    /// Advances the devices over one step ending at `t` and returns what they apply during
    /// the next step. Returns `true` in the second value when the watchdog tripped now.
    pub fn advance(&mut self, t: f64, dt: f64) -> (DeviceForces, bool) {
        let mut tripped_now = false;
        if let Some(last) = self.last_command_at {
            if self.watchdog == Watchdog::Ok && t - last >= self.timeout - 1e-12 {
                self.watchdog = Watchdog::Tripped;
                tripped_now = true;
            }
        }
        let live = self.watchdog == Watchdog::Ok;
        let (force_targets, damping_target) = match (live, self.command.mode) {
            (true, CornerMode::Force) => (self.command.corners, None),
            (true, CornerMode::Damping) => ([0.0; 4], Some(self.command.corners)),
            (false, _) => ([0.0; 4], None),
        };
        let seat_target = if live { self.command.seat } else { 0.0 };
        let limits = [
            self.corner_limit,
            self.corner_limit,
            self.corner_limit,
            self.corner_limit,
            self.seat_limit,
        ];
        let targets = [
            force_targets[0],
            force_targets[1],
            force_targets[2],
            force_targets[3],
            seat_target,
        ];
        for i in 0..5 {
            let target = targets[i].clamp(-limits[i], limits[i]);
            let wanted = lag(self.force[i], target, self.force_tau, dt);
            let max_step = self.rate_limit * dt;
            let stepped = self.force[i] + (wanted - self.force[i]).clamp(-max_step, max_step);
            self.force[i] = stepped.clamp(-limits[i], limits[i]);
        }
        let (lo, hi) = self.damping_range;
        for i in 0..4 {
            let target = match damping_target {
                Some(c) => c[i].clamp(lo, hi),
                None => self.failsafe_damping,
            };
            self.damping[i] = lag(self.damping[i], target, self.damping_tau, dt);
        }
        (self.devices(), tripped_now)
    }

    /// What the devices apply now, without advancing them.
    pub fn devices(&self) -> DeviceForces {
        let semi_active = self.command.mode == CornerMode::Damping;
        let variable_damping = (semi_active
            && matches!(self.watchdog, Watchdog::Ok | Watchdog::Tripped))
        .then_some(self.damping);
        DeviceForces {
            corner_force: [self.force[0], self.force[1], self.force[2], self.force[3]],
            variable_damping,
            seat_force: self.force[4],
        }
    }
}
