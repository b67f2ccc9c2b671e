//! Suspension devices: lag, limits, rate limit, variable damper range and the watchdog.

use plant_emulator::actuator::{ActuatorCommand, Actuators, CornerMode, Watchdog};
use plant_emulator::CarParams;

const DT: f64 = 0.001;

#[test]
fn force_follows_a_first_order_lag_within_its_limits() {
    let params = CarParams::default();
    let mut act = Actuators::new(&params);
    assert_eq!(act.watchdog(), Watchdog::Waiting);
    let mut t = 0.0;
    act.command(
        ActuatorCommand {
            mode: CornerMode::Force,
            corners: [1000.0, -9000.0, 0.0, 0.0],
            seat: 5000.0,
        },
        t,
    );
    let mut after_one_tau = [0.0; 5];
    for k in 1..=100 {
        t = k as f64 * DT;
        let (devices, _) = act.advance(t, DT);
        assert!(devices.variable_damping.is_none());
        if k == 5 {
            after_one_tau = act.forces();
        }
        act.command(
            ActuatorCommand {
                mode: CornerMode::Force,
                corners: [1000.0, -9000.0, 0.0, 0.0],
                seat: 5000.0,
            },
            t,
        );
        assert!(
            act.forces()[1] >= -4000.0 && act.forces()[4] <= 1000.0,
            "never beyond the limits"
        );
    }
    // One time constant: 1 - 1/e of the way.
    assert!(
        (after_one_tau[0] / 1000.0 - (1.0 - (-1.0f64).exp())).abs() < 0.01,
        "{after_one_tau:?}"
    );
    let f = act.forces();
    assert!((f[0] - 1000.0).abs() < 1.0);
    assert!(
        f[1] >= -4000.0 && f[1] < -3999.0,
        "corner force limit: {}",
        f[1]
    );
    assert!(f[4] <= 1000.0 && f[4] > 999.0, "seat force limit: {}", f[4]);
}

#[test]
fn the_rate_limit_caps_each_step() {
    let mut params = CarParams::default();
    params.actuator.rate_limit = 100_000.0; // 100 N per 1 ms step
    params.actuator.time_constant = 0.0;
    let mut act = Actuators::new(&params);
    act.command(
        ActuatorCommand {
            mode: CornerMode::Force,
            corners: [4000.0; 4],
            seat: 0.0,
        },
        0.0,
    );
    act.advance(DT, DT);
    assert!((act.forces()[0] - 100.0).abs() < 1e-9);
}

#[test]
fn the_watchdog_trips_after_its_timeout_and_every_force_decays_within_25_ms() {
    // From small forces up to the limits, where the rate limit shapes the decay's first steps.
    for (corner, seat) in [
        (500.0, 100.0),
        (2000.0, 500.0),
        (4000.0, 1000.0),
        (-4000.0, -1000.0),
    ] {
        let params = CarParams::default();
        let mut act = Actuators::new(&params);
        let command = ActuatorCommand {
            mode: CornerMode::Force,
            corners: [corner; 4],
            seat,
        };
        let mut t = 0.0;
        for k in 0..100 {
            t = k as f64 * DT;
            act.command(command, t);
            act.advance(t + DT, DT);
        }
        let last_command = t;
        let held = act.forces();
        let mut tripped_at = None;
        let mut below_one_percent_at = None;
        for k in 1..=100 {
            let now = last_command + k as f64 * DT;
            let (_, tripped) = act.advance(now, DT);
            if tripped {
                tripped_at = Some(now);
            }
            let all_below = (0..5).all(|i| act.forces()[i].abs() < 0.01 * held[i].abs());
            if tripped_at.is_some() && below_one_percent_at.is_none() && all_below {
                below_one_percent_at = Some(now);
            }
        }
        let tripped_at = tripped_at.expect("the watchdog trips");
        let trip_delay = tripped_at - last_command;
        let decay = below_one_percent_at.expect("the force decays") - tripped_at;
        eprintln!(
            "{corner} N: tripped {:.1} ms after the last command; below 1 % {:.1} ms later",
            1e3 * trip_delay,
            1e3 * decay
        );
        assert!((trip_delay - 0.020).abs() < 1e-9, "trips at the timeout");
        assert!(decay <= 0.025 + 1e-9, "{corner} N: {decay} s");
        assert_eq!(act.watchdog(), Watchdog::Tripped);
        // A new command revives it.
        act.command(command, last_command + 0.2);
        assert_eq!(act.watchdog(), Watchdog::Ok);
    }
}

#[test]
fn variable_dampers_stay_in_range_and_fall_back_to_failsafe() {
    let params = CarParams::default();
    let mut act = Actuators::new(&params);
    let mut devices = None;
    for k in 0..100 {
        let t = k as f64 * DT;
        act.command(
            ActuatorCommand {
                mode: CornerMode::Damping,
                corners: [9000.0, 100.0, 1500.0, 1500.0],
                seat: 0.0,
            },
            t,
        );
        devices = Some(act.advance(t + DT, DT).0);
    }
    let c = devices.unwrap().variable_damping.expect("semi-active mode");
    assert!(
        (c[0] - 5000.0).abs() < 1.0 && (c[1] - 500.0).abs() < 1.0 && (c[2] - 1500.0).abs() < 1.0,
        "{c:?}"
    );
    assert_eq!(
        act.forces()[..4],
        [0.0; 4],
        "no active force in damping mode"
    );
    let mut last = None;
    for k in 0..200 {
        last = Some(act.advance(0.1 + k as f64 * DT, DT).0);
    }
    let c = last
        .unwrap()
        .variable_damping
        .expect("still a variable damper");
    assert!(
        c.iter().all(|c| (c - 2500.0).abs() < 1.0),
        "failsafe damping: {c:?}"
    );
}
