//! CAN over UDP between two OS processes on loopback.

#![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test

mod util;

use std::time::Duration;

use suspension_dbc::bus_load::{frame_rate_hz, MeasurementGroup};
use suspension_dbc::{FrameGroup, MESSAGES};
use util::{free_udp_pair, Peer};

const BUS_PEER: &str = env!("CARGO_BIN_EXE_bus-peer");

/// Frames per second on the bus at the default control rate with the STATE group published.
fn system_frame_rate() -> f64 {
    let _ = MeasurementGroup::State;
    MESSAGES
        .iter()
        .filter(|m| m.group != FrameGroup::Sensor)
        .map(|m| frame_rate_hz(m, 500.0))
        .sum()
}

fn args(list: &[&str]) -> Vec<String> {
    list.iter().map(|s| s.to_string()).collect()
}

#[test]
fn ten_thousand_paced_frames_arrive_complete_in_order_and_intact() {
    let (rx_addr, tx_addr) = free_udp_pair();
    let rate = system_frame_rate();
    assert!(rate > 3000.0, "{rate}");
    let (rx_bus, tx_bus) = (
        format!("udp:{rx_addr},{tx_addr}"),
        format!("udp:{tx_addr},{rx_addr}"),
    );
    let mut receiver = Peer::spawn(
        "receiver",
        BUS_PEER,
        &args(&[
            "recv",
            "--bus",
            &rx_bus,
            "--count",
            "10000",
            "--idle-ms",
            "3000",
        ]),
    );
    receiver.wait_for_line("ready");
    let sender = Peer::spawn(
        "sender",
        BUS_PEER,
        &args(&[
            "send",
            "--bus",
            &tx_bus,
            "--count",
            "10000",
            "--rate",
            &rate.to_string(),
        ]),
    );
    let sent = sender.finish(Duration::from_secs(30));
    let got = receiver.finish(Duration::from_secs(30));
    eprintln!("paced at {rate} frames/s: sender {sent}, receiver {got}");
    assert_eq!(sent["sent"], 10000);
    assert_eq!(sent["refused"], 0);
    assert_eq!(got["received"], 10000);
    assert_eq!(got["missing"], 0);
    assert_eq!(got["out_of_order"], 0);
    assert_eq!(got["malformed"], 0);
    assert_eq!(got["packets_lost"], 0);
    assert_eq!(got["last_index"], 9999);
}

#[test]
fn an_unpaced_flood_loses_frames_and_the_sequence_numbers_count_them() {
    let (rx_addr, tx_addr) = free_udp_pair();
    let (rx_bus, tx_bus) = (
        format!("udp:{rx_addr},{tx_addr}"),
        format!("udp:{tx_addr},{rx_addr}"),
    );
    let total = 50_000 + 5;
    let mut receiver = Peer::spawn(
        "receiver",
        BUS_PEER,
        &args(&[
            "recv",
            "--bus",
            &rx_bus,
            "--count",
            &total.to_string(),
            "--idle-ms",
            "1500",
            "--rcvbuf",
            "4096",
            "--start-delay-ms",
            "300",
        ]),
    );
    receiver.wait_for_line("ready");
    let sender = Peer::spawn(
        "sender",
        BUS_PEER,
        &args(&[
            "send",
            "--bus",
            &tx_bus,
            "--count",
            "50000",
            "--rate",
            "0",
            "--tail",
            "5",
            "--tail-delay-ms",
            "800",
        ]),
    );
    let sent = sender.finish(Duration::from_secs(60));
    let got = receiver.finish(Duration::from_secs(60));
    eprintln!("flood: sender {sent}, receiver {got}");
    let missing = got["missing"].as_u64().unwrap();
    let lost = got["packets_lost"].as_u64().unwrap();
    let refused = sent["refused"].as_u64().unwrap();
    assert!(
        missing > 0,
        "a 4 KiB buffer left asleep for 300 ms must overflow"
    );
    // One frame per packet: every frame that left the sender and did not arrive is a gap
    // in seq_no, counted modulo 256 per gap (an 8-bit sequence number cannot see whole
    // wraps). Frames the sender's kernel refused never took a sequence number.
    let lost_in_transit = missing - refused.min(missing);
    assert_eq!(got["received"].as_u64().unwrap() + missing, total);
    assert!(
        lost <= lost_in_transit,
        "lost {lost} > missing {lost_in_transit}"
    );
    assert_eq!(
        lost % 256,
        lost_in_transit % 256,
        "seq_no gaps must add up to the frames lost"
    );
    assert!(
        lost > 0 || lost_in_transit % 256 == 0,
        "loss went unnoticed"
    );
    assert_eq!(got["out_of_order"], 0);
    assert_eq!(got["malformed"], 0);
}
