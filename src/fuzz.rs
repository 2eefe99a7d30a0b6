//! Fuzz target bodies for what reaches the daemon from outside the bus codecs: the
//! configuration file, the control-socket request line and SocketCAN error frames. As in
//! `rtobd_core::fuzz` (re-exported here with the core's bodies), one function serves the
//! coverage-guided targets in `fuzz/` and the short runs of the test suite.

pub use rtobd_core::fuzz::{host_decoders, sim_cia402_drive, sim_mit_drive, RECORD_BYTES};

use crate::config::Config;
use crate::daemon::control::{parse_request, AxisCommandLimits, Request, MAX_DEBUG_STALL_MS};
use crate::rt::Command;

/// A configuration file's text: refused with an error that names a key or a line and
/// says what to do, or accepted within the limits the daemon relies on (and then
/// `check-config`'s report renders it).
pub fn config_text(data: &[u8]) -> bool {
    let Ok(text) = std::str::from_utf8(data) else {
        return false;
    };
    match Config::from_toml_str(text) {
        Ok(c) => {
            assert!(!c.axes.is_empty() && c.axes.len() <= crate::config::MAX_AXES);
            assert!(c.daemon.period_ns() > 0);
            for a in &c.axes {
                assert!(a.limits.current_limit_a > 0.0 && a.limits.torque_limit_nm > 0.0);
                assert!(a.limits.position_min_rad < a.limits.position_max_rad);
                assert!(a.sim_drive_config().is_ok(), "axis {}", a.name);
            }
            assert!(!crate::config::report(&c).is_empty());
            true
        }
        Err(e) => {
            assert!(!e.message.is_empty(), "an error without a message: {e:?}");
            false
        }
    }
}

/// Two axes, 300 rad/s each, as the control server knows them.
fn axes() -> [AxisCommandLimits; 2] {
    ["master", "slave"].map(|name| AxisCommandLimits {
        name: name.into(),
        velocity_limit_rad_s: 300.0,
    })
}

/// A control-socket request (bytes as a client sends them): refused with a reason, or a
/// request whose values are within what the loop accepts.
pub fn control_request(data: &[u8]) -> bool {
    let line = String::from_utf8_lossy(data);
    match parse_request(&line, &axes()) {
        Ok(Request::Command(Command::IdentifyVelocity { axis, omega_rad_s })) => {
            assert!(axis < 2);
            assert!(omega_rad_s.is_none_or(|w| w.is_finite() && w.abs() < 300.0));
            true
        }
        Ok(Request::Command(Command::DebugStall { ms })) => {
            assert!(ms <= MAX_DEBUG_STALL_MS);
            true
        }
        Ok(_) => true,
        Err(e) => {
            assert!(!e.0.is_empty());
            false
        }
    }
}

/// SocketCAN error frames: 4 bytes of CAN id (the error class bits), 8 of data.
pub fn bus_error_frame(data: &[u8]) -> u32 {
    let mut decoded = 0;
    for r in data.chunks_exact(12) {
        let id = u32::from_le_bytes([r[0], r[1], r[2], r[3]]);
        let mut d = [0u8; 8];
        d.copy_from_slice(&r[4..12]);
        if let Some(e) = crate::bus::decode_error_frame(id, &d) {
            assert!(!e.to_string().is_empty());
            decoded += 1;
        }
    }
    decoded
}
