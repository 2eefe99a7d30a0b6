//! SDO server of the simulated drive: expedited upload / download with the CiA 301 abort
//! codes, and the semantic checks and side effects of every writable object (shared
//! with RPDO writes), including the CiA 301 rules for editing PDO parameters.

use super::od::{Access, FAULT_INJECTION, MAPPING_SLOTS};
use super::pdo_io::PdoTable;
use super::SimCia402Drive;
use crate::drive::cia402::heartbeat::NmtState;
use crate::drive::cia402::objects as o;
use crate::drive::cia402::pdo::{PdoEntry, COB_ID_DISABLED};
use crate::drive::cia402::sdo::{ObjectAddr, SdoAbortCode, SdoData, SdoRequest, SdoResponse};
use crate::drive::{CanFrame, FrameDecodeError};
use crate::sim::drive::FrameQueue;

/// COB-ID bits that must be 0: 11..=28 (an 11-bit id) and 29 (29-bit frames unsupported).
const COB_ID_RESERVED: u32 = 0x3FFF_F800;

/// The object named by a request this server cannot decode: bytes 1..=3 for initiate
/// and block requests, none (0:0) for segments, which carry data there.
fn request_addr(frame: &CanFrame) -> ObjectAddr {
    let d = frame.raw_data();
    match d[0] >> 5 {
        1 | 2 | 5 | 6 => ObjectAddr::new(u16::from_le_bytes([d[1], d[2]]), d[3]),
        _ => ObjectAddr::new(0, 0),
    }
}

/// Which PDO parameter object `index` is: `(is_rpdo, is_comm, pdo number 0..=3)`.
fn pdo_object(index: u16) -> Option<(bool, bool, usize)> {
    let (rx, comm, base) = match index {
        0x1400..=0x1403 => (true, true, o::RPDO_COMM_BASE),
        0x1600..=0x1603 => (true, false, o::RPDO_MAPPING_BASE),
        0x1800..=0x1803 => (false, true, o::TPDO_COMM_BASE),
        0x1A00..=0x1A03 => (false, false, o::TPDO_MAPPING_BASE),
        _ => return None,
    };
    Some((rx, comm, usize::from(index - base)))
}

impl SimCia402Drive {
    /// An SDO request (pre-operational and operational only). Frames that are not 8
    /// bytes are ignored; client aborts need no answer; segmented, block and unknown
    /// commands are aborted with 0x05040001.
    pub(super) fn on_sdo(&mut self, frame: &CanFrame, out: &mut FrameQueue) {
        if !matches!(self.nmt, NmtState::PreOperational | NmtState::Operational) {
            return;
        }
        let node = self.cfg.node;
        let response = match SdoRequest::from_frame(frame, node) {
            Ok(SdoRequest::Upload { addr }) => self.upload(addr),
            Ok(SdoRequest::Download { addr, data }) => match self.download(addr, &data, out) {
                Ok(()) => SdoResponse::DownloadAck { addr },
                Err(code) => SdoResponse::abort(addr, code),
            },
            Ok(SdoRequest::Abort { .. }) | Err(FrameDecodeError::WrongLength { .. }) => return,
            Err(_) => SdoResponse::abort(request_addr(frame), SdoAbortCode::COMMAND_SPECIFIER),
        };
        out.push(response.to_frame(node));
    }

    fn upload(&self, addr: ObjectAddr) -> SdoResponse {
        let e = match self.od.entry(addr) {
            Ok(e) => *e,
            Err(code) => return SdoResponse::abort(addr, code),
        };
        if e.access == Access::Wo {
            return SdoResponse::abort(addr, SdoAbortCode::WRITE_ONLY);
        }
        let value = self
            .object_value(addr.index, addr.subindex)
            .unwrap_or(e.value);
        SdoResponse::Upload {
            addr,
            data: e.ty.to_sdo(value),
        }
    }

    fn download(
        &mut self,
        addr: ObjectAddr,
        data: &SdoData,
        out: &mut FrameQueue,
    ) -> Result<(), SdoAbortCode> {
        let e = *self.od.entry(addr)?;
        if e.access == Access::Ro {
            return Err(SdoAbortCode::READ_ONLY);
        }
        let raw = e.ty.decode_sdo(data)?;
        self.write_value(addr, raw, out)
    }

    /// Write raw value `raw` (zero-extended bits of the object's type) after the
    /// object's range / state checks, then apply its side effects. Access rights are the
    /// caller's business (SDO checks them, RPDO mapping only admits writable objects).
    pub(super) fn write_value(
        &mut self,
        addr: ObjectAddr,
        raw: u32,
        out: &mut FrameQueue,
    ) -> Result<(), SdoAbortCode> {
        let e = *self.od.entry(addr)?;
        let v = e.ty.as_i64(raw);
        let in_range = match addr.index {
            o::CONSUMER_HEARTBEAT_TIME => (raw >> 16) & 0xFF <= 127,
            FAULT_INJECTION => raw != 0,
            o::ABORT_CONNECTION_OPTION => (0..=3).contains(&v),
            o::QUICK_STOP_OPTION => (0..=8).contains(&v),
            o::MODES_OF_OPERATION => v == 0 || v == i64::from(o::MODE_CST),
            o::RATED_TORQUE => raw != 0,
            _ => true,
        };
        if !in_range {
            return Err(SdoAbortCode::VALUE_RANGE);
        }
        let pdo = pdo_object(addr.index);
        if let Some(p) = pdo {
            self.check_pdo_write(p, addr.subindex, raw)?;
        }
        if addr.index == FAULT_INJECTION {
            self.inject_fault(raw as u16, out);
            return Ok(());
        }
        self.od.set(addr.index, addr.subindex, raw);
        match addr.index {
            o::CONSUMER_HEARTBEAT_TIME => self.configure_host_consumer(),
            o::PRODUCER_HEARTBEAT_TIME => self.schedule_heartbeat(),
            o::CONTROLWORD => self.apply_controlword(raw as u16, out),
            _ if pdo.is_some() => {
                self.pdo = PdoTable::from_od(&self.od);
                self.pending = [None; 4];
            }
            _ => {}
        }
        self.update_applied();
        Ok(())
    }

    /// CiA 301 PDO parameter rules. Communication: while the PDO is valid only bit 31
    /// may change, ids are 11-bit, transmission types 0..=240 and 254 / 255 (RPDO) or
    /// 252..=255 (TPDO). Mapping: only while the PDO is disabled (0x06010000), entries
    /// only while the count is 0 (0x06010000), entries must name mappable objects of
    /// their width (0x06040041), at most 8 entries / 64 bits (0x06040042).
    fn check_pdo_write(
        &self,
        (rx, comm, k): (bool, bool, usize),
        sub: u8,
        raw: u32,
    ) -> Result<(), SdoAbortCode> {
        let slots = if rx { &self.pdo.rpdo } else { &self.pdo.tpdo };
        let slot = slots.get(k).ok_or(SdoAbortCode::NO_OBJECT)?;
        let index = match (rx, comm) {
            (true, true) => o::RPDO_COMM_BASE,
            (true, false) => o::RPDO_MAPPING_BASE,
            (false, true) => o::TPDO_COMM_BASE,
            (false, false) => o::TPDO_MAPPING_BASE,
        } + k as u16;
        if comm {
            let ok = match sub {
                1 => {
                    let valid = raw & COB_ID_DISABLED == 0;
                    raw & COB_ID_RESERVED == 0
                        && !(slot.valid && valid && raw & 0x7FF != slot.cob_id)
                }
                2 => {
                    let t = raw as u8;
                    t <= 240 || t >= if rx { 254 } else { 252 }
                }
                // CiA 301: the inhibit time may only change while the PDO is invalid.
                3 if slot.valid => return Err(SdoAbortCode::UNSUPPORTED_ACCESS),
                _ => true,
            };
            return if ok {
                Ok(())
            } else {
                Err(SdoAbortCode::VALUE_RANGE)
            };
        }
        if slot.valid {
            return Err(SdoAbortCode::UNSUPPORTED_ACCESS);
        }
        if sub == 0 {
            if raw > u32::from(MAPPING_SLOTS) {
                return Err(SdoAbortCode::PDO_LENGTH);
            }
            let mut bits = 0u32;
            for s in 1..=raw as u8 {
                bits += u32::from(self.mappable(self.od.get(index, s), rx)?.bits.bits());
            }
            if bits > 64 {
                return Err(SdoAbortCode::PDO_LENGTH);
            }
        } else {
            if self.od.get(index, 0) != 0 {
                return Err(SdoAbortCode::UNSUPPORTED_ACCESS);
            }
            if raw != 0 {
                self.mappable(raw, rx)?;
            }
        }
        Ok(())
    }

    /// The mapping entry `raw` if it names an object mappable in this direction with
    /// the object's own width.
    fn mappable(&self, raw: u32, rx: bool) -> Result<PdoEntry, SdoAbortCode> {
        let e = PdoEntry::from_mapping_value(raw).map_err(|_| SdoAbortCode::NOT_MAPPABLE)?;
        let obj = self
            .od
            .entry(e.addr)
            .map_err(|_| SdoAbortCode::NOT_MAPPABLE)?;
        let dir_ok = if rx { obj.rx } else { obj.tx };
        if dir_ok && obj.ty.bits() == e.bits {
            Ok(e)
        } else {
            Err(SdoAbortCode::NOT_MAPPABLE)
        }
    }
}
