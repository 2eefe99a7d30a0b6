//! Decoding of SocketCAN error frames (linux/can/error.h), pure.
//!
//! An error frame has CAN_ERR_FLAG (0x2000_0000) in its id; the id's low bits say which
//! classes are present, the data bytes give details. We keep what the cycle acts on.

/// Error-class bits of the id (CAN_ERR_*).
pub mod class {
    pub const TX_TIMEOUT: u32 = 0x0001;
    pub const LOST_ARBITRATION: u32 = 0x0002;
    pub const CONTROLLER: u32 = 0x0004;
    pub const PROTOCOL: u32 = 0x0008;
    pub const TRANSCEIVER: u32 = 0x0010;
    pub const NO_ACK: u32 = 0x0020;
    pub const BUS_OFF: u32 = 0x0040;
    pub const BUS_ERROR: u32 = 0x0080;
    pub const RESTARTED: u32 = 0x0100;
    pub const COUNTERS: u32 = 0x0200;
    /// Every class above.
    pub const ALL: u32 = 0x03FF;
}

/// CAN_ERR_FLAG: marks an error frame in the raw id.
pub const CAN_ERR_FLAG: u32 = 0x2000_0000;

/// Controller state from data[1] (CAN_ERR_CRTL_*), worst first.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ControllerState {
    /// Not reported in this frame.
    Unchanged,
    Active,
    Warning,
    Passive,
}

/// A protocol violation (`CAN_ERR_PROT`): data[2] (what) and data[3] (where).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ProtocolViolation {
    /// CAN_ERR_PROT_* bits: 0x01 bit, 0x02 form, 0x04 stuff, 0x08 dominant bit not sent,
    /// 0x10 recessive bit not sent, 0x20 overload, 0x40 active error announced, 0x80 on
    /// transmission.
    pub kind_bits: u8,
    /// CAN_ERR_PROT_LOC_* code (0 unspecified).
    pub location: u8,
}

/// `CAN_ERR_PROT_LOC_*` codes of the fields a CAN FD frame with bit-rate switch sends at
/// the data bitrate (DLC 0x0B, data 0x0A, CRC sequence 0x08, CRC delimiter 0x18, whose
/// sample point ends the data phase).
pub const DATA_PHASE_LOCATIONS: [u8; 4] = [0x0B, 0x0A, 0x08, 0x18];

impl ProtocolViolation {
    /// In a field that an FD frame with BRS sends at the data bitrate: where a data
    /// bitrate too high for the bus (or a wrong transceiver delay compensation) shows.
    /// The kernel does not say whether the frame was an FD one.
    pub fn in_data_phase_field(&self) -> bool {
        DATA_PHASE_LOCATIONS.contains(&self.location)
    }

    fn kind_text(&self) -> &'static str {
        let k = self.kind_bits & 0x7F;
        match k {
            0x01 => "bit error",
            0x02 => "form error",
            0x04 => "stuff error",
            0x08 => "dominant bit not sent",
            0x10 => "recessive bit not sent",
            0x20 => "bus overload",
            0x40 => "active error announced",
            _ => "protocol violation",
        }
    }

    fn location_text(&self) -> Option<&'static str> {
        Some(match self.location {
            0x03 => "start of frame",
            0x02 | 0x06 | 0x07 | 0x0F | 0x0E => "identifier",
            0x04 | 0x0C => "RTR/RRS bit",
            0x05 => "IDE bit",
            0x0D | 0x09 => "reserved bit",
            0x0B => "DLC",
            0x0A => "data field",
            0x08 => "CRC sequence",
            0x18 => "CRC delimiter",
            0x19 => "ACK slot",
            0x1B => "ACK delimiter",
            0x1A => "end of frame",
            0x12 => "intermission",
            _ => return None,
        })
    }
}

/// The parts of an error frame that matter to the cycle.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BusErrorFrame {
    /// The raw class bits (see [`class`]).
    pub classes: u32,
    pub bus_off: bool,
    pub no_ack: bool,
    pub restarted: bool,
    pub controller: ControllerState,
    /// Receive or transmit buffer overflow in the controller.
    pub overflow: bool,
    /// Transmit / receive error counters, when reported.
    pub tx_errors: Option<u8>,
    pub rx_errors: Option<u8>,
    /// What and where, for a protocol violation.
    pub protocol: Option<ProtocolViolation>,
}

impl BusErrorFrame {
    /// The bus cannot carry frames until it recovers.
    pub fn is_fatal_for_cycle(&self) -> bool {
        self.bus_off
    }
}

/// Decode a raw SocketCAN frame id and data; `None` when it is not an error frame.
pub fn decode_error_frame(raw_id: u32, data: &[u8; 8]) -> Option<BusErrorFrame> {
    if raw_id & CAN_ERR_FLAG == 0 {
        return None;
    }
    let classes = raw_id & class::ALL;
    let crtl = data[1];
    let controller = if classes & class::CONTROLLER == 0 {
        ControllerState::Unchanged
    } else if crtl & 0x30 != 0 {
        ControllerState::Passive
    } else if crtl & 0x0C != 0 {
        ControllerState::Warning
    } else if crtl & 0x40 != 0 {
        ControllerState::Active
    } else {
        ControllerState::Unchanged
    };
    let counters = classes & class::COUNTERS != 0;
    Some(BusErrorFrame {
        classes,
        bus_off: classes & class::BUS_OFF != 0,
        no_ack: classes & class::NO_ACK != 0,
        restarted: classes & class::RESTARTED != 0,
        controller,
        overflow: classes & class::CONTROLLER != 0 && crtl & 0x03 != 0,
        tx_errors: counters.then_some(data[6]),
        rx_errors: counters.then_some(data[7]),
        protocol: (classes & class::PROTOCOL != 0).then_some(ProtocolViolation {
            kind_bits: data[2],
            location: data[3],
        }),
    })
}

impl std::fmt::Display for BusErrorFrame {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let mut parts: Vec<&str> = Vec::new();
        if self.bus_off {
            parts.push("bus-off");
        }
        if self.no_ack {
            parts.push("no ACK (no other node on the bus?)");
        }
        if self.restarted {
            parts.push("controller restarted");
        }
        match self.controller {
            ControllerState::Passive => parts.push("error-passive"),
            ControllerState::Warning => parts.push("error-warning"),
            ControllerState::Active => parts.push("back to error-active"),
            ControllerState::Unchanged => {}
        }
        if self.overflow {
            parts.push("controller buffer overflow");
        }
        let protocol;
        if let Some(p) = self.protocol {
            let tx = if p.kind_bits & 0x80 != 0 {
                " while sending"
            } else {
                ""
            };
            protocol = match p.location_text() {
                Some(at) => format!("{}{tx} in the {at}", p.kind_text()),
                None => format!("{}{tx}", p.kind_text()),
            };
            parts.push(&protocol);
        }
        if self.classes & class::TRANSCEIVER != 0 {
            parts.push("transceiver fault");
        }
        if self.classes & class::TX_TIMEOUT != 0 {
            parts.push("transmit timeout");
        }
        if parts.is_empty() {
            parts.push("unclassified CAN error");
        }
        write!(f, "{}", parts.join(", "))?;
        if let (Some(tx), Some(rx)) = (self.tx_errors, self.rx_errors) {
            write!(f, " (TEC {tx}, REC {rx})")?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn data_frames_are_not_errors() {
        assert_eq!(decode_error_frame(0x181, &[0; 8]), None);
    }

    #[test]
    fn bus_off_frame() {
        // candump shows a bus-off as "20000040#0000000000000000".
        let e = decode_error_frame(0x2000_0040, &[0; 8]).unwrap();
        assert!(e.bus_off && e.is_fatal_for_cycle() && !e.no_ack);
        assert_eq!(e.to_string(), "bus-off");
    }

    #[test]
    fn error_passive_with_counters() {
        // CRTL | CNT, data[1] = CAN_ERR_CRTL_TX_PASSIVE (0x20), TEC 136, REC 12.
        let e = decode_error_frame(0x2000_0204, &[0, 0x20, 0, 0, 0, 0, 136, 12]).unwrap();
        assert_eq!(e.controller, ControllerState::Passive);
        assert_eq!((e.tx_errors, e.rx_errors), (Some(136), Some(12)));
        assert_eq!(e.to_string(), "error-passive (TEC 136, REC 12)");
        assert!(!e.is_fatal_for_cycle());
    }

    #[test]
    fn protocol_violation_what_and_where() {
        // PROT (0x08), data[2] = CAN_ERR_PROT_STUFF (0x04), data[3] = CAN_ERR_PROT_LOC_DATA
        // (0x0A): a stuff error in the data field, which an FD frame with BRS sends at the
        // data bitrate.
        let e = decode_error_frame(0x2000_0008, &[0, 0, 0x04, 0x0A, 0, 0, 0, 0]).unwrap();
        let p = e.protocol.unwrap();
        assert_eq!((p.kind_bits, p.location), (0x04, 0x0A));
        assert!(p.in_data_phase_field());
        assert_eq!(e.to_string(), "stuff error in the data field");
        // bit error while sending (0x81) in the CRC delimiter (0x18), with counters
        let e = decode_error_frame(0x2000_0208, &[0, 0, 0x81, 0x18, 0, 0, 9, 0]).unwrap();
        assert!(e.protocol.unwrap().in_data_phase_field());
        assert_eq!(
            e.to_string(),
            "bit error while sending in the CRC delimiter (TEC 9, REC 0)"
        );
        // form error in the ACK delimiter (0x1B): arbitration-rate field
        let e = decode_error_frame(0x2000_0008, &[0, 0, 0x02, 0x1B, 0, 0, 0, 0]).unwrap();
        assert!(!e.protocol.unwrap().in_data_phase_field());
        assert_eq!(e.to_string(), "form error in the ACK delimiter");
        // unspecified: the kernel says only "protocol violation"
        let e = decode_error_frame(0x2000_0008, &[0; 8]).unwrap();
        assert_eq!(e.to_string(), "protocol violation");
        assert_eq!(
            decode_error_frame(0x2000_0040, &[0; 8]).unwrap().protocol,
            None
        );
    }

    #[test]
    fn no_ack_and_restart_and_overflow() {
        let e = decode_error_frame(0x2000_0020, &[0; 8]).unwrap();
        assert!(e.no_ack);
        let e = decode_error_frame(0x2000_0100, &[0; 8]).unwrap();
        assert!(e.restarted);
        let e = decode_error_frame(0x2000_0004, &[0, 0x01, 0, 0, 0, 0, 0, 0]).unwrap();
        assert!(e.overflow && e.controller == ControllerState::Unchanged);
        let e = decode_error_frame(0x2000_0004, &[0, 0x40, 0, 0, 0, 0, 0, 0]).unwrap();
        assert_eq!(e.controller, ControllerState::Active);
    }
}
