//! `[safety]` and `[ipc]`: fault detection and reaction, and what the daemon publishes.

use super::check::{int, name, positive, real, real_or, Result};
use super::raw::{RawIpc, RawSafety, StopMode};
use super::ConfigError;
use std::ops::Bound::{Excluded, Included};

/// `[safety]`, validated.
#[derive(Debug, Clone, PartialEq)]
pub struct SafetySettings {
    /// Consecutive cycles without an axis's feedback before the daemon stops the axes.
    pub feedback_missing_cycles: u32,
    /// The host declares a drive lost after this long without its heartbeat, ms.
    pub heartbeat_timeout_ms: u16,
    /// Period of the host's own heartbeat (producer), ms.
    pub host_heartbeat_ms: u16,
    /// Consumer heartbeat time written to each drive: it stops when the host's heartbeat
    /// is missing this long, ms.
    pub drive_watchdog_ms: u16,
    /// Largest believable change of a motor angle in one cycle, rad.
    pub max_position_jump_rad: f64,
    /// Overruns in a row that are a fault (OVERRUN_STORM).
    pub overrun_storm_cycles: u32,
    pub stop_mode: StopMode,
    /// Braking for `stop_mode = damping`, N*m*s/rad; None: each axis's hold damping.
    pub stop_damping_nm_s_per_rad: Option<f64>,
}

/// `[ipc]`, validated.
#[derive(Debug, Clone, PartialEq)]
pub struct IpcSettings {
    pub estimate_service: String,
    pub status_service: String,
    /// Status publication rate, Hz (at most the loop rate).
    pub status_rate_hz: f64,
}

fn ms(path: &str, v: Option<i64>, default: u16, fix: &str) -> Result<u16> {
    v.map_or(Ok(default), |v| {
        int(path, v, 1, 65_535, fix).map(|v| v as u16)
    })
}

pub fn safety(raw: &RawSafety, warnings: &mut Vec<String>) -> Result<SafetySettings> {
    let p = |k: &str| format!("safety.{k}");
    let feedback_missing_cycles = raw.feedback_missing_cycles.map_or(Ok(3), |v| {
        int(
            &p("feedback-missing-cycles"),
            v,
            1,
            100,
            "give how many cycles in a row may lack feedback before the axes stop",
        )
    })? as u32;
    let heartbeat_timeout_ms = ms(
        &p("heartbeat-timeout-ms"),
        raw.heartbeat_timeout_ms,
        100,
        "give the time without a drive heartbeat after which the drive counts as lost",
    )?;
    let host_heartbeat_ms = ms(
        &p("host-heartbeat-ms"),
        raw.host_heartbeat_ms,
        50,
        "give the period of the host's heartbeat in ms",
    )?;
    let drive_watchdog_ms = ms(
        &p("drive-watchdog-ms"),
        raw.drive_watchdog_ms,
        100,
        "give the consumer heartbeat time the drives get, in ms",
    )?;
    if drive_watchdog_ms <= host_heartbeat_ms {
        return Err(ConfigError::new(
            p("drive-watchdog-ms"),
            format!(
                "{drive_watchdog_ms} ms is not above safety.host-heartbeat-ms = {host_heartbeat_ms} ms: the drives would stop between two host heartbeats; \
                 allowed: drive-watchdog-ms > host-heartbeat-ms (2x or more recommended)"
            ),
        ));
    }
    if u32::from(drive_watchdog_ms) < 2 * u32::from(host_heartbeat_ms) {
        warnings.push(format!(
            "safety.drive-watchdog-ms = {drive_watchdog_ms} ms is less than twice safety.host-heartbeat-ms = {host_heartbeat_ms} ms: \
             one late host heartbeat stops the drives"
        ));
    }
    let max_position_jump_rad = real_or(
        &p("max-position-jump-rad"),
        raw.max_position_jump_rad,
        0.5,
        |path, v| {
            real(
                path,
                v,
                Excluded(0.0),
                Included(100.0),
                "rad",
                "give the largest believable motor-angle change per cycle",
            )
        },
    )?;
    let overrun_storm_cycles = raw.overrun_storm_cycles.map_or(Ok(20), |v| {
        int(
            &p("overrun-storm-cycles"),
            v,
            2,
            1_000_000,
            "give how many overrun cycles in a row make a fault (the loop has lost its timing)",
        )
    })? as u32;
    let stop_mode = raw.stop_mode.unwrap_or_default();
    let stop_damping_nm_s_per_rad = match (stop_mode, raw.stop_damping_nm_s_per_rad) {
        (StopMode::ZeroTorque, Some(_)) => {
            return Err(ConfigError::new(
                p("stop-damping-nm-s-per-rad"),
                "is set but safety.stop-mode = \"zero-torque\" never uses it; set stop-mode = \"damping\" or remove the key",
            ))
        }
        (_, v) => v
            .map(|v| positive(&p("stop-damping-nm-s-per-rad"), v, "N*m*s/rad", "give the braking K_D at the motor"))
            .transpose()?,
    };
    Ok(SafetySettings {
        feedback_missing_cycles,
        heartbeat_timeout_ms,
        host_heartbeat_ms,
        drive_watchdog_ms,
        max_position_jump_rad,
        overrun_storm_cycles,
        stop_mode,
        stop_damping_nm_s_per_rad,
    })
}

pub fn ipc(raw: &RawIpc, loop_rate_hz: u32) -> Result<IpcSettings> {
    let service = |key: &str, v: &Option<String>, default: &str| -> Result<String> {
        name(
            &format!("ipc.{key}"),
            v.as_deref().unwrap_or(default),
            "give a service name such as \"rtobd/estimate\"",
        )
    };
    let estimate_service = service("estimate-service", &raw.estimate_service, "rtobd/estimate")?;
    let status_service = service("status-service", &raw.status_service, "rtobd/status")?;
    if let Some(v) = &raw.event_service {
        return Err(ConfigError::new(
            "ipc.event-service",
            format!(
                "{v:?} is not a setting: the event service of each topic is its service's name \
                 plus \"/event\" (here {:?}), the name every reader derives; remove the key",
                crate::ipc::event_service_name(&estimate_service)
            ),
        ));
    }
    let event = crate::ipc::event_service_name;
    if status_service == estimate_service
        || status_service == event(&estimate_service)
        || estimate_service == event(&status_service)
    {
        return Err(ConfigError::new(
            "ipc.status-service",
            format!(
                "{status_service:?} collides with ipc.estimate-service {estimate_service:?} \
                 (or its event service, NAME/event); give each topic its own name"
            ),
        ));
    }
    let status_rate_hz = real_or("ipc.status-rate-hz", raw.status_rate_hz, 10.0, |path, v| {
        real(
            path,
            v,
            Excluded(0.0),
            Included(f64::from(loop_rate_hz)),
            "Hz",
            "status cannot be published faster than daemon.loop-rate-hz",
        )
    })?;
    Ok(IpcSettings {
        estimate_service,
        status_service,
        status_rate_hz,
    })
}
