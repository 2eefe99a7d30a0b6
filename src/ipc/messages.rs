//! The messages rtobd publishes over shared memory (pure: plain data, no I/O).
//!
//! Every type here is `#[repr(C)]`, `Copy`, contains no pointers and no padding, and has a
//! fixed byte layout that other languages mirror (see `examples/python/read_estimates.py`).
//! All multi-byte fields are in the host's native byte order (little-endian on every target
//! rtobd runs on). The layout is written down field by field below, and
//! `tests::layout_is_exactly_as_documented` fails if the compiler disagrees.
//!
//! Compatibility rule: any change to a layout bumps its `*_LAYOUT_VERSION` *and* the
//! version suffix of its iceoryx2 type name (`#[type_name(...)]`). iceoryx2 refuses to
//! connect a reader whose type name, size or alignment differ from the publisher's, so a
//! stale reader fails at start-up instead of misreading bytes; the `layout_version` field
//! is the second line of defence for readers that copy raw bytes (logs, recordings).

use iceoryx2::prelude::ZeroCopySend;

/// Maximum number of axes and arms one sample carries (the daemon's limits). Unused
/// entries are zero.
pub use rtobd_core::wire::{MAX_ARMS, MAX_AXES};

/// Value of [`EstimateSample::layout_version`] for the layout documented here.
pub const ESTIMATE_LAYOUT_VERSION: u32 = 3;

/// Value of [`StatusSample::layout_version`] for the layout documented here.
pub const STATUS_LAYOUT_VERSION: u32 = 3;

pub use rtobd_core::wire::{fault, Mode};

/// One axis's state and torque estimates in one cycle. 64 bytes, align 8, all `f64`.
///
/// Torques are load torques at the motor shaft in N*m (positive when opposing positive
/// motor torque, the crate-wide sign convention); positions and velocities are motor side.
///
/// | offset | size | field |
/// |---:|---:|---|
/// | 0 | 8 | `position_rad` |
/// | 8 | 8 | `velocity_rad_s` |
/// | 16 | 8 | `current_cmd_a` |
/// | 24 | 8 | `dob_nm` |
/// | 32 | 8 | `rtob_nm` |
/// | 40 | 8 | `gravity_nm` |
/// | 48 | 8 | `friction_nm` |
/// | 56 | 8 | `torque_cmd_nm` |
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[repr(C)]
#[type_name("rtobd::AxisEstimate.v1")]
pub struct AxisEstimate {
    /// Motor position (rad).
    pub position_rad: f64,
    /// Filtered motor velocity (rad/s).
    pub velocity_rad_s: f64,
    /// Commanded motor current (A).
    pub current_cmd_a: f64,
    /// Disturbance observer output: everything that is not nominal motor torque (N*m).
    pub dob_nm: f64,
    /// Reaction torque observer output: the external torque (N*m).
    pub rtob_nm: f64,
    /// Gravity model torque (N*m).
    pub gravity_nm: f64,
    /// Friction model torque (N*m).
    pub friction_nm: f64,
    /// Commanded motor torque (N*m).
    pub torque_cmd_nm: f64,
}

/// The wrench the environment applies at one arm's tool (the force at the instrument
/// tip, what the surgeon should feel), from its joints' RTOB estimates at the measured
/// posture (`ArmModel::tip_wrench`). 104 bytes, align 8.
///
/// Components that cannot be recovered (fewer than 6 joints: the torque; fewer than 3
/// joints or near a singularity: everything) are zero and their `valid` bit is clear.
///
/// | offset | size | field |
/// |---:|---:|---|
/// | 0 | 24 | `force_base_n: [f64; 3]` (base frame, N) |
/// | 24 | 24 | `torque_base_nm: [f64; 3]` (base frame, N*m) |
/// | 48 | 24 | `force_tool_n: [f64; 3]` (tool frame, N) |
/// | 72 | 24 | `torque_tool_nm: [f64; 3]` (tool frame, N*m) |
/// | 96 | 4 | `valid: u32` (bit 0 [`TIP_FORCE_VALID`], bit 1 [`TIP_TORQUE_VALID`]) |
/// | 100 | 4 | `reserved: u32` (0) |
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[repr(C)]
#[type_name("rtobd::ArmEstimate.v1")]
pub struct ArmEstimate {
    /// Force at the tool frame's origin, base frame (N).
    pub force_base_n: [f64; 3],
    /// Torque about the tool frame's origin, base frame (N*m).
    pub torque_base_nm: [f64; 3],
    /// The force in the tool frame (N).
    pub force_tool_n: [f64; 3],
    /// The torque in the tool frame (N*m).
    pub torque_tool_nm: [f64; 3],
    /// [`TIP_FORCE_VALID`] | [`TIP_TORQUE_VALID`].
    pub valid: u32,
    /// Always 0.
    pub reserved: u32,
}

/// [`ArmEstimate::valid`] bit: the force components are recoverable at this posture.
pub const TIP_FORCE_VALID: u32 = 1 << 0;
/// [`ArmEstimate::valid`] bit: the torque components are recoverable (6+ joints).
pub const TIP_TORQUE_VALID: u32 = 1 << 1;

/// The per-cycle estimate of all axes and arms (published every real-time cycle, e.g.
/// 1 kHz). 4968 bytes, align 8.
///
/// | offset | size | field |
/// |---:|---:|---|
/// | 0 | 4 | `layout_version: u32` (= [`ESTIMATE_LAYOUT_VERSION`]) |
/// | 4 | 4 | `axis_count: u32` (valid entries at the start of `axes`, <= [`MAX_AXES`]) |
/// | 8 | 8 | `cycle: u64` (real-time cycle counter, +1 per cycle; gaps are drops) |
/// | 16 | 8 | `monotonic_ns: u64` (CLOCK_MONOTONIC at the cycle's wake-up, ns) |
/// | 24 | 4 | `mode: u32` (see [`Mode`]) |
/// | 28 | 4 | `fault_flags: u32` (see [`fault`]) |
/// | 32 | 4 | `arm_count: u32` (valid entries at the start of `arms`, <= [`MAX_ARMS`]) |
/// | 36 | 4 | `reserved: u32` (0) |
/// | 40 | 4096 | `axes: [AxisEstimate; 64]` (axis `k` at `40 + 64*k`) |
/// | 4136 | 832 | `arms: [ArmEstimate; 8]` (arm `k` at `4136 + 104*k`, in `[[arm]]` order) |
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("rtobd::EstimateSample.v3")]
pub struct EstimateSample {
    /// [`ESTIMATE_LAYOUT_VERSION`].
    pub layout_version: u32,
    /// Number of valid entries at the start of `axes`.
    pub axis_count: u32,
    /// Real-time cycle counter.
    pub cycle: u64,
    /// CLOCK_MONOTONIC at the cycle's wake-up (ns).
    pub monotonic_ns: u64,
    /// [`Mode`] wire value.
    pub mode: u32,
    /// [`fault`] bits.
    pub fault_flags: u32,
    /// Number of valid entries at the start of `arms`.
    pub arm_count: u32,
    /// Always 0.
    pub reserved: u32,
    /// Per-axis estimates; entries at and after `axis_count` are zero.
    pub axes: [AxisEstimate; MAX_AXES],
    /// Per-arm tip wrenches; entries at and after `arm_count` are zero.
    pub arms: [ArmEstimate; MAX_ARMS],
}

impl Default for EstimateSample {
    fn default() -> Self {
        Self {
            layout_version: ESTIMATE_LAYOUT_VERSION,
            axis_count: 0,
            cycle: 0,
            monotonic_ns: 0,
            mode: Mode::Idle.as_u32(),
            fault_flags: 0,
            arm_count: 0,
            reserved: 0,
            axes: [AxisEstimate::default(); MAX_AXES],
            arms: [ArmEstimate::default(); MAX_ARMS],
        }
    }
}

impl EstimateSample {
    /// The valid axes (`axis_count` clamped to [`MAX_AXES`]).
    pub fn active_axes(&self) -> &[AxisEstimate] {
        &self.axes[..(self.axis_count as usize).min(MAX_AXES)]
    }

    /// The valid arms (`arm_count` clamped to [`MAX_ARMS`]).
    pub fn active_arms(&self) -> &[ArmEstimate] {
        &self.arms[..(self.arm_count as usize).min(MAX_ARMS)]
    }

    /// The mode, `None` for an unknown wire value.
    pub fn mode(&self) -> Option<Mode> {
        Mode::from_u32(self.mode)
    }
}

/// Value of [`StatusSample::last_fault_cycle`] when no fault has happened.
pub const NO_FAULT_CYCLE: u64 = u64::MAX;

/// Daemon health, published at 10 Hz. 152 bytes, align 8.
///
/// Percentiles and maxima cover the window since the previous status sample; counters
/// are totals since the daemon started.
///
/// | offset | size | field |
/// |---:|---:|---|
/// | 0 | 4 | `layout_version: u32` (= [`STATUS_LAYOUT_VERSION`]) |
/// | 4 | 4 | `mode: u32` (see [`Mode`]) |
/// | 8 | 4 | `fault_flags: u32` (see [`fault`]) |
/// | 12 | 4 | `estimate_readers: u32` (estimate readers connected) |
/// | 16 | 8 | `cycles: u64` (cycles run) |
/// | 24 | 8 | `overruns: u64` (cycles that missed their deadline) |
/// | 32 | 8 | `missed_frames: u64` (expected feedback frames that did not arrive) |
/// | 40 | 8 | `monotonic_ns: u64` (CLOCK_MONOTONIC when this sample was made, ns) |
/// | 48 | 4 | `wakeup_latency_p50_ns: u32` |
/// | 52 | 4 | `wakeup_latency_p90_ns: u32` |
/// | 56 | 4 | `wakeup_latency_p99_ns: u32` |
/// | 60 | 4 | `wakeup_latency_max_ns: u32` |
/// | 64 | 4 | `compute_p50_ns: u32` |
/// | 68 | 4 | `compute_p99_ns: u32` |
/// | 72 | 4 | `compute_max_ns: u32` |
/// | 76 | 4 | `bus_load_pct: f32` (CAN bus load, %) |
/// | 80 | 8 | `dropped_events: u64` (loop events, e.g. log lines, the main thread could not take) |
/// | 88 | 8 | `last_fault_cycle: u64` (cycle of the latest fault, [`NO_FAULT_CYCLE`] if none) |
/// | 96 | 8 | `estimates_not_queued: u64` (estimate samples the publisher thread could not take) |
/// | 104 | 8 | `statuses_not_queued: u64` (status samples the publisher thread could not take) |
/// | 112 | 8 | `publish_failures: u64` (samples of either topic lost in iceoryx2: loan or send failed) |
/// | 120 | 8 | `notify_failures: u64` (wake-ups that failed; the samples were delivered) |
/// | 128 | 8 | `reader_misses: u64` (estimate samples a reader's full buffer refused, summed over readers) |
/// | 136 | 8 | `faulted_axis_mask: u64` (bit `k` = axis `k` reported a fault) |
/// | 144 | 4 | `clutch_engaged: u32` (1: every pair holds, the masters move freely) |
/// | 148 | 4 | `handed_off_pairs: u32` (bit `k` = pair `k` holds after its master was let go) |
///
/// The counters from `estimates_not_queued` on are the publisher thread's view as of the
/// status sample before this one (it publishes this one). Nanosecond durations are `u32`
/// (saturating at 4.29 s, far beyond any deadline).
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("rtobd::StatusSample.v3")]
pub struct StatusSample {
    /// [`STATUS_LAYOUT_VERSION`].
    pub layout_version: u32,
    /// [`Mode`] wire value.
    pub mode: u32,
    /// [`fault`] bits.
    pub fault_flags: u32,
    /// Estimate readers connected.
    pub estimate_readers: u32,
    /// Cycles run since start.
    pub cycles: u64,
    /// Cycles that missed their deadline since start.
    pub overruns: u64,
    /// Expected feedback frames that did not arrive since start.
    pub missed_frames: u64,
    /// CLOCK_MONOTONIC when this sample was made (ns).
    pub monotonic_ns: u64,
    /// Wake-up latency (actual minus planned wake-up), median (ns).
    pub wakeup_latency_p50_ns: u32,
    /// Wake-up latency, 90th percentile (ns).
    pub wakeup_latency_p90_ns: u32,
    /// Wake-up latency, 99th percentile (ns).
    pub wakeup_latency_p99_ns: u32,
    /// Wake-up latency, maximum (ns).
    pub wakeup_latency_max_ns: u32,
    /// Compute time per cycle (wake-up to commands sent), median (ns).
    pub compute_p50_ns: u32,
    /// Compute time per cycle, 99th percentile (ns).
    pub compute_p99_ns: u32,
    /// Compute time per cycle, maximum (ns).
    pub compute_max_ns: u32,
    /// CAN bus load (%).
    pub bus_load_pct: f32,
    /// Loop events (log lines, command replies) the main thread could not take.
    pub dropped_events: u64,
    /// Cycle of the latest fault, [`NO_FAULT_CYCLE`] if none.
    pub last_fault_cycle: u64,
    /// Estimate samples lost because the publisher thread's queue was full.
    pub estimates_not_queued: u64,
    /// Status samples lost because the publisher thread's queue was full.
    pub statuses_not_queued: u64,
    /// Samples of either topic lost inside iceoryx2 (loan or send failed).
    pub publish_failures: u64,
    /// Reader wake-ups that failed (the samples themselves were delivered).
    pub notify_failures: u64,
    /// Estimate samples that a connected reader missed because its buffer was full,
    /// summed over readers.
    pub reader_misses: u64,
    /// Bit `k` set: axis `k` reported a fault.
    pub faulted_axis_mask: u64,
    /// 1 while the clutch is engaged, else 0.
    pub clutch_engaged: u32,
    /// Bit `k` set: `[[pair]]` `k` holds after a hand-off.
    pub handed_off_pairs: u32,
}

impl Default for StatusSample {
    fn default() -> Self {
        Self {
            layout_version: STATUS_LAYOUT_VERSION,
            mode: Mode::Idle.as_u32(),
            fault_flags: 0,
            estimate_readers: 0,
            cycles: 0,
            overruns: 0,
            missed_frames: 0,
            monotonic_ns: 0,
            wakeup_latency_p50_ns: 0,
            wakeup_latency_p90_ns: 0,
            wakeup_latency_p99_ns: 0,
            wakeup_latency_max_ns: 0,
            compute_p50_ns: 0,
            compute_p99_ns: 0,
            compute_max_ns: 0,
            bus_load_pct: 0.0,
            dropped_events: 0,
            last_fault_cycle: NO_FAULT_CYCLE,
            estimates_not_queued: 0,
            statuses_not_queued: 0,
            publish_failures: 0,
            notify_failures: 0,
            reader_misses: 0,
            faulted_axis_mask: 0,
            clutch_engaged: 0,
            handed_off_pairs: 0,
        }
    }
}

impl StatusSample {
    /// The mode, `None` for an unknown wire value.
    pub fn mode(&self) -> Option<Mode> {
        Mode::from_u32(self.mode)
    }

    /// Samples the daemon lost before any reader could get them (queues full, iceoryx2
    /// failures).
    pub fn lost_before_readers(&self) -> u64 {
        self.estimates_not_queued + self.statuses_not_queued + self.publish_failures
    }

    /// The pairs holding after a hand-off, ascending.
    pub fn handed_off(&self) -> impl Iterator<Item = u32> + '_ {
        (0..u32::BITS).filter(|k| self.handed_off_pairs >> k & 1 != 0)
    }

    /// The clutch and hand-off state for an operator: `clutch released | hand-off none`,
    /// `clutch ENGAGED | hand-off pairs 0 2 hold`.
    pub fn control_text(&self) -> String {
        let clutch = if self.clutch_engaged != 0 {
            "ENGAGED"
        } else {
            "released"
        };
        let pairs: Vec<String> = self.handed_off().map(|k| k.to_string()).collect();
        if pairs.is_empty() {
            format!("clutch {clutch} | hand-off none")
        } else {
            format!("clutch {clutch} | hand-off pairs {} hold", pairs.join(" "))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use core::mem::{align_of, offset_of, size_of};

    #[test]
    fn layout_is_exactly_as_documented() {
        assert_eq!(size_of::<AxisEstimate>(), 64);
        assert_eq!(align_of::<AxisEstimate>(), 8);
        assert_eq!(offset_of!(AxisEstimate, position_rad), 0);
        assert_eq!(offset_of!(AxisEstimate, velocity_rad_s), 8);
        assert_eq!(offset_of!(AxisEstimate, current_cmd_a), 16);
        assert_eq!(offset_of!(AxisEstimate, dob_nm), 24);
        assert_eq!(offset_of!(AxisEstimate, rtob_nm), 32);
        assert_eq!(offset_of!(AxisEstimate, gravity_nm), 40);
        assert_eq!(offset_of!(AxisEstimate, friction_nm), 48);
        assert_eq!(offset_of!(AxisEstimate, torque_cmd_nm), 56);

        assert_eq!(size_of::<ArmEstimate>(), 104);
        assert_eq!(align_of::<ArmEstimate>(), 8);
        assert_eq!(offset_of!(ArmEstimate, force_base_n), 0);
        assert_eq!(offset_of!(ArmEstimate, torque_base_nm), 24);
        assert_eq!(offset_of!(ArmEstimate, force_tool_n), 48);
        assert_eq!(offset_of!(ArmEstimate, torque_tool_nm), 72);
        assert_eq!(offset_of!(ArmEstimate, valid), 96);
        assert_eq!(offset_of!(ArmEstimate, reserved), 100);

        assert_eq!(size_of::<EstimateSample>(), 4968);
        assert_eq!(align_of::<EstimateSample>(), 8);
        assert_eq!(offset_of!(EstimateSample, layout_version), 0);
        assert_eq!(offset_of!(EstimateSample, axis_count), 4);
        assert_eq!(offset_of!(EstimateSample, cycle), 8);
        assert_eq!(offset_of!(EstimateSample, monotonic_ns), 16);
        assert_eq!(offset_of!(EstimateSample, mode), 24);
        assert_eq!(offset_of!(EstimateSample, fault_flags), 28);
        assert_eq!(offset_of!(EstimateSample, arm_count), 32);
        assert_eq!(offset_of!(EstimateSample, reserved), 36);
        assert_eq!(offset_of!(EstimateSample, axes), 40);
        assert_eq!(size_of::<[AxisEstimate; MAX_AXES]>(), 4096);
        assert_eq!(offset_of!(EstimateSample, arms), 4136);
        assert_eq!(size_of::<[ArmEstimate; MAX_ARMS]>(), 832);

        assert_eq!(size_of::<StatusSample>(), 152);
        assert_eq!(align_of::<StatusSample>(), 8);
        assert_eq!(offset_of!(StatusSample, layout_version), 0);
        assert_eq!(offset_of!(StatusSample, mode), 4);
        assert_eq!(offset_of!(StatusSample, fault_flags), 8);
        assert_eq!(offset_of!(StatusSample, estimate_readers), 12);
        assert_eq!(offset_of!(StatusSample, cycles), 16);
        assert_eq!(offset_of!(StatusSample, overruns), 24);
        assert_eq!(offset_of!(StatusSample, missed_frames), 32);
        assert_eq!(offset_of!(StatusSample, monotonic_ns), 40);
        assert_eq!(offset_of!(StatusSample, wakeup_latency_p50_ns), 48);
        assert_eq!(offset_of!(StatusSample, wakeup_latency_p90_ns), 52);
        assert_eq!(offset_of!(StatusSample, wakeup_latency_p99_ns), 56);
        assert_eq!(offset_of!(StatusSample, wakeup_latency_max_ns), 60);
        assert_eq!(offset_of!(StatusSample, compute_p50_ns), 64);
        assert_eq!(offset_of!(StatusSample, compute_p99_ns), 68);
        assert_eq!(offset_of!(StatusSample, compute_max_ns), 72);
        assert_eq!(offset_of!(StatusSample, bus_load_pct), 76);
        assert_eq!(offset_of!(StatusSample, dropped_events), 80);
        assert_eq!(offset_of!(StatusSample, last_fault_cycle), 88);
        assert_eq!(offset_of!(StatusSample, estimates_not_queued), 96);
        assert_eq!(offset_of!(StatusSample, statuses_not_queued), 104);
        assert_eq!(offset_of!(StatusSample, publish_failures), 112);
        assert_eq!(offset_of!(StatusSample, notify_failures), 120);
        assert_eq!(offset_of!(StatusSample, reader_misses), 128);
        assert_eq!(offset_of!(StatusSample, faulted_axis_mask), 136);
        assert_eq!(offset_of!(StatusSample, clutch_engaged), 144);
        assert_eq!(offset_of!(StatusSample, handed_off_pairs), 148);
    }

    #[test]
    fn type_names_carry_the_layout_version() {
        use iceoryx2::prelude::ZeroCopySend;
        // SAFETY: `type_name` is `unsafe` only because implementors promise its value;
        // calling it has no preconditions.
        let (estimate, status) =
            unsafe { (EstimateSample::type_name(), StatusSample::type_name()) };
        assert_eq!(
            estimate,
            format!("rtobd::EstimateSample.v{ESTIMATE_LAYOUT_VERSION}")
        );
        assert_eq!(
            status,
            format!("rtobd::StatusSample.v{STATUS_LAYOUT_VERSION}")
        );
    }

    #[test]
    fn defaults_carry_versions_and_active_axes_clamp() {
        let mut s = EstimateSample::default();
        assert_eq!(s.layout_version, ESTIMATE_LAYOUT_VERSION);
        assert!(s.active_axes().is_empty());
        s.axis_count = 3;
        assert_eq!(s.active_axes().len(), 3);
        s.axis_count = 1000;
        assert_eq!(s.active_axes().len(), MAX_AXES);
        assert!(s.active_arms().is_empty());
        s.arm_count = 2;
        assert_eq!(s.active_arms().len(), 2);
        s.arm_count = 1000;
        assert_eq!(s.active_arms().len(), MAX_ARMS);
        let mut st = StatusSample::default();
        assert_eq!(st.control_text(), "clutch released | hand-off none");
        st.clutch_engaged = 1;
        st.handed_off_pairs = 0b101;
        assert_eq!(
            st.control_text(),
            "clutch ENGAGED | hand-off pairs 0 2 hold"
        );
        let st = StatusSample::default();
        assert_eq!(st.layout_version, STATUS_LAYOUT_VERSION);
        assert_eq!(st.last_fault_cycle, NO_FAULT_CYCLE);
        assert_eq!(st.mode(), Some(Mode::Idle));
    }
}
