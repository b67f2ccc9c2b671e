//! No heap allocation per control cycle after start-up, for every law: a counting global
//! allocator watches the core's whole cycle (STATE frames in, law, COMMAND and status
//! frames out).

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicU64, Ordering};

use plant_emulator::frames::StateEncoder;
use suspd::controller::{ControllerCore, CoreConfig};
use suspd::laws::{build, LawConfig, LawName};
use suspd::Vehicle;

struct Counting;

static ALLOCATIONS: AtomicU64 = AtomicU64::new(0);

// SAFETY: forwards to the system allocator, only counting calls.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: same layout contract as the caller's.
        unsafe { System.alloc(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: ptr came from System.alloc with this layout.
        unsafe { System.dealloc(ptr, layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: same contract as the caller's.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// The STATE frames of step `k`, from the chassis' encoder.
fn frames(encoder: &mut StateEncoder, k: u64) -> [canbus::CanFrame; 4] {
    let s = (k as f64 * 0.013).sin();
    encoder.encode(&std::array::from_fn(|i| 0.01 * s * (1.0 + i as f64 / 8.0)))
}

#[test]
fn a_control_cycle_allocates_nothing_for_any_law() {
    // The counter sees allocations at all.
    let before = ALLOCATIONS.load(Ordering::Relaxed);
    std::hint::black_box(vec![0u8; 64]);
    assert!(
        ALLOCATIONS.load(Ordering::Relaxed) > before,
        "the counting allocator is in use"
    );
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
        let before = ALLOCATIONS.load(Ordering::Relaxed);
        for k in 50..2050 {
            for frame in frames(&mut chassis, k) {
                core.on_frame(&frame);
            }
            std::hint::black_box(core.cycle(dt));
        }
        let allocations = ALLOCATIONS.load(Ordering::Relaxed) - before;
        assert_eq!(
            allocations, 0,
            "{law}: {allocations} allocations in 2000 cycles"
        );
    }
}

#[test]
fn an_observer_cycle_allocates_nothing() {
    use suspd::observer::{Observer, ObserverConfig};
    let dt = 0.002;
    let mut observer =
        Observer::new(&ObserverConfig::default(), &Vehicle::default(), dt).expect("default design");
    let command = suspd::Command::ZERO_FORCE;
    let reading = |k: u64| std::array::from_fn(|i| 0.001 * ((k + i as u64) as f64 * 0.02).sin());
    for k in 0..50 {
        std::hint::black_box(observer.step(Some(&reading(k))));
        observer.set_input(&command);
    }
    let before = ALLOCATIONS.load(Ordering::Relaxed);
    for k in 50..2050 {
        // Every third cycle without a reading: the predict-only path too.
        let y = reading(k);
        std::hint::black_box(observer.step((k % 3 != 0).then_some(&y)));
        observer.set_input(&command);
    }
    let allocations = ALLOCATIONS.load(Ordering::Relaxed) - before;
    assert_eq!(allocations, 0, "{allocations} allocations in 2000 cycles");
}
