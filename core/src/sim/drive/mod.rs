//! Simulated motor drives: a [`Plant`](super::Plant) behind a CAN protocol server
//! (pure: frames in, frames out, time passed in as microseconds).
//!
//! The in-process sim bus (`rtobd::bus::SimBus`) and the `vcan-sim` binary host the same
//! drives, so a test cannot tell which one it talks to, and neither can rtobd.

pub mod cia402;
pub mod mit;

pub use cia402::{SimCia402Config, SimCia402Drive};
pub use mit::{SimMitConfig, SimMitDrive};

use crate::drive::CanFrame;
use crate::sim::Truth;

/// Why a simulated drive's configuration is unusable.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum SimDriveConfigError {
    /// Encoder increments per rad not finite or not > 0.
    #[error("increments per rad must be finite and > 0")]
    BadIncrementsPerRad,
    /// Rated torque 0 mN*m.
    #[error("rated torque must be > 0 mN*m")]
    ZeroRatedTorque,
    /// The plant's torque constant is not finite or not > 0 (no current for a torque).
    #[error("plant torque constant must be finite and > 0")]
    BadTorqueConstant,
    /// Integration step or MIT control period of 0 us.
    #[error("integration step / control period must be > 0 us")]
    ZeroStep,
    /// MIT motor id outside 1..=127 (the value).
    #[error("MIT motor id {0} outside 1..=127")]
    MotorIdOutOfRange(u8),
    /// MIT reply id above 0x7FF (the value).
    #[error("MIT reply id {0:#x} exceeds 0x7ff")]
    ReplyIdOutOfRange(u16),
    /// MIT limits unusable.
    #[error("{0}")]
    MitLimits(crate::drive::mit::MitLimitsCheckError),
    /// Torque limit not finite or not > 0.
    #[error("torque limit must be finite and > 0")]
    BadTorqueLimit,
    /// MIT output-to-motor ratio not finite or not > 0.
    #[error("output rad per motor rad must be finite and > 0")]
    BadGearRatio,
}

/// One simulated drive of either protocol, described before it is built: what the daemon's
/// configuration (`[axis.sim]`), the test rig and `vcan-sim` produce, so every host of
/// simulated drives builds them the same way.
#[derive(Debug, Clone)]
pub enum SimDriveConfig {
    Cia402(SimCia402Config),
    Mit(SimMitConfig),
}

impl SimDriveConfig {
    /// The joint behind the drive (a host adjusts e.g. the integration step).
    pub fn plant_mut(&mut self) -> &mut crate::sim::PlantConfig {
        match self {
            Self::Cia402(c) => &mut c.plant,
            Self::Mit(c) => &mut c.plant,
        }
    }

    /// CANopen node id or MIT motor id.
    pub fn node_id(&self) -> u8 {
        match self {
            Self::Cia402(c) => c.node.get(),
            Self::Mit(c) => c.motor_id,
        }
    }

    /// The drive, ready to be put on a bus.
    pub fn build(self) -> Result<Box<dyn SimDrive + Send>, SimDriveConfigError> {
        Ok(match self {
            Self::Cia402(c) => Box::new(SimCia402Drive::new(c)?),
            Self::Mit(c) => Box::new(SimMitDrive::new(c)?),
        })
    }
}

/// Frames a drive wants to send, in order. Fixed capacity: no allocation per cycle.
#[derive(Debug, Clone)]
pub struct FrameQueue {
    frames: [CanFrame; FRAME_QUEUE_CAPACITY],
    len: usize,
    dropped: u64,
}

/// Frames one drive may emit per call.
pub const FRAME_QUEUE_CAPACITY: usize = 16;

impl Default for FrameQueue {
    fn default() -> Self {
        Self {
            frames: [CanFrame::default(); FRAME_QUEUE_CAPACITY],
            len: 0,
            dropped: 0,
        }
    }
}

impl FrameQueue {
    /// Queue a frame; when full, the frame is dropped and counted.
    pub fn push(&mut self, frame: CanFrame) {
        if self.len < FRAME_QUEUE_CAPACITY {
            self.frames[self.len] = frame;
            self.len += 1;
        } else {
            self.dropped += 1;
        }
    }

    pub fn as_slice(&self) -> &[CanFrame] {
        &self.frames[..self.len]
    }

    pub fn clear(&mut self) {
        self.len = 0;
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Frames dropped because the queue was full, since creation.
    pub fn dropped(&self) -> u64 {
        self.dropped
    }
}

/// What a simulated drive exposes besides its frames: the plant's truth and the drive's
/// own state, for tests and the ground-truth publisher.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct DriveTruth {
    /// Plant truth at the last advance.
    pub plant: Truth,
    /// Torque the power stage applies now, N*m (0 when disabled or faulted).
    pub applied_torque_nm: f64,
    /// Power stage on and following the command.
    pub enabled: bool,
    /// Latched drive fault.
    pub fault: bool,
    /// The drive-side watchdog (SYNC/RPDO/host heartbeat or MIT command timeout) fired.
    pub watchdog_tripped: bool,
}

/// A simulated drive on a CAN bus.
pub trait SimDrive {
    /// A frame seen on the bus (the drive ignores frames not meant for it); replies go to
    /// `out`. `now_us` is the bus time of the frame.
    fn receive(&mut self, now_us: u64, frame: &CanFrame, out: &mut FrameQueue);

    /// Advance the plant to `now_us` holding the torque in force, and emit time-driven
    /// frames (heartbeat, EMCY when the watchdog fires) to `out`.
    fn advance(&mut self, now_us: u64, out: &mut FrameQueue);

    /// Ground truth and drive state.
    fn truth(&self) -> DriveTruth;

    /// The SYNC period the master configured (object 0x1006), us; 0 when none (or when
    /// the protocol has no SYNC).
    fn sync_period_us(&self) -> u64 {
        0
    }

    /// Latch a drive fault with this error code (tests: over-current 0x2310 etc.); a drive
    /// that cannot fault ignores it.
    fn inject_fault(&mut self, _error_code: u16, _out: &mut FrameQueue) {}

    /// The drive's joint (None: a drive with no plant, e.g. a test double). A simulated
    /// arm couples it and sets its state.
    fn sim_plant(&self) -> Option<&crate::sim::Plant> {
        None
    }

    /// See [`Self::sim_plant`].
    fn sim_plant_mut(&mut self) -> Option<&mut crate::sim::Plant> {
        None
    }

    /// The motor current the drive makes flow from now until its next command or event,
    /// A (what it would integrate its own plant with; 0 when its power stage is off).
    fn motor_current_a(&self) -> f64 {
        0.0
    }
}
