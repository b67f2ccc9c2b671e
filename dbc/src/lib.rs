//! The suspension CAN contract: `suspension.dbc` and the typed codec generated from it.
//!
//! `dbc/suspension.dbc` is the single source of truth. At build time `codegen.rs` reads it
//! (with `can-dbc`), checks every rule the codec relies on, and writes one struct per
//! message with physical-unit getters, range-checked setters and length-checked decoding,
//! a [`Message`] enum that dispatches `(id, bytes)` to a message, and the [`MESSAGES`]
//! spec table. On top of it:
//!
//! - [`e2e`]: COUNTER/CHECKSUM protection and checking (CRC8 SAE J1850).
//! - [`bus_load`]: the worst-case bus-load budget from the frames and cycle times.
//!
//! ```
//! use suspension_dbc::{e2e::E2eSender, StateBodyPos, Message};
//!
//! let mut frame = StateBodyPos::new();
//! frame.set_body_heave(0.0123)?.set_body_pitch(-0.002)?;
//! E2eSender::new().protect(StateBodyPos::SPEC, frame.bytes_mut());
//! let Message::StateBodyPos(back) = Message::decode(StateBodyPos::ID, frame.bytes())? else {
//!     unreachable!()
//! };
//! assert!((back.body_heave() - 0.0123).abs() < 1e-4);
//! assert!(frame.set_body_heave(1.0).is_err()); // outside the +-0.4 m range
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

pub mod bus_load;
pub mod e2e;
mod error;
mod spec;

pub use error::{DecodeError, EncodeError};
pub use spec::{message_by_id, message_by_name, FrameGroup, MessageSpec, SignalSpec, PAYLOAD_LEN};

#[allow(clippy::all, missing_docs)]
mod generated {
    use crate::{DecodeError, EncodeError, FrameGroup, MessageSpec, SignalSpec};
    include!(concat!(env!("OUT_DIR"), "/codec.rs"));
}
pub use generated::*;
