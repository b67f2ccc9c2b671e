//! The bench: the closed loop in process and across processes, bus tools, comparisons.
//!
//! - [`lockstep`]: plant and controller exchanging real frames over the in-process bus.
//! - [`adaptation`]: `hil adaptation`: adaptive against fixed, learning rates swept.
//! - [`child`]: child processes stopped and reaped when their owner drops them.
//! - [`compare`]: every law on one road: Table I, JSON, plots, robustness.
//! - [`realtime`]: the SCHED_FIFO priorities the bench's processes run at.
//! - [`latency`]: `hil latency`: cyclictest, an echo peer and suspd on one bus, in turn.
//! - [`pareto`]: `hil pareto`: comfort against road holding, an LQR sweep beside the laws.
//! - [`report`]: `report.json` of a `hil run`, typed; [`estimation`] its observer figures.
//! - [`quiet_host`]: real-time runs again while the host stalls past its limit.
//! - [`progress`]: progress on stderr, a bar on a terminal and sparse lines in a pipe.
//! - [`validation`]: `hil validation`: Table I's laws on every validation case.
//! - [`tune`]: `hil tune`: gains searched on the training set, sharded and merged.
//! - [`soak`]: `hil soak`: a long run on a random road with random wire faults, memory watched.
//! - `bus-peer`: sends, receives or echoes numbered frames on any bus, printing a JSON
//!   summary; the cross-process transport tests and the frame-latency anchor use it.
//! - `echo-peer`: answers each STATE set with a command at once, in suspd's place: the
//!   anchor `hil latency` measures suspd against.

pub mod adaptation;
pub mod attack;
pub mod child;
pub mod compare;
pub mod cyclictest;
pub mod echo;
pub mod estimation;
pub mod fuzzing;
pub mod hil_run;
pub mod histogram_plot;
pub mod host_stalls;
pub mod latency;
pub mod latency_markdown;
pub mod load;
pub mod lockstep;
pub mod numbered;
pub mod paper;
pub mod pareto;
pub mod plot;
pub mod ports;
pub mod progress;
pub mod quiet_host;
pub mod realtime;
pub mod report;
pub mod scatter_plot;
pub mod soak;
pub mod tools;
pub mod tune;
pub mod validation;
