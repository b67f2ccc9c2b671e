//! No heap allocation per control cycle after start-up, for every law: a counting global
//! allocator watches the core's whole cycle (STATE frames in, law, COMMAND and status
//! frames out).

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicU64, Ordering};

use suspd::controller::{ControllerCore, CoreConfig};
use suspd::laws::{build, LawConfig, LawName};
use suspd::Vehicle;
use suspension_dbc::e2e::E2eSender;
use suspension_dbc::{StateBodyPos, StateBodyVel, StateWheelPos, StateWheelVel};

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

/// The STATE frames of step `k`, built into fixed buffers.
fn frames(senders: &mut [E2eSender; 4], k: u64) -> [canbus::CanFrame; 4] {
    let s = (k as f64 * 0.013).sin();
    let mut pos = StateBodyPos::new();
    let _ = pos
        .set_body_heave(0.02 * s)
        .and_then(|p| p.set_body_roll(0.01 * s))
        .and_then(|p| p.set_seat_heave(0.03 * s));
    let mut vel = StateBodyVel::new();
    let _ = vel
        .set_body_heave_rate(0.2 * s)
        .and_then(|v| v.set_body_pitch_rate(-0.1 * s));
    let mut wheels = StateWheelPos::new();
    let _ = wheels.set_wheel_heave_fl(0.01 * s);
    let mut rates = StateWheelVel::new();
    let _ = rates.set_wheel_heave_rate_rr(0.5 * s);
    senders[0].protect(StateBodyPos::SPEC, pos.bytes_mut());
    senders[1].protect(StateBodyVel::SPEC, vel.bytes_mut());
    senders[2].protect(StateWheelPos::SPEC, wheels.bytes_mut());
    senders[3].protect(StateWheelVel::SPEC, rates.bytes_mut());
    [
        pos.to_frame(),
        vel.to_frame(),
        wheels.to_frame(),
        rates.to_frame(),
    ]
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
        let mut senders: [E2eSender; 4] = Default::default();
        // Start-up: the first cycles may touch lazily initialised state.
        for k in 0..50 {
            for frame in frames(&mut senders, k) {
                core.on_frame(&frame);
            }
            std::hint::black_box(core.cycle(dt));
        }
        let before = ALLOCATIONS.load(Ordering::Relaxed);
        for k in 50..2050 {
            for frame in frames(&mut senders, k) {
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
