//! Wind-up: the adaptive laws against a car that does not respond. The measured state is a
//! slow sine for 5 s, then rest, with no plant in the loop; within 5 s of the motion stopping
//! every corner force falls below 200 N (5 % of its limit), the seat below 50 N, and no
//! adapted parameter ever leaves its bounds.
//!
//! Why it holds: at rest x₁ = e/e_scale = 0, so the gradient x₁·r·∂u/∂θ vanishes and only the
//! leakage moves the parameters, back to their initial values; the network's output at rest is
//! −Σ αₗ wₗ tanh(cₗ/ψₗ) / Σ αₗ, which is zero while c is zero and small while c, which learns
//! slowly and is bounded to |c| ≤ 0.5 ψ₀, has moved little. The equivalent control of
//! `anfsmc-eq` is a function of the state, zero at rest.

#![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test

use suspd::laws::{build, LawConfig, LawName};
use suspd::{Measurement, Vehicle};

const DT: f64 = 0.002;
const MOVING_S: f64 = 5.0;
const REST_S: f64 = 10.0;
const SETTLE_S: f64 = 5.0;

/// Which channel moves, and how far (m or rad), at 0.5 Hz.
#[derive(Debug, Clone, Copy)]
enum Motion {
    Heave(f64),
    Pitch(f64),
    Roll(f64),
    Seat(f64),
    All,
}

fn measurement(motion: Motion, t: f64) -> Measurement {
    let omega = std::f64::consts::TAU * 0.5;
    let mut m = Measurement::default();
    if t >= MOVING_S {
        return m;
    }
    let (s, c) = ((omega * t).sin(), omega * (omega * t).cos());
    let mut set = |channel: Motion| match channel {
        Motion::Heave(a) => (m.heave, m.heave_rate) = (a * s, a * c),
        Motion::Pitch(a) => (m.pitch, m.pitch_rate) = (a * s, a * c),
        Motion::Roll(a) => (m.roll, m.roll_rate) = (a * s, a * c),
        Motion::Seat(a) => (m.seat, m.seat_rate) = (a * s, a * c),
        Motion::All => {}
    };
    match motion {
        Motion::All => {
            set(Motion::Heave(0.02));
            set(Motion::Pitch(0.01));
            set(Motion::Roll(0.01));
            set(Motion::Seat(0.02));
        }
        one => set(one),
    }
    m
}

/// Runs the scenario; returns the largest corner and seat force from `SETTLE_S` after the
/// motion stopped, and the last time either was above its threshold.
fn run(law: LawName, motion: Motion) -> (f64, f64, f64) {
    let vehicle = Vehicle::default();
    let mut controller = build(law, &LawConfig::default(), &vehicle, DT).unwrap();
    let steps = ((MOVING_S + REST_S) / DT).round() as usize;
    let (mut corner_after, mut seat_after, mut last_above) = (0.0f64, 0.0f64, 0.0f64);
    for k in 0..steps {
        let t = k as f64 * DT;
        let command = controller.step(&measurement(motion, t), DT);
        assert_eq!(
            controller.adaptation_within_bounds(),
            Some(true),
            "{} {motion:?}: a parameter left its bounds at t = {t:.3} s",
            law.as_str()
        );
        let corner = command.corners.iter().fold(0.0f64, |a, f| a.max(f.abs()));
        let seat = command.seat.abs();
        if t >= MOVING_S && (corner >= 200.0 || seat >= 50.0) {
            last_above = t - MOVING_S;
        }
        if t >= MOVING_S + SETTLE_S {
            corner_after = corner_after.max(corner);
            seat_after = seat_after.max(seat);
        }
    }
    (corner_after, seat_after, last_above)
}

#[test]
fn adaptive_laws_let_go_within_five_seconds_of_a_car_that_stopped_responding() {
    let motions = [
        Motion::Heave(0.02),
        Motion::Pitch(0.01),
        Motion::Roll(0.01),
        Motion::Seat(0.02),
        Motion::All,
    ];
    let mut held_on = Vec::new();
    for law in [LawName::Anfsmc, LawName::AnfsmcEq] {
        for motion in motions {
            let (corner, seat, settled) = run(law, motion);
            let law = law.as_str();
            eprintln!(
                "{law} {motion:?}: below 200 N / 50 N from {settled:.3} s after the stop; \
                 largest after {SETTLE_S} s: corner {corner:.1} N, seat {seat:.1} N"
            );
            if corner >= 200.0 || seat >= 50.0 {
                held_on.push(format!(
                    "{law} {motion:?}: {corner:.1} N at a corner, {seat:.1} N at the seat"
                ));
            }
        }
    }
    assert!(
        held_on.is_empty(),
        "{SETTLE_S} s after the motion stopped: {held_on:#?}"
    );
}
