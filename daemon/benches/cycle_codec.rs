//! The codec of one control cycle: four STATE frames decoded (id dispatch, length, E2E
//! CRC and counter, range) and folded into a measurement, and the two COMMAND frames
//! encoded with E2E. The anchor in the same run is the E2E floor: the CRC8 of the same six
//! frames and nothing else.

use std::hint::black_box;

use canbus::CanFrame;
use criterion::{criterion_group, criterion_main, Criterion};
use plant_emulator::frames::StateEncoder;
use suspd::frames::{CommandEncoder, StateAssembler};
use suspd::{Command, CornerMode};
use suspension_dbc::e2e::{crc8_j1850, E2eConfig};
use suspension_dbc::Message;

/// Fifteen consecutive sets from the chassis' encoder: the E2E counter runs 0..=14, so
/// looping over them keeps every counter one step after the last.
fn sets() -> Vec<[CanFrame; 4]> {
    let mut encoder = StateEncoder::new();
    (0..15)
        .map(|k| {
            let s = (f64::from(k) * 0.4).sin();
            encoder.encode(&std::array::from_fn(|i| 0.01 * s * (1.0 + i as f64 / 8.0)))
        })
        .collect()
}

fn benches(c: &mut Criterion) {
    let sets = sets();
    let command = Command {
        mode: CornerMode::Force,
        corners: [120.0, -80.0, 40.0, -10.0],
        seat: 15.0,
    };
    let mut group = c.benchmark_group("cycle_codec");
    let mut assembler = StateAssembler::new(E2eConfig::default());
    let mut encoder = CommandEncoder::new();
    let mut k = 0usize;
    group.bench_function("decode_4_encode_2", |b| {
        b.iter(|| {
            k = (k + 1) % sets.len();
            for frame in &sets[k] {
                if let Ok(message) = Message::from_frame(black_box(frame)) {
                    black_box(assembler.accept_message(&message));
                }
            }
            black_box(encoder.encode(black_box(&command)))
        })
    });
    let mut j = 0usize;
    group.bench_function("anchor_crc_of_6_frames", |b| {
        b.iter(|| {
            j = (j + 1) % sets.len();
            let mut acc = 0u8;
            for frame in sets[j].iter().chain(&sets[(j + 1) % sets.len()][..2]) {
                acc ^= crc8_j1850(black_box(frame.data()));
            }
            black_box(acc)
        })
    });
    group.finish();
}

criterion_group!(codec, benches);
criterion_main!(codec);
