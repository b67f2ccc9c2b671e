//! Car parameters: a documented TOML file, parsed once and validated.

use serde::{Deserialize, Serialize};

/// The default car, embedded.
pub const DEFAULT_CAR_TOML: &str = include_str!("../car.toml");

/// Sprung mass.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Body {
    /// kg.
    pub mass: f64,
    /// kg m².
    pub pitch_inertia: f64,
    /// kg m².
    pub roll_inertia: f64,
}

/// Wheel positions relative to the centre of gravity.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Geometry {
    /// m (paper: s1).
    pub cg_to_front_axle: f64,
    /// m (paper: s2).
    pub cg_to_rear_axle: f64,
    /// m.
    pub cg_to_left_wheels: f64,
    /// m.
    pub cg_to_right_wheels: f64,
}

/// Unsprung masses and tyres.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Wheels {
    /// kg, each front wheel.
    pub front_mass: f64,
    /// kg, each rear wheel.
    pub rear_mass: f64,
    /// N/m.
    pub tyre_stiffness: f64,
    /// N/m³.
    pub tyre_cubic: f64,
}

/// Springs, dampers, friction and bump stops at each corner.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Suspension {
    /// N/m.
    pub front_stiffness: f64,
    /// N/m.
    pub rear_stiffness: f64,
    /// 1/m²: cubic spring term as a multiple of the linear stiffness.
    pub spring_cubic_ratio: f64,
    /// N s/m, mean of bump and rebound.
    pub damping: f64,
    /// Rebound = damping (1 + a), bump = damping (1 - a).
    pub damping_asymmetry: f64,
    /// m/s.
    pub asymmetry_velocity: f64,
    /// N.
    pub coulomb_friction: f64,
    /// m/s.
    pub friction_velocity: f64,
    /// m.
    pub rattle_space: f64,
    /// N/m.
    pub bump_stop_stiffness: f64,
}

/// Seat with passenger.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Seat {
    /// false: a 7-DOF car.
    pub enabled: bool,
    /// kg.
    pub mass: f64,
    /// N/m.
    pub stiffness: f64,
    /// N s/m.
    pub damping: f64,
    /// m forward of the CG.
    pub x: f64,
    /// m left of the CG.
    pub y: f64,
}

/// Force actuators.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Actuator {
    /// N.
    pub corner_force_limit: f64,
    /// N.
    pub seat_force_limit: f64,
    /// s.
    pub time_constant: f64,
    /// N/s.
    pub rate_limit: f64,
    /// s.
    pub watchdog_timeout: f64,
}

/// Semi-active variable dampers.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VariableDamper {
    /// N s/m.
    pub min_damping: f64,
    /// N s/m.
    pub max_damping: f64,
    /// s.
    pub time_constant: f64,
    /// N s/m.
    pub failsafe_damping: f64,
}

/// Integration settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Simulation {
    /// s, at most 1 ms.
    pub plant_step: f64,
    /// m/s².
    pub gravity: f64,
}

/// Every parameter of the car.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CarParams {
    /// Sprung mass.
    pub body: Body,
    /// Wheel positions.
    pub geometry: Geometry,
    /// Unsprung masses and tyres.
    pub wheels: Wheels,
    /// Corner suspension.
    pub suspension: Suspension,
    /// Seat.
    pub seat: Seat,
    /// Force actuators.
    pub actuator: Actuator,
    /// Variable dampers.
    pub variable_damper: VariableDamper,
    /// Integration.
    pub simulation: Simulation,
    /// Chassis sensors: noise, offsets, biases.
    pub sensors: crate::sensor_noise::SensorParams,
}

/// A parameter file that cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum ParamsError {
    /// Not valid TOML, an unknown key or a missing one.
    #[error("{origin}: {message}")]
    Parse {
        /// File name or "built-in".
        origin: String,
        /// What the TOML parser said (it names the key and line).
        message: String,
    },
    /// A value outside what the model accepts.
    #[error("{origin}: {key} = {value}: {rule}")]
    Invalid {
        /// File name or "built-in".
        origin: String,
        /// Dotted key.
        key: &'static str,
        /// Value given.
        value: f64,
        /// What it must be.
        rule: &'static str,
    },
    /// The file could not be read.
    #[error("cannot read {path}")]
    Read {
        /// Path given.
        path: String,
        /// OS error.
        #[source]
        source: std::io::Error,
    },
}

impl Default for CarParams {
    fn default() -> Self {
        Self::from_toml(DEFAULT_CAR_TOML, "built-in car.toml")
            .unwrap_or_else(|e| unreachable!("the embedded car.toml is valid: {e}"))
    }
}

impl CarParams {
    /// Parses and validates a parameter file's text.
    pub fn from_toml(text: &str, origin: &str) -> Result<Self, ParamsError> {
        let params: CarParams = toml::from_str(text).map_err(|e| {
            let line = e
                .span()
                .map(|span| text[..span.start.min(text.len())].matches('\n').count() + 1);
            ParamsError::Parse {
                origin: origin.to_string(),
                message: match line {
                    Some(line) => format!("line {line}: {}", e.message()),
                    None => e.message().to_string(),
                },
            }
        })?;
        params.validate(origin)?;
        Ok(params)
    }

    /// Reads, parses and validates a parameter file.
    pub fn from_file(path: &std::path::Path) -> Result<Self, ParamsError> {
        let text = std::fs::read_to_string(path).map_err(|source| ParamsError::Read {
            path: path.display().to_string(),
            source,
        })?;
        Self::from_toml(&text, &path.display().to_string())
    }

    /// Checks every value against what the model needs.
    pub fn validate(&self, origin: &str) -> Result<(), ParamsError> {
        let positive = "must be a finite number above zero";
        let non_negative = "must be a finite number, zero or above";
        let finite = "must be a finite number";
        let b = &self.body;
        let g = &self.geometry;
        let w = &self.wheels;
        let s = &self.suspension;
        let seat = &self.seat;
        let a = &self.actuator;
        let v = &self.variable_damper;
        let checks: [(&'static str, f64, &'static str, bool); 38] = [
            ("body.mass", b.mass, positive, b.mass > 0.0),
            (
                "body.pitch_inertia",
                b.pitch_inertia,
                positive,
                b.pitch_inertia > 0.0,
            ),
            (
                "body.roll_inertia",
                b.roll_inertia,
                positive,
                b.roll_inertia > 0.0,
            ),
            (
                "geometry.cg_to_front_axle",
                g.cg_to_front_axle,
                positive,
                g.cg_to_front_axle > 0.0,
            ),
            (
                "geometry.cg_to_rear_axle",
                g.cg_to_rear_axle,
                positive,
                g.cg_to_rear_axle > 0.0,
            ),
            (
                "geometry.cg_to_left_wheels",
                g.cg_to_left_wheels,
                positive,
                g.cg_to_left_wheels > 0.0,
            ),
            (
                "geometry.cg_to_right_wheels",
                g.cg_to_right_wheels,
                positive,
                g.cg_to_right_wheels > 0.0,
            ),
            (
                "wheels.front_mass",
                w.front_mass,
                positive,
                w.front_mass > 0.0,
            ),
            ("wheels.rear_mass", w.rear_mass, positive, w.rear_mass > 0.0),
            (
                "wheels.tyre_stiffness",
                w.tyre_stiffness,
                positive,
                w.tyre_stiffness > 0.0,
            ),
            (
                "wheels.tyre_cubic",
                w.tyre_cubic,
                non_negative,
                w.tyre_cubic >= 0.0,
            ),
            (
                "suspension.front_stiffness",
                s.front_stiffness,
                positive,
                s.front_stiffness > 0.0,
            ),
            (
                "suspension.rear_stiffness",
                s.rear_stiffness,
                positive,
                s.rear_stiffness > 0.0,
            ),
            (
                "suspension.spring_cubic_ratio",
                s.spring_cubic_ratio,
                non_negative,
                s.spring_cubic_ratio >= 0.0,
            ),
            (
                "suspension.damping",
                s.damping,
                non_negative,
                s.damping >= 0.0,
            ),
            (
                "suspension.damping_asymmetry",
                s.damping_asymmetry,
                "must lie in [0, 1)",
                (0.0..1.0).contains(&s.damping_asymmetry),
            ),
            (
                "suspension.asymmetry_velocity",
                s.asymmetry_velocity,
                positive,
                s.asymmetry_velocity > 0.0,
            ),
            (
                "suspension.coulomb_friction",
                s.coulomb_friction,
                non_negative,
                s.coulomb_friction >= 0.0,
            ),
            (
                "suspension.friction_velocity",
                s.friction_velocity,
                positive,
                s.friction_velocity > 0.0,
            ),
            (
                "suspension.rattle_space",
                s.rattle_space,
                positive,
                s.rattle_space > 0.0,
            ),
            (
                "suspension.bump_stop_stiffness",
                s.bump_stop_stiffness,
                non_negative,
                s.bump_stop_stiffness >= 0.0,
            ),
            ("seat.mass", seat.mass, positive, seat.mass > 0.0),
            (
                "seat.stiffness",
                seat.stiffness,
                positive,
                seat.stiffness > 0.0,
            ),
            (
                "seat.damping",
                seat.damping,
                non_negative,
                seat.damping >= 0.0,
            ),
            ("seat.x", seat.x, finite, true),
            ("seat.y", seat.y, finite, true),
            (
                "actuator.corner_force_limit",
                a.corner_force_limit,
                non_negative,
                a.corner_force_limit >= 0.0,
            ),
            (
                "actuator.seat_force_limit",
                a.seat_force_limit,
                non_negative,
                a.seat_force_limit >= 0.0,
            ),
            (
                "actuator.time_constant",
                a.time_constant,
                non_negative,
                a.time_constant >= 0.0,
            ),
            (
                "actuator.rate_limit",
                a.rate_limit,
                positive,
                a.rate_limit > 0.0,
            ),
            (
                "actuator.watchdog_timeout",
                a.watchdog_timeout,
                positive,
                a.watchdog_timeout > 0.0,
            ),
            (
                "variable_damper.min_damping",
                v.min_damping,
                non_negative,
                v.min_damping >= 0.0,
            ),
            (
                "variable_damper.max_damping",
                v.max_damping,
                "must be at least variable_damper.min_damping",
                v.max_damping >= v.min_damping,
            ),
            (
                "variable_damper.time_constant",
                v.time_constant,
                non_negative,
                v.time_constant >= 0.0,
            ),
            (
                "variable_damper.failsafe_damping",
                v.failsafe_damping,
                "must lie in [min_damping, max_damping]",
                (v.min_damping..=v.max_damping).contains(&v.failsafe_damping),
            ),
            (
                "simulation.plant_step",
                self.simulation.plant_step,
                "must lie in (0, 0.001] s",
                self.simulation.plant_step > 0.0 && self.simulation.plant_step <= 0.001 + 1e-15,
            ),
            (
                "simulation.gravity",
                self.simulation.gravity,
                positive,
                self.simulation.gravity > 0.0,
            ),
            (
                "suspension.damping_asymmetry",
                s.damping_asymmetry,
                finite,
                s.damping_asymmetry.is_finite(),
            ),
        ];
        let sensors = self
            .sensors
            .checks()
            .map(|(key, value)| (key, value, non_negative, value >= 0.0));
        for (key, value, rule, ok) in checks.into_iter().chain(sensors) {
            if !ok || !value.is_finite() {
                return Err(ParamsError::Invalid {
                    origin: origin.to_string(),
                    key,
                    value,
                    rule,
                });
            }
        }
        Ok(())
    }

    /// The same car as linear elements only: no cubic springs, symmetric dampers, no
    /// friction, no bump stops (tyre lift-off stays: it is gravity, not an element).
    pub fn linear_elements(mut self) -> Self {
        self.suspension.spring_cubic_ratio = 0.0;
        self.suspension.damping_asymmetry = 0.0;
        self.suspension.coulomb_friction = 0.0;
        self.suspension.bump_stop_stiffness = 0.0;
        self.wheels.tyre_cubic = 0.0;
        self
    }
}
