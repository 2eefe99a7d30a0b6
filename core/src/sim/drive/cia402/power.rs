//! NMT, the CiA 402 power state machine and faults of the simulated drive: what a
//! controlword, an NMT command or a detected fault does to the drive's state, and the
//! torque the power stage applies as a result.

use super::od::{MAX_TORQUE, TORQUE_OFFSET};
use super::pdo_io::PdoTable;
use super::{cause, error_register_for, SimCia402Drive};
use crate::drive::cia402::emcy::Emcy;
use crate::drive::cia402::heartbeat::{encode_heartbeat, NmtState};
use crate::drive::cia402::nmt::{decode_nmt, NmtCommand};
use crate::drive::cia402::objects::{
    MODES_OF_OPERATION, MODE_CST, PRODUCER_HEARTBEAT_TIME, QUICK_STOP_OPTION, RATED_TORQUE,
    TARGET_TORQUE,
};
use crate::drive::cia402::state::{
    drive_event, drive_transition, quick_stop_holds, DriveEvent, PowerState,
};
use crate::drive::CanFrame;
use crate::sim::drive::FrameQueue;

impl SimCia402Drive {
    // --- power-on, NMT -------------------------------------------------------------

    /// Power-on or reset: initialise, then the boot-up message ([`Self::finish_boot`])
    /// at once or after the configured boot time.
    pub(super) fn boot(&mut self, out: &mut FrameQueue) {
        if self.cfg.boot_time_us > 0 {
            self.nmt = NmtState::BootUp;
            self.next_heartbeat_us = None;
            self.pending = [None; 4];
            self.booting_until_us = Some(self.now_us.saturating_add(self.cfg.boot_time_us));
        } else {
            self.finish_boot(out);
        }
    }

    /// Initialisation done: pre-operational, boot-up message, heartbeat and PDOs from the
    /// object dictionary.
    pub(super) fn finish_boot(&mut self, out: &mut FrameQueue) {
        self.booting_until_us = None;
        self.nmt = NmtState::PreOperational;
        self.tpdo_sync_count = [0; 4];
        self.pending = [None; 4];
        out.push(encode_heartbeat(self.cfg.node, NmtState::BootUp));
        self.schedule_heartbeat();
        self.configure_host_consumer();
        self.pdo = PdoTable::from_od(&self.od);
    }

    pub(super) fn power_on(&mut self, now_us: u64, out: &mut FrameQueue) {
        self.booted = true;
        self.now_us = now_us;
        self.last_sync_us = now_us;
        self.rpdo_seen_us = [now_us; 4];
        self.state = drive_event(self.state, DriveEvent::InitDone, 0);
        self.boot(out);
        if let Some(code) = self.held_fault {
            self.raise_fault(code, cause::HELD, [0; 5], out);
        }
    }

    pub(super) fn schedule_heartbeat(&mut self) {
        let ms = self.od.get(PRODUCER_HEARTBEAT_TIME, 0);
        self.next_heartbeat_us =
            (ms != 0).then(|| self.now_us.saturating_add(u64::from(ms) * 1000));
    }

    pub(super) fn on_nmt(&mut self, frame: &CanFrame, out: &mut FrameQueue) {
        let Ok((cmd, target)) = decode_nmt(frame) else {
            return;
        };
        if !target.addresses(self.cfg.node) {
            return;
        }
        // RPDOs received before a state change are not actuated after it.
        self.pending = [None; 4];
        match cmd {
            NmtCommand::Start => {
                if self.nmt != NmtState::Operational {
                    self.tpdo_sync_count = [0; 4];
                    // Event-driven TPDOs are sent once on entering Operational.
                    self.tpdo_sent = [None; 4];
                }
                self.nmt = NmtState::Operational;
            }
            NmtCommand::Stop => self.nmt = NmtState::Stopped,
            NmtCommand::EnterPreOperational => self.nmt = NmtState::PreOperational,
            NmtCommand::ResetCommunication => {
                self.od.reset(0x1000..=0x1FFF);
                self.boot(out);
            }
            NmtCommand::ResetNode => {
                self.od.reset(0x0000..=0xFFFF);
                self.state = PowerState::SwitchOnDisabled;
                self.prev_cw = 0;
                self.error_code = 0;
                self.error_register = 0;
                self.fault_causes = 0;
                self.watchdog_tripped = false;
                self.boot(out);
                self.update_applied();
                if let Some(code) = self.held_fault {
                    self.raise_fault(code, cause::HELD, [0; 5], out);
                }
            }
        }
    }

    // --- power state machine -------------------------------------------------------

    pub(super) fn quick_stop_option(&self) -> i16 {
        self.od.get(QUICK_STOP_OPTION, 0) as u16 as i16
    }

    /// Controlword 0x6040 written (SDO at once, synchronous RPDO at SYNC).
    pub(super) fn apply_controlword(&mut self, cw: u16, out: &mut FrameQueue) {
        let prev = self.prev_cw;
        self.prev_cw = cw;
        let qs = self.quick_stop_option();
        let mut next = drive_transition(self.state, prev, cw, qs);
        if self.state == PowerState::Fault && next != PowerState::Fault {
            if self.fault_cause_gone() {
                self.clear_fault(out);
            } else {
                next = PowerState::Fault;
            }
        }
        self.set_state(next);
    }

    pub(super) fn set_state(&mut self, mut next: PowerState) {
        let qs = self.quick_stop_option();
        // Torque mode has no ramp: a quick stop is done the moment torque is removed.
        if next == PowerState::QuickStopActive && !quick_stop_holds(qs) {
            next = drive_event(next, DriveEvent::QuickStopDone, qs);
        }
        if next == PowerState::OperationEnabled && self.state != PowerState::OperationEnabled {
            // Arm the watchdog from now: entering Operation enabled is a fresh start.
            self.last_sync_us = self.now_us;
            self.rpdo_seen_us = [self.now_us; 4];
            self.watchdog_tripped = false;
        }
        self.state = next;
        self.update_applied();
    }

    /// Recompute the torque the power stage applies, and the holding brake. Outside
    /// Operation enabled the target torque is held at 0, so re-enabling never applies a
    /// torque set before, and the brake (if fitted) is engaged.
    pub(super) fn update_applied(&mut self) {
        let enabled = self.state == PowerState::OperationEnabled;
        if !enabled {
            self.od.set(TARGET_TORQUE, 0, 0);
        }
        if self.cfg.holding_brake {
            self.plant.set_brake(!enabled);
        }
        // CiA 402 cst: the demand is target torque + torque offset (0x60B2).
        let target = i32::from(self.od.get(TARGET_TORQUE, 0) as u16 as i16)
            + i32::from(self.od.get(TORQUE_OFFSET, 0) as u16 as i16);
        let max = self.od.get(MAX_TORQUE, 0).min(i16::MAX as u32) as i32;
        let mode = self.od.get(MODES_OF_OPERATION, 0) as u8 as i8;
        let active = enabled && mode == MODE_CST;
        let pm = if active {
            target.clamp(-max, max) as i16
        } else {
            0
        };
        self.torque_limited = active && i32::from(pm) != target;
        self.applied_per_mille = pm;
        let rated = f64::from(self.od.get(RATED_TORQUE, 0));
        self.applied_nm = f64::from(pm) * rated * 1.0e-6;
    }

    // --- faults --------------------------------------------------------------------

    pub(super) fn raise_fault(&mut self, code: u16, why: u8, mfr: [u8; 5], out: &mut FrameQueue) {
        let new = !self.state.is_fault() || self.error_code != code;
        self.fault_causes |= why;
        if why & (cause::SYNC | cause::RPDO | cause::HEARTBEAT) != 0 {
            self.watchdog_tripped = true;
        }
        self.error_code = code;
        self.error_register |= error_register_for(code);
        // Commands received before the fault must not act after it.
        self.pending = [None; 4];
        // Fault reaction of a torque drive: remove torque, nothing to ramp.
        let s = drive_event(self.state, DriveEvent::FaultDetected, 0);
        self.state = drive_event(s, DriveEvent::FaultReactionDone, 0);
        self.update_applied();
        if new {
            out.push(self.emcy(code, mfr));
        }
    }

    pub(super) fn emcy(&self, code: u16, manufacturer: [u8; 5]) -> CanFrame {
        Emcy {
            error_code: code,
            error_register: self.error_register,
            manufacturer,
        }
        .to_frame(self.cfg.node)
    }

    pub(super) fn fault_cause_gone(&self) -> bool {
        let c = self.fault_causes;
        (c & cause::SYNC == 0 || !self.sync_missing())
            && (c & cause::RPDO == 0 || self.rpdo_missing().is_none())
            && (c & cause::HEARTBEAT == 0 || !self.host_lost)
            && (c & cause::HELD == 0 || self.held_fault.is_none())
    }

    pub(super) fn clear_fault(&mut self, out: &mut FrameQueue) {
        self.error_code = 0;
        self.error_register = 0;
        self.fault_causes = 0;
        self.watchdog_tripped = false;
        out.push(self.emcy(0, [0; 5]));
    }
}
