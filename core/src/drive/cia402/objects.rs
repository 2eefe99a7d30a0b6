//! Object dictionary indices (CiA 301 communication area, CiA 402 drive profile) and
//! the torque scaling of CiA 402 (per mille of rated torque).

/// 0x1006 communication cycle period, u32, microseconds (sub 0).
pub const COMM_CYCLE_PERIOD: u16 = 0x1006;
/// 0x1016 consumer heartbeat time, array of u32 (sub 1..): `node << 16 | time_ms`.
pub const CONSUMER_HEARTBEAT_TIME: u16 = 0x1016;
/// 0x1017 producer heartbeat time, u16, milliseconds (sub 0; 0 = off).
pub const PRODUCER_HEARTBEAT_TIME: u16 = 0x1017;
/// 0x1400 RPDO1 communication parameter (0x1400 + n for RPDO n+1).
pub const RPDO_COMM_BASE: u16 = 0x1400;
/// 0x1600 RPDO1 mapping parameter (0x1600 + n for RPDO n+1).
pub const RPDO_MAPPING_BASE: u16 = 0x1600;
/// 0x1800 TPDO1 communication parameter (0x1800 + n for TPDO n+1).
pub const TPDO_COMM_BASE: u16 = 0x1800;
/// 0x1A00 TPDO1 mapping parameter (0x1A00 + n for TPDO n+1).
pub const TPDO_MAPPING_BASE: u16 = 0x1A00;

/// 0x6007 abort connection option code, i16 (reaction to loss of the host: 0 none,
/// 1 fault signal, 2 disable voltage, 3 quick stop).
pub const ABORT_CONNECTION_OPTION: u16 = 0x6007;
/// 0x6040 controlword, u16.
pub const CONTROLWORD: u16 = 0x6040;
/// 0x6041 statusword, u16.
pub const STATUSWORD: u16 = 0x6041;
/// 0x605A quick stop option code, i16.
pub const QUICK_STOP_OPTION: u16 = 0x605A;
/// 0x6060 modes of operation, i8.
pub const MODES_OF_OPERATION: u16 = 0x6060;
/// 0x6061 modes of operation display, i8.
pub const MODES_OF_OPERATION_DISPLAY: u16 = 0x6061;
/// 0x6064 position actual value, i32, encoder increments.
pub const POSITION_ACTUAL: u16 = 0x6064;
/// 0x606C velocity actual value, i32, increments/s.
pub const VELOCITY_ACTUAL: u16 = 0x606C;
/// 0x6071 target torque, i16, per mille of rated torque.
pub const TARGET_TORQUE: u16 = 0x6071;
/// 0x6076 motor rated torque, u32, mN*m.
pub const RATED_TORQUE: u16 = 0x6076;
/// 0x6077 torque actual value, i16, per mille of rated torque.
pub const TORQUE_ACTUAL: u16 = 0x6077;

/// Value of 0x6060 for cyclic synchronous torque mode.
pub const MODE_CST: i8 = 10;

/// Why a torque could not be converted to per mille of rated torque.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum TorqueScaleError {
    /// The torque is NaN or infinite.
    #[error("torque is not finite")]
    NonFinite,
    /// The torque does not fit in i16 per mille (|value| > 32.767 x rated torque).
    #[error("torque exceeds the i16 per-mille range")]
    OutOfRange,
    /// Rated torque 0 mN*m: no scale.
    #[error("rated torque is 0 mN*m")]
    ZeroRatedTorque,
}

/// Exact real value of `torque_nm` in per mille of `rated_torque_mnm` (not rounded).
fn per_mille_exact(torque_nm: f64, rated_torque_mnm: u32) -> Result<f64, TorqueScaleError> {
    if !torque_nm.is_finite() {
        return Err(TorqueScaleError::NonFinite);
    }
    if rated_torque_mnm == 0 {
        return Err(TorqueScaleError::ZeroRatedTorque);
    }
    // N*m -> mN*m (x1000), divided by rated mN*m gives a fraction, x1000 -> per mille.
    Ok(torque_nm * 1.0e6 / f64::from(rated_torque_mnm))
}

/// N*m -> per mille of rated torque (`rated_torque_mnm` in mN*m, object 0x6076), rounded
/// to nearest. Strict: values outside i16 are an error.
pub fn torque_nm_to_per_mille(
    torque_nm: f64,
    rated_torque_mnm: u32,
) -> Result<i16, TorqueScaleError> {
    let pm = per_mille_exact(torque_nm, rated_torque_mnm)?.round();
    if pm < f64::from(i16::MIN) || pm > f64::from(i16::MAX) {
        return Err(TorqueScaleError::OutOfRange);
    }
    Ok(pm as i16)
}

/// N*m -> per mille, saturated to `+-limit_per_mille` (itself capped at 32767). NaN and
/// infinities are still an error: they are never a torque.
pub fn torque_nm_to_per_mille_saturating(
    torque_nm: f64,
    rated_torque_mnm: u32,
    limit_per_mille: u16,
) -> Result<i16, TorqueScaleError> {
    let lim = f64::from(limit_per_mille.min(i16::MAX as u16));
    let pm = per_mille_exact(torque_nm, rated_torque_mnm)?.round();
    Ok(pm.clamp(-lim, lim) as i16)
}

/// Per mille of rated torque -> N*m.
pub fn per_mille_to_torque_nm(per_mille: i16, rated_torque_mnm: u32) -> f64 {
    f64::from(per_mille) * f64::from(rated_torque_mnm) * 1.0e-6
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn strict_scaling_rounds_to_nearest() {
        // rated 2000 mN*m = 2 N*m: 1 N*m = 1/2 = 500 per mille.
        assert_eq!(torque_nm_to_per_mille(1.0, 2000), Ok(500));
        // -0.3 N*m / 2 N*m = -150 per mille.
        assert_eq!(torque_nm_to_per_mille(-0.3, 2000), Ok(-150));
        // 0.0011 N*m / 2 N*m = 0.55 per mille -> 1.
        assert_eq!(torque_nm_to_per_mille(0.0011, 2000), Ok(1));
        // i16::MAX per mille of 2 N*m = 65.534 N*m: fits; 65.536 N*m = 32768: does not.
        assert_eq!(torque_nm_to_per_mille(65.534, 2000), Ok(32767));
        assert_eq!(
            torque_nm_to_per_mille(65.536, 2000),
            Err(TorqueScaleError::OutOfRange)
        );
        assert_eq!(
            torque_nm_to_per_mille(-1.0e9, 2000),
            Err(TorqueScaleError::OutOfRange)
        );
    }

    #[test]
    fn strict_scaling_rejects_non_finite_and_zero_rating() {
        assert_eq!(
            torque_nm_to_per_mille(f64::NAN, 2000),
            Err(TorqueScaleError::NonFinite)
        );
        assert_eq!(
            torque_nm_to_per_mille(f64::INFINITY, 2000),
            Err(TorqueScaleError::NonFinite)
        );
        assert_eq!(
            torque_nm_to_per_mille(1.0, 0),
            Err(TorqueScaleError::ZeroRatedTorque)
        );
    }

    #[test]
    fn saturating_scaling_clamps_but_rejects_nan() {
        // 5 N*m of 2 N*m = 2500 per mille, limited to 1000.
        assert_eq!(torque_nm_to_per_mille_saturating(5.0, 2000, 1000), Ok(1000));
        assert_eq!(
            torque_nm_to_per_mille_saturating(-5.0, 2000, 1000),
            Ok(-1000)
        );
        assert_eq!(torque_nm_to_per_mille_saturating(0.5, 2000, 1000), Ok(250));
        // limit above i16 is capped at 32767.
        assert_eq!(
            torque_nm_to_per_mille_saturating(1.0e9, 2000, u16::MAX),
            Ok(32767)
        );
        assert_eq!(
            torque_nm_to_per_mille_saturating(f64::NAN, 2000, 1000),
            Err(TorqueScaleError::NonFinite)
        );
        assert_eq!(
            torque_nm_to_per_mille_saturating(f64::NEG_INFINITY, 2000, 1000),
            Err(TorqueScaleError::NonFinite)
        );
    }

    #[test]
    fn per_mille_back_to_nm() {
        // 500 per mille of 2000 mN*m = 1000 mN*m = 1 N*m.
        assert!((per_mille_to_torque_nm(500, 2000) - 1.0).abs() < 1e-12);
        assert!((per_mille_to_torque_nm(-150, 2000) + 0.3).abs() < 1e-12);
        for pm in [-32768i16, -1, 0, 1, 777, 32767] {
            let nm = per_mille_to_torque_nm(pm, 1234);
            assert_eq!(torque_nm_to_per_mille(nm, 1234), Ok(pm));
        }
    }
}
