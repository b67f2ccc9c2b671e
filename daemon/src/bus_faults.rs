//! CAN error frames as fault kinds: what the bus reported, counted by class.
//!
//! Linux error frames (`<linux/can/error.h>`) carry class bits in the id and details in the
//! data; a controller problem with the RX or TX error-passive bit (data byte 1) is counted
//! as error passive, apart from other controller problems (overflow, warning level).

use canbus::{CanFault, FaultClass};

use crate::frames::FaultKind;

/// `CAN_ERR_CRTL_RX_PASSIVE | CAN_ERR_CRTL_TX_PASSIVE`, in data byte 1.
const CONTROLLER_PASSIVE: u8 = 0x10 | 0x20;

/// The kinds one error frame counts as, each at most once.
pub fn fault_kinds(fault: &CanFault) -> impl Iterator<Item = FaultKind> + '_ {
    let mut other = false;
    let mut kinds = [None; 5];
    for class in fault.classes() {
        match class {
            FaultClass::BusOff => kinds[0] = Some(FaultKind::BusOff),
            FaultClass::NoAck => kinds[2] = Some(FaultKind::NoAck),
            FaultClass::Controller if fault.data()[1] & CONTROLLER_PASSIVE != 0 => {
                kinds[1] = Some(FaultKind::ErrorPassive)
            }
            FaultClass::Controller => kinds[3] = Some(FaultKind::Controller),
            FaultClass::TxTimeout
            | FaultClass::LostArbitration
            | FaultClass::Protocol
            | FaultClass::Transceiver
            | FaultClass::BusError
            | FaultClass::Restarted => other = true,
        }
    }
    // An error frame without a known class bit still reports a bus problem.
    if other || kinds.iter().all(Option::is_none) {
        kinds[4] = Some(FaultKind::BusError);
    }
    kinds.into_iter().flatten()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn kinds(class_bits: u32, data: [u8; 8]) -> Vec<FaultKind> {
        fault_kinds(&CanFault::new(class_bits, data)).collect()
    }

    #[test]
    fn each_class_counts_as_its_kind() {
        assert_eq!(kinds(0x040, [0; 8]), [FaultKind::BusOff]);
        assert_eq!(kinds(0x020, [0; 8]), [FaultKind::NoAck]);
        assert_eq!(
            kinds(0x004, [0, 0x20, 0, 0, 0, 0, 0, 0]),
            [FaultKind::ErrorPassive]
        );
        assert_eq!(
            kinds(0x004, [0, 0x04, 0, 0, 0, 0, 0, 0]),
            [FaultKind::Controller]
        );
        assert_eq!(kinds(0x008, [0; 8]), [FaultKind::BusError]);
        assert_eq!(kinds(0, [0; 8]), [FaultKind::BusError]);
    }

    #[test]
    fn a_frame_with_several_classes_counts_each_once() {
        assert_eq!(
            kinds(0x040 | 0x020 | 0x008 | 0x080, [0; 8]),
            [FaultKind::BusOff, FaultKind::NoAck, FaultKind::BusError]
        );
    }
}
