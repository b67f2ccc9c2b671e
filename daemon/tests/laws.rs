//! Control-law properties that hold for any input.

#![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test

use suspd::laws::allocation::Allocator;
use suspd::laws::{anfsmc::Anfsmc, build, BuildError, ControlLaw, LawConfig, LawName};
use suspd::{CornerMode, Measurement, Vehicle};

fn pseudo_random_measurement(seed: u64) -> Measurement {
    let mut s = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
    let mut next = || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s % 20_001) as f64 / 10_000.0 - 1.0
    };
    Measurement {
        heave: 0.2 * next(),
        pitch: 0.1 * next(),
        roll: 0.1 * next(),
        seat: 0.2 * next(),
        wheel: [0.2 * next(), 0.2 * next(), 0.2 * next(), 0.2 * next()],
        heave_rate: 2.0 * next(),
        pitch_rate: next(),
        roll_rate: next(),
        seat_rate: 2.0 * next(),
        wheel_rate: [5.0 * next(), 5.0 * next(), 5.0 * next(), 5.0 * next()],
    }
}

#[test]
fn names_round_trip_and_unknown_names_are_errors() {
    for law in LawName::ALL {
        assert_eq!(law.as_str().parse::<LawName>(), Ok(law));
    }
    let e = "fuzzy".parse::<LawName>().unwrap_err().to_string();
    assert!(
        e.contains("unknown control law \"fuzzy\"") && e.contains("anfsmc-fixed"),
        "{e}"
    );
}

#[test]
fn allocation_reproduces_the_generalised_forces() {
    let allocator = Allocator::new(&Vehicle::default()).expect("the default corners");
    for w in [
        [1000.0, 0.0, 0.0],
        [0.0, 500.0, 0.0],
        [0.0, 0.0, -300.0],
        [120.0, -80.0, 45.0],
    ] {
        let back = allocator.generalised(allocator.corners(w));
        for (a, b) in w.iter().zip(back) {
            assert!((a - b).abs() < 1e-9, "{w:?} -> {back:?}");
        }
    }
}

#[test]
fn corners_that_cannot_carry_roll_apart_are_refused_not_a_panic() {
    // Positive and finite, so the vehicle validates, but GGᵀ underflows to singular.
    let vehicle = Vehicle {
        cg_to_left_wheels: 1e-200,
        cg_to_right_wheels: 1e-200,
        ..Vehicle::default()
    };
    assert_eq!(vehicle.validate(), Ok(()));
    for law in [
        LawName::Skyhook,
        LawName::Pid,
        LawName::SmcSat,
        LawName::Anfsmc,
        LawName::AnfsmcEq,
    ] {
        let e = build(law, &LawConfig::default(), &vehicle, 0.002)
            .map(|_| ())
            .unwrap_err();
        assert!(matches!(e, BuildError::Geometry(_)), "{law}: {e:?}");
        assert!(e.to_string().contains("cg_to_"), "{e}");
    }
    assert!(build(LawName::Passive, &LawConfig::default(), &vehicle, 0.002).is_ok());
}

#[test]
fn every_active_force_stays_within_the_actuator_limits_and_slew_rate() {
    let vehicle = Vehicle::default();
    let dt = 0.002;
    for law in LawName::ALL {
        let mut controller = build(law, &LawConfig::default(), &vehicle, dt).unwrap();
        let mut last = [0.0; 5];
        for k in 0..2000 {
            let command = controller.step(&pseudo_random_measurement(k), dt);
            let values = [
                command.corners[0],
                command.corners[1],
                command.corners[2],
                command.corners[3],
                command.seat,
            ];
            match command.mode {
                CornerMode::Force => {
                    for (i, v) in values.iter().enumerate() {
                        let limit = if i < 4 {
                            vehicle.corner_force_limit
                        } else {
                            vehicle.seat_force_limit
                        };
                        assert!(
                            v.is_finite() && v.abs() <= limit + 1e-9,
                            "{law}: {v} beyond {limit}"
                        );
                        assert!(
                            (v - last[i]).abs() <= vehicle.force_rate_limit * dt + 1e-6,
                            "{law}: slew"
                        );
                    }
                    last = values;
                }
                CornerMode::Damping => {
                    assert_eq!(law, LawName::SemiActive);
                    for c in &command.corners {
                        assert!(
                            (vehicle.min_damping..=vehicle.max_damping).contains(c),
                            "{c}"
                        );
                    }
                }
            }
        }
    }
}

#[test]
fn the_passive_law_commands_nothing() {
    let mut p = build(
        LawName::Passive,
        &LawConfig::default(),
        &Vehicle::default(),
        0.002,
    )
    .unwrap();
    assert_eq!(
        p.step(&pseudo_random_measurement(3), 0.002),
        suspd::Command::ZERO_FORCE
    );
}

#[test]
fn anfsmc_adaptation_stays_bounded_under_any_input() {
    let vehicle = Vehicle::default();
    let mut law =
        Anfsmc::printed(&LawConfig::default().anfsmc, &vehicle, true).expect("the default corners");
    for k in 0..200_000 {
        law.step(&pseudo_random_measurement(k), 0.002);
    }
    assert!(law.within_bounds());
    let fixed_start =
        Anfsmc::printed(&LawConfig::default().anfsmc, &vehicle, true).expect("the default corners");
    let moved = law.networks()[0]
        .w
        .iter()
        .zip(&fixed_start.networks()[0].w)
        .any(|(a, b)| (a - b).abs() > 1e-6);
    assert!(moved, "adaptation changed the consequent weights");
    law.reset();
    assert_eq!(law.networks()[0].w, fixed_start.networks()[0].w);
}

#[test]
fn anfsmc_channels_adapt_each_on_its_own_error() {
    // The four networks run side by side in SIMD lanes: a heave error that differs must move
    // the heave network alone, to the last bit of the others.
    let vehicle = Vehicle::default();
    let config = LawConfig::default().anfsmc;
    let mut law = Anfsmc::printed(&config, &vehicle, true).expect("the default corners");
    let mut other = Anfsmc::printed(&config, &vehicle, true).expect("the default corners");
    for k in 0..5000 {
        let m = pseudo_random_measurement(k);
        let mut heave_moved = m;
        heave_moved.heave = -m.heave + 0.01;
        heave_moved.heave_rate = 0.5 * m.heave_rate;
        let (a, b) = (
            law.channel_forces(&m, 0.002),
            other.channel_forces(&heave_moved, 0.002),
        );
        assert_eq!(a[1..], b[1..], "step {k}");
    }
    let (a, b) = (law.networks(), other.networks());
    assert_ne!(a[0], b[0], "the heave networks saw different errors");
    assert_eq!(a[1..], b[1..]);
}

#[test]
fn anfsmc_networks_of_another_shape_are_refused() {
    let vehicle = Vehicle::default();
    let mut law =
        Anfsmc::printed(&LawConfig::default().anfsmc, &vehicle, true).expect("the default corners");
    let before = law.networks();
    let mut wrong = before.clone();
    wrong[2].w.pop();
    let e = law.set_networks(&wrong).unwrap_err();
    assert_eq!((e.channel, e.sets, e.rules), (2, 3, 9));
    assert!(e.to_string().contains("9 rules"), "{e}");
    assert_eq!(law.networks(), before, "nothing was set");
    let mut moved = before.clone();
    moved[3].c[4] = 0.01;
    law.set_networks(&moved).unwrap();
    assert_eq!(law.networks(), moved);
}

#[test]
fn anfsmc_fixed_never_adapts() {
    let vehicle = Vehicle::default();
    let mut law = Anfsmc::printed(&LawConfig::default().anfsmc, &vehicle, false)
        .expect("the default corners");
    let before = law.networks()[1].lambda.clone();
    for k in 0..1000 {
        law.step(&pseudo_random_measurement(k), 0.002);
    }
    assert_eq!(law.networks()[1].lambda, before);
    assert_eq!(law.name(), LawName::AnfsmcFixed);
}

#[test]
fn semi_active_only_asks_for_dissipation() {
    // A damper can only oppose the relative velocity: whatever it commands, the force
    // −c·v_rel has the sign opposite to v_rel, since c > 0.
    let vehicle = Vehicle::default();
    let mut law = build(LawName::SemiActive, &LawConfig::default(), &vehicle, 0.002).unwrap();
    for k in 0..5000 {
        let c = law.step(&pseudo_random_measurement(k), 0.002);
        assert_eq!(c.mode, CornerMode::Damping);
        assert!(c.corners.iter().all(|c| *c > 0.0));
    }
}
