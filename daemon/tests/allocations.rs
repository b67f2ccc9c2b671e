//! No heap allocation per control cycle after start-up, for every law and on the sensor path,
//! failsafe entry and recovery included: a counting global allocator watches the core's whole
//! cycle (STATE or SENSOR frames in, observer, law, COMMAND and status frames out).

use plant_emulator::frames::StateEncoder;
use suspd::alloc_count::{thread_allocations, CountingAllocator};
use suspd::controller::{ControllerCore, CoreConfig};
use suspd::laws::{build, LawConfig, LawName};
use suspd::Vehicle;

// Counts each thread's allocations: the tests of this file run on threads of their own, side
// by side, and each watches only its own.
#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

/// This thread's allocations so far.
fn allocations() -> u64 {
    thread_allocations().expect("the counting allocator is installed")
}

/// The STATE frames of step `k`, from the chassis' encoder.
fn frames(encoder: &mut StateEncoder, k: u64) -> [canbus::CanFrame; 4] {
    let s = (k as f64 * 0.013).sin();
    encoder.encode(&std::array::from_fn(|i| 0.01 * s * (1.0 + i as f64 / 8.0)))
}

#[test]
fn a_control_cycle_allocates_nothing_for_any_law() {
    // The counter sees allocations at all.
    let before = allocations();
    std::hint::black_box(vec![0u8; 64]);
    assert!(allocations() > before, "the counting allocator is in use");
    let dt = 0.002;
    for law in LawName::ALL {
        let built =
            build(law, &LawConfig::default(), &Vehicle::default(), dt).expect("default gains");
        let mut core = ControllerCore::new(
            built,
            CoreConfig {
                status_period_cycles: 10,
                ..CoreConfig::default()
            },
        );
        let mut chassis = StateEncoder::new();
        // Start-up: the first cycles may touch lazily initialised state.
        for k in 0..50 {
            for frame in frames(&mut chassis, k) {
                core.on_frame(&frame);
            }
            std::hint::black_box(core.cycle(dt));
        }
        let before = allocations();
        for k in 50..2050 {
            // Sets withheld for 5 cycles from k = 1000: a failsafe entry (the law is reset)
            // and, 25 good cycles later, the return to active, inside the counted stretch.
            if !(1000..1005).contains(&k) {
                for frame in frames(&mut chassis, k) {
                    core.on_frame(&frame);
                }
            }
            std::hint::black_box(core.cycle(dt));
        }
        let allocations = allocations() - before;
        assert_eq!(
            core.failsafe_entries(),
            1,
            "{law}: the stretch has a failsafe entry"
        );
        assert_eq!(core.state(), suspd::controller::DaemonState::Active);
        assert_eq!(
            allocations, 0,
            "{law}: {allocations} allocations in 2000 cycles"
        );
    }
}

#[test]
fn an_observer_cycle_allocates_nothing() {
    use suspd::observer::ObserverConfig;
    // Readings unrelated to one another: the parity test names suspects and fits corners.
    observer_cycles_allocate_nothing(&ObserverConfig::default());
}

#[test]
fn an_observer_cycle_without_the_parity_test_allocates_nothing() {
    use suspd::observer::ObserverConfig;
    observer_cycles_allocate_nothing(&ObserverConfig {
        parity_persistence: 0,
        ..Default::default()
    });
}

fn observer_cycles_allocate_nothing(config: &suspd::observer::ObserverConfig) {
    use suspd::observer::Observer;
    let dt = 0.002;
    let mut observer = Observer::new(config, &Vehicle::default(), dt).expect("default design");
    let command = suspd::Command::ZERO_FORCE;
    let reading = |k: u64| std::array::from_fn(|i| 0.001 * ((k + i as u64) as f64 * 0.02).sin());
    for k in 0..50 {
        std::hint::black_box(observer.step(Some(&reading(k))));
        observer.set_input(&command);
    }
    let before = allocations();
    for k in 50..4050 {
        // Every third cycle without a reading (the predict-only path), and ten in a row
        // every second (a gap: the tests' sums start again).
        let y = reading(k);
        let missing = k % 3 == 0 || k % 500 < 10;
        std::hint::black_box(observer.step((!missing).then_some(&y)));
        observer.set_input(&command);
    }
    let allocations = allocations() - before;
    assert_eq!(allocations, 0, "{allocations} allocations in 4000 cycles");
}

#[test]
fn a_control_cycle_on_the_sensor_path_with_its_estimates_logged_allocates_nothing() {
    use plant_emulator::frames::SensorEncoder;
    use plant_emulator::sensors::Sensed;
    use suspd::observer::{Observer, ObserverConfig};
    let dt = 0.002;
    let vehicle = Vehicle::default();
    let observer = Observer::new(&ObserverConfig::default(), &vehicle, dt).expect("design");
    let law = build(LawName::AnfsmcEq, &LawConfig::default(), &vehicle, dt).expect("gains");
    let mut core = ControllerCore::new(law, CoreConfig::default()).with_observer(observer);
    // The estimate log's queue, made before the loop as suspd makes it.
    let (sink, rows) = suspd::estimate_log::EstimateSink::bounded(4096);
    core.log_estimates(sink);
    let mut chassis = SensorEncoder::new();
    // Slow sines with each sensor's noise on them (a fixed sequence, about its datasheet σ):
    // without noise, a reading held for dozens of sets while the filter's prediction moves
    // is a stuck sensor.
    let set = |chassis: &mut SensorEncoder, k: u64| {
        let s = (k as f64 * 0.013).sin();
        // Uniform, σ `sigma`: splitmix64 of (set, sensor).
        let noise = |i: u64, sigma: f64| {
            let mut z = (k * 13 + i).wrapping_add(0x9E37_79B9_7F4A_7C15);
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            let unit = ((z ^ (z >> 31)) >> 40) as f64 / (1u64 << 24) as f64;
            sigma * (2.0 * unit - 1.0) * 3f64.sqrt()
        };
        chassis.encode(
            &Sensed {
                deflection: std::array::from_fn(|c| 0.002 * s + noise(c as u64, 2e-4)),
                hub_accel: std::array::from_fn(|c| 0.5 * s + noise(4 + c as u64, 0.1)),
                body_accel: 0.1 * s + noise(8, 0.02),
                pitch_rate: 0.01 * s + noise(9, 0.002),
                roll_rate: -0.01 * s + noise(10, 0.002),
                seat_accel: 0.1 * s + noise(11, 0.02),
                seat_deflection: 0.001 * s + noise(12, 2e-4),
            },
            k as u32,
        )
    };
    for k in 0..50 {
        for frame in set(&mut chassis, k) {
            core.on_frame(&frame);
        }
        std::hint::black_box(core.cycle(dt));
    }
    let before = allocations();
    for k in 50..2050 {
        for frame in set(&mut chassis, k) {
            core.on_frame(&frame);
        }
        std::hint::black_box(core.cycle(dt));
    }
    let allocations = allocations() - before;
    assert_eq!(allocations, 0, "{allocations} allocations in 2000 cycles");
    assert_eq!(core.state(), suspd::controller::DaemonState::Active);
    // Every set's estimate was queued, with the set's step number.
    let steps: Vec<u32> = rows.try_iter().map(|r| r.step).collect();
    assert_eq!(steps, (0..2050).collect::<Vec<u32>>());
    assert_eq!(core.take_estimate_sink().map(|s| s.dropped()), Some(0));
}

#[test]
fn a_control_cycle_with_secoc_allocates_nothing_sealing_and_answering() {
    use suspension_dbc::secoc::{CommandKey, CommandSigner, CommandVerifier};
    let dt = 0.002;
    let key = CommandKey::new(*b"alloc-test-key!!");
    let law = build(LawName::Lqr, &LawConfig::default(), &Vehicle::default(), dt).expect("gains");
    let mut core = ControllerCore::new(law, CoreConfig::default()).with_secoc(
        suspd::secured_commands::SecuredCommandEncoder::new(CommandSigner::new(key.clone(), 1)),
    );
    let mut actuators = CommandVerifier::new(key, 0);
    let mut chassis = StateEncoder::new();
    let mut accepted = 0;
    let mut cycle = |core: &mut ControllerCore, actuators: &mut CommandVerifier, k: u64| {
        // Every 25th cycle the actuators ask for their window: suspd answers it in the cycle.
        let request = (k % 25 == 0).then(|| actuators.request_sync(k).to_frame());
        if let Some(r) = &request {
            core.on_frame(r);
        }
        for frame in frames(&mut chassis, k) {
            core.on_frame(&frame);
        }
        let out = core.cycle(dt);
        if let Some(response) = out.sync_response {
            if let Ok(r) = suspension_dbc::SecocSyncResponse::from_frame(&response) {
                let _ = actuators.accept_sync(&r);
            }
        }
        let mut taken = 0;
        for frame in out.command_frames.iter() {
            if let Ok(cmd) = suspension_dbc::SuspCmdAuth::from_frame(frame) {
                taken += u64::from(actuators.verify(&cmd) == suspension_dbc::AuthVerdict::Accepted);
            }
        }
        std::hint::black_box(out);
        taken
    };
    for k in 0..50 {
        cycle(&mut core, &mut actuators, k);
    }
    let before = allocations();
    for k in 50..2050 {
        accepted += cycle(&mut core, &mut actuators, k);
    }
    let allocations = allocations() - before;
    assert_eq!(accepted, 2000, "every sealed command verifies");
    assert_eq!(allocations, 0, "{allocations} allocations in 2000 cycles");
}
