//! The bench: the closed loop in process and across processes, bus tools, comparisons.
//!
//! - [`lockstep`]: plant and controller exchanging real frames over the in-process bus.
//! - [`compare`]: every law on one road: Table I, JSON, plots, robustness.
//! - [`realtime`]: the SCHED_FIFO priorities the bench's processes run at.
//! - [`report`]: `report.json` of a `hil run`, typed.
//! - [`progress`]: progress on stderr, a bar on a terminal and sparse lines in a pipe.
//! - `bus-peer`: sends, receives or echoes numbered frames on any bus, printing a JSON
//!   summary; the cross-process transport tests and the frame-latency anchor use it.

pub mod compare;
pub mod hil_run;
pub mod lockstep;
pub mod numbered;
pub mod paper;
pub mod plot;
pub mod progress;
pub mod realtime;
pub mod report;
