//! Time-driven behaviour of the simulated drive: the SYNC watchdog and the RPDO
//! deadlines, the host heartbeat consumer with its 0x6007 reaction, and the heartbeat
//! producer.
//!
//! As on real drives, nothing is supervised until the master asks for it: SYNC loss
//! once it has written the communication cycle period 0x1006 (timeout 3 periods, or
//! the configured one), an RPDO's loss once it has set that RPDO's event timer (sub 5,
//! its deadline), the host once it has written 0x1016. A master that commands through
//! SDO alone is therefore never cut off; rtobd configures all three.

use super::{
    cause, error_register_for, SimCia402Drive, EMCY_COMMUNICATION, EMCY_HEARTBEAT,
    EMCY_RPDO_TIMEOUT,
};
use crate::drive::cia402::heartbeat::{encode_heartbeat, HeartbeatConsumer, HeartbeatStatus};
use crate::drive::cia402::objects::{
    ABORT_CONNECTION_OPTION, CONSUMER_HEARTBEAT_TIME, PRODUCER_HEARTBEAT_TIME,
};
use crate::drive::cia402::state::PowerState;
use crate::drive::cia402::NodeId;
use crate::drive::CanFrame;
use crate::sim::drive::FrameQueue;

impl SimCia402Drive {
    /// Host supervision time from 0x1016:1 (`node << 16 | ms`), us; 0 = off.
    fn host_timeout_us(&self) -> u64 {
        u64::from(self.od.get(CONSUMER_HEARTBEAT_TIME, 1) & 0xFFFF) * 1000
    }

    /// (Re)start host supervision from 0x1016:1. As in CiA 301, monitoring starts with
    /// the first heartbeat received; node 0 or time 0 switch it off.
    pub(super) fn configure_host_consumer(&mut self) {
        let node = ((self.od.get(CONSUMER_HEARTBEAT_TIME, 1) >> 16) & 0xFF) as u8;
        let timeout = self.host_timeout_us();
        self.host = match NodeId::new(node) {
            Ok(n) if timeout > 0 => Some(HeartbeatConsumer::new(n, timeout)),
            _ => None,
        };
        self.host_lost = false;
    }

    /// A frame that may be the host's heartbeat.
    pub(super) fn observe_host(&mut self, frame: &CanFrame, out: &mut FrameQueue) {
        let Some(c) = self.host.as_mut() else {
            return;
        };
        if c.observe(self.now_us, frame).is_ok() && self.host_lost {
            self.host_lost = false;
            // Back again: a non-fault heartbeat error is over (EMCY error reset).
            if !self.state.is_fault() && self.error_code == EMCY_HEARTBEAT {
                self.error_code = 0;
                self.error_register = 0;
                out.push(self.emcy(0, [0; 5]));
            }
        }
    }

    /// The instant the SYNC watchdog fires (first microsecond past its timeout), if it
    /// is armed: Operation enabled and 0x1006 set.
    fn sync_deadline_us(&self) -> Option<u64> {
        let timeout = self.sync_timeout_us()?;
        (self.state == PowerState::OperationEnabled)
            .then(|| self.last_sync_us.saturating_add(timeout).saturating_add(1))
    }

    /// The earliest instant a monitored RPDO's deadline expires, in Operation enabled.
    fn rpdo_deadline_us(&self) -> Option<u64> {
        if self.state != PowerState::OperationEnabled {
            return None;
        }
        (0..self.rpdo_seen_us.len())
            .filter_map(|ch| {
                let timeout = self.rpdo_timeout_us(ch)?;
                Some(
                    self.rpdo_seen_us[ch]
                        .saturating_add(timeout)
                        .saturating_add(1),
                )
            })
            .min()
    }

    /// SYNC monitoring is configured and the last SYNC is older than its timeout.
    pub(super) fn sync_missing(&self) -> bool {
        self.sync_timeout_us()
            .is_some_and(|t| self.now_us > self.last_sync_us.saturating_add(t))
    }

    /// The first monitored RPDO (0..=3) older than its deadline, if any.
    pub(super) fn rpdo_missing(&self) -> Option<usize> {
        (0..self.rpdo_seen_us.len()).find(|&ch| {
            self.rpdo_timeout_us(ch)
                .is_some_and(|t| self.now_us > self.rpdo_seen_us[ch].saturating_add(t))
        })
    }

    /// The next instant something time-driven happens: a watchdog or host-heartbeat
    /// deadline (first microsecond past the timeout), an event-driven TPDO's event
    /// timer, or a heartbeat to send.
    pub(super) fn next_event_us(&self) -> Option<u64> {
        let mut next: Option<u64> = None;
        let mut consider = |t: u64| next = Some(next.map_or(t, |n| n.min(t)));
        if let Some(t) = self.sync_deadline_us() {
            consider(t);
        }
        if let Some(t) = self.rpdo_deadline_us() {
            consider(t);
        }
        if let Some(t) = self.next_event_tpdo_us() {
            consider(t);
        }
        if let (Some(c), false) = (self.host, self.host_lost) {
            if let Some(seen) = c.last_seen_us() {
                consider(
                    seen.saturating_add(self.host_timeout_us())
                        .saturating_add(1),
                );
            }
        }
        if let Some(t) = self.next_heartbeat_us {
            consider(t);
        }
        if let Some(t) = self.booting_until_us {
            consider(t);
        }
        next
    }

    /// Run the time-driven checks at `self.now_us`.
    pub(super) fn time_checks(&mut self, out: &mut FrameQueue) {
        let now = self.now_us;
        if self.booting_until_us.is_some_and(|t| now >= t) {
            self.finish_boot(out);
        }
        if self.state == PowerState::OperationEnabled {
            if self.sync_missing() {
                self.raise_fault(EMCY_COMMUNICATION, cause::SYNC, [1, 0, 0, 0, 0], out);
            } else if let Some(ch) = self.rpdo_missing() {
                // Manufacturer byte 0: the RPDO number.
                let n = ch as u8 + 1;
                self.raise_fault(EMCY_RPDO_TIMEOUT, cause::RPDO, [n, 0, 0, 0, 0], out);
            }
        }
        if let Some(c) = self.host {
            if !self.host_lost && matches!(c.status(now), HeartbeatStatus::Lost(_)) {
                self.host_lost = true;
                self.host_loss(out);
            }
        }
        if let Some(t) = self.next_heartbeat_us {
            if now >= t {
                out.push(encode_heartbeat(self.cfg.node, self.nmt));
                let period = u64::from(self.od.get(PRODUCER_HEARTBEAT_TIME, 0)) * 1000;
                let mut next = t.saturating_add(period);
                if next <= now {
                    next = now.saturating_add(period);
                }
                self.next_heartbeat_us = Some(next);
            }
        }
    }

    /// Host heartbeat lost: EMCY 0x8130 and the reaction of 0x6007 (0 none, 1 Fault,
    /// 2 disable voltage, 3 quick stop).
    fn host_loss(&mut self, out: &mut FrameQueue) {
        let option = self.od.get(ABORT_CONNECTION_OPTION, 0) as u16 as i16;
        if option == 1 {
            self.raise_fault(EMCY_HEARTBEAT, cause::HEARTBEAT, [0; 5], out);
            return;
        }
        self.watchdog_tripped = true;
        if !self.state.is_fault() {
            self.error_code = EMCY_HEARTBEAT;
        }
        self.error_register |= error_register_for(EMCY_HEARTBEAT);
        out.push(self.emcy(EMCY_HEARTBEAT, [0; 5]));
        use PowerState as S;
        let powered = matches!(
            self.state,
            S::ReadyToSwitchOn | S::SwitchedOn | S::OperationEnabled | S::QuickStopActive
        );
        match option {
            3 if self.state == S::OperationEnabled => self.set_state(S::QuickStopActive),
            2 | 3 if powered => self.set_state(S::SwitchOnDisabled),
            _ => {}
        }
    }
}
