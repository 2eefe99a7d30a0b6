//! Bus-load arithmetic (pure): worst-case frame lengths with bit stuffing, utilisation of
//! a cycle's traffic, and the verdict a configuration check needs.

/// Frame format on the wire.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FrameFormat {
    /// Classic CAN, 11-bit identifier.
    ClassicStandard,
    /// Classic CAN, 29-bit identifier.
    ClassicExtended,
}

/// Worst-case length in bits of a classic frame with `data_len` bytes, including stuff
/// bits and the 3-bit interframe space.
///
/// Unstuffed: 47 + 8n bits (11-bit id) or 67 + 8n (29-bit id). Stuffing covers SOF to the
/// CRC (34 + 8n, resp. 54 + 8n bits) and adds at most one bit per four after the first:
/// `floor((g + 8n - 1)/4)`. For 8 bytes and an 11-bit id: 111 + 24 = 135 bits.
pub fn frame_bits_worst_case(format: FrameFormat, data_len: u8) -> u32 {
    let n = u32::from(data_len.min(8));
    let (fixed, stuffed) = match format {
        FrameFormat::ClassicStandard => (47, 34),
        FrameFormat::ClassicExtended => (67, 54),
    };
    fixed + 8 * n + (stuffed + 8 * n - 1) / 4
}

/// Utilisation of a bus by a periodic set of frames.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BusLoad {
    /// Worst-case bits per cycle.
    pub bits_per_cycle: u32,
    /// Bits available per cycle at the bitrate.
    pub capacity_bits_per_cycle: f64,
    /// `bits_per_cycle / capacity`, 0..; above 1 the traffic does not fit.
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

/// A load that cannot be run.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum BusLoadError {
    /// Bitrate or period not positive and finite.
    #[error("bitrate and cycle period must be positive")]
    BadArguments,
    /// The cycle's traffic needs more than the bus carries.
    #[error(
        "bus load {:.0} %: {bits_per_cycle} worst-case bits per cycle but the bus carries \
         {capacity_bits_per_cycle:.0}; lower the loop rate, raise the bitrate, or split the \
         axes over more buses",
        utilisation * 100.0
    )]
    Exceeds {
        utilisation: f64,
        bits_per_cycle: u32,
        capacity_bits_per_cycle: f64,
    },
}

impl BusLoad {
    /// Load of `frames` (format and data length of each frame sent or received in one
    /// cycle) at `bitrate_bps` with cycle period `period_s`.
    pub fn of(
        frames: &[(FrameFormat, u8)],
        bitrate_bps: f64,
        period_s: f64,
    ) -> Result<Self, BusLoadError> {
        if !(bitrate_bps.is_finite() && bitrate_bps > 0.0 && period_s.is_finite() && period_s > 0.0)
        {
            return Err(BusLoadError::BadArguments);
        }
        let bits_per_cycle: u32 = frames
            .iter()
            .map(|&(f, n)| frame_bits_worst_case(f, n))
            .sum();
        let capacity_bits_per_cycle = bitrate_bps * period_s;
        Ok(Self {
            bits_per_cycle,
            capacity_bits_per_cycle,
            utilisation: f64::from(bits_per_cycle) / capacity_bits_per_cycle,
        })
    }

    /// Refuse a load above 100 %, warn above `warn_threshold` (e.g. 0.7).
    pub fn verdict(&self, warn_threshold: f64) -> Result<LoadVerdict, BusLoadError> {
        if self.utilisation > 1.0 {
            Err(BusLoadError::Exceeds {
                utilisation: self.utilisation,
                bits_per_cycle: self.bits_per_cycle,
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
            BusLoad::of(&frames, 1e6, 1e-3).unwrap()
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
        let load = BusLoad::of(&standard, 1e6, 1e-3).unwrap();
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
        let load = BusLoad::of(&frames, 1e6, 1e-3).unwrap();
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
        let err = BusLoad::of(&frames, 1e6, 5e-4)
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
            BusLoad::of(&frames, 0.0, 1e-3),
            Err(BusLoadError::BadArguments)
        );
    }
}
