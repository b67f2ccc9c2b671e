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
    // One frame per packet, so frame i went out with seq_no i mod 256 (a blocking loopback
    // socket makes the sender wait rather than refuse). An 8-bit seq_no reads a burst of n
    // lost packets as n mod 256 below 128 and as a late packet at or above (it cannot tell
    // 200 lost from 56 behind); the count must be exactly that reading of the bursts the
    // receiver saw by frame index.
    assert_eq!(refused, 0, "the loopback sender refused frames");
    assert_eq!(got["received"].as_u64().unwrap() + missing, total);
    assert!(lost <= missing, "lost {lost} > missing {missing}");
    let (mut read_as_lost, mut read_as_late, mut behind) = (0u64, 0u64, 0u64);
    for gap in got["index_gaps"].as_array().unwrap() {
        let gap = gap.as_u64().unwrap();
        let seen = (behind + gap) % 256;
        if seen >= 128 {
            read_as_late += 1;
            behind += gap + 1;
        } else {
            read_as_lost += seen;
            behind = 0;
        }
    }
    eprintln!("an 8-bit seq_no reads {read_as_lost} lost and {read_as_late} late");
    assert_eq!(
        lost, read_as_lost,
        "seq_no gaps must add up to the bursts lost, as 8 bits read them"
    );
    assert_eq!(got["out_of_order"], 0);
    assert_eq!(got["malformed"], 0);
}
