//! One real-time cycle over a [`BusSet`]: wake at the absolute deadline, SYNC on every
//! bus with CiA 402 axes, collect feedback from every bus until every axis answered or
//! the one receive deadline passed, estimate, control, supervise, send all commands in
//! one batch per bus, report. A fault on any bus stops every axis (one latch).
//!
//! Real-time safe after [`Cycle::new`]: no allocation, no locks, no logging. Commands
//! arrive and events leave through bounded crossbeam channels with `try_recv` /
//! `try_send`; a full event channel drops the event and counts it.

use super::controller::{AxisOutput, Controller, Mode};
use super::estop::EStopLine;
use super::histogram::Histogram;
use super::safety::{fault, AxisLimits, AxisObservation, AxisSupervisor, FaultLatch};
use crate::bus::{BusEvent, BusSet, MAX_BUSES};
use crate::control::{PedalChange, PedalInput, PedalTracker};
use crate::drive::cia402::heartbeat::{HeartbeatConsumer, HeartbeatStatus};
use crate::drive::cia402::nmt::encode_sync;
use crate::drive::cia402::NodeId;
use crate::drive::{
    AnyDrive, CanFrame, Consumed, DriveClock, DriveProtocol, PowerRequest, ProtocolKind,
};
use crate::model::arm::TipWrench;
use crate::wire::MAX_AXES;
use crossbeam_channel::{Receiver, Sender, TrySendError};
use std::sync::Arc;

/// Commands to the real-time thread.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Command {
    SetMode(Mode),
    /// Emergency stop: latch ESTOP, safe stop, disable.
    EStop,
    ClearFault,
    /// Engage (true) or release the clutch: in bilateral mode, while engaged, every pair
    /// holds and the masters move freely; on release the pairs resume with the offset kept.
    Clutch(bool),
    /// Identification motion of one axis (identify mode only); None stops it.
    IdentifyVelocity {
        axis: usize,
        omega_rad_s: Option<f64>,
    },
    /// Inject a fault (tests, and a manual stop from the command line).
    InjectFault(u32),
    /// Block the real-time thread for this long (tests of the systemd watchdog only; the
    /// control socket accepts it only when the daemon was started with
    /// `RTOBD_DEBUG_COMMANDS=1`).
    DebugStall {
        ms: u32,
    },
    Shutdown,
}

/// A command as the loop receives it: with the sender's number for matching the answer,
/// and the time after which it must not run any more.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CommandRequest {
    /// The sender's number; comes back in [`Event::CommandDone`].
    pub id: u64,
    pub command: Command,
    /// CLOCK_MONOTONIC ns after which the loop refuses the command
    /// ([`CommandRefusal::Expired`]) instead of running it, so that a sender that stopped
    /// waiting can say it did not run. None: no deadline.
    pub expires_at_ns: Option<u64>,
}

impl From<Command> for CommandRequest {
    /// Number 0, no deadline.
    fn from(command: Command) -> Self {
        Self {
            id: 0,
            command,
            expires_at_ns: None,
        }
    }
}

/// Why a command was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CommandRefusal {
    /// It reached the loop after its deadline ([`CommandRequest::expires_at_ns`]) and
    /// did not run.
    Expired,
    /// Faulted: only clear-fault, e-stop and shutdown are accepted.
    Faulted,
    /// The fault's cause is still present (its flags).
    FaultStillPresent(u32),
    /// Not in identify mode, or no such axis.
    NotApplicable,
}

/// Events from the real-time thread (rare; counters travel in the status).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Event {
    /// Reply to a command, in order.
    CommandDone {
        /// [`CommandRequest::id`].
        id: u64,
        command: Command,
        result: Result<(), CommandRefusal>,
    },
    ModeChanged {
        from: Mode,
        to: Mode,
        cycle: u64,
    },
    FaultLatched {
        flags: u32,
        axis_mask: u64,
        cycle: u64,
    },
    FaultCleared {
        cycle: u64,
    },
    DrivesDisabled {
        cycle: u64,
    },
    /// The loop woke this late; several periods were skipped, not caught up.
    Overrun {
        late_ns: u64,
        skipped: u64,
        cycle: u64,
    },
    /// The clutch pedal's report engaged (`true`) or released the clutch.
    ClutchPedal {
        pressed: bool,
        cycle: u64,
    },
    /// No frame from the clutch pedal for its timeout: the clutch is engaged until it
    /// reports again.
    ClutchPedalSilent {
        cycle: u64,
    },
    /// A controller error frame (not bus-off) on bus `bus`.
    BusError {
        bus: u8,
        classes: u32,
        cycle: u64,
    },
    /// The bus is off: restart the controller (outside the real-time thread, e.g.
    /// [`crate::bus::restart_interface`]). Sent at bus-off and once a second while it
    /// lasts; the restart clears it when the bus reports it.
    BusOffRecoveryRequested {
        bus: u8,
        cycle: u64,
    },
    Stopped {
        cycle: u64,
    },
}

/// Timing and counters of the loop.
#[derive(Debug, Clone)]
pub struct LoopStats {
    pub cycles: u64,
    pub overruns: u64,
    pub skipped_periods: u64,
    pub missed_feedback: u64,
    pub dropped_events: u64,
    /// Batches of frames the bus refused (SYNC + heartbeat, or the commands).
    pub send_failures: u64,
    /// Receive calls that failed (socket errors, not timeouts).
    pub receive_failures: u64,
    pub saturated_commands: u64,
    pub wakeup_latency: Histogram,
    pub compute: Histogram,
    /// Each bus's counters (the first `bus_count`).
    pub buses: [BusCounters; MAX_BUSES],
    pub bus_count: usize,
}

/// What one bus did, counted by the cycle as it happens.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct BusCounters {
    /// Frames sent and received (error frames aside).
    pub frames_sent: u64,
    pub frames_received: u64,
    /// Batches the bus refused (as [`LoopStats::send_failures`], for this bus).
    pub send_failures: u64,
    /// Receive calls that failed (socket errors, not timeouts).
    pub receive_failures: u64,
    /// Error frames from the controller (bus-off ones included).
    pub error_frames: u64,
    /// Times the bus went bus-off.
    pub bus_off_events: u64,
    /// The bus is off now.
    pub bus_off: bool,
    /// The socket's own counters (FD frames, protocol errors, refusals), read at every
    /// status; None on the simulated bus.
    pub socket: Option<crate::bus::SocketCanStats>,
}

/// The operator-facing state of bilateral control, reported with the status.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ControlState {
    /// The clutch is engaged (every pair holds; the masters move freely).
    pub clutch_engaged: bool,
    /// Bit `k` set: pair `k` holds after a hand-off (its master was let go).
    pub handed_off_pairs: u32,
}

/// Per-cycle snapshot for telemetry (shared-memory publishing).
pub trait Telemetry {
    /// Called once per cycle from the real-time thread: must not block or allocate.
    /// `arms` holds each `[[arm]]`'s tip wrench from this cycle's RTOB estimates.
    fn on_cycle(
        &mut self,
        cycle: u64,
        time_ns: u64,
        mode: Mode,
        fault_flags: u32,
        axes: &[AxisOutput],
        arms: &[TipWrench],
    );
    /// Called every `status_every` cycles (not necessarily cheap, but must not block).
    /// `control` is the clutch and hand-off state at this cycle.
    fn on_status(
        &mut self,
        mode: Mode,
        control: ControlState,
        latch: &FaultLatch,
        stats: &LoopStats,
    );
}

/// A telemetry sink that does nothing.
pub struct NoTelemetry;

impl Telemetry for NoTelemetry {
    fn on_cycle(&mut self, _: u64, _: u64, _: Mode, _: u32, _: &[AxisOutput], _: &[TipWrench]) {}
    fn on_status(&mut self, _: Mode, _: ControlState, _: &FaultLatch, _: &LoopStats) {}
}

/// Timing and protocol parameters of the cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CycleConfig {
    pub period_ns: u64,
    /// Feedback is awaited until this long after the deadline.
    pub receive_window_ns: u64,
    /// Host heartbeat: node id and period (CiA 402 drives consume it).
    pub host_node: u8,
    pub host_heartbeat_period_ns: u64,
    /// A drive heartbeat older than this is lost.
    pub drive_heartbeat_timeout_ns: u64,
    /// Status every this many cycles.
    pub status_every: u64,
    /// Overruns in a row that count as an overrun storm (a fault).
    pub overrun_storm: u32,
    /// How the time between two samples is counted.
    pub drive_clock: DriveClock,
    /// The clutch pedal's frame and bit (`[clutch] pedal`), if any.
    pub clutch_pedal: Option<PedalInput>,
}

/// Per-axis bus-side state.
struct AxisLink {
    drive: AnyDrive,
    /// The bus the drive is on (index into the cycle's [`BusSet`]).
    bus: usize,
    heartbeat: Option<HeartbeatConsumer>,
    supervisor: AxisSupervisor,
    expected_feedback: u8,
    got_feedback: u8,
    /// A frame with a new position arrived this cycle (not just, say, velocity).
    got_position: bool,
    /// The SYNC (exchange start) the newest position belongs to, and the one of the
    /// sample before it, ns: their distance is the time the estimators divide by.
    sample_sync_ns: u64,
    last_sample_sync_ns: Option<u64>,
    /// [`DriveClock::SyncLocked`]: the SYNCs sent and not yet answered, oldest first.
    /// Such drives answer every SYNC once and in order, so a position frame is the
    /// answer to the oldest one however late it comes (a slow host delivers bursts).
    unanswered: SyncQueue,
    emcy_seen: bool,
    /// Bus time by which the drive must reach Operation Enabled after an enable request;
    /// until then its (old) fault state and missing feedback are expected, not faults.
    enable_deadline_ns: Option<u64>,
}

/// Cycles in a row whose frames could not all be sent before [`fault::SEND_FAILED`]
/// latches (one refused batch, e.g. a full transmit queue, is counted, not a fault).
const SEND_FAILURES_FAULT: u32 = 3;

/// Longest wait for the answers to a SYNC under [`DriveClock::SyncLocked`], ns.
const SYNC_LOCKED_WAIT_NS: u64 = 250_000_000;

/// SYNC times awaiting their answer, oldest first (fixed capacity: when full, the
/// oldest is dropped as never to be answered).
#[derive(Debug, Clone, Copy, Default)]
struct SyncQueue {
    times_ns: [u64; SYNC_QUEUE_CAPACITY],
    len: usize,
}

/// Unanswered SYNCs remembered per axis: answers later than this many cycles are
/// attributed to the oldest remembered one.
const SYNC_QUEUE_CAPACITY: usize = 16;

impl SyncQueue {
    fn push(&mut self, t_ns: u64) {
        if self.len == SYNC_QUEUE_CAPACITY {
            self.times_ns.copy_within(1.., 0);
            self.len -= 1;
        }
        self.times_ns[self.len] = t_ns;
        self.len += 1;
    }

    fn pop_oldest(&mut self) -> Option<u64> {
        if self.len == 0 {
            return None;
        }
        let t = self.times_ns[0];
        self.times_ns.copy_within(1..self.len, 0);
        self.len -= 1;
        Some(t)
    }
}

/// How long a drive may take to enable (clearing its fault on the way), ns. Real drives
/// need tens of milliseconds; torque stays zero meanwhile, so a generous bound costs
/// nothing and tolerates slow hosts.
const ENABLE_GRACE_NS: u64 = 3_000_000_000;

/// The real-time cycle.
pub struct Cycle<B: BusSet, T: Telemetry> {
    pub bus: B,
    pub telemetry: T,
    config: CycleConfig,
    axes: Vec<AxisLink>,
    controller: Controller,
    latch: FaultLatch,
    outputs: Vec<AxisOutput>,
    /// Each arm's tip wrench, computed after the commands are sent (off the
    /// feedback-to-command path).
    tips: Vec<TipWrench>,
    pedal: Option<PedalTracker>,
    /// The bus the clutch pedal's frames come on.
    pedal_bus: usize,
    /// Where the search for a received frame's axis starts: the axis of the previous
    /// frame. Drives answer in order, so the owner is found at once and a cycle's frame
    /// handling stays linear in the axes rather than quadratic.
    scan_from: usize,
    /// Bit `k` set: bus `k` has SYNC-driven (CiA 402) axes and gets SYNC and heartbeat.
    sync_buses: u32,
    theta: Vec<Option<f64>>,
    frames: Vec<CanFrame>,
    stats: LoopStats,
    commands: Receiver<CommandRequest>,
    events: Sender<Event>,
    estop: Arc<EStopLine>,
    next_deadline_ns: u64,
    last_host_heartbeat_ns: u64,
    started_ns: u64,
    overruns_in_row: u32,
    /// Wake time of the previous cycle, and the periods between it and this one.
    last_woke_ns: Option<u64>,
    elapsed_periods: u32,
    /// Bus `k` is off.
    bus_off: [bool; MAX_BUSES],
    send_failed_this_cycle: bool,
    send_failures_in_row: u32,
    /// Each bus's cycles in bus-off so far (recovery is requested every second of them).
    bus_off_cycles: [u64; MAX_BUSES],
    disabled: bool,
    stop_requested: bool,
    /// Time of the previous exchange (its SYNC) on the drives' clock, ns.
    prev_sync_ns: u64,
    /// Exchanges (SYNCs) so far.
    exchanges: u64,
}

impl<B: BusSet, T: Telemetry> Cycle<B, T> {
    /// Allocate everything. `drives[i]` belongs to axis i of `controller`; every drive
    /// is on bus 0 until [`Self::on_buses`].
    pub fn new(
        bus: B,
        telemetry: T,
        config: CycleConfig,
        drives: Vec<(AnyDrive, AxisLimits)>,
        controller: Controller,
        commands: Receiver<CommandRequest>,
        events: Sender<Event>,
    ) -> Self {
        let timeout_us = config.drive_heartbeat_timeout_ns / 1000;
        let axes: Vec<AxisLink> = drives
            .into_iter()
            .map(|(drive, limits)| {
                let heartbeat = match (&drive, drive.kind()) {
                    (AnyDrive::Cia402(d), ProtocolKind::Cia402Cst) => {
                        Some(HeartbeatConsumer::new(d.node(), timeout_us))
                    }
                    _ => None,
                };
                // The TPDOs of the axis's PDO mapping per SYNC, or the one MIT reply.
                let expected_feedback = drive.feedback_frames_per_cycle();
                AxisLink {
                    drive,
                    bus: 0,
                    heartbeat,
                    supervisor: AxisSupervisor::new(limits),
                    expected_feedback,
                    got_feedback: 0,
                    got_position: false,
                    sample_sync_ns: 0,
                    last_sample_sync_ns: None,
                    unanswered: SyncQueue::default(),
                    emcy_seen: false,
                    enable_deadline_ns: None,
                }
            })
            .collect();
        let n = axes.len();
        let arm_count = controller.arm_count();
        let bus_count = bus.bus_count();
        assert!(
            (1..=MAX_BUSES).contains(&bus_count),
            "a cycle serves 1 to {MAX_BUSES} buses"
        );
        let now = bus.now_ns();
        let sync_buses = u32::from(axes.iter().any(|a| a.heartbeat.is_some()));
        Self {
            bus,
            telemetry,
            config,
            axes,
            controller,
            latch: FaultLatch::default(),
            outputs: vec![AxisOutput::default(); n],
            tips: vec![TipWrench::default(); arm_count],
            pedal: config.clutch_pedal.map(|p| PedalTracker::new(p, now)),
            pedal_bus: 0,
            scan_from: 0,
            sync_buses,
            theta: vec![None; n],
            frames: Vec::with_capacity(4 * n + 4),
            stats: LoopStats {
                cycles: 0,
                overruns: 0,
                skipped_periods: 0,
                missed_feedback: 0,
                dropped_events: 0,
                send_failures: 0,
                receive_failures: 0,
                saturated_commands: 0,
                wakeup_latency: Histogram::default(),
                compute: Histogram::default(),
                buses: [BusCounters::default(); MAX_BUSES],
                bus_count,
            },
            commands,
            events,
            estop: Arc::default(),
            next_deadline_ns: now + config.period_ns,
            last_host_heartbeat_ns: 0,
            started_ns: now,
            overruns_in_row: 0,
            last_woke_ns: None,
            elapsed_periods: 1,
            bus_off: [false; MAX_BUSES],
            send_failed_this_cycle: false,
            send_failures_in_row: 0,
            bus_off_cycles: [0; MAX_BUSES],
            disabled: true,
            stop_requested: false,
            prev_sync_ns: match config.drive_clock {
                DriveClock::Wall => now,
                DriveClock::SyncLocked => 0,
            },
            exchanges: 0,
        }
    }

    /// Put axis `i` on bus `axis_bus[i]` and the clutch pedal on `pedal_bus`
    /// (configuration time).
    ///
    /// # Panics
    /// If `axis_bus` does not name one existing bus per axis, or `pedal_bus` is no bus.
    pub fn on_buses(mut self, axis_bus: &[usize], pedal_bus: usize) -> Self {
        let count = self.bus.bus_count();
        assert!(
            axis_bus.len() == self.axes.len() && axis_bus.iter().all(|&b| b < count),
            "one bus below {count} per axis"
        );
        assert!(
            pedal_bus < count,
            "the pedal's bus {pedal_bus} is not one of {count}"
        );
        self.sync_buses = 0;
        for (a, &b) in self.axes.iter_mut().zip(axis_bus) {
            a.bus = b;
            if a.heartbeat.is_some() {
                self.sync_buses |= 1 << b;
            }
        }
        self.pedal_bus = pedal_bus;
        self
    }

    pub fn stats(&self) -> &LoopStats {
        &self.stats
    }

    /// Whether the clutch is engaged.
    pub fn clutch(&self) -> bool {
        self.controller.clutch()
    }

    pub fn mode(&self) -> Mode {
        self.controller.mode()
    }

    pub fn latch(&self) -> &FaultLatch {
        &self.latch
    }

    pub fn outputs(&self) -> &[AxisOutput] {
        &self.outputs
    }

    /// Latest drive feedback of axis `i`.
    pub fn feedback(&self, i: usize) -> Option<crate::drive::Feedback> {
        self.axes.get(i).map(|a| a.drive.feedback())
    }

    pub fn stop_requested(&self) -> bool {
        self.stop_requested
    }

    /// Take stop requests from `line` (the control socket's), which reaches this loop
    /// whatever else is queued.
    pub fn use_estop_line(&mut self, line: Arc<EStopLine>) {
        self.estop = line;
    }

    /// Command axis `axis` in identify mode for the following cycles (the calibration
    /// tool, which runs the cycle in its own thread). False when not in identify mode, the
    /// axis is unknown, or a fault is latched. Real-time safe.
    pub fn set_identify_command(
        &mut self,
        axis: usize,
        command: Option<super::IdentifyCommand>,
    ) -> bool {
        !self.latch.is_faulted() && self.controller.set_identify_command(axis, command)
    }

    /// Swap axis `axis`'s RTOB model (calibration verification). Real-time safe.
    pub fn set_rtob_model(&mut self, axis: usize, model: crate::observer::RtobModel) -> bool {
        self.controller.set_rtob_model(axis, model)
    }

    /// Whether every drive reports enabled.
    pub fn all_enabled(&self) -> bool {
        self.axes
            .iter()
            .all(|a| a.drive.feedback().status == crate::drive::AxisStatus::Enabled)
    }

    /// Ask every drive to enable (the codecs walk them through their state machines over
    /// the next cycles; torque stays zero until they are enabled).
    pub fn enable_drives(&mut self) {
        let now_ns = self.bus.now_ns();
        for a in &mut self.axes {
            a.drive.set_power(PowerRequest::Enable);
            a.supervisor.forget_position();
            a.enable_deadline_ns = Some(now_ns + ENABLE_GRACE_NS);
            a.emcy_seen = false;
        }
        self.disabled = false;
    }

    /// Ask every drive to disable (power stage off).
    pub fn disable_drives(&mut self) {
        for a in &mut self.axes {
            a.drive.set_power(PowerRequest::Disable);
        }
        self.controller.reset_commands();
        self.disabled = true;
    }

    fn emit(&mut self, e: Event) {
        if let Err(TrySendError::Full(_) | TrySendError::Disconnected(_)) = self.events.try_send(e)
        {
            self.stats.dropped_events += 1;
        }
    }

    fn handle_command(&mut self, request: CommandRequest) {
        let c = request.command;
        let expired = request
            .expires_at_ns
            .is_some_and(|t| crate::bus::monotonic_now_ns() > t);
        let result = match c {
            // A stop is never refused, however late.
            Command::EStop => {
                self.raise(fault::ESTOP, None);
                Ok(())
            }
            _ if expired => Err(CommandRefusal::Expired),
            Command::SetMode(m) if !self.latch.is_faulted() && m != Mode::FaultStop => {
                let from = self.controller.mode();
                self.controller.set_mode(m);
                if from != m {
                    self.emit(Event::ModeChanged {
                        from,
                        to: m,
                        cycle: self.stats.cycles,
                    });
                }
                Ok(())
            }
            Command::SetMode(_) => Err(CommandRefusal::Faulted),
            Command::IdentifyVelocity { axis, omega_rad_s } => {
                if self.controller.set_identify_velocity(axis, omega_rad_s) {
                    Ok(())
                } else {
                    Err(CommandRefusal::NotApplicable)
                }
            }
            Command::InjectFault(flags) => {
                self.raise(flags, None);
                Ok(())
            }
            Command::ClearFault => self.clear_fault(),
            Command::Clutch(engaged) => {
                self.controller.set_clutch(engaged);
                Ok(())
            }
            Command::DebugStall { ms } => {
                std::thread::sleep(std::time::Duration::from_millis(u64::from(ms)));
                Ok(())
            }
            Command::Shutdown => {
                self.stop_requested = true;
                Ok(())
            }
        };
        self.emit(Event::CommandDone {
            id: request.id,
            command: c,
            result,
        });
    }

    fn clear_fault(&mut self) -> Result<(), CommandRefusal> {
        if !self.latch.is_faulted() {
            return Ok(());
        }
        // What can be judged now, with the drives off: the bus, drive heartbeats and the
        // last position against its limits. Drive faults are reset by the re-enable, and
        // whatever is still wrong then latches again (the enable grace bounds the wait).
        let now_us = self.drive_clock_ns(self.bus.now_ns()) / 1000;
        let mut present = if self.bus_off.iter().any(|&off| off) {
            fault::BUS_OFF
        } else {
            0
        };
        for a in &self.axes {
            if matches!(
                a.heartbeat.as_ref().map(|h| h.status(now_us)),
                Some(HeartbeatStatus::Lost(_))
            ) {
                present |= fault::HEARTBEAT_LOST;
            }
            let p = a.drive.feedback().position_rad;
            let l = &a.supervisor.limits;
            if p < l.position_min_rad || p > l.position_max_rad {
                present |= fault::LIMIT_POSITION;
            }
        }
        self.latch.clear(present).map_err(|e| match e {
            super::safety::FaultClearError::StillPresent(f) => CommandRefusal::FaultStillPresent(f),
        })?;
        for a in &mut self.axes {
            a.emcy_seen = false;
        }
        // The drives come back in hold (gravity compensation and damping): their holding
        // brakes release at the enable, and a joint under a load (gravity on an arm stopped
        // away from rest, a hand on the handle) must not be released into zero torque.
        let from = self.controller.mode();
        self.controller.set_mode(Mode::Hold);
        self.controller.reset_commands();
        self.emit(Event::ModeChanged {
            from,
            to: Mode::Hold,
            cycle: self.stats.cycles,
        });
        self.enable_drives();
        self.emit(Event::FaultCleared {
            cycle: self.stats.cycles,
        });
        Ok(())
    }

    fn raise(&mut self, flags: u32, axis: Option<usize>) {
        let was = self.latch.is_faulted();
        self.latch.raise(flags, axis, self.stats.cycles);
        if !was && self.latch.is_faulted() {
            let from = self.controller.mode();
            self.controller.set_mode(Mode::FaultStop);
            self.emit(Event::ModeChanged {
                from,
                to: Mode::FaultStop,
                cycle: self.stats.cycles,
            });
            self.emit(Event::FaultLatched {
                flags: self.latch.flags(),
                axis_mask: self.latch.axis_mask(),
                cycle: self.stats.cycles,
            });
        }
    }

    /// `host_ns` on the drives' clock: the host's own for real drives; for drives whose
    /// time follows SYNC, the time of the latest exchange (one period per SYNC).
    fn drive_clock_ns(&self, host_ns: u64) -> u64 {
        match self.config.drive_clock {
            DriveClock::Wall => host_ns,
            DriveClock::SyncLocked => self.prev_sync_ns,
        }
    }

    /// Sleep until the next deadline and run one cycle. Real-time safe.
    pub fn run_once(&mut self) {
        let period = self.config.period_ns;
        self.bus.sleep_until(self.next_deadline_ns);
        let woke = self.bus.now_ns();
        let late = woke.saturating_sub(self.next_deadline_ns);
        self.stats.wakeup_latency.record(late);
        let deadline = self.next_deadline_ns;
        // Periods since the previous sample: more than one after an overrun, so that
        // estimators and the jump check use the time that really passed (on drives whose
        // time follows SYNC, one period passed whatever the host's clock says).
        self.elapsed_periods = match self.config.drive_clock {
            DriveClock::Wall => self.last_woke_ns.map_or(1, |prev| {
                ((woke.saturating_sub(prev) + period / 2) / period).clamp(1, u64::from(u32::MAX))
                    as u32
            }),
            DriveClock::SyncLocked => 1,
        };
        self.last_woke_ns = Some(woke);
        if self.elapsed_periods > 1 {
            self.controller.note_elapsed_periods(self.elapsed_periods);
        }
        if late >= period {
            // Skip the missed periods; never run a burst to catch up.
            let skipped = late / period;
            self.stats.overruns += 1;
            self.stats.skipped_periods += skipped;
            self.overruns_in_row += 1;
            self.next_deadline_ns += (skipped + 1) * period;
            self.emit(Event::Overrun {
                late_ns: late,
                skipped,
                cycle: self.stats.cycles,
            });
            if self.overruns_in_row >= self.config.overrun_storm {
                self.raise(fault::OVERRUN_STORM, None);
            }
        } else {
            self.overruns_in_row = 0;
            self.next_deadline_ns += period;
        }
        if let Some(n) = self.estop.pending() {
            self.raise(fault::ESTOP, None);
            self.estop.acknowledge(n);
        }
        while let Ok(c) = self.commands.try_recv() {
            self.handle_command(c);
        }
        self.exchange(deadline.max(woke));
        self.apply_pedal(woke);
        self.compute_and_send(woke);
        self.stats
            .compute
            .record(self.bus.now_ns().saturating_sub(woke));
        self.stats.cycles += 1;
        if self
            .stats
            .cycles
            .is_multiple_of(self.config.status_every.max(1))
        {
            for k in 0..self.stats.bus_count {
                self.stats.buses[k].socket = self.bus.socket_stats(k);
            }
            let control = ControlState {
                clutch_engaged: self.controller.clutch(),
                handed_off_pairs: self.controller.handed_off_mask(),
            };
            self.telemetry
                .on_status(self.controller.mode(), control, &self.latch, &self.stats);
        }
    }

    /// Late replies first, then SYNC and host heartbeat out; feedback in until complete or
    /// the receive window ends.
    ///
    /// Frames already queued when the cycle starts missed the previous window: they are
    /// the previous SYNC's samples and are consumed as such (a noisy host delivers many),
    /// so a late position is neither lost nor taken for a sample of this SYNC.
    fn exchange(&mut self, start_ns: u64) {
        for a in &mut self.axes {
            a.got_feedback = 0;
            a.got_position = false;
        }
        let prev_sync = self.prev_sync_ns;
        self.exchanges += 1;
        let bus_count = self.stats.bus_count;
        for bus in 0..bus_count {
            for _ in 0..4 * self.axes.len() + 8 {
                match self.bus.receive(bus, 0) {
                    Ok(Some(ev)) => {
                        self.consume_event(bus, ev, prev_sync);
                    }
                    _ => break,
                }
            }
        }
        // SYNC-driven axes (CiA 402) answer the SYNC sent below: what was queued is late
        // and does not complete this window. Command-driven axes (MIT) answer the
        // previous cycle's command, so their queued reply is this cycle's feedback.
        for a in &mut self.axes {
            if a.heartbeat.is_some() {
                a.got_feedback = 0;
            }
        }
        // This exchange's time on the drives' clock (what samples are stamped with): on
        // the host's clock, when the SYNC leaves, not when the loop woke. Whatever delayed
        // it since (commands, a preemption) passed for the joints too, and a sample stamped
        // earlier than it was taken reads their motion meanwhile as one period's.
        let start_ns = start_ns.max(self.bus.now_ns());
        let sync_ns = match self.config.drive_clock {
            DriveClock::Wall => start_ns,
            DriveClock::SyncLocked => self.exchanges * self.config.period_ns,
        };
        if self.sync_buses != 0 {
            // One SYNC (and the host heartbeat when due) per bus, back to back.
            self.frames.clear();
            self.frames.push(encode_sync());
            if start_ns.saturating_sub(self.last_host_heartbeat_ns)
                >= self.config.host_heartbeat_period_ns
            {
                if let Ok(node) = NodeId::new(self.config.host_node) {
                    self.frames
                        .push(crate::drive::cia402::heartbeat::encode_heartbeat(
                            node,
                            crate::drive::cia402::heartbeat::NmtState::Operational,
                        ));
                }
                self.last_host_heartbeat_ns = start_ns;
            }
            let mut synced = 0u32;
            let sync_buses = self.sync_buses;
            for bus in (0..bus_count).filter(|b| sync_buses & (1 << b) != 0) {
                // The SYNC is the batch's first frame: once it is out, the drives answer
                // it, whether or not the heartbeat behind it went too.
                if self.send_frames(bus) >= 1 {
                    synced |= 1 << bus;
                }
            }
            if self.config.drive_clock == DriveClock::SyncLocked {
                for a in self.axes.iter_mut() {
                    if a.heartbeat.is_some() && synced & (1 << a.bus) != 0 {
                        a.unanswered.push(sync_ns);
                    }
                }
            }
        }
        self.prev_sync_ns = sync_ns;
        // Drives whose time follows SYNC stand still until they answer it: waiting for
        // their answers costs the plant nothing, and makes the closed loop the lockstep
        // one however slowly the host delivers them (the wait is bounded; a drive that
        // does not answer in it is missing, as always).
        let window = match self.config.drive_clock {
            DriveClock::Wall => self.config.receive_window_ns,
            DriveClock::SyncLocked => self.config.receive_window_ns.max(SYNC_LOCKED_WAIT_NS),
        };
        let deadline = start_ns + window;
        // Each bus in turn against the one deadline: the others' frames queue (stamped
        // by the kernel) meanwhile, so the exchange ends when the slowest bus answered.
        for bus in 0..bus_count {
            // Counted once, then down as axes complete (not re-checked per frame).
            let mut awaiting = self
                .axes
                .iter()
                .filter(|a| a.bus == bus && a.got_feedback < a.expected_feedback)
                .count();
            while awaiting > 0 {
                match self.bus.receive(bus, deadline) {
                    Ok(Some(ev)) => {
                        if self.consume_event(bus, ev, sync_ns) {
                            awaiting -= 1;
                        }
                    }
                    Ok(None) => break,
                    Err(_) => {
                        self.stats.receive_failures += 1;
                        self.stats.buses[bus].receive_failures += 1;
                        break;
                    }
                }
            }
        }
    }

    /// Send `self.frames` on bus `bus`, counting what went out and a refusal (which
    /// [`SEND_FAILURES_FAULT`] cycles in a row make a fault); how many went out.
    fn send_frames(&mut self, bus: usize) -> usize {
        let (sent, r) = self.bus.send(bus, &self.frames);
        let counters = &mut self.stats.buses[bus];
        counters.frames_sent += sent as u64;
        if r.is_err() {
            counters.send_failures += 1;
            self.stats.send_failures += 1;
            self.send_failed_this_cycle = true;
        }
        sent
    }

    /// The clutch pedal's latest report (or its silence) sets the clutch; an operator's
    /// `rtobctl clutch` between two reports stands until the pedal changes.
    fn apply_pedal(&mut self, now_ns: u64) {
        let Some(change) = self.pedal.as_mut().and_then(|p| p.poll(now_ns)) else {
            return;
        };
        let cycle = self.stats.cycles;
        match change {
            PedalChange::Pressed(pressed) => {
                self.controller.set_clutch(pressed);
                self.emit(Event::ClutchPedal { pressed, cycle });
            }
            PedalChange::Silent => {
                self.controller.set_clutch(true);
                self.emit(Event::ClutchPedalSilent { cycle });
            }
        }
    }

    /// One event received on bus `bus`; a position in it is the sample of the SYNC at
    /// `sync_ns` (under [`DriveClock::SyncLocked`], of the oldest unanswered SYNC). True
    /// when it was the last feedback frame its axis expected this cycle.
    fn consume_event(&mut self, bus: usize, ev: BusEvent, sync_ns: u64) -> bool {
        let mut completed = false;
        let clock = self.config.drive_clock;
        match ev {
            BusEvent::Frame(rx) => {
                self.stats.buses[bus].frames_received += 1;
                if bus == self.pedal_bus {
                    if let Some(p) = &mut self.pedal {
                        if p.observe(&rx.frame, self.bus.now_ns()) {
                            return false;
                        }
                    }
                }
                let n = self.axes.len();
                for k in 0..n {
                    let i = (self.scan_from + k) % n;
                    let a = &mut self.axes[i];
                    if a.bus != bus {
                        continue;
                    }
                    if let Some(hb) = &mut a.heartbeat {
                        let stamp_ns = match clock {
                            DriveClock::Wall => rx.timestamp_ns,
                            DriveClock::SyncLocked => sync_ns,
                        };
                        if hb.observe(stamp_ns / 1000, &rx.frame).is_ok() {
                            self.scan_from = i;
                            break;
                        }
                    }
                    if a.drive.owns(&rx.frame) {
                        let before = a.drive.feedback().position_updates;
                        match a.drive.consume(&rx.frame) {
                            Ok(Consumed::Feedback) => {
                                a.got_feedback = a.got_feedback.saturating_add(1);
                                completed = a.got_feedback == a.expected_feedback;
                                if a.drive.feedback().position_updates != before {
                                    a.got_position = true;
                                    a.sample_sync_ns = match (clock, a.heartbeat.is_some()) {
                                        (DriveClock::SyncLocked, true) => {
                                            a.unanswered.pop_oldest().unwrap_or(sync_ns)
                                        }
                                        _ => sync_ns,
                                    };
                                }
                            }
                            Ok(Consumed::Emergency(e)) => a.emcy_seen |= e.error_code != 0,
                            _ => {}
                        }
                        self.scan_from = i;
                        break;
                    }
                }
            }
            BusEvent::Error(e) => {
                let counters = &mut self.stats.buses[bus];
                counters.error_frames += 1;
                if e.bus_off {
                    if !self.bus_off[bus] {
                        counters.bus_off_events += 1;
                    }
                    self.bus_off[bus] = true;
                } else {
                    self.emit(Event::BusError {
                        bus: bus as u8,
                        classes: e.classes,
                        cycle: self.stats.cycles,
                    });
                }
                if e.restarted {
                    self.bus_off[bus] = false;
                }
                self.stats.buses[bus].bus_off = self.bus_off[bus];
            }
        }
        completed
    }

    fn compute_and_send(&mut self, now_ns: u64) {
        let since_start = now_ns.saturating_sub(self.started_ns);
        let period = self.config.period_ns.max(1);
        let mut sample_periods = [0u32; MAX_AXES];
        for (i, a) in self.axes.iter_mut().enumerate() {
            let fresh = a.got_position;
            self.theta[i] = fresh.then(|| a.drive.feedback().position_rad);
            if fresh {
                // Periods between the SYNCs of this sample and the previous one.
                let p = a.last_sample_sync_ns.map_or(1, |last| {
                    ((a.sample_sync_ns.saturating_sub(last) + period / 2) / period)
                        .clamp(1, u64::from(u32::MAX)) as u32
                });
                a.last_sample_sync_ns = Some(a.sample_sync_ns);
                sample_periods[i] = p;
                self.controller.note_sample_periods(i, p);
            } else {
                self.stats.missed_feedback += 1;
            }
        }
        self.controller.step(&self.theta, &mut self.outputs);
        // Supervision. Drive heartbeats are timed on the drives' clock: drives whose time
        // follows SYNC send theirs in it, however slowly the host runs.
        let drive_now_ns = self.drive_clock_ns(now_ns);
        let drive_since_start = match self.config.drive_clock {
            DriveClock::Wall => since_start,
            DriveClock::SyncLocked => drive_now_ns,
        };
        let mut raised = [0u32; MAX_AXES];
        for (i, a) in self.axes.iter_mut().enumerate() {
            let fb = a.drive.feedback();
            let heartbeat_lost = match a.heartbeat.as_ref().map(|h| h.status(drive_now_ns / 1000)) {
                Some(HeartbeatStatus::Lost(_)) => true,
                Some(HeartbeatStatus::NotSeen) => {
                    !self.disabled && drive_since_start > self.config.drive_heartbeat_timeout_ns * 2
                }
                _ => false,
            };
            let o = &self.outputs[i];
            let e = &o.estimate;
            let obs = AxisObservation {
                fresh: a.got_position && !self.disabled,
                position_rad: fb.position_rad,
                velocity_rad_s: e.omega_rad_s,
                drive_fault: !self.disabled && (fb.fault || a.emcy_seen),
                heartbeat_lost,
                command_nm: o.torque_nm,
                sample_periods: sample_periods[i],
                estimate_finite: e.dob_nm.is_finite()
                    && e.rtob_nm.is_finite()
                    && e.omega_rad_s.is_finite(),
            };
            // Disabled drives are not supervised: nothing is powered, and their feedback may
            // legitimately stop. While a drive is still enabling, only the grace expiring
            // counts (it did not come up). Once enabled, a drive must stay so until the host
            // disables it: any other status (a drive fault aside, which the supervisor
            // names) means its joint lost torque.
            if fb.status == crate::drive::AxisStatus::Enabled {
                a.enable_deadline_ns = None;
            }
            let f = if self.disabled {
                0
            } else if let Some(deadline) = a.enable_deadline_ns {
                if now_ns >= deadline {
                    a.enable_deadline_ns = None;
                    fault::ENABLE_TIMEOUT
                } else {
                    0
                }
            } else {
                let dropped_out = !matches!(
                    fb.status,
                    crate::drive::AxisStatus::Enabled | crate::drive::AxisStatus::Fault
                );
                a.supervisor.check(&obs, self.elapsed_periods)
                    | if dropped_out {
                        fault::DRIVE_DISABLED
                    } else {
                        0
                    }
            };
            raised[i] = f;
            if o.saturated {
                self.stats.saturated_commands += 1;
            }
        }
        for (i, &f) in raised.iter().enumerate().take(self.axes.len()) {
            if f != 0 {
                self.raise(f, Some(i));
            }
        }
        // A bus that is off stops every axis, on every bus (one latch). Recovery (a
        // netlink restart) is not real-time work: ask for it, once at bus-off and then
        // once a second while it lasts. The bus reports the restart with an error frame,
        // which clears its `bus_off`.
        let every = (1_000_000_000 / self.config.period_ns.max(1)).max(1);
        for bus in 0..self.stats.bus_count {
            if self.bus_off[bus] {
                self.raise(fault::BUS_OFF, None);
                if self.bus_off_cycles[bus].is_multiple_of(every) {
                    self.emit(Event::BusOffRecoveryRequested {
                        bus: bus as u8,
                        cycle: self.stats.cycles,
                    });
                }
                self.bus_off_cycles[bus] += 1;
            } else {
                self.bus_off_cycles[bus] = 0;
            }
        }
        if self.controller.stop_complete() && !self.disabled {
            self.disable_drives();
            self.emit(Event::DrivesDisabled {
                cycle: self.stats.cycles,
            });
        }
        // Commands out, one batch per bus.
        let zero_torque =
            self.disabled || self.latch.is_faulted() && self.controller.mode() != Mode::FaultStop;
        for bus in 0..self.stats.bus_count {
            self.frames.clear();
            for (i, a) in self.axes.iter_mut().enumerate() {
                if a.bus != bus {
                    continue;
                }
                let torque = if zero_torque {
                    0.0
                } else {
                    a.drive.torque_range().clamp(self.outputs[i].torque_nm)
                };
                if let Ok(frames) = a.drive.command_frames(torque) {
                    self.frames.extend_from_slice(frames.as_slice());
                }
            }
            if self.frames.is_empty() {
                continue;
            }
            let _ = self.send_frames(bus);
        }
        // Commands that do not reach the drives for several cycles in a row: a fault (the
        // drives' own deadlines stop them too, but the operator must hear it from here).
        if std::mem::take(&mut self.send_failed_this_cycle) {
            self.send_failures_in_row += 1;
            if self.send_failures_in_row >= SEND_FAILURES_FAULT {
                self.raise(fault::SEND_FAILED, None);
            }
        } else {
            self.send_failures_in_row = 0;
        }
        for (k, tip) in self.tips.iter_mut().enumerate() {
            *tip = self.controller.tip_wrench(k).unwrap_or_default();
        }
        let mode = self.controller.mode();
        self.telemetry.on_cycle(
            self.stats.cycles,
            now_ns,
            mode,
            self.latch.flags(),
            &self.outputs,
            &self.tips,
        );
    }

    /// The safe stop at shutdown: run the stop mode for its cycles, then disable and keep
    /// sending until every drive reports disabled (or `max_cycles` passed).
    pub fn safe_shutdown(&mut self, max_cycles: u32) {
        if self.controller.mode() != Mode::FaultStop {
            self.controller.set_mode(Mode::FaultStop);
        }
        for _ in 0..max_cycles {
            self.run_once();
            if self.disabled
                && self.axes.iter().all(|a| {
                    !matches!(
                        a.drive.feedback().status,
                        crate::drive::AxisStatus::Enabled | crate::drive::AxisStatus::Enabling
                    )
                })
            {
                break;
            }
        }
        if !self.disabled {
            self.disable_drives();
            for _ in 0..10 {
                self.run_once();
            }
        }
        self.emit(Event::Stopped {
            cycle: self.stats.cycles,
        });
    }
}
