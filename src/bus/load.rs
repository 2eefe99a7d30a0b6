//! Bus-load arithmetic (pure): worst-case frame lengths with bit stuffing, utilisation of
//! a cycle's traffic, and the verdict a configuration check needs.
//!
//! Classic frames run at the nominal bitrate throughout. A CAN FD frame with bit-rate
//! switch runs its arbitration phase (SOF to BRS, and CRC delimiter to the interframe
//! space) at the nominal bitrate and its data phase (ESI to the CRC sequence) at the data
//! bitrate, so the load adds times, not bits: a cycle's traffic takes
//! `nominal_bits / nominal_bitrate + data_phase_bits / data_bitrate` seconds.

use crate::drive::frame::fd_padded_len;

/// Frame format on the wire.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FrameFormat {
    /// Classic CAN, 11-bit identifier.
    ClassicStandard,
    /// Classic CAN, 29-bit identifier.
    ClassicExtended,
    /// CAN FD, 11-bit identifier (FBFF); `brs`: data phase at the data bitrate, else the
    /// whole frame at the nominal bitrate.
    FdStandard {
        /// Bit-rate switch.
        brs: bool,
    },
}

/// Worst-case length in bits of a classic frame with `data_len` bytes, including stuff
/// bits and the 3-bit interframe space. For an FD frame: the sum of both phases of
/// [`fd_frame_bits_worst_case`].
///
/// Unstuffed: 47 + 8n bits (11-bit id) or 67 + 8n (29-bit id). Stuffing covers SOF to the
/// CRC (34 + 8n, resp. 54 + 8n bits) and adds at most one bit per four after the first:
/// `floor((g + 8n - 1)/4)`. For 8 bytes and an 11-bit id: 111 + 24 = 135 bits.
pub fn frame_bits_worst_case(format: FrameFormat, data_len: u8) -> u32 {
    let n = u32::from(data_len.min(8));
    let (fixed, stuffed) = match format {
        FrameFormat::ClassicStandard => (47, 34),
        FrameFormat::ClassicExtended => (67, 54),
        FrameFormat::FdStandard { .. } => {
            let b = fd_frame_bits_worst_case(data_len);
            return b.arbitration_bits + b.data_phase_bits;
        }
    };
    fixed + 8 * n + (stuffed + 8 * n - 1) / 4
}

/// Worst-case bits of a CAN FD frame, by the phase they are sent in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FdFrameBits {
    /// Bits at the nominal bitrate: SOF to BRS with their stuff bits, CRC delimiter,
    /// ACK slot and delimiter, EOF and the interframe space.
    pub arbitration_bits: u32,
    /// Bits at the data bitrate (with BRS): ESI, DLC, data, their stuff bits, the stuff
    /// count and the CRC sequence with their fixed stuff bits.
    pub data_phase_bits: u32,
}

/// Worst-case bits of a CAN FD frame with an 11-bit identifier and `data_len` data bytes
/// (padded up to the next FD length, at most 64), per phase, including stuff bits and the
/// 3-bit interframe space.
///
/// Frame format of ISO 11898-1:2015, clause 10.4.2 (FD base frame format; the same as in
/// the Bosch CAN FD specification 1.0, 2012, section 3.1):
/// - arbitration phase, nominal bitrate: SOF 1, identifier 11, RRS 1, IDE 1, FDF 1, res 1,
///   BRS 1 (the switch happens at BRS's sample point) = 17 bits; and after the data
///   phase CRC delimiter 1 (the switch back happens at its sample point; counted here in
///   full), ACK slot 1, ACK delimiter 1, EOF 7, IFS 3 = 13 bits;
/// - data phase: ESI 1, DLC 4, data 8n, stuff count 4 (3-bit Gray-coded count + parity),
///   CRC sequence 17 bits for n <= 16, 21 bits for n > 16.
///
/// Stuffing (ISO 11898-1:2015, clause 10.5): dynamic stuffing from SOF to the end of the
/// data field, `L = 22 + 8n` bits, adds at most one bit per four after the first,
/// `floor((L - 1) / 4)` (the classic bound, Davis et al. 2007). Of those, at most 3 fall
/// in the arbitration phase (after its 5th, 9th and 13th bits; one after the 17th, BRS,
/// is already sent at the data bitrate), and this split is the slowest. The stuff count
/// and CRC sequence carry fixed stuff bits instead: one before the stuff count and one
/// after every 4 bits of stuff count + CRC, i.e. `1 + floor((4 + crc - 1) / 4)` = 6 for
/// CRC-17 and 7 for CRC-21 (the CRC field is then 4 + 17 + 6 + 1 = 28 or 4 + 21 + 7 + 1 =
/// 33 bits with its delimiter). The bound counts a fixed stuff bit that replaces a
/// dynamic one twice: at most one bit too many.
///
/// For 8 bytes: arbitration 17 + 3 + 13 = 33; data phase 5 + 64 + (21 - 3) + 4 + 17 + 6
/// = 114 bits. At 1 Mbit/s nominal and 5 Mbit/s data: 33 + 22.8 = 55.8 us.
pub fn fd_frame_bits_worst_case(data_len: u8) -> FdFrameBits {
    let n = u32::from(fd_padded_len(usize::from(data_len)).unwrap_or(64));
    const ARBITRATION: u32 = 17;
    const ARBITRATION_STUFF: u32 = 3;
    const TRAILER: u32 = 13;
    let dynamic_stuff = (ARBITRATION + 5 + 8 * n - 1) / 4;
    let crc = if n <= 16 { 17 } else { 21 };
    let fixed_stuff = 1 + (4 + crc - 1) / 4;
    FdFrameBits {
        arbitration_bits: ARBITRATION + ARBITRATION_STUFF + TRAILER,
        data_phase_bits: 5 + 8 * n + (dynamic_stuff - ARBITRATION_STUFF) + 4 + crc + fixed_stuff,
    }
}

/// Utilisation of a bus by a periodic set of frames.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BusLoad {
    /// Worst-case bits per cycle, both phases of FD frames included.
    pub bits_per_cycle: u32,
    /// Of those, the bits of FD data phases sent at the data bitrate (FD frames with BRS).
    pub data_phase_bits_per_cycle: u32,
    /// The cycle's worst-case bus time in nominal bit times: `bits_per_cycle` for classic
    /// traffic; data-phase bits count `nominal / data` bitrate each.
    pub bit_times_per_cycle: f64,
    /// Bits available per cycle at the nominal bitrate.
    pub capacity_bits_per_cycle: f64,
    /// `bit_times_per_cycle / capacity`, 0..; above 1 the traffic does not fit.
    pub utilisation: f64,
}

/// What a configuration check should do with a load.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LoadVerdict {
    Ok,
    /// Fits, but above the warning threshold: arbitration delays grow, retries may not fit.
    High {
        utilisation: f64,
        threshold: f64,
    },
}

/// The FD part of a load's description: empty without FD data phases.
fn fd_part(data_phase_bits: u32, bit_times: f64) -> String {
    if data_phase_bits == 0 {
        String::new()
    } else {
        format!(
            " ({data_phase_bits} of them in FD data phases at the data bitrate: {bit_times:.1} \
             nominal bit times)"
        )
    }
}

/// A load that cannot be run.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum BusLoadError {
    /// Bitrate or period not positive and finite.
    #[error("bitrate and cycle period must be positive")]
    BadArguments,
    /// The cycle's traffic needs more than the bus carries.
    #[error(
        "bus load {:.0} %: {bits_per_cycle} worst-case bits per cycle{} but the bus carries \
         {capacity_bits_per_cycle:.0}; lower the loop rate, raise the bitrate, or split the \
         axes over more buses",
        utilisation * 100.0,
        fd_part(*data_phase_bits_per_cycle, *bit_times_per_cycle)
    )]
    Exceeds {
        utilisation: f64,
        bits_per_cycle: u32,
        data_phase_bits_per_cycle: u32,
        bit_times_per_cycle: f64,
        capacity_bits_per_cycle: f64,
    },
}

impl BusLoad {
    /// Load of `frames` (format and data length of each frame sent or received in one
    /// cycle) at nominal bitrate `bitrate_bps` and FD data bitrate `data_bitrate_bps`
    /// (used by FD frames with BRS only) with cycle period `period_s`.
    pub fn of(
        frames: &[(FrameFormat, u8)],
        bitrate_bps: f64,
        data_bitrate_bps: f64,
        period_s: f64,
    ) -> Result<Self, BusLoadError> {
        let positive = |x: f64| x.is_finite() && x > 0.0;
        if !(positive(bitrate_bps) && positive(data_bitrate_bps) && positive(period_s)) {
            return Err(BusLoadError::BadArguments);
        }
        let (mut bits_per_cycle, mut data_phase_bits_per_cycle) = (0u32, 0u32);
        for &(format, n) in frames {
            bits_per_cycle += frame_bits_worst_case(format, n);
            if format == (FrameFormat::FdStandard { brs: true }) {
                data_phase_bits_per_cycle += fd_frame_bits_worst_case(n).data_phase_bits;
            }
        }
        let nominal_bits = bits_per_cycle - data_phase_bits_per_cycle;
        let bit_times_per_cycle = f64::from(nominal_bits)
            + f64::from(data_phase_bits_per_cycle) * bitrate_bps / data_bitrate_bps;
        let capacity_bits_per_cycle = bitrate_bps * period_s;
        Ok(Self {
            bits_per_cycle,
            data_phase_bits_per_cycle,
            bit_times_per_cycle,
            capacity_bits_per_cycle,
            utilisation: bit_times_per_cycle / capacity_bits_per_cycle,
        })
    }

    /// The FD part of the description (`" (N of them in FD data phases ...)"`), empty
    /// for classic traffic.
    pub fn fd_description(&self) -> String {
        fd_part(self.data_phase_bits_per_cycle, self.bit_times_per_cycle)
    }

    /// Refuse a load above 100 %, warn above `warn_threshold` (e.g. 0.7).
    pub fn verdict(&self, warn_threshold: f64) -> Result<LoadVerdict, BusLoadError> {
        if self.utilisation > 1.0 {
            Err(BusLoadError::Exceeds {
                utilisation: self.utilisation,
                bits_per_cycle: self.bits_per_cycle,
                data_phase_bits_per_cycle: self.data_phase_bits_per_cycle,
                bit_times_per_cycle: self.bit_times_per_cycle,
                capacity_bits_per_cycle: self.capacity_bits_per_cycle,
            })
        } else if self.utilisation > warn_threshold {
            Ok(LoadVerdict::High {
                utilisation: self.utilisation,
                threshold: warn_threshold,
            })
        } else {
            Ok(LoadVerdict::Ok)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use FrameFormat::*;

    #[test]
    fn worst_case_lengths_match_the_literature() {
        // Davis et al. (2007): 8-byte standard frame 135 bits, extended 160 bits.
        assert_eq!(frame_bits_worst_case(ClassicStandard, 8), 135);
        assert_eq!(frame_bits_worst_case(ClassicExtended, 8), 160);
        // 0 bytes: 47 + floor(33/4) = 55.
        assert_eq!(frame_bits_worst_case(ClassicStandard, 0), 55);
        // SYNC without counter (0 bytes) and a 2-byte heartbeat-sized frame: 47+16+12 = 75.
        assert_eq!(frame_bits_worst_case(ClassicStandard, 2), 75);
    }

    #[test]
    fn four_compact_cia402_axes_fit_1mbit_at_1khz() {
        // Compact mapping, per cycle: SYNC (0 B), per axis RPDO1 (4 B) and TPDO1 (8 B).
        // CiA 301 / ISO 11898 worst case, 11-bit id: 47 + 8n bits plus one stuff bit per
        // four of the 34 + 8n stuffed ones after the first, floor((33 + 8n)/4):
        // SYNC n=0: 47 + floor(33/4) = 47 + 8 = 55; RPDO n=4: 47 + 32 + floor(65/4) =
        // 79 + 16 = 95; TPDO n=8: 47 + 64 + floor(97/4) = 111 + 24 = 135.
        assert_eq!(
            [0, 4, 8].map(|n| frame_bits_worst_case(ClassicStandard, n)),
            [55, 95, 135]
        );
        let compact = |axes: usize| {
            let mut frames = vec![(ClassicStandard, 0)];
            for _ in 0..axes {
                frames.extend([(ClassicStandard, 4), (ClassicStandard, 8)]);
            }
            BusLoad::of(&frames, 1e6, 1e6, 1e-3).unwrap()
        };
        // 55 + 4*(95 + 135) = 55 + 920 = 975 bits of 1000 (1 Mbit/s * 1 ms).
        let four = compact(4);
        assert_eq!(four.bits_per_cycle, 975);
        assert_eq!(four.capacity_bits_per_cycle, 1000.0);
        assert!((four.utilisation - 0.975).abs() < 1e-12);
        assert_eq!(
            four.verdict(0.8),
            Ok(LoadVerdict::High {
                utilisation: 0.975,
                threshold: 0.8
            })
        );
        // A fifth axis: 55 + 5*230 = 1205 bits: refused.
        assert!(matches!(
            compact(5).verdict(0.8),
            Err(BusLoadError::Exceeds {
                bits_per_cycle: 1205,
                ..
            })
        ));
        // Four axes with the standard mapping (TPDO2 of 4 B, 95 bits, each):
        // 55 + 4*(95 + 135 + 95) = 1355 bits: refused.
        let mut standard = vec![(ClassicStandard, 0)];
        for _ in 0..4 {
            standard.extend([
                (ClassicStandard, 4),
                (ClassicStandard, 8),
                (ClassicStandard, 4),
            ]);
        }
        let load = BusLoad::of(&standard, 1e6, 1e6, 1e-3).unwrap();
        assert_eq!(load.bits_per_cycle, 1355);
        assert!(load.verdict(0.8).is_err());
    }

    #[test]
    fn cia402_pair_at_1khz_on_1mbit() {
        // Per cycle: SYNC (0 B), per axis RPDO1 (4 B), TPDO1 (8 B), TPDO2 (4 B); two axes.
        let mut frames = vec![(ClassicStandard, 0)];
        for _ in 0..2 {
            frames.extend([
                (ClassicStandard, 4),
                (ClassicStandard, 8),
                (ClassicStandard, 4),
            ]);
        }
        let load = BusLoad::of(&frames, 1e6, 1e6, 1e-3).unwrap();
        // 55 + 2*(95 + 135 + 95) = 705 bits of 1000.
        assert_eq!(load.bits_per_cycle, 705);
        assert!((load.utilisation - 0.705).abs() < 1e-12);
        assert_eq!(
            load.verdict(0.7),
            Ok(LoadVerdict::High {
                utilisation: 0.705,
                threshold: 0.7
            })
        );
        // At 2 kHz it no longer fits.
        let err = BusLoad::of(&frames, 1e6, 1e6, 5e-4)
            .unwrap()
            .verdict(0.7)
            .unwrap_err();
        assert!(matches!(
            err,
            BusLoadError::Exceeds {
                bits_per_cycle: 705,
                ..
            }
        ));
        assert!(err.to_string().starts_with("bus load 141 %"), "{err}");
        assert_eq!(
            BusLoad::of(&frames, 0.0, 1e6, 1e-3),
            Err(BusLoadError::BadArguments)
        );
    }

    #[test]
    fn fd_frame_lengths_by_phase_hand_computed() {
        // ISO 11898-1:2015 FBFF, see fd_frame_bits_worst_case: arbitration phase
        // 17 (SOF..BRS) + 3 stuff + 13 (CRC delimiter..IFS) = 33 bits for every length.
        // Data phase = 5 (ESI, DLC) + 8n + (floor((21 + 8n)/4) - 3) dynamic stuff
        // + 4 stuff count + CRC (17 | 21) + fixed stuff (6 | 7):
        // n=0:  5 +   0 + ( 5 - 3) + 4 + 17 + 6 =  34
        // n=8:  5 +  64 + (21 - 3) + 4 + 17 + 6 = 114
        // n=12: 5 +  96 + (29 - 3) + 4 + 17 + 6 = 154
        // n=16: 5 + 128 + (37 - 3) + 4 + 17 + 6 = 194
        // n=20: 5 + 160 + (45 - 3) + 4 + 21 + 7 = 239 (CRC-21 above 16 bytes)
        // n=64: 5 + 512 + (133 - 3) + 4 + 21 + 7 = 679
        let data: Vec<u32> = [0, 8, 12, 16, 20, 64]
            .iter()
            .map(|&n| {
                let b = fd_frame_bits_worst_case(n);
                assert_eq!(b.arbitration_bits, 33, "n = {n}");
                b.data_phase_bits
            })
            .collect();
        assert_eq!(data, [34, 114, 154, 194, 239, 679]);
        // 9 bytes are sent as 12 (padded), 65 and more as 64.
        assert_eq!(fd_frame_bits_worst_case(9), fd_frame_bits_worst_case(12));
        assert_eq!(fd_frame_bits_worst_case(200), fd_frame_bits_worst_case(64));
        // Both phases together: 8 bytes 33 + 114 = 147 bits, 64 bytes 33 + 679 = 712.
        let fd = FdStandard { brs: true };
        assert_eq!(frame_bits_worst_case(fd, 8), 147);
        assert_eq!(frame_bits_worst_case(FdStandard { brs: false }, 64), 712);
    }

    #[test]
    fn eight_damiao_fd_axes_fit_1mbit_5mbit_at_1khz_and_classic_ones_do_not() {
        // Per Damiao axis and cycle: command (8 B) and reply (8 B).
        let axes = |n: usize, f: FrameFormat| vec![(f, 8u8); 2 * n];
        let brs = FdStandard { brs: true };
        // FD with BRS at 1 Mbit/s / 5 Mbit/s: per frame 33 nominal bit times + 114 data
        // bits / 5 = 22.8: 55.8 us; 8 axes: 16 frames = 892.8 us of 1000 (OpenArm's 8
        // motors per bus at 1 kHz).
        let l = BusLoad::of(&axes(8, brs), 1e6, 5e6, 1e-3).unwrap();
        assert_eq!(
            (l.bits_per_cycle, l.data_phase_bits_per_cycle),
            (16 * 147, 16 * 114)
        );
        assert!((l.bit_times_per_cycle - 892.8).abs() < 1e-9, "{l:?}");
        assert!((l.utilisation - 0.8928).abs() < 1e-12);
        assert_eq!(
            l.fd_description(),
            " (1824 of them in FD data phases at the data bitrate: 892.8 nominal bit times)"
        );
        assert!(matches!(l.verdict(0.9), Ok(LoadVerdict::Ok)));
        // A ninth axis: 18 * 55.8 = 1004.4 us: refused.
        let e = BusLoad::of(&axes(9, brs), 1e6, 5e6, 1e-3)
            .unwrap()
            .verdict(0.9)
            .unwrap_err();
        assert_eq!(
            e.to_string(),
            "bus load 100 %: 2646 worst-case bits per cycle (2052 of them in FD data phases at \
             the data bitrate: 1004.4 nominal bit times) but the bus carries 1000; lower the \
             loop rate, raise the bitrate, or split the axes over more buses"
        );
        // FD without BRS: everything at 1 Mbit/s, 147 bits per frame: 3 axes 882 bits.
        let l = BusLoad::of(&axes(3, FdStandard { brs: false }), 1e6, 5e6, 1e-3).unwrap();
        assert_eq!((l.bits_per_cycle, l.data_phase_bits_per_cycle), (882, 0));
        assert_eq!(l.bit_times_per_cycle, 882.0);
        // The same 8 axes with classic frames: 16 * 135 = 2160 bits, 216 %: refused.
        let l = BusLoad::of(&axes(8, ClassicStandard), 1e6, 5e6, 1e-3).unwrap();
        assert_eq!((l.bits_per_cycle, l.bit_times_per_cycle), (2160, 2160.0));
        assert!(l.verdict(0.9).is_err());
        assert_eq!(
            BusLoad::of(&axes(1, brs), 1e6, 0.0, 1e-3),
            Err(BusLoadError::BadArguments)
        );
    }
}
