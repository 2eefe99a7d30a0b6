//! Unit conversions, in one place. Internally everything is SI: rad, rad/s, N*m, A,
//! kg*m^2, s. Cut-off frequencies are stored in rad/s; `_hz` values are converted here.

use std::f64::consts::TAU;

/// Standard gravity, m/s^2.
pub const STANDARD_GRAVITY_M_S2: f64 = 9.80665;

/// kg*cm^2 -> kg*m^2.
pub const fn kg_cm2_to_kg_m2(v: f64) -> f64 {
    v * 1.0e-4
}

/// N*cm/A -> N*m/A.
pub const fn n_cm_per_a_to_n_m_per_a(v: f64) -> f64 {
    v * 1.0e-2
}

/// Hz -> rad/s.
pub fn hz_to_rad_s(f_hz: f64) -> f64 {
    f_hz * TAU
}

/// rad/s -> Hz.
pub fn rad_s_to_hz(w_rad_s: f64) -> f64 {
    w_rad_s / TAU
}

/// Encoder pulses per revolution -> radians per pulse.
pub fn rad_per_pulse(pulses_per_rev: u32) -> f64 {
    TAU / f64::from(pulses_per_rev)
}

/// Nyquist frequency of sampling period `period_s`, in rad/s (`pi / T`).
pub fn nyquist_rad_s(period_s: f64) -> f64 {
    std::f64::consts::PI / period_s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_units_convert_to_si() {
        assert!((kg_cm2_to_kg_m2(0.2) - 2.0e-5).abs() < 1e-20);
        assert!((n_cm_per_a_to_n_m_per_a(24.0) - 0.24).abs() < 1e-15);
        assert!((hz_to_rad_s(1000.0) - 6283.185307179586).abs() < 1e-9);
        assert!((rad_s_to_hz(hz_to_rad_s(30.0)) - 30.0).abs() < 1e-12);
        assert!((rad_per_pulse(1_003_846) - 6.259_112_759_5e-6).abs() < 1e-15);
        assert!((nyquist_rad_s(1e-3) - 3141.592653589793).abs() < 1e-9);
    }
}
