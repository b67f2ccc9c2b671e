//! The bench: tools and tests that run the real processes on a real or emulated bus.
//!
//! - `bus-peer`: sends, receives or echoes numbered frames on any bus, printing a JSON
//!   summary; the cross-process transport tests and the frame-latency anchor use it.

pub mod numbered;
