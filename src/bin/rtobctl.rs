//! `rtobctl`: command the running rtobd over its control socket. Argument parsing and
//! one request/reply exchange; the protocol is `rtobd::daemon::control`.

use clap::{CommandFactory, Parser, Subcommand, ValueEnum};
use std::io::{Read, Write};
use std::os::unix::net::UnixStream;
use std::time::Duration;

/// Command the running rtobd over its control socket.
///
/// Exit status: 0 ok, 1 refused or error, 2 cannot reach the daemon.
#[derive(Debug, Parser)]
#[command(name = "rtobctl", version)]
struct Cli {
    #[command(flatten)]
    daemon: rtobd::cli::DaemonSocket,
    #[command(subcommand)]
    request: Request,
}

#[derive(Debug, Subcommand)]
enum Request {
    /// Mode, faults and each axis's estimates.
    Status,
    /// Loop statistics: overruns, missed feedback, send and receive failures, latencies.
    Stats,
    /// Switch mode (bumpless); refused while faulted.
    Mode {
        #[arg(value_enum)]
        mode: ModeArg,
    },
    /// Emergency stop: safe stop, drives disabled, fault latched.
    Estop,
    /// Clear a latched fault (refused while its cause persists); the drives re-enable in
    /// hold (gravity compensation and damping: a braked joint stays where it is).
    ClearFault,
    /// The clutch (a console's clutch pedal): `on` holds every bilateral pair (the slaves
    /// stay, the masters move freely under gravity compensation) so the operator can
    /// reposition the masters; `off` resumes with the new offset kept.
    Clutch {
        #[arg(value_enum)]
        state: OnOff,
    },
    /// Identification motion of one axis at a motor speed (identify mode), or `stop`.
    IdentifyVelocity {
        /// Axis name.
        axis: String,
        /// Motor rad/s, or `stop`.
        #[arg(value_name = "RAD_S|stop", allow_hyphen_values = true)]
        speed: String,
    },
    /// Block the daemon's real-time thread for MS ms (tests of the systemd watchdog;
    /// accepted only by a daemon started with RTOBD_DEBUG_COMMANDS=1).
    #[command(hide = true)]
    DebugStall { ms: u32 },
    /// Live view: each axis's position, velocity, DOB, RTOB and command with an RTOB
    /// history, mode and faults, loop timing, bus load, readers and losses. Reads the
    /// shared-memory topics (any user who can read them); q, Esc or Ctrl-C quits.
    Top {
        /// Estimate service [default: rtobd/estimate].
        #[arg(long, value_name = "NAME", default_value = rtobd::ipc::ESTIMATE_SERVICE)]
        service: String,
        /// Status service [default: rtobd/status].
        #[arg(long, value_name = "NAME", default_value = rtobd::ipc::STATUS_SERVICE)]
        status_service: String,
        /// Redraw interval, ms.
        #[arg(long, value_name = "MS", default_value_t = 250)]
        refresh_ms: u64,
    },
    /// Print a shell completion script.
    Completions {
        #[arg(value_name = "SHELL")]
        shell: clap_complete::Shell,
    },
}

#[derive(Debug, Clone, Copy, ValueEnum)]
enum OnOff {
    On,
    Off,
}

#[derive(Debug, Clone, Copy, ValueEnum)]
enum ModeArg {
    Idle,
    Hold,
    Bilateral,
    Identify,
}

/// The request line the daemon reads.
fn request_line(r: &Request) -> String {
    match r {
        Request::Status => "status".into(),
        Request::Stats => "stats".into(),
        Request::Mode { mode } => format!(
            "mode {}",
            mode.to_possible_value()
                .expect("no skipped values")
                .get_name()
        ),
        Request::Estop => "estop".into(),
        Request::ClearFault => "clear-fault".into(),
        Request::Clutch { state } => match state {
            OnOff::On => "clutch on".into(),
            OnOff::Off => "clutch off".into(),
        },
        Request::IdentifyVelocity { axis, speed } => format!("identify-velocity {axis} {speed}"),
        Request::DebugStall { ms } => format!("debug-stall {ms}"),
        Request::Completions { .. } | Request::Top { .. } => unreachable!("handled locally"),
    }
}

fn main() {
    let cli = Cli::parse();
    if let Request::Completions { shell } = cli.request {
        clap_complete::generate(
            shell,
            &mut Cli::command(),
            "rtobctl",
            &mut std::io::stdout(),
        );
        return;
    }
    if let Request::Top {
        service,
        status_service,
        refresh_ms,
    } = &cli.request
    {
        // Axis names from the daemon once it answers with them (tried for 30 s, off the
        // view's thread); the view works without them.
        let (names_tx, names_rx) = crossbeam_channel::bounded(1);
        let socket = cli.daemon.socket.clone();
        std::thread::spawn(move || {
            for _ in 0..30 {
                let names =
                    exchange(&socket, "status").map_or_else(|_| Vec::new(), |r| axis_names(&r));
                if !names.is_empty() {
                    let _ = names_tx.send(names);
                    return;
                }
                std::thread::sleep(Duration::from_secs(1));
            }
        });
        let refresh = Duration::from_millis((*refresh_ms).max(20));
        let ipc_dir = cli.daemon.ipc_dir();
        if let Err(e) = rtobd::monitor::run(&ipc_dir, service, status_service, names_rx, refresh) {
            eprintln!("rtobctl top: {e:#}");
            std::process::exit(1);
        }
        return;
    }
    let socket = cli.daemon.socket.display().to_string();
    let request = request_line(&cli.request);
    let reply = match exchange(&cli.daemon.socket, &request) {
        Ok(r) => r,
        Err(why) => {
            eprintln!("rtobctl: {why} (rtobd at {socket}; is it running? right --socket?)");
            std::process::exit(2);
        }
    };
    let ok = reply.starts_with("ok");
    let body = reply
        .strip_prefix("ok\n")
        .or_else(|| reply.strip_prefix("ok"))
        .unwrap_or(&reply);
    if ok {
        print!("{}", if body.is_empty() { "ok\n" } else { body });
    } else {
        eprint!("{reply}");
        std::process::exit(1);
    }
}

/// The axis names in a `status` reply ("axis NAME: ...").
fn axis_names(reply: &str) -> Vec<String> {
    reply
        .lines()
        .filter_map(|l| {
            l.strip_prefix("axis ")?
                .split_once(':')
                .map(|(n, _)| n.to_string())
        })
        .collect()
}

/// One request line, one reply; only to a daemon running as a trusted user (the kernel
/// names the socket's server: `SO_PEERCRED`), so a socket another user put in its place
/// never receives an e-stop that then "succeeds".
fn exchange(socket: &std::path::Path, request: &str) -> Result<String, String> {
    let trusted = rtobd::daemon::server::trusted_daemon_uids();
    let line = format!("{request}\n");
    let mut stream = UnixStream::connect(socket).map_err(|e| format!("cannot reach rtobd: {e}"))?;
    match rtobd::daemon::server::peer(&stream) {
        Some(c) if trusted.contains(&Some(c.uid)) => {}
        Some(c) => {
            return Err(format!(
                "the socket is served by uid {} (PID {}), which is not root, you or the \
                 `rtobd` user: not sending `{request}` to what may be a fake daemon",
                c.uid, c.pid
            ))
        }
        None => return Err("cannot tell who serves the socket (SO_PEERCRED failed)".into()),
    }
    // The daemon answers within its own deadlines (request 1 s, answer 2 s, reply 1 s);
    // a debug stall adds its length.
    let stall_ms = request
        .strip_prefix("debug-stall ")
        .and_then(|ms| ms.trim().parse::<u64>().ok())
        .unwrap_or(0);
    let _ = stream.set_read_timeout(Some(Duration::from_millis(5000 + stall_ms)));
    stream
        .write_all(line.as_bytes())
        .map_err(|e| format!("could not send the request ({e})"))?;
    let _ = stream.shutdown(std::net::Shutdown::Write);
    let mut reply = String::new();
    if stream.read_to_string(&mut reply).is_err() || reply.is_empty() {
        return Err("no reply from rtobd".into());
    }
    Ok(reply)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn requests_become_the_protocol_lines() {
        Cli::command().debug_assert();
        let line = |args: &[&str]| {
            let mut v = vec!["rtobctl"];
            v.extend_from_slice(args);
            request_line(&Cli::try_parse_from(v).unwrap().request)
        };
        assert_eq!(line(&["status"]), "status");
        assert_eq!(line(&["mode", "bilateral"]), "mode bilateral");
        assert_eq!(line(&["clear-fault"]), "clear-fault");
        assert_eq!(line(&["clutch", "on"]), "clutch on");
        assert_eq!(line(&["clutch", "off"]), "clutch off");
        assert_eq!(
            line(&["identify-velocity", "master", "-40"]),
            "identify-velocity master -40"
        );
        assert!(Cli::try_parse_from(["rtobctl", "mode", "fast"]).is_err());
        assert_eq!(
            axis_names("ok\nmode: hold\naxis master: position +0.1 rad\naxis slave: position 0\n"),
            ["master", "slave"]
        );
        assert!(Cli::try_parse_from(["rtobctl"]).is_err());
    }
}
