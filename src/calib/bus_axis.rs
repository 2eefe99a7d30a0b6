//! A [`CalibAxis`] over the real-time [`Cycle`]: the same bus, drives, codecs, watchdogs
//! and safety latch as the daemon, on SocketCAN hardware, vcan with `vcan-sim`, or the
//! in-process simulated bus.
//!
//! The calibration tool owns the bus (the daemon must not run): it brings the drives up,
//! runs the cycle in its own thread and commands one axis through identify mode while the
//! others hold. Any latched fault ends the procedure with the fault's name; the drives are
//! stopped and disabled on every exit, including drop.

use super::{CalibAxis, CalibError};
use crate::bus::BusSet;
use crate::model::NominalParams;
use crate::observer::{JointEstimate, RtobModel};
use crate::rt::{
    AxisSpec, Command, CommandRequest, Cycle, Event, IdentifyCommand, Mode, Telemetry,
};
use crossbeam_channel::{Receiver, Sender};

/// Cycles the safe shutdown may take before giving up on a drive reporting disabled.
const SHUTDOWN_CYCLES: u32 = 2000;

/// One axis of a running cycle, commanded cycle by cycle.
pub struct CycleCalibAxis<B: BusSet, T: Telemetry> {
    cycle: Cycle<B, T>,
    commands: Sender<CommandRequest>,
    events: Receiver<Event>,
    axis: usize,
    spec: AxisSpec,
    gear_ratio: f64,
    last_torque_nm: f64,
    stopped: Option<CalibError>,
    shut_down: bool,
}

impl<B: BusSet, T: Telemetry> CycleCalibAxis<B, T> {
    /// `cycle` was built with the receiving end of `commands` and the sending end of
    /// `events`; `spec` and `gear_ratio` describe axis `axis`. Nothing is powered yet.
    pub fn new(
        cycle: Cycle<B, T>,
        commands: Sender<CommandRequest>,
        events: Receiver<Event>,
        axis: usize,
        spec: AxisSpec,
        gear_ratio: f64,
    ) -> Self {
        Self {
            cycle,
            commands,
            events,
            axis,
            spec,
            gear_ratio,
            last_torque_nm: 0.0,
            stopped: None,
            shut_down: false,
        }
    }

    /// Enable every drive and enter identify mode (every axis holds). Fails with the
    /// latched fault if a drive does not come up within the cycle's enable grace.
    pub fn start(&mut self) -> Result<(), CalibError> {
        self.cycle.enable_drives();
        // The enable grace (3 s) raises ENABLE_TIMEOUT; this bound only guards a loop that
        // would otherwise never end.
        let max_cycles = (5.0 / self.spec.observer.period_s) as u64;
        for _ in 0..max_cycles {
            self.run_cycle();
            if let Some(e) = self.stopped {
                return Err(e);
            }
            if self.cycle.all_enabled() {
                break;
            }
        }
        if !self.cycle.all_enabled() {
            return Err(CalibError::Aborted);
        }
        let _ = self
            .commands
            .try_send(Command::SetMode(Mode::Identify).into());
        self.run_cycle();
        if self.cycle.mode() != Mode::Identify {
            return Err(self.stopped.unwrap_or(CalibError::Aborted));
        }
        Ok(())
    }

    /// Safe stop, then disable, waiting for the drives to report it.
    pub fn shut_down(&mut self) {
        if !self.shut_down {
            self.shut_down = true;
            self.cycle.safe_shutdown(SHUTDOWN_CYCLES);
            self.drain_events();
        }
    }

    /// The cycle (loop statistics, the bus for taking drives down after [`Self::shut_down`]).
    pub fn cycle_mut(&mut self) -> &mut Cycle<B, T> {
        &mut self.cycle
    }

    fn drain_events(&mut self) {
        while self.events.try_recv().is_ok() {}
    }

    fn run_cycle(&mut self) {
        self.cycle.run_once();
        self.drain_events();
        let latch = self.cycle.latch();
        if latch.is_faulted() && self.stopped.is_none() {
            self.stopped = Some(CalibError::AxisFault {
                flags: latch.flags(),
                axis_mask: latch.axis_mask(),
            });
        }
    }
}

impl<B: BusSet, T: Telemetry> CalibAxis for CycleCalibAxis<B, T> {
    fn step(
        &mut self,
        accel_ref_rad_s2: Option<f64>,
        torque_nm: Option<f64>,
    ) -> Option<JointEstimate> {
        if self.stopped.is_some() || self.shut_down {
            return None;
        }
        let command = match (accel_ref_rad_s2, torque_nm) {
            (Some(a), _) => Some(IdentifyCommand::Acceleration(a)),
            (None, Some(t)) => Some(IdentifyCommand::Torque(t)),
            (None, None) => None,
        };
        if !self.cycle.set_identify_command(self.axis, command) {
            self.stopped.get_or_insert(CalibError::Aborted);
            return None;
        }
        self.run_cycle();
        if self.stopped.is_some() || self.cycle.mode() != Mode::Identify {
            self.stopped.get_or_insert(CalibError::Aborted);
            return None;
        }
        let out = self.cycle.outputs()[self.axis];
        self.last_torque_nm = out.requested_torque_nm;
        Some(out.estimate)
    }
    fn period_s(&self) -> f64 {
        self.spec.observer.period_s
    }
    fn gear_ratio(&self) -> f64 {
        self.gear_ratio
    }
    fn nominal(&self) -> NominalParams {
        self.spec.nominal
    }
    fn last_torque_nm(&self) -> f64 {
        self.last_torque_nm
    }
    fn set_rtob_model(&mut self, model: RtobModel) {
        self.cycle.set_rtob_model(self.axis, model);
    }
    fn stop_reason(&self) -> Option<CalibError> {
        self.stopped
    }
}

impl<B: BusSet, T: Telemetry> Drop for CycleCalibAxis<B, T> {
    fn drop(&mut self) {
        self.shut_down();
    }
}
