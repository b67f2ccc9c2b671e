//! The bus-load budget, computed from the database's frames and cycle times.

#![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test

use suspension_dbc::bus_load::{
    bits_per_second, default_control_rate_hz, markdown_table, worst_case_frame_bits,
    worst_case_load, MeasurementGroup,
};
use suspension_dbc::DATABASE_BITRATE;

#[test]
fn worst_case_frame_is_135_bits_for_eight_bytes() {
    assert_eq!(worst_case_frame_bits(8), 135);
    assert_eq!(worst_case_frame_bits(0), 55);
}

#[test]
fn one_control_cycle_at_500_hz_fits_half_of_1_mbit() {
    assert_eq!(default_control_rate_hz(), 500.0);
    assert_eq!(DATABASE_BITRATE, 1_000_000);
    let load = worst_case_load(500.0, f64::from(DATABASE_BITRATE));
    let state = bits_per_second(MeasurementGroup::State, 500.0);
    let sensor = bits_per_second(MeasurementGroup::Sensor, 500.0);
    eprintln!(
        "worst-case load at 500 Hz, 1 Mbit/s: {:.1} % (STATE {state} bit/s, SENSOR {sensor} bit/s)",
        100.0 * load
    );
    assert!(load <= 0.5, "bus load {load}");
    // Four measurement frames + two command frames per cycle, plus three 50 Hz status frames
    // and the 50 Hz vehicle speed.
    assert_eq!(state, 135.0 * (6.0 * 500.0 + 4.0 * 50.0));
}

#[test]
fn readme_table_is_the_computed_one() {
    let readme = include_str!("../../README.md");
    let table = markdown_table(
        &[200.0, 500.0, 1000.0],
        &[250_000.0, 500_000.0, 1_000_000.0],
    );
    assert!(
        readme.contains(&table),
        "README.md must carry this table:\n{table}"
    );
}
