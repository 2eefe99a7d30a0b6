//! The control-socket protocol (pure): one request line per connection, one reply.
//!
//! A Unix socket rather than iceoryx2 request-response: the kernel tells the daemon who
//! is asking (`SO_PEERCRED`), so "only the configured user or group may command the robot"
//! is enforced by the OS, and file permissions on the socket add a second gate.
//!
//! Requests: `status`, `stats`, `mode idle|hold|bilateral|identify`, `estop`,
//! `clear-fault`, `clutch on|off`, `identify-velocity AXIS RAD_PER_S|stop`. Replies start with `ok`,
//! `refused: <why>` or `error: <why>`; status and stats add lines after `ok`.

use crate::rt::{Command, Mode};

/// A parsed request.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Request {
    Status,
    Stats,
    /// A command for the real-time thread.
    Command(Command),
}

/// Why a request line is not understood (the text goes back to the client).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RequestParseError(pub String);

/// What a command may ask of one axis (from its configuration).
#[derive(Debug, Clone, PartialEq)]
pub struct AxisCommandLimits {
    pub name: String,
    /// `velocity-limit-rad-s`: an identification speed must stay below it.
    pub velocity_limit_rad_s: f64,
}

/// Longest `debug-stall`, ms (longer than any watchdog it exists to test).
pub const MAX_DEBUG_STALL_MS: u32 = 10_000;

/// Parse one request line against the configured axes (index = axis number).
pub fn parse_request(line: &str, axes: &[AxisCommandLimits]) -> Result<Request, RequestParseError> {
    let words: Vec<&str> = line.split_whitespace().collect();
    let bad = |m: &str| Err(RequestParseError(m.to_string()));
    match words.as_slice() {
        ["status"] => Ok(Request::Status),
        ["stats"] => Ok(Request::Stats),
        ["estop"] => Ok(Request::Command(Command::EStop)),
        ["clear-fault"] => Ok(Request::Command(Command::ClearFault)),
        ["clutch", state] => match *state {
            "on" => Ok(Request::Command(Command::Clutch(true))),
            "off" => Ok(Request::Command(Command::Clutch(false))),
            other => bad(&format!("unknown clutch state `{other}`; use on or off")),
        },
        ["mode", m] => match *m {
            "idle" => Ok(Request::Command(Command::SetMode(Mode::Idle))),
            "hold" => Ok(Request::Command(Command::SetMode(Mode::Hold))),
            "bilateral" => Ok(Request::Command(Command::SetMode(Mode::Bilateral))),
            "identify" => Ok(Request::Command(Command::SetMode(Mode::Identify))),
            other => bad(&format!("unknown mode `{other}`; use idle, hold, bilateral or identify")),
        },
        ["identify-velocity", name, v] => {
            let Some(axis) = axes.iter().position(|a| a.name == *name) else {
                return bad(&format!("no axis named `{name}`"));
            };
            let limit = axes[axis].velocity_limit_rad_s;
            let omega_rad_s = if *v == "stop" {
                None
            } else {
                match v.parse::<f64>() {
                    Ok(x) if x.is_finite() && x.abs() < limit => Some(x),
                    Ok(x) if x.is_finite() => {
                        return bad(&format!(
                            "{v} rad/s is not below {name}'s velocity limit {limit} rad/s \
                             (velocity-limit-rad-s); nothing was run"
                        ))
                    }
                    _ => return bad(&format!("`{v}` is not a velocity in rad/s (or `stop`)")),
                }
            };
            Ok(Request::Command(Command::IdentifyVelocity { axis, omega_rad_s }))
        }
        ["debug-stall", ms] => match ms.parse::<u32>() {
            Ok(ms) if ms <= MAX_DEBUG_STALL_MS => Ok(Request::Command(Command::DebugStall { ms })),
            _ => bad(&format!(
                "`{ms}` is not a whole number of milliseconds up to {MAX_DEBUG_STALL_MS}"
            )),
        },
        [] => bad("empty request"),
        [w, ..] => bad(&format!(
            "unknown request `{w}`; use status, stats, mode <idle|hold|bilateral|identify>, estop, clear-fault, clutch <on|off>, identify-velocity <axis> <rad/s|stop>"
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn axes() -> Vec<AxisCommandLimits> {
        ["master", "slave"]
            .iter()
            .map(|n| AxisCommandLimits {
                name: n.to_string(),
                velocity_limit_rad_s: 300.0,
            })
            .collect()
    }

    #[test]
    fn requests_parse() {
        assert_eq!(parse_request("status", &axes()), Ok(Request::Status));
        assert_eq!(
            parse_request(" mode  hold \n", &axes()),
            Ok(Request::Command(Command::SetMode(Mode::Hold)))
        );
        assert_eq!(
            parse_request("estop", &axes()),
            Ok(Request::Command(Command::EStop))
        );
        assert_eq!(
            parse_request("identify-velocity slave -12.5", &axes()),
            Ok(Request::Command(Command::IdentifyVelocity {
                axis: 1,
                omega_rad_s: Some(-12.5)
            }))
        );
        assert_eq!(
            parse_request("clutch on", &axes()),
            Ok(Request::Command(Command::Clutch(true)))
        );
        assert_eq!(
            parse_request("clutch off", &axes()),
            Ok(Request::Command(Command::Clutch(false)))
        );
        assert_eq!(
            parse_request("identify-velocity master stop", &axes()),
            Ok(Request::Command(Command::IdentifyVelocity {
                axis: 0,
                omega_rad_s: None
            }))
        );
    }

    #[test]
    fn bad_requests_say_why() {
        assert_eq!(
            parse_request("mode fast", &axes()).unwrap_err().0,
            "unknown mode `fast`; use idle, hold, bilateral or identify"
        );
        assert!(parse_request("fly", &axes())
            .unwrap_err()
            .0
            .starts_with("unknown request `fly`"));
        assert_eq!(
            parse_request("identify-velocity elbow 1", &axes())
                .unwrap_err()
                .0,
            "no axis named `elbow`"
        );
        assert!(parse_request("identify-velocity master nan", &axes()).is_err());
        assert_eq!(parse_request("", &axes()).unwrap_err().0, "empty request");
        assert_eq!(
            parse_request("clutch maybe", &axes()).unwrap_err().0,
            "unknown clutch state `maybe`; use on or off"
        );
        // Commanded values stay inside the configured limits.
        assert_eq!(
            parse_request("identify-velocity master 1e308", &axes())
                .unwrap_err()
                .0,
            "1e308 rad/s is not below master's velocity limit 300 rad/s \
             (velocity-limit-rad-s); nothing was run"
        );
        assert!(parse_request("identify-velocity master -300", &axes()).is_err());
        assert!(parse_request("identify-velocity master -299.5", &axes()).is_ok());
        assert!(parse_request("debug-stall 10001", &axes()).is_err());
        assert!(parse_request("debug-stall 10000", &axes()).is_ok());
    }
}
