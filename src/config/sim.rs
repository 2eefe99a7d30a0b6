//! `[axis.sim]`: the simulated plant's true values and what acts on it from outside.
//!
//! Validated for every bus kind, so that a hardware file keeps a working simulation of
//! itself (switch `bus.kind` to "sim" to dry-run it) and a typo fails the same way.

use super::axis::protocol_name;
use super::check::{finite, int, join, non_negative, positive, real, real_or, required, Result};
use super::raw::{DisturbanceKind, RawDisturbance, RawFriction, RawHand, RawSim, RawWall};
use super::ConfigError;
use crate::drive::ProtocolKind;
use crate::model::FrictionParams;
use crate::sim::{Disturbance, Environment, Hand, Wall};
use crate::units::STANDARD_GRAVITY_M_S2;
use std::ops::Bound::{Excluded, Included};

/// `[axis.sim]`, validated.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimSettings {
    /// True rotor inertia relative to nominal, percent (the paper's dJ).
    pub inertia_variation_percent: f64,
    /// True torque constant relative to nominal, percent (the paper's dK_t).
    pub torque_constant_variation_percent: f64,
    /// Rotor viscous damping B_m, N*m*s/rad.
    pub motor_damping_nm_s_per_rad: f64,
    pub link_shaft_mass_kg: f64,
    pub link_load_mass_kg: f64,
    pub link_com_distance_m: f64,
    pub link_inertia_zz_kg_m2: f64,
    pub link_offset_rad: f64,
    pub gravity_m_s2: f64,
    /// True friction, motor side.
    pub friction: FrictionParams,
    pub quantise_encoder: bool,
    /// Current-loop time constant, s (0 = ideal current source).
    pub current_lag_s: f64,
    /// Longest RK4 substep of the joint's integration, s.
    pub substep_s: f64,
    pub current_noise_std_a: f64,
    pub initial_theta_rad: f64,
    pub seed: u64,
    pub environment: Environment,
    /// How the simulated drive itself behaves.
    pub drive: SimDriveSettings,
}

/// `[axis.sim]`'s drive keys: the simulated drive's own behaviour, as a drive's
/// parameters would set it (the host configures the rest over the bus).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SimDriveSettings {
    /// CiA 402: a holding brake, engaged outside Operation enabled (`holding-brake`,
    /// default true). MIT motors have none.
    pub holding_brake: bool,
    /// CiA 402: power-on or NMT reset to boot-up, us (`boot-time-ms`, default 0).
    pub boot_time_us: u64,
    /// CiA 402: heartbeat produced before the host configures one, ms (`heartbeat-ms`,
    /// default 0 = none).
    pub producer_heartbeat_ms: u16,
    /// CiA 402: SYNC watchdog once the host has set 0x1006, us (`watchdog-ms`, default
    /// `safety.drive-watchdog-ms`: a noisy host misses SYNCs by milliseconds, and 3
    /// periods would trip on it).
    pub sync_watchdog_us: u64,
    /// MIT: motor-mode command timeout, us (`command-timeout-ms`, default 50; 0 = none).
    pub command_timeout_us: u64,
}

/// A friction table (identified or true), motor side.
pub fn friction(path: &str, raw: &RawFriction) -> Result<FrictionParams> {
    let k = |key: &str| join(path, key);
    let coulomb_nm = non_negative(
        &k("coulomb-nm"),
        required(
            &k("coulomb-nm"),
            raw.coulomb_nm,
            "the Coulomb friction F_c in N*m",
        )?,
        "N*m",
        "give F_c >= 0",
    )?;
    let static_nm = real_or(&k("static-nm"), raw.static_nm, coulomb_nm, |p, v| {
        real(
            p,
            v,
            Included(coulomb_nm),
            Excluded(f64::INFINITY),
            "N*m",
            "breakaway friction is at least the Coulomb friction (leave it out to use coulomb-nm)",
        )
    })?;
    let nn = |key: &str, v: Option<f64>, unit: &str, fix: &str| {
        real_or(&k(key), v, 0.0, |p, v| non_negative(p, v, unit, fix))
    };
    Ok(FrictionParams {
        coulomb_nm,
        static_nm,
        stribeck_velocity_rad_s: nn(
            "stribeck-velocity-rad-s",
            raw.stribeck_velocity_rad_s,
            "rad/s",
            "give w_s >= 0 (0 disables the Stribeck term)",
        )?,
        viscous_nm_s_per_rad: nn(
            "viscous-nm-s-per-rad",
            raw.viscous_nm_s_per_rad,
            "N*m*s/rad",
            "give B_v >= 0",
        )?,
    })
}

/// Validate `[axis.sim]` (absent = defaults). `position_rad` is the axis's motor-side
/// position range, which the initial angle must lie in.
pub fn sim(
    path: &str,
    raw: Option<&RawSim>,
    default_seed: u64,
    position_rad: (f64, f64),
    protocol: ProtocolKind,
    drive_watchdog_ms: u16,
) -> Result<SimSettings> {
    let default = RawSim::default();
    let raw = raw.unwrap_or(&default);
    let k = |key: &str| join(path, key);
    let nn = |key: &str, v: Option<f64>, unit: &str| {
        real_or(&k(key), v, 0.0, |p, v| {
            non_negative(p, v, unit, "give a value >= 0")
        })
    };
    let percent = |key: &str, v: Option<f64>| {
        real_or(&k(key), v, 0.0, |p, v| {
            real(
                p,
                v,
                Excluded(-100.0),
                Included(1000.0),
                "%",
                "the true value must stay positive",
            )
        })
    };
    let initial_theta_rad = real_or(
        &k("initial-theta-rad"),
        raw.initial_theta_rad,
        0.0,
        |p, v| {
            real(
                p,
                v,
                Included(position_rad.0),
                Included(position_rad.1),
                "rad",
                "start the simulated joint inside the axis's position-min-rad..position-max-rad",
            )
        },
    )?;
    Ok(SimSettings {
        inertia_variation_percent: percent(
            "inertia-variation-percent",
            raw.inertia_variation_percent,
        )?,
        torque_constant_variation_percent: percent(
            "torque-constant-variation-percent",
            raw.torque_constant_variation_percent,
        )?,
        motor_damping_nm_s_per_rad: nn(
            "motor-damping-nm-s-per-rad",
            raw.motor_damping_nm_s_per_rad,
            "N*m*s/rad",
        )?,
        link_shaft_mass_kg: nn("link-shaft-mass-kg", raw.link_shaft_mass_kg, "kg")?,
        link_load_mass_kg: nn("link-load-mass-kg", raw.link_load_mass_kg, "kg")?,
        link_com_distance_m: nn("link-com-distance-m", raw.link_com_distance_m, "m")?,
        link_inertia_zz_kg_m2: nn("link-inertia-zz-kg-m2", raw.link_inertia_zz_kg_m2, "kg*m^2")?,
        link_offset_rad: real_or(&k("link-offset-rad"), raw.link_offset_rad, 0.0, |p, v| {
            finite(
                p,
                v,
                "rad",
                "give the link's angle to the horizontal at zero",
            )
        })?,
        gravity_m_s2: real_or(
            &k("gravity-m-s2"),
            raw.gravity_m_s2,
            STANDARD_GRAVITY_M_S2,
            |p, v| {
                non_negative(
                    p,
                    v,
                    "m/s^2",
                    "give g >= 0 (0 for a joint with a vertical axis)",
                )
            },
        )?,
        friction: raw
            .friction
            .as_ref()
            .map_or(Ok(FrictionParams::NONE), |f| friction(&k("friction"), f))?,
        quantise_encoder: raw.quantise_encoder.unwrap_or(true),
        current_lag_s: nn("current-lag-ms", raw.current_lag_ms, "ms")? * 1e-3,
        substep_s: real_or(&k("substep-us"), raw.substep_us, 10.0, |p, v| {
            real(
                p,
                v,
                Included(1.0),
                Included(1000.0),
                "us",
                "give the integration substep in us, 1 to 1000: about a tenth of the \
                 joint's fastest time constant (10 for the paper's joint, J = 2.5e-5 kg*m^2)",
            )
        })? / 1e6,
        current_noise_std_a: nn("current-noise-std-a", raw.current_noise_std_a, "A")?,
        initial_theta_rad,
        seed: raw.seed.map_or(Ok(default_seed), |v| {
            int(&k("seed"), v, 0, i64::MAX, "give any non-negative integer").map(|v| v as u64)
        })?,
        environment: Environment {
            disturbance: raw
                .disturbance
                .as_ref()
                .map_or(Ok(Disturbance::None), |d| disturbance(&k("disturbance"), d))?,
            wall: raw.wall.as_ref().map(|w| wall(&k("wall"), w)).transpose()?,
            hand: raw.hand.as_ref().map(|h| hand(&k("hand"), h)).transpose()?,
        },
        drive: drive(path, raw, protocol, drive_watchdog_ms)?,
    })
}

/// The simulated drive's own keys; those of the other protocol are refused.
fn drive(
    path: &str,
    raw: &RawSim,
    protocol: ProtocolKind,
    drive_watchdog_ms: u16,
) -> Result<SimDriveSettings> {
    let k = |key: &str| join(path, key);
    let cia402 = protocol == ProtocolKind::Cia402Cst;
    let only = |key: &str, given: bool, applies: bool, to: &str| -> Result<()> {
        if given && !applies {
            Err(ConfigError::new(
                k(key),
                format!(
                    "applies to {to} drives only, and this axis is protocol = \"{}\"; remove it",
                    protocol_name(protocol)
                ),
            ))
        } else {
            Ok(())
        }
    };
    only(
        "holding-brake",
        raw.holding_brake.is_some(),
        cia402,
        "CiA 402",
    )?;
    only(
        "boot-time-ms",
        raw.boot_time_ms.is_some(),
        cia402,
        "CiA 402",
    )?;
    only(
        "heartbeat-ms",
        raw.heartbeat_ms.is_some(),
        cia402,
        "CiA 402",
    )?;
    only("watchdog-ms", raw.watchdog_ms.is_some(), cia402, "CiA 402")?;
    only(
        "command-timeout-ms",
        raw.command_timeout_ms.is_some(),
        !cia402,
        "MIT",
    )?;
    let ms = |key: &str, v: Option<i64>, default: i64, lo: i64, hi: i64, fix: &str| {
        v.map_or(Ok(default), |v| int(&k(key), v, lo, hi, fix))
    };
    Ok(SimDriveSettings {
        holding_brake: cia402 && raw.holding_brake.unwrap_or(true),
        boot_time_us: ms(
            "boot-time-ms",
            raw.boot_time_ms,
            0,
            0,
            60_000,
            "give the drive's boot time in ms",
        )? as u64
            * 1000,
        producer_heartbeat_ms: ms(
            "heartbeat-ms",
            raw.heartbeat_ms,
            0,
            0,
            i64::from(u16::MAX),
            "give the period in ms (0: no heartbeat until the host configures one)",
        )? as u16,
        sync_watchdog_us: ms(
            "watchdog-ms",
            raw.watchdog_ms,
            i64::from(drive_watchdog_ms),
            1,
            60_000,
            "give the timeout in ms (leave it out for safety.drive-watchdog-ms)",
        )? as u64
            * 1000,
        command_timeout_us: ms(
            "command-timeout-ms",
            raw.command_timeout_ms,
            50,
            0,
            60_000,
            "give the timeout in ms (0: none)",
        )? as u64
            * 1000,
    })
}

fn disturbance(path: &str, raw: &RawDisturbance) -> Result<Disturbance> {
    let k = |key: &str| join(path, key);
    let kind = required(
        &k("kind"),
        raw.kind,
        "kind = \"none\", \"periodic\", \"supporting\" or \"opposing\"",
    )?;
    let name = |kind: DisturbanceKind| match kind {
        DisturbanceKind::None => "none",
        DisturbanceKind::Periodic => "periodic",
        DisturbanceKind::Supporting => "supporting",
        DisturbanceKind::Opposing => "opposing",
    };
    let refuse = |key: &str, given: bool| -> Result<()> {
        if given {
            Err(ConfigError::new(
                k(key),
                format!("does not apply to kind = \"{}\"; remove it", name(kind)),
            ))
        } else {
            Ok(())
        }
    };
    let amplitude = |fix: &str| {
        required(
            &k("amplitude-nm"),
            raw.amplitude_nm,
            "the disturbance amplitude in N*m at the motor",
        )
        .and_then(|v| non_negative(&k("amplitude-nm"), v, "N*m", fix))
    };
    let smoothing = || {
        real_or(
            &k("sign-smoothing-rad-s"),
            raw.sign_smoothing_rad_s,
            0.5,
            |p, v| positive(p, v, "rad/s", "give the tanh width of the velocity sign"),
        )
    };
    match kind {
        DisturbanceKind::None => {
            refuse("amplitude-nm", raw.amplitude_nm.is_some())?;
            refuse("frequency-hz", raw.frequency_hz.is_some())?;
            refuse("phase-rad", raw.phase_rad.is_some())?;
            refuse("sign-smoothing-rad-s", raw.sign_smoothing_rad_s.is_some())?;
            Ok(Disturbance::None)
        }
        DisturbanceKind::Periodic => {
            refuse("sign-smoothing-rad-s", raw.sign_smoothing_rad_s.is_some())?;
            Ok(Disturbance::Periodic {
                amplitude_nm: amplitude("give A >= 0 (the sign is set by phase-rad)")?,
                frequency_hz: non_negative(
                    &k("frequency-hz"),
                    required(&k("frequency-hz"), raw.frequency_hz, "the frequency in Hz")?,
                    "Hz",
                    "give f >= 0",
                )?,
                phase_rad: real_or(&k("phase-rad"), raw.phase_rad, 0.0, |p, v| {
                    finite(p, v, "rad", "give the phase in rad")
                })?,
            })
        }
        DisturbanceKind::Supporting | DisturbanceKind::Opposing => {
            refuse("frequency-hz", raw.frequency_hz.is_some())?;
            refuse("phase-rad", raw.phase_rad.is_some())?;
            let magnitude_nm =
                amplitude("give the magnitude A >= 0 (the kind sets the direction)")?;
            let sign_smoothing_rad_s = smoothing()?;
            Ok(if kind == DisturbanceKind::Supporting {
                Disturbance::Supporting {
                    magnitude_nm,
                    sign_smoothing_rad_s,
                }
            } else {
                Disturbance::Opposing {
                    magnitude_nm,
                    sign_smoothing_rad_s,
                }
            })
        }
    }
}

fn wall(path: &str, raw: &RawWall) -> Result<Wall> {
    let k = |key: &str| join(path, key);
    let angle = required(
        &k("angle-rad"),
        raw.angle_rad,
        "the contact angle at the link in rad",
    )?;
    let stiffness = required(
        &k("stiffness-nm-per-rad"),
        raw.stiffness_nm_per_rad,
        "the wall stiffness in N*m/rad at the link",
    )?;
    Ok(Wall {
        angle_rad: finite(&k("angle-rad"), angle, "rad", "give the contact angle")?,
        stiffness_nm_per_rad: positive(
            &k("stiffness-nm-per-rad"),
            stiffness,
            "N*m/rad",
            "a wall needs a stiffness > 0",
        )?,
        damping_nm_s_per_rad: real_or(
            &k("damping-nm-s-per-rad"),
            raw.damping_nm_s_per_rad,
            0.0,
            |p, v| non_negative(p, v, "N*m*s/rad", "give a damping >= 0"),
        )?,
    })
}

fn hand(path: &str, raw: &RawHand) -> Result<Hand> {
    let k = |key: &str| join(path, key);
    let amplitude = required(
        &k("amplitude-rad"),
        raw.amplitude_rad,
        "the hand's motion amplitude at the link in rad",
    )?;
    let frequency = required(
        &k("frequency-hz"),
        raw.frequency_hz,
        "the hand's motion frequency in Hz",
    )?;
    let stiffness = required(
        &k("stiffness-nm-per-rad"),
        raw.stiffness_nm_per_rad,
        "the hand's stiffness in N*m/rad at the link",
    )?;
    Ok(Hand {
        start_s: real_or(&k("start-s"), raw.start_s, 0.0, |p, v| {
            non_negative(
                p,
                v,
                "s",
                "give when the stroke starts, s of simulated time",
            )
        })?,
        amplitude_rad: finite(&k("amplitude-rad"), amplitude, "rad", "give the amplitude")?,
        frequency_hz: non_negative(&k("frequency-hz"), frequency, "Hz", "give f >= 0")?,
        offset_rad: real_or(&k("offset-rad"), raw.offset_rad, 0.0, |p, v| {
            finite(p, v, "rad", "give the centre of the motion")
        })?,
        stiffness_nm_per_rad: positive(
            &k("stiffness-nm-per-rad"),
            stiffness,
            "N*m/rad",
            "a hand that moves the link needs a stiffness > 0",
        )?,
        damping_nm_s_per_rad: real_or(
            &k("damping-nm-s-per-rad"),
            raw.damping_nm_s_per_rad,
            0.0,
            |p, v| non_negative(p, v, "N*m*s/rad", "give a damping >= 0"),
        )?,
    })
}
