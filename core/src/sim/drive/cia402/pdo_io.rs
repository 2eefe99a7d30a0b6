//! PDO side of the simulated drive: the PDO configuration as read from the object
//! dictionary, RPDO reception, SYNC (actuate synchronous RPDOs, then send TPDOs), and
//! event-driven TPDOs (types 254 / 255: sent when a mapped value changes, no sooner
//! than the inhibit time after the last one, and when the event timer expires).

use super::od::ObjectDictionary;
use super::{SimCia402Drive, EMCY_PDO_LENGTH, EMCY_PDO_TOO_LONG};
use crate::drive::cia402::heartbeat::NmtState;
use crate::drive::cia402::nmt::decode_sync;
use crate::drive::cia402::objects::CONTROLWORD;
use crate::drive::cia402::pdo::{
    PdoBits, PdoChannel, PdoEntry, PdoMapping, PdoValues, COB_ID_DISABLED, MAX_PDO_ENTRIES,
};
use crate::drive::CanFrame;
use crate::sim::drive::FrameQueue;

/// RPDO1..4.
pub const RPDOS: [PdoChannel; 4] = [
    PdoChannel::Rpdo1,
    PdoChannel::Rpdo2,
    PdoChannel::Rpdo3,
    PdoChannel::Rpdo4,
];
/// TPDO1..4.
pub const TPDOS: [PdoChannel; 4] = [
    PdoChannel::Tpdo1,
    PdoChannel::Tpdo2,
    PdoChannel::Tpdo3,
    PdoChannel::Tpdo4,
];

/// One PDO's configuration.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PdoSlot {
    /// 11-bit COB-ID.
    pub cob_id: u32,
    /// COB-ID bit 31 clear.
    pub valid: bool,
    pub transmission: u8,
    /// Sub 3: shortest time between two event-driven TPDOs, 100 us units.
    pub inhibit_100us: u16,
    /// Sub 5: TPDO, longest time between two event-driven TPDOs; RPDO, the deadline
    /// within which the next one must arrive (0: off), ms.
    pub event_timer_ms: u16,
    /// `None` if the mapping object holds an unusable mapping.
    pub mapping: Option<PdoMapping>,
}

impl PdoSlot {
    /// A valid TPDO sent on events (transmission type 254 or 255).
    fn event_driven(&self) -> Option<PdoMapping> {
        (self.valid && self.transmission >= 254)
            .then_some(self.mapping)
            .flatten()
    }
}

/// All eight PDOs, rebuilt from the object dictionary after every PDO parameter write.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PdoTable {
    pub rpdo: [PdoSlot; 4],
    pub tpdo: [PdoSlot; 4],
}

/// The mapping stored in mapping object `index` (count in sub 0, entries in 1..).
pub fn mapping_from_od(od: &ObjectDictionary, index: u16) -> Option<PdoMapping> {
    let n = usize::from(od.get(index, 0) as u8);
    if n > MAX_PDO_ENTRIES {
        return None;
    }
    let mut entries = [PdoEntry::new(0, 0, PdoBits::B8); MAX_PDO_ENTRIES];
    for (sub, e) in (1u8..).zip(entries.iter_mut().take(n)) {
        *e = PdoEntry::from_mapping_value(od.get(index, sub)).ok()?;
    }
    PdoMapping::new(entries.get(..n)?).ok()
}

fn slot(od: &ObjectDictionary, ch: PdoChannel) -> PdoSlot {
    let cob = od.get(ch.comm_index(), 1);
    PdoSlot {
        cob_id: cob & 0x7FF,
        valid: cob & COB_ID_DISABLED == 0,
        transmission: od.get(ch.comm_index(), 2) as u8,
        inhibit_100us: od.get(ch.comm_index(), 3) as u16,
        event_timer_ms: od.get(ch.comm_index(), 5) as u16,
        mapping: mapping_from_od(od, ch.mapping_index()),
    }
}

impl PdoTable {
    pub fn from_od(od: &ObjectDictionary) -> Self {
        Self {
            rpdo: RPDOS.map(|ch| slot(od, ch)),
            tpdo: TPDOS.map(|ch| slot(od, ch)),
        }
    }

    /// The valid RPDO received on CAN id `id`.
    pub fn rpdo_for(&self, id: u32) -> Option<usize> {
        self.rpdo.iter().position(|s| s.valid && s.cob_id == id)
    }
}

impl SimCia402Drive {
    /// SYNC: in pre-operational it only feeds the watchdog; in operational the
    /// synchronous RPDOs received since the last SYNC are actuated, then the TPDOs are
    /// sampled (state after actuation, plant at this instant) and sent.
    pub(super) fn on_sync(&mut self, frame: &CanFrame, out: &mut FrameQueue) {
        if decode_sync(frame).is_err() {
            return;
        }
        self.last_sync_us = self.now_us;
        if self.nmt != NmtState::Operational {
            return;
        }
        for ch in 0..RPDOS.len() {
            if let Some(values) = self.pending.get_mut(ch).and_then(Option::take) {
                self.apply_rpdo(ch, &values, out);
            }
        }
        self.refresh_live();
        for ch in 0..TPDOS.len() {
            self.send_tpdo_at_sync(ch, out);
        }
    }

    fn send_tpdo_at_sync(&mut self, ch: usize, out: &mut FrameQueue) {
        let Some(&slot) = self.pdo.tpdo.get(ch) else {
            return;
        };
        let (true, Some(map)) = (slot.valid, slot.mapping) else {
            return;
        };
        // 0 (acyclic synchronous) is sent every SYNC too; 252..=255 never on SYNC.
        let every = match slot.transmission {
            0 => 1,
            t @ 1..=240 => t,
            _ => return,
        };
        let Some(count) = self.tpdo_sync_count.get_mut(ch) else {
            return;
        };
        *count = count.saturating_add(1);
        if *count < every {
            return;
        }
        *count = 0;
        let values = self.mapped_values(&map);
        if let Ok(f) = map.encode(slot.cob_id, &values[..map.entries().len()]) {
            out.push(f);
        }
    }

    /// The current values of `map`'s objects (live values refreshed by the caller).
    fn mapped_values(&self, map: &PdoMapping) -> [u32; MAX_PDO_ENTRIES] {
        let mut values = [0u32; MAX_PDO_ENTRIES];
        for (v, e) in values.iter_mut().zip(map.entries()) {
            *v = self.od.get(e.addr.index, e.addr.subindex) & e.bits.mask();
        }
        values
    }

    /// Send the event-driven TPDOs that are due (operational only): a mapped value
    /// changed since the last one and the inhibit time has passed, or the event timer
    /// expired. The first one after entering Operational is always due.
    pub(super) fn send_event_tpdos(&mut self, out: &mut FrameQueue) {
        if self.nmt != NmtState::Operational
            || !self.pdo.tpdo.iter().any(|s| s.event_driven().is_some())
        {
            return;
        }
        self.refresh_live();
        let now = self.now_us;
        for ch in 0..TPDOS.len() {
            let (Some(slot), Some(sent)) = (self.pdo.tpdo.get(ch), self.tpdo_sent.get(ch)) else {
                continue;
            };
            let Some(map) = slot.event_driven() else {
                continue;
            };
            let values = self.mapped_values(&map);
            let due = match *sent {
                None => true,
                Some((at, last)) => {
                    let changed = last != values && now >= at + u64::from(slot.inhibit_100us) * 100;
                    let timer = slot.event_timer_ms > 0
                        && now >= at + u64::from(slot.event_timer_ms) * 1000;
                    changed || timer
                }
            };
            if !due {
                continue;
            }
            if let Ok(f) = map.encode(slot.cob_id, &values[..map.entries().len()]) {
                out.push(f);
            }
            self.tpdo_sent[ch] = Some((now, values));
        }
    }

    /// When an event-driven TPDO's event timer next expires (value changes are found
    /// when they happen, at a frame or a time step).
    pub(super) fn next_event_tpdo_us(&self) -> Option<u64> {
        if self.nmt != NmtState::Operational {
            return None;
        }
        self.pdo
            .tpdo
            .iter()
            .zip(&self.tpdo_sent)
            .filter_map(|(slot, sent)| {
                slot.event_driven()?;
                let (at, _) = (*sent)?;
                (slot.event_timer_ms > 0).then(|| at + u64::from(slot.event_timer_ms) * 1000)
            })
            .min()
    }

    /// An RPDO in operational: length must match its mapping (else EMCY 0x8210 / 0x8220
    /// and the PDO is dropped); synchronous ones wait for SYNC, 254 / 255 act at once.
    pub(super) fn on_rpdo(&mut self, ch: usize, frame: &CanFrame, out: &mut FrameQueue) {
        let Some(&slot) = self.pdo.rpdo.get(ch) else {
            return;
        };
        let Some(map) = slot.mapping else {
            return;
        };
        let want = map.byte_len();
        if frame.len() != want {
            let code = if frame.len() < want {
                EMCY_PDO_LENGTH
            } else {
                EMCY_PDO_TOO_LONG
            };
            out.push(self.emcy(code, [0; 5]));
            return;
        }
        let Ok(values) = map.decode(slot.cob_id, frame) else {
            return;
        };
        if let Some(seen) = self.rpdo_seen_us.get_mut(ch) {
            *seen = self.now_us;
        }
        if slot.transmission <= 240 {
            if let Some(p) = self.pending.get_mut(ch) {
                *p = Some(values);
            }
        } else {
            self.apply_rpdo(ch, &values, out);
        }
    }

    /// Write the mapped objects, the controlword first so that a torque in the same PDO
    /// meets the power state the controlword leads to.
    fn apply_rpdo(&mut self, ch: usize, values: &PdoValues, out: &mut FrameQueue) {
        let Some(map) = self.pdo.rpdo.get(ch).and_then(|s| s.mapping) else {
            return;
        };
        for controlword_pass in [true, false] {
            for (e, &raw) in map.entries().iter().zip(values.as_slice()) {
                if (e.addr.index == CONTROLWORD) == controlword_pass {
                    // A value the object rejects is ignored, as a drive does with PDO data.
                    let _ = self.write_value(e.addr, raw, out);
                }
            }
        }
    }
}
