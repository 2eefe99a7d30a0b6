//! The simulated drive's object dictionary: a small fixed, sorted table of typed entries
//! with access rights and PDO mappability. Values are stored as raw little-endian bit
//! patterns in a `u32` (an `i16` of -1 is `0x0000_FFFF`); meaning lives in the drive.

use crate::drive::cia402::objects::{
    ABORT_CONNECTION_OPTION, COMM_CYCLE_PERIOD, CONSUMER_HEARTBEAT_TIME, CONTROLWORD,
    MODES_OF_OPERATION, MODES_OF_OPERATION_DISPLAY, POSITION_ACTUAL, PRODUCER_HEARTBEAT_TIME,
    QUICK_STOP_OPTION, RATED_TORQUE, RPDO_COMM_BASE, RPDO_MAPPING_BASE, STATUSWORD, TARGET_TORQUE,
    TORQUE_ACTUAL, TPDO_COMM_BASE, TPDO_MAPPING_BASE, VELOCITY_ACTUAL,
};
use crate::drive::cia402::pdo::{PdoBits, COB_ID_DISABLED};
use crate::drive::cia402::sdo::{ObjectAddr, SdoAbortCode, SdoData};
use crate::drive::cia402::NodeId;

/// 0x1000 device type.
pub const DEVICE_TYPE: u16 = 0x1000;
/// 0x1005 COB-ID SYNC (the drive consumes SYNC on 0x80).
pub const COB_ID_SYNC: u16 = 0x1005;
/// 0x1014 COB-ID EMCY (0x80 + node id).
pub const COB_ID_EMCY: u16 = 0x1014;
/// 0x1200 SDO server parameter.
pub const SDO_SERVER: u16 = 0x1200;
/// 0x60B2 torque offset, i16 per mille of rated torque, added to the target torque.
pub const TORQUE_OFFSET: u16 = 0x60B2;
/// 0x6502 supported drive modes, u32 bit field.
pub const SUPPORTED_DRIVE_MODES: u16 = 0x6502;
/// 0x6502 bit 9: cyclic synchronous torque mode, the only mode this drive has.
pub const SUPPORTS_CST: u32 = 1 << 9;
/// 0x1001 error register.
pub const ERROR_REGISTER: u16 = 0x1001;
/// 0x1018 identity.
pub const IDENTITY: u16 = 0x1018;
/// 0x2000 (manufacturer area) simulated fault injection, write-only u16 error code.
pub const FAULT_INJECTION: u16 = 0x2000;
/// 0x603F error code.
pub const ERROR_CODE: u16 = 0x603F;
/// 0x6072 max torque, per mille of rated.
pub const MAX_TORQUE: u16 = 0x6072;
/// CiA 402 device profile 402, servo drive (bits 16..23 = 0x02).
pub const DEVICE_TYPE_SERVO: u32 = 0x0002_0192;
/// Mapping entries per PDO (8 x 8 bits).
pub const MAPPING_SLOTS: u8 = 8;

/// A PDO's power-on configuration (COB-ID = function code + node id).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DefaultPdo {
    pub rx: bool,
    pub function_code: u32,
    pub valid: bool,
    pub transmission: u8,
    /// Mapping values, `index << 16 | subindex << 8 | bits`.
    pub entries: &'static [u32],
}

const fn pdo(
    rx: bool,
    function_code: u32,
    valid: bool,
    transmission: u8,
    entries: &'static [u32],
) -> DefaultPdo {
    DefaultPdo {
        rx,
        function_code,
        valid,
        transmission,
        entries,
    }
}

/// RPDO1..4 then TPDO1..4 at power-on (see [`ObjectDictionary::new`]).
pub const DEFAULT_PDOS: [DefaultPdo; 8] = [
    pdo(true, 0x200, true, 255, &[0x6040_0010, 0x6071_0010]),
    pdo(true, 0x300, true, 255, &[0x6040_0010, 0x6060_0008]),
    pdo(true, 0x400, false, 255, &[]),
    pdo(true, 0x500, false, 255, &[]),
    pdo(false, 0x180, true, 255, &[0x6041_0010, 0x6061_0008]),
    pdo(false, 0x280, true, 1, &[0x6064_0020, 0x6077_0010]),
    pdo(false, 0x380, false, 1, &[]),
    pdo(false, 0x480, false, 1, &[]),
];

const RPDO_NAMES: [[&str; 2]; 4] = [
    ["RPDO1 communication parameter", "RPDO1 mapping parameter"],
    ["RPDO2 communication parameter", "RPDO2 mapping parameter"],
    ["RPDO3 communication parameter", "RPDO3 mapping parameter"],
    ["RPDO4 communication parameter", "RPDO4 mapping parameter"],
];
const TPDO_NAMES: [[&str; 2]; 4] = [
    ["TPDO1 communication parameter", "TPDO1 mapping parameter"],
    ["TPDO2 communication parameter", "TPDO2 mapping parameter"],
    ["TPDO3 communication parameter", "TPDO3 mapping parameter"],
    ["TPDO4 communication parameter", "TPDO4 mapping parameter"],
];
const MAPPING_ENTRY_NAMES: [&str; 8] = [
    "Mapping entry 1",
    "Mapping entry 2",
    "Mapping entry 3",
    "Mapping entry 4",
    "Mapping entry 5",
    "Mapping entry 6",
    "Mapping entry 7",
    "Mapping entry 8",
];

/// Data type of an entry.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ObjType {
    U8,
    I8,
    U16,
    I16,
    U32,
    I32,
}

impl ObjType {
    pub const fn bits(self) -> PdoBits {
        match self {
            Self::U8 | Self::I8 => PdoBits::B8,
            Self::U16 | Self::I16 => PdoBits::B16,
            Self::U32 | Self::I32 => PdoBits::B32,
        }
    }

    /// The raw value as SDO data of this type's size.
    pub const fn to_sdo(self, raw: u32) -> SdoData {
        match self.bits() {
            PdoBits::B8 => SdoData::from_u8(raw as u8),
            PdoBits::B16 => SdoData::from_u16(raw as u16),
            PdoBits::B32 => SdoData::from_u32(raw),
        }
    }

    /// SDO data of exactly this size (or of unstated size) as a raw value.
    pub fn decode_sdo(self, data: &SdoData) -> Result<u32, SdoAbortCode> {
        let v = match self.bits() {
            PdoBits::B8 => data.as_u8().map(u32::from),
            PdoBits::B16 => data.as_u16().map(u32::from),
            PdoBits::B32 => data.as_u32(),
        };
        v.map_err(|_| SdoAbortCode::TYPE_MISMATCH)
    }

    /// Raw bits as a signed or unsigned number.
    pub const fn as_i64(self, raw: u32) -> i64 {
        match self {
            Self::U8 => raw as u8 as i64,
            Self::I8 => raw as u8 as i8 as i64,
            Self::U16 => raw as u16 as i64,
            Self::I16 => raw as u16 as i16 as i64,
            Self::U32 => raw as i64,
            Self::I32 => raw as i32 as i64,
        }
    }
}

/// Access right over SDO.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Access {
    Ro,
    Rw,
    Wo,
}

/// One entry. `rx` / `tx`: may be mapped into an RPDO / TPDO.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Entry {
    pub addr: ObjectAddr,
    /// Parameter name (the EDS's `ParameterName`; for sub 0 of a record, the record's).
    pub name: &'static str,
    pub ty: ObjType,
    pub access: Access,
    pub rx: bool,
    pub tx: bool,
    pub value: u32,
    pub default: u32,
}

/// Values the dictionary is built with (from the simulated drive's configuration).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct OdDefaults {
    pub node: NodeId,
    pub identity: [u32; 4],
    pub producer_heartbeat_ms: u16,
    pub rated_torque_mnm: u32,
    pub max_torque_per_mille: u16,
}

/// The object dictionary.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ObjectDictionary {
    entries: Vec<Entry>,
}

struct Builder(Vec<Entry>);

impl Builder {
    #[allow(clippy::too_many_arguments)]
    fn add(
        &mut self,
        index: u16,
        sub: u8,
        name: &'static str,
        ty: ObjType,
        access: Access,
        value: u32,
    ) -> &mut Self {
        self.0.push(Entry {
            addr: ObjectAddr::new(index, sub),
            name,
            ty,
            access,
            rx: false,
            tx: false,
            value,
            default: value,
        });
        self
    }

    /// Mark the last entry mappable.
    fn map(&mut self, rx: bool, tx: bool) -> &mut Self {
        if let Some(e) = self.0.last_mut() {
            e.rx = rx;
            e.tx = tx;
        }
        self
    }
}

impl ObjectDictionary {
    /// The table with its power-on defaults. The objects are those CiA 301 makes
    /// mandatory (device type, error register, identity, producer heartbeat) or
    /// conditional on what the drive does (SYNC and EMCY COB-IDs, SDO server, PDOs), and
    /// those CiA 402 makes mandatory for a drive with cyclic synchronous torque (error
    /// code, controlword, statusword, modes of operation and its display, supported drive
    /// modes, target torque, torque actual, rated torque), plus what a torque master
    /// reads or maps (position, velocity, max torque, torque offset, quick stop and
    /// abort connection option codes).
    ///
    /// Default PDO mapping ([`DEFAULT_PDOS`]): RPDO1 controlword + target torque and
    /// RPDO2 controlword + modes of operation, both acting on reception (type 255);
    /// TPDO1 statusword + modes of operation display, sent on change (type 255);
    /// TPDO2 position + torque actual at every SYNC (type 1). RPDO3/4 and TPDO3/4 are
    /// disabled and empty. No event timers: nothing is supervised until the master
    /// configures it.
    pub fn new(d: &OdDefaults) -> Self {
        use Access::{Ro, Rw, Wo};
        use ObjType::{I16, I32, I8, U16, U32, U8};
        let n = u32::from(d.node.get());
        let mut b = Builder(Vec::with_capacity(160));
        b.add(DEVICE_TYPE, 0, "Device type", U32, Ro, DEVICE_TYPE_SERVO);
        b.add(ERROR_REGISTER, 0, "Error register", U8, Ro, 0)
            .map(false, true);
        b.add(COB_ID_SYNC, 0, "COB-ID SYNC", U32, Ro, 0x80);
        b.add(
            COMM_CYCLE_PERIOD,
            0,
            "Communication cycle period",
            U32,
            Rw,
            0,
        );
        b.add(COB_ID_EMCY, 0, "COB-ID EMCY", U32, Ro, 0x80 + n);
        b.add(
            CONSUMER_HEARTBEAT_TIME,
            0,
            "Consumer heartbeat time",
            U8,
            Ro,
            1,
        );
        b.add(
            CONSUMER_HEARTBEAT_TIME,
            1,
            "Consumer heartbeat time 1",
            U32,
            Rw,
            0,
        );
        b.add(
            PRODUCER_HEARTBEAT_TIME,
            0,
            "Producer heartbeat time",
            U16,
            Rw,
            u32::from(d.producer_heartbeat_ms),
        );
        b.add(IDENTITY, 0, "Identity object", U8, Ro, 4);
        for ((sub, v), name) in (1u8..).zip(d.identity).zip([
            "Vendor-ID",
            "Product code",
            "Revision number",
            "Serial number",
        ]) {
            b.add(IDENTITY, sub, name, U32, Ro, v);
        }
        b.add(SDO_SERVER, 0, "SDO server parameter", U8, Ro, 2);
        b.add(SDO_SERVER, 1, "COB-ID client to server", U32, Ro, 0x600 + n);
        b.add(SDO_SERVER, 2, "COB-ID server to client", U32, Ro, 0x580 + n);
        for (i, p) in DEFAULT_PDOS.iter().enumerate() {
            let k = (i % 4) as u16;
            let (comm, map) = if p.rx {
                (RPDO_COMM_BASE + k, RPDO_MAPPING_BASE + k)
            } else {
                (TPDO_COMM_BASE + k, TPDO_MAPPING_BASE + k)
            };
            let cob = (p.function_code + n) | if p.valid { 0 } else { COB_ID_DISABLED };
            let names = if p.rx {
                RPDO_NAMES[k as usize]
            } else {
                TPDO_NAMES[k as usize]
            };
            b.add(comm, 0, names[0], U8, Ro, if p.rx { 5 } else { 6 });
            b.add(comm, 1, "COB-ID", U32, Rw, cob);
            b.add(
                comm,
                2,
                "Transmission type",
                U8,
                Rw,
                u32::from(p.transmission),
            );
            b.add(comm, 3, "Inhibit time", U16, Rw, 0);
            b.add(comm, 5, "Event timer", U16, Rw, 0);
            if !p.rx {
                b.add(comm, 6, "SYNC start value", U8, Rw, 0);
            }
            b.add(map, 0, names[1], U8, Rw, p.entries.len() as u32);
            for sub in 1..=MAPPING_SLOTS {
                let v = p.entries.get(usize::from(sub) - 1).copied().unwrap_or(0);
                b.add(
                    map,
                    sub,
                    MAPPING_ENTRY_NAMES[usize::from(sub) - 1],
                    U32,
                    Rw,
                    v,
                );
            }
        }
        b.add(
            FAULT_INJECTION,
            0,
            "Simulated fault (error code)",
            U16,
            Wo,
            0,
        );
        b.add(
            ABORT_CONNECTION_OPTION,
            0,
            "Abort connection option code",
            I16,
            Rw,
            1,
        );
        b.add(ERROR_CODE, 0, "Error code", U16, Ro, 0)
            .map(false, true);
        b.add(CONTROLWORD, 0, "Controlword", U16, Rw, 0)
            .map(true, true);
        b.add(STATUSWORD, 0, "Statusword", U16, Ro, 0)
            .map(false, true);
        b.add(QUICK_STOP_OPTION, 0, "Quick stop option code", I16, Rw, 2);
        b.add(MODES_OF_OPERATION, 0, "Modes of operation", I8, Rw, 0)
            .map(true, true);
        b.add(
            MODES_OF_OPERATION_DISPLAY,
            0,
            "Modes of operation display",
            I8,
            Ro,
            0,
        )
        .map(false, true);
        b.add(POSITION_ACTUAL, 0, "Position actual value", I32, Ro, 0)
            .map(false, true);
        b.add(VELOCITY_ACTUAL, 0, "Velocity actual value", I32, Ro, 0)
            .map(false, true);
        b.add(TARGET_TORQUE, 0, "Target torque", I16, Rw, 0)
            .map(true, true);
        b.add(
            MAX_TORQUE,
            0,
            "Max torque",
            U16,
            Rw,
            u32::from(d.max_torque_per_mille),
        )
        .map(true, true);
        b.add(
            RATED_TORQUE,
            0,
            "Motor rated torque",
            U32,
            Rw,
            d.rated_torque_mnm,
        );
        b.add(TORQUE_ACTUAL, 0, "Torque actual value", I16, Ro, 0)
            .map(false, true);
        b.add(TORQUE_OFFSET, 0, "Torque offset", I16, Rw, 0)
            .map(true, true);
        b.add(
            SUPPORTED_DRIVE_MODES,
            0,
            "Supported drive modes",
            U32,
            Ro,
            SUPPORTS_CST,
        );
        let mut entries = b.0;
        entries.sort_by_key(|e| e.addr);
        Self { entries }
    }

    /// Every entry, by index and subindex.
    pub fn entries(&self) -> &[Entry] {
        &self.entries
    }

    fn position(&self, addr: ObjectAddr) -> Result<usize, SdoAbortCode> {
        self.entries
            .binary_search_by_key(&addr, |e| e.addr)
            .map_err(|_| {
                if self.entries.iter().any(|e| e.addr.index == addr.index) {
                    SdoAbortCode::NO_SUBINDEX
                } else {
                    SdoAbortCode::NO_OBJECT
                }
            })
    }

    /// The entry at `addr`, or the abort for a missing object / subindex.
    pub fn entry(&self, addr: ObjectAddr) -> Result<&Entry, SdoAbortCode> {
        let i = self.position(addr)?;
        self.entries.get(i).ok_or(SdoAbortCode::NO_OBJECT)
    }

    /// Raw value of an existing entry; 0 for a missing one (internal reads of objects
    /// that are always in the table).
    pub fn get(&self, index: u16, sub: u8) -> u32 {
        self.entry(ObjectAddr::new(index, sub))
            .map_or(0, |e| e.value)
    }

    /// Store a raw value without any check (internal updates of live values).
    pub fn set(&mut self, index: u16, sub: u8, value: u32) {
        if let Ok(i) = self.position(ObjectAddr::new(index, sub)) {
            if let Some(e) = self.entries.get_mut(i) {
                e.value = value;
            }
        }
    }

    /// Restore the defaults of every entry whose index is in `range`.
    pub fn reset(&mut self, range: std::ops::RangeInclusive<u16>) {
        for e in self
            .entries
            .iter_mut()
            .filter(|e| range.contains(&e.addr.index))
        {
            e.value = e.default;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn od() -> ObjectDictionary {
        ObjectDictionary::new(&OdDefaults {
            node: NodeId::new(5).unwrap(),
            identity: [1, 2, 3, 4],
            producer_heartbeat_ms: 0,
            rated_torque_mnm: 316,
            max_torque_per_mille: 1000,
        })
    }

    #[test]
    fn lookup_distinguishes_missing_object_and_subindex() {
        let od = od();
        assert_eq!(
            od.entry(ObjectAddr::new(0x6041, 0)).unwrap().ty,
            ObjType::U16
        );
        assert_eq!(
            od.entry(ObjectAddr::new(0x6041, 1)),
            Err(SdoAbortCode::NO_SUBINDEX)
        );
        assert_eq!(
            od.entry(ObjectAddr::new(0x6042, 0)),
            Err(SdoAbortCode::NO_OBJECT)
        );
        // predefined connection set for node 5: RPDO1/2 and TPDO1/2 valid with their
        // default mappings, the others disabled and empty
        assert_eq!(od.get(0x1400, 1), 0x0000_0205);
        assert_eq!((od.get(0x1400, 2), od.get(0x1401, 2)), (255, 255));
        assert_eq!((od.get(0x1600, 0), od.get(0x1600, 2)), (2, 0x6071_0010));
        assert_eq!(
            (od.get(0x1601, 1), od.get(0x1601, 2)),
            (0x6040_0010, 0x6060_0008)
        );
        assert_eq!((od.get(0x1402, 1), od.get(0x1602, 0)), (0x8000_0405, 0));
        assert_eq!((od.get(0x1800, 1), od.get(0x1800, 2)), (0x185, 255));
        assert_eq!(
            (od.get(0x1A00, 1), od.get(0x1A00, 2)),
            (0x6041_0010, 0x6061_0008)
        );
        assert_eq!((od.get(0x1801, 1), od.get(0x1801, 2)), (0x285, 1));
        assert_eq!(
            (od.get(0x1A01, 1), od.get(0x1A01, 2)),
            (0x6064_0020, 0x6077_0010)
        );
        assert_eq!(od.get(0x1803, 1), 0x8000_0485);
        // no event timers: nothing supervised, no periodic TPDO
        assert!((0x1400..=0x1403)
            .chain(0x1800..=0x1803)
            .all(|i| od.get(i, 5) == 0));
        // sub 0 = highest sub-index; sub 4 (reserved) absent
        assert_eq!((od.get(0x1400, 0), od.get(0x1800, 0)), (5, 6));
        assert_eq!(
            od.entry(ObjectAddr::new(0x1800, 4)),
            Err(SdoAbortCode::NO_SUBINDEX)
        );
        assert_eq!(od.get(0x1018, 4), 4);
        // CiA 301 conditional objects and CiA 402 mandatory ones
        assert_eq!((od.get(0x1005, 0), od.get(0x1014, 0)), (0x80, 0x85));
        assert_eq!((od.get(0x1200, 1), od.get(0x1200, 2)), (0x605, 0x585));
        assert_eq!(od.get(0x6502, 0), 0x200, "cst only");
    }

    #[test]
    fn reset_restores_defaults_in_range_only() {
        let mut od = od();
        od.set(0x1017, 0, 100);
        od.set(0x6071, 0, 7);
        od.reset(0x1000..=0x1FFF);
        assert_eq!((od.get(0x1017, 0), od.get(0x6071, 0)), (0, 7));
    }

    #[test]
    fn typed_conversions() {
        assert_eq!(ObjType::I16.as_i64(0xFFFF), -1);
        assert_eq!(ObjType::I8.as_i64(0x0A), 10);
        assert_eq!(ObjType::U16.to_sdo(0x0237).bytes(), &[0x37, 0x02]);
        assert_eq!(
            ObjType::U32.decode_sdo(&SdoData::from_u16(1)),
            Err(SdoAbortCode::TYPE_MISMATCH)
        );
    }
}
