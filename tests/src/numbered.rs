//! Numbered test frames: frame `i` carries `i` and its complement, so a receiver can check
//! order, loss and contents without any shared state with the sender.

use canbus::{CanFrame, CanId};

/// Ids cycle through four consecutive values from this base, like a control cycle's frames.
pub const BASE_ID: u16 = 0x200;

/// Frame number `index`.
pub fn frame(index: u32) -> CanFrame {
    let mut data = [0u8; 8];
    data[..4].copy_from_slice(&index.to_le_bytes());
    data[4..].copy_from_slice(&(!index).to_le_bytes());
    CanFrame::from_payload(CanId::Standard(BASE_ID + (index % 4) as u16), data)
}

/// The number a frame carries, if it is a well-formed numbered frame.
pub fn index_of(frame: &CanFrame) -> Option<u32> {
    let data: [u8; 8] = frame.data().try_into().ok()?;
    let index = u32::from_le_bytes([data[0], data[1], data[2], data[3]]);
    let check = u32::from_le_bytes([data[4], data[5], data[6], data[7]]);
    (check == !index && frame.id() == CanId::Standard(BASE_ID + (index % 4) as u16))
        .then_some(index)
}
