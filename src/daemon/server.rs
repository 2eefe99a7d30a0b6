//! The control socket (not real time): `rtobctl` connects, sends one request line, reads
//! the reply. Only root, the daemon's own user, or members of `command-group` may command;
//! the kernel names the peer (`SO_PEERCRED`).

use super::telemetry::{StatusSnapshot, TelemetryCounters};
use crate::daemon::control::{parse_request, Request};
use crate::rt::{describe_faults, Command, CommandRefusal};
use crossbeam_channel::{bounded, Receiver, Sender};
use std::io::{BufRead, BufReader, Write};
use std::os::fd::AsRawFd;
use std::os::unix::fs::PermissionsExt;
use std::os::unix::net::{UnixListener, UnixStream};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::Duration;

/// The latest status, shared between the main thread (writer) and the server (reader).
pub struct SharedStatus {
    names: Vec<String>,
    latest: Mutex<Option<StatusSnapshot>>,
    telemetry: Arc<TelemetryCounters>,
}

impl SharedStatus {
    pub fn new(names: Vec<String>, telemetry: Arc<TelemetryCounters>) -> Self {
        Self {
            names,
            latest: Mutex::new(None),
            telemetry,
        }
    }

    pub fn update(&self, s: StatusSnapshot) {
        if let Ok(mut l) = self.latest.lock() {
            *l = Some(s);
        }
    }

    fn status_text(&self) -> String {
        let Some(s) = self.latest.lock().ok().and_then(|l| *l) else {
            return "ok\nstarting: no status yet\n".into();
        };
        let mut t = format!(
            "ok\nmode: {}\nfaults: {}\ncycle: {}\n",
            s.mode.name(),
            describe_faults(s.fault_flags),
            s.cycle
        );
        for (i, a) in s.axes.iter().take(s.axis_count).enumerate() {
            t.push_str(&format!(
                "axis {}: position {:+.4} rad, velocity {:+.3} rad/s, DOB {:+.5} N*m, RTOB {:+.5} N*m, command {:+.5} N*m\n",
                self.names.get(i).map_or("?", String::as_str),
                a.estimate.theta_rad,
                a.estimate.omega_rad_s,
                a.estimate.dob_nm,
                a.estimate.rtob_nm,
                a.torque_nm
            ));
        }
        t
    }

    fn stats_text(&self) -> String {
        let Some(s) = self.latest.lock().ok().and_then(|l| *l) else {
            return "ok\nstarting: no statistics yet\n".into();
        };
        let us = |ns: u64| ns as f64 / 1000.0;
        let t = self.telemetry.read();
        let mut text = format!(
            "ok\ncycles: {}\noverruns: {} ({} periods skipped)\nmissed feedback: {}\nsend failures: {}\nreceive failures: {}\nsaturated commands: {}\n\
             dropped events: {}\ndropped status: {}\nwake-up latency us: p50 {:.0} p90 {:.0} p99 {:.0} max {:.0}\n\
             compute time us: p50 {:.1} p99 {:.1} max {:.1}\n",
            s.cycle,
            s.overruns,
            s.skipped_periods,
            s.missed_feedback,
            s.send_failures,
            s.receive_failures,
            s.saturated_commands,
            s.dropped_events,
            s.dropped_status,
            us(s.wakeup_ns[0]),
            us(s.wakeup_ns[1]),
            us(s.wakeup_ns[2]),
            us(s.wakeup_ns[3]),
            us(s.compute_ns[0]),
            us(s.compute_ns[1]),
            us(s.compute_ns[2]),
        );
        text.push_str(&format!(
            "estimates published: {} to {} readers\n\
             estimates not queued (publisher thread behind): {}\n\
             status samples not queued: {}\n\
             samples lost in iceoryx2 (loan or send failed): {}\n\
             reader wake-ups failed: {}\n\
             reader misses (full reader buffers): {}\n\
             dead readers removed: {}\n",
            t.estimates_published,
            t.estimate_readers,
            t.estimates_not_queued,
            t.statuses_not_queued,
            t.publish_failures,
            t.notify_failures,
            t.reader_misses,
            t.dead_readers_removed,
        ));
        text
    }
}

pub struct ControlServer {
    path: PathBuf,
    stop: Arc<AtomicBool>,
    replies: Sender<(Command, Result<(), CommandRefusal>)>,
    thread: Option<JoinHandle<()>>,
}

fn group_id(name: &str) -> Option<u32> {
    let c = std::ffi::CString::new(name).ok()?;
    // SAFETY: getgrnam returns a pointer to static storage or null; read gid at once.
    let g = unsafe { libc::getgrnam(c.as_ptr()) };
    (!g.is_null()).then(|| unsafe { (*g).gr_gid })
}

fn peer(stream: &UnixStream) -> Option<libc::ucred> {
    let mut cred = libc::ucred {
        pid: 0,
        uid: 0,
        gid: 0,
    };
    let mut len = std::mem::size_of::<libc::ucred>() as libc::socklen_t;
    // SAFETY: valid fd, buffer and length for SO_PEERCRED.
    let rc = unsafe {
        libc::getsockopt(
            stream.as_raw_fd(),
            libc::SOL_SOCKET,
            libc::SO_PEERCRED,
            &mut cred as *mut _ as *mut libc::c_void,
            &mut len,
        )
    };
    (rc == 0).then_some(cred)
}

fn peer_in_group(cred: &libc::ucred, gid: u32) -> bool {
    if cred.gid == gid {
        return true;
    }
    std::fs::read_to_string(format!("/proc/{}/status", cred.pid))
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("Groups:"))
                .map(|l| l[7..].split_whitespace().any(|g| g.parse() == Ok(gid)))
        })
        .unwrap_or(false)
}

impl ControlServer {
    pub fn start(
        path: &Path,
        group: Option<&str>,
        axis_names: Vec<String>,
        commands: Sender<Command>,
        status: Arc<SharedStatus>,
    ) -> anyhow::Result<Self> {
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir)
                .map_err(|e| anyhow::anyhow!("control socket directory {}: {e}", dir.display()))?;
        }
        let _ = std::fs::remove_file(path);
        let listener = UnixListener::bind(path)
            .map_err(|e| anyhow::anyhow!("control socket {}: {e}", path.display()))?;
        let gid = match group {
            Some(g) => Some(group_id(g).ok_or_else(|| {
                anyhow::anyhow!("[daemon] command-group `{g}` does not exist on this system")
            })?),
            None => None,
        };
        let mode = if gid.is_some() { 0o660 } else { 0o600 };
        std::fs::set_permissions(path, std::fs::Permissions::from_mode(mode))?;
        if let Some(g) = gid {
            let c = std::ffi::CString::new(path.as_os_str().as_encoded_bytes())
                .expect("path without NUL");
            // SAFETY: valid C string; -1 keeps the owner.
            unsafe { libc::chown(c.as_ptr(), u32::MAX, g) };
        }
        // SAFETY: plain getter.
        let me = unsafe { libc::geteuid() };
        let stop = Arc::new(AtomicBool::new(false));
        let (reply_tx, reply_rx) = bounded(16);
        let stop2 = stop.clone();
        let thread = std::thread::Builder::new()
            .name("rtobd-control".into())
            .spawn(move || {
                for conn in listener.incoming() {
                    if stop2.load(Ordering::Relaxed) {
                        break;
                    }
                    let Ok(mut stream) = conn else { continue };
                    let allowed = peer(&stream).is_some_and(|c| {
                        c.uid == 0 || c.uid == me || gid.is_some_and(|g| peer_in_group(&c, g))
                    });
                    let reply = handle(
                        &mut stream,
                        allowed,
                        &axis_names,
                        &commands,
                        &reply_rx,
                        &status,
                    );
                    let _ = stream.write_all(reply.as_bytes());
                }
            })?;
        Ok(Self {
            path: path.to_path_buf(),
            stop,
            replies: reply_tx,
            thread: Some(thread),
        })
    }

    /// Route a command's result from the real-time thread to the waiting client.
    pub fn reply(&self, command: Command, result: Result<(), CommandRefusal>) {
        let _ = self.replies.try_send((command, result));
    }

    pub fn stop(mut self) {
        self.stop.store(true, Ordering::Relaxed);
        let _ = UnixStream::connect(&self.path);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
        let _ = std::fs::remove_file(&self.path);
    }
}

fn handle(
    stream: &mut UnixStream,
    allowed: bool,
    names: &[String],
    commands: &Sender<Command>,
    replies: &Receiver<(Command, Result<(), CommandRefusal>)>,
    status: &SharedStatus,
) -> String {
    let _ = stream.set_read_timeout(Some(Duration::from_secs(2)));
    let mut line = String::new();
    if BufReader::new(&mut *stream).read_line(&mut line).is_err() {
        return "error: no request received\n".into();
    }
    let request = match parse_request(&line, |n| names.iter().position(|a| a == n)) {
        Ok(r) => r,
        Err(e) => return format!("error: {}\n", e.0),
    };
    match request {
        Request::Status => status.status_text(),
        Request::Stats => status.stats_text(),
        Request::Command(Command::DebugStall { .. }) if std::env::var_os("RTOBD_DEBUG_COMMANDS").is_none() => {
            "refused: debug commands are off (start rtobd with RTOBD_DEBUG_COMMANDS=1)\n".into()
        }
        Request::Command(_) if !allowed => {
            "refused: not permitted (run as root, as the daemon's user, or as a member of [daemon] command-group)\n".into()
        }
        Request::Command(c) => {
            while replies.try_recv().is_ok() {}
            if commands.send_timeout(c, Duration::from_secs(1)).is_err() {
                return "error: the real-time loop is not accepting commands\n".into();
            }
            let wait = match c {
                Command::DebugStall { ms } => Duration::from_millis(u64::from(ms) + 2000),
                _ => Duration::from_secs(2),
            };
            match replies.recv_timeout(wait) {
                Ok((_, Ok(()))) => "ok\n".into(),
                Ok((_, Err(r))) => format!("refused: {}\n", super::run::refusal_text(r)),
                Err(_) => "error: no answer from the real-time loop within 2 s\n".into(),
            }
        }
    }
}
