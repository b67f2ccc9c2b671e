//! Plant speed: one RK4 step of the full nonlinear model, and the paper road's 24 s at the
//! default 1 ms plant step (real time would be 24 s; 1,000x faster is 24 ms).

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use plant_emulator::model::{DeviceForces, DOF, HEAVE, STATES};
use plant_emulator::road::{Drive, RoadSpec};
use plant_emulator::sim::{rk4_step, Simulation};
use plant_emulator::{Car, CarParams};

fn benches(c: &mut Criterion) {
    let car = Car::new(CarParams::default());
    let wheelbase = 2.6;
    let drive = Drive {
        speed: 20.0,
        duration: 24.0,
        seed: 1,
    };
    let road = RoadSpec::PaperBumps
        .build(drive, wheelbase)
        .expect("paper road");
    let mut x = [0.0; STATES];
    x[HEAVE] = 0.02;
    x[DOF + HEAVE] = 0.1;
    let devices = DeviceForces {
        corner_force: [100.0, -50.0, 20.0, 0.0],
        variable_damping: None,
        seat_force: 10.0,
    };
    c.bench_function("rk4_step_full_nonlinear", |b| {
        b.iter(|| {
            rk4_step(
                black_box(&car),
                road.as_ref(),
                black_box(&x),
                black_box(1.5),
                0.001,
                &devices,
            )
        })
    });
    let mut group = c.benchmark_group("paper_road");
    group.sample_size(20);
    group.bench_function("simulate_24s_at_1ms_with_metrics", |b| {
        b.iter(|| {
            let road = RoadSpec::PaperBumps
                .build(drive, wheelbase)
                .expect("paper road");
            let mut sim = Simulation::new(car.clone(), road);
            sim.run_until(24.0);
            black_box(sim.metrics())
        })
    });
    group.finish();
}

criterion_group!(plant, benches);
criterion_main!(plant);
