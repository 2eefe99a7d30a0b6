//! Ground truth of simulated drives (`vcan-sim/truth`), so tests and tools in other
//! processes can judge rtobd's estimates against what the simulated plant really did.

use iceoryx2::prelude::*;

/// Most drives one truth sample carries.
pub const MAX_TRUTH_DRIVES: usize = 8;
/// Layout version of [`TruthSample`].
pub const TRUTH_LAYOUT_VERSION: u32 = 1;

/// One drive's truth (motor side; torques in the load convention), 80 bytes.
///
/// | offset | field |
/// |---|---|
/// | 0 | `node_id: u32` |
/// | 4 | `flags: u32` (bit 0 enabled, bit 1 fault, bit 2 watchdog tripped) |
/// | 8 | `theta_rad: f64` |
/// | 16 | `omega_rad_s: f64` |
/// | 24 | `current_a: f64` (flowing) |
/// | 32 | `applied_torque_nm: f64` (what the power stage applies, drive's K_t) |
/// | 40 | `external_nm: f64` (disturbance + wall + hand: the RTOB's target) |
/// | 48 | `disturbance_nm: f64` (eq. 33 w.r.t. nominal: the DOB's target) |
/// | 56 | `gravity_nm: f64` |
/// | 64 | `friction_nm: f64` |
/// | 72 | `t_s: f64` (plant time) |
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[repr(C)]
pub struct DriveTruthSample {
    pub node_id: u32,
    pub flags: u32,
    pub theta_rad: f64,
    pub omega_rad_s: f64,
    pub current_a: f64,
    pub applied_torque_nm: f64,
    pub external_nm: f64,
    pub disturbance_nm: f64,
    pub gravity_nm: f64,
    pub friction_nm: f64,
    pub t_s: f64,
}

/// All drives of one simulator tick, 16 + 8 x 80 = 656 bytes.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("rtobd::TruthSample.v1")]
pub struct TruthSample {
    pub layout_version: u32,
    pub drive_count: u32,
    /// CLOCK_MONOTONIC of the simulator, ns.
    pub monotonic_ns: u64,
    pub drives: [DriveTruthSample; MAX_TRUTH_DRIVES],
}

impl Default for TruthSample {
    fn default() -> Self {
        Self {
            layout_version: TRUTH_LAYOUT_VERSION,
            drive_count: 0,
            monotonic_ns: 0,
            drives: [DriveTruthSample::default(); MAX_TRUTH_DRIVES],
        }
    }
}

/// Default truth service.
pub const TRUTH_SERVICE: &str = "vcan-sim/truth";

impl super::Topic for TruthSample {
    const SERVICE: &'static str = TRUTH_SERVICE;
    const SUBSCRIBER_BUFFER: usize = 256;
    const NAME: &'static str = "truth";
}

/// Publisher and subscriber of [`TruthSample`].
pub type TruthPublisher = super::SamplePublisher<TruthSample>;
pub type TruthSubscriber = super::SampleSubscriber<TruthSample>;

#[cfg(test)]
mod tests {
    use super::*;
    use std::mem::{align_of, offset_of, size_of};

    #[test]
    fn layout_is_as_documented() {
        assert_eq!(size_of::<DriveTruthSample>(), 80);
        assert_eq!(offset_of!(DriveTruthSample, theta_rad), 8);
        assert_eq!(offset_of!(DriveTruthSample, external_nm), 40);
        assert_eq!(offset_of!(DriveTruthSample, t_s), 72);
        assert_eq!(size_of::<TruthSample>(), 656);
        assert_eq!(align_of::<TruthSample>(), 8);
        assert_eq!(offset_of!(TruthSample, drives), 16);
    }

    #[test]
    fn publish_and_receive_round_trip() {
        let dir = crate::testing::TestIpcDir::new();
        let mut publisher = TruthPublisher::new(&dir, TRUTH_SERVICE).unwrap();
        let mut subscriber = TruthSubscriber::new(&dir, TRUTH_SERVICE).unwrap();
        let mut s = TruthSample {
            drive_count: 1,
            ..Default::default()
        };
        s.drives[0] = DriveTruthSample {
            node_id: 3,
            flags: 1,
            theta_rad: 1.25,
            external_nm: -0.02,
            ..Default::default()
        };
        assert_eq!(publisher.publish(&s), Ok(1));
        assert_eq!(subscriber.receive(), Some(s));
    }
}
