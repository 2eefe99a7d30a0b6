//! The control socket (not real time): `rtobctl` connects, sends one request line, reads
//! the reply. Only root, the daemon's own user, or members of `command-group` may command;
//! the kernel names the peer (`SO_PEERCRED`).
//!
//! No client can take the stop button away from another:
//! - connections are served together, by one thread polling them all (no connection
//!   waits for another), at most [`MAX_CONNECTIONS`]; when full, the oldest one still
//!   sending its request is dropped to admit the new one;
//! - a request is at most [`MAX_REQUEST_BYTES`] and must be complete within
//!   [`REQUEST_DEADLINE`] of connecting, and a reply must be taken within
//!   [`REPLY_DEADLINE`]; a slow or silent client is cut off, and an incomplete request
//!   never runs;
//! - `estop` does not queue behind anything: it goes down the loop's [`EStopLine`];
//! - other commands carry a deadline ([`COMMAND_EXPIRY`]) after which the loop refuses
//!   them, so a command reported as failed or unanswered never runs later.
//!
//! The thread checks its stop flag at least every [`IDLE_POLL`], so shutdown never depends
//! on a client connecting.

use super::telemetry::{StatusSnapshot, TelemetryCounters};
use crate::daemon::control::{parse_request, AxisCommandLimits, Request};
use crate::rt::{describe_faults, Command, CommandRefusal, CommandRequest, EStopLine};
use crossbeam_channel::{bounded, Receiver, Sender, TrySendError};
use std::io::{ErrorKind, Read, Write};
use std::os::fd::AsRawFd;
use std::os::unix::fs::{FileTypeExt, MetadataExt, PermissionsExt};
use std::os::unix::net::{UnixListener, UnixStream};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// Connections served at once.
pub const MAX_CONNECTIONS: usize = 32;
/// Longest request line (the longest valid one is well under 100 bytes).
pub const MAX_REQUEST_BYTES: usize = 256;
/// From connecting to the end of the request line. A client sends its line at once; the
/// bound is generous for a starved client process (an emulated VM whose cores the
/// real-time threads keep busy), and costs the stop button nothing: connections are
/// served together.
pub const REQUEST_DEADLINE: Duration = Duration::from_secs(3);
/// From the reply being ready to the client having read it.
pub const REPLY_DEADLINE: Duration = Duration::from_secs(1);
/// After this, a command that has not reached the loop is refused by it, not run.
pub const COMMAND_EXPIRY: Duration = Duration::from_secs(1);
/// How long the server waits for the loop's answer (the expiry, and time for the answer
/// to travel back), and for the loop to acknowledge an e-stop.
pub const ANSWER_DEADLINE: Duration = Duration::from_secs(2);
/// Poll interval with nothing in flight (bounds how long a stop request waits).
pub const IDLE_POLL: Duration = Duration::from_millis(50);
/// Poll interval while waiting for the loop (the e-stop acknowledgement is polled).
const BUSY_POLL: Duration = Duration::from_millis(2);

/// The latest status, shared between the main thread (writer) and the server (reader).
pub struct SharedStatus {
    names: Vec<String>,
    pair_names: Vec<String>,
    arm_names: Vec<String>,
    bus_names: Vec<String>,
    latest: Mutex<Option<StatusSnapshot>>,
    telemetry: Arc<TelemetryCounters>,
}

impl SharedStatus {
    /// Axis, `[[pair]]` and `[[arm]]` names (index order) for the status text.
    pub fn new(
        names: Vec<String>,
        pair_names: Vec<String>,
        arm_names: Vec<String>,
        telemetry: Arc<TelemetryCounters>,
    ) -> Self {
        Self {
            names,
            pair_names,
            arm_names,
            bus_names: Vec::new(),
            latest: Mutex::new(None),
            telemetry,
        }
    }

    /// The buses' names (index order) for the stats text (default `bus0`, `bus1`, ...).
    pub fn with_bus_names(mut self, names: Vec<String>) -> Self {
        self.bus_names = names;
        self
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
        if !self.pair_names.is_empty() {
            let clutch = if s.control.clutch_engaged {
                "engaged"
            } else {
                "released"
            };
            t.push_str(&format!("clutch: {clutch}\n"));
            for (k, name) in self.pair_names.iter().enumerate() {
                let state = if s.control.handed_off_pairs >> k & 1 != 0 {
                    "holds after a hand-off (master let go; a grip resumes it)"
                } else {
                    "not handed off"
                };
                t.push_str(&format!("pair {name}: {state}\n"));
            }
        }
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
        for (i, w) in s.arms.iter().take(s.arm_count).enumerate() {
            let name = self.arm_names.get(i).map_or("?", String::as_str);
            let xyz = |v: [f64; 3]| format!("[{:+.3}, {:+.3}, {:+.3}]", v[0], v[1], v[2]);
            let force = if w.force_valid {
                format!("{} N", xyz(w.force_base_n))
            } else {
                "not recoverable at this posture".to_string()
            };
            let torque = if w.torque_valid {
                format!(", torque {} N*m", xyz(w.torque_base_nm))
            } else {
                String::new()
            };
            t.push_str(&format!(
                "arm {name}: tip force {force}{torque} (base frame)\n"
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
        for (k, b) in s.buses.iter().take(s.bus_count).enumerate() {
            let name = self
                .bus_names
                .get(k)
                .cloned()
                .unwrap_or_else(|| format!("bus{k}"));
            text.push_str(&format!(
                "bus {name}: frames sent {} received {}, send failures {}, receive failures {}, \
                 error frames {}, bus-off {} times{}\n",
                b.frames_sent,
                b.frames_received,
                b.send_failures,
                b.receive_failures,
                b.error_frames,
                b.bus_off_events,
                if b.bus_off { " (off now)" } else { "" }
            ));
            if let Some(c) = b.socket {
                text.push_str(&format!(
                    "bus {name} socket: CAN FD frames sent {} received {} (error-passive senders {}), \
                     FD sends refused {}, protocol errors {} ({} in FD data-phase fields), \
                     transmit queue full {}, unsupported frames {}\n",
                    c.fd_frames_sent,
                    c.fd_frames_received,
                    c.fd_esi_frames,
                    c.fd_send_refused,
                    c.protocol_errors,
                    c.data_phase_protocol_errors,
                    c.tx_queue_full,
                    c.unsupported_frames
                ));
            }
        }
        text
    }
}

/// The running control server.
pub struct ControlServer {
    path: PathBuf,
    /// Device and inode of the socket this server bound: it removes only that one.
    bound: (u64, u64),
    stop: Arc<AtomicBool>,
    replies: Sender<(u64, Result<(), CommandRefusal>)>,
    thread: Option<JoinHandle<()>>,
}

/// What the control server needs to know and reach.
pub struct ServerSetup {
    /// The socket path; its directory is already checked (see `instance`), and this
    /// daemon holds the lock next to it, so a socket found there is stale.
    pub path: PathBuf,
    /// `command-group`'s id, if one is configured.
    pub group_id: Option<u32>,
    pub axes: Vec<AxisCommandLimits>,
    pub commands: Sender<CommandRequest>,
    pub estop: Arc<EStopLine>,
    pub status: Arc<SharedStatus>,
    /// Accept `debug-stall` (RTOBD_DEBUG_COMMANDS=1).
    pub debug_commands: bool,
}

/// `command-group`'s id, or None when no such group exists.
pub fn group_id(name: &str) -> Option<u32> {
    let c = std::ffi::CString::new(name).ok()?;
    // SAFETY: getgrnam returns a pointer to static storage or null; read gid at once.
    let g = unsafe { libc::getgrnam(c.as_ptr()) };
    (!g.is_null()).then(|| unsafe { (*g).gr_gid })
}

/// The name of group `gid`, or None when the system has no such group. Uses the
/// non-reentrant getgrgid: for start-up messages, not for threads racing each other.
pub fn group_name(gid: u32) -> Option<String> {
    // SAFETY: getgrgid returns a pointer to static storage or null; copy the name at once.
    let g = unsafe { libc::getgrgid(gid) };
    if g.is_null() {
        return None;
    }
    let name = unsafe { std::ffi::CStr::from_ptr((*g).gr_name) };
    Some(name.to_string_lossy().into_owned())
}

/// The users a real rtobd runs as: root, whoever runs this tool, and the packaged
/// service's `rtobd` user: whom `rtobctl` sends commands to (the socket's server) and
/// whose shared memory readers trust (its directory's owner). Looked up before
/// connecting: the user database can be slow (NSS modules), and the daemon gives a
/// connection a bounded time to send its request.
pub fn trusted_daemon_uids() -> [Option<u32>; 3] {
    // SAFETY: plain getter.
    let me = unsafe { libc::geteuid() };
    let service = c"rtobd";
    // SAFETY: getpwnam returns static storage or null; the uid is read at once.
    let service_uid = unsafe {
        let p = libc::getpwnam(service.as_ptr());
        (!p.is_null()).then(|| (*p).pw_uid)
    };
    [Some(0), Some(me), service_uid]
}

/// The connected process's credentials, as the kernel reports them.
pub fn peer(stream: &UnixStream) -> Option<libc::ucred> {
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
    /// Bind the socket (0600, or 0660 for `command-group`) and start serving.
    pub fn start(setup: ServerSetup) -> anyhow::Result<Self> {
        let path = setup.path.clone();
        match std::fs::symlink_metadata(&path) {
            Ok(m) if m.file_type().is_socket() => std::fs::remove_file(&path)?,
            Ok(_) => anyhow::bail!(
                "control socket {}: something that is not a socket is there; remove it",
                path.display()
            ),
            Err(_) => {}
        }
        let listener = UnixListener::bind(&path)
            .map_err(|e| anyhow::anyhow!("control socket {}: {e}", path.display()))?;
        listener.set_nonblocking(true)?;
        let mode = if setup.group_id.is_some() {
            0o660
        } else {
            0o600
        };
        std::fs::set_permissions(&path, std::fs::Permissions::from_mode(mode))?;
        if let Some(g) = setup.group_id {
            std::os::unix::fs::chown(&path, None, Some(g))?;
        }
        let m = std::fs::metadata(&path)?;
        let stop = Arc::new(AtomicBool::new(false));
        let (reply_tx, reply_rx) = bounded(4 * MAX_CONNECTIONS);
        let stop2 = stop.clone();
        let thread = std::thread::Builder::new()
            .name("rtobd-control".into())
            .spawn(move || Server::new(setup, reply_rx).serve(&listener, &stop2))?;
        Ok(Self {
            path,
            bound: (m.dev(), m.ino()),
            stop,
            replies: reply_tx,
            thread: Some(thread),
        })
    }

    /// Route a command's result from the real-time thread to the waiting client.
    pub fn reply(&self, id: u64, result: Result<(), CommandRefusal>) {
        let _ = self.replies.try_send((id, result));
    }

    /// Stop serving and remove the socket, if it is still the one this server bound.
    pub fn stop(mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
        if std::fs::symlink_metadata(&self.path).is_ok_and(|m| (m.dev(), m.ino()) == self.bound) {
            let _ = std::fs::remove_file(&self.path);
        }
    }
}

/// Where one connection is.
enum Phase {
    /// Reading the request line (until the deadline).
    Reading,
    /// Waiting for the loop's answer to command `id`.
    Command { id: u64, until: Instant },
    /// Waiting for the loop to latch e-stop request `n`.
    EStop { n: u64, until: Instant },
    /// Writing the reply: bytes sent so far (until the deadline).
    Writing { sent: usize, until: Instant },
}

struct Conn {
    stream: UnixStream,
    allowed: bool,
    accepted: Instant,
    input: Vec<u8>,
    reply: String,
    phase: Phase,
    done: bool,
}

struct Server {
    setup: ServerSetup,
    replies: Receiver<(u64, Result<(), CommandRefusal>)>,
    me: u32,
    next_id: u64,
    conns: Vec<Conn>,
    pollfds: Vec<libc::pollfd>,
}

impl Server {
    fn new(setup: ServerSetup, replies: Receiver<(u64, Result<(), CommandRefusal>)>) -> Self {
        Self {
            setup,
            replies,
            // SAFETY: plain getter.
            me: unsafe { libc::geteuid() },
            next_id: 1,
            conns: Vec::with_capacity(MAX_CONNECTIONS),
            pollfds: Vec::with_capacity(MAX_CONNECTIONS + 1),
        }
    }

    fn serve(mut self, listener: &UnixListener, stop: &AtomicBool) {
        while !stop.load(Ordering::Relaxed) {
            self.wait(listener);
            self.accept(listener);
            let now = Instant::now();
            while let Ok((id, result)) = self.replies.try_recv() {
                if let Some(c) = self
                    .conns
                    .iter_mut()
                    .find(|c| matches!(c.phase, Phase::Command { id: i, .. } if i == id))
                {
                    c.answer(answer_text(result), now);
                }
            }
            for i in 0..self.conns.len() {
                self.progress(i, now);
            }
            self.conns.retain(|c| !c.done);
        }
    }

    /// Sleep in `poll` until a connection or the listener is ready, or the interval ends.
    fn wait(&mut self, listener: &UnixListener) {
        self.pollfds.clear();
        self.pollfds.push(libc::pollfd {
            fd: listener.as_raw_fd(),
            events: libc::POLLIN,
            revents: 0,
        });
        let mut busy = false;
        for c in &self.conns {
            let events = match c.phase {
                Phase::Reading => libc::POLLIN,
                Phase::Writing { .. } => libc::POLLOUT,
                Phase::Command { .. } | Phase::EStop { .. } => {
                    busy = true;
                    0
                }
            };
            self.pollfds.push(libc::pollfd {
                fd: c.stream.as_raw_fd(),
                events,
                revents: 0,
            });
        }
        let timeout = if busy { BUSY_POLL } else { IDLE_POLL };
        // SAFETY: a valid array of pollfd of the given length.
        unsafe {
            libc::poll(
                self.pollfds.as_mut_ptr(),
                self.pollfds.len() as libc::nfds_t,
                timeout.as_millis() as libc::c_int,
            )
        };
    }

    fn accept(&mut self, listener: &UnixListener) {
        while let Ok((stream, _)) = listener.accept() {
            if stream.set_nonblocking(true).is_err() {
                continue;
            }
            if self.conns.len() >= MAX_CONNECTIONS {
                // Admit the newcomer: drop the oldest connection still sending its request
                // (an idle or slow client), or refuse the newcomer if every one is busy.
                match self
                    .conns
                    .iter()
                    .enumerate()
                    .filter(|(_, c)| matches!(c.phase, Phase::Reading))
                    .min_by_key(|(_, c)| c.accepted)
                    .map(|(i, _)| i)
                {
                    Some(i) => {
                        let mut old = self.conns.swap_remove(i);
                        old.write_now(
                            "error: dropped to admit a newer connection (too many open)\n",
                        );
                    }
                    None => {
                        let mut s = stream;
                        let _ = s.write(b"error: too many requests in flight; try again\n");
                        continue;
                    }
                }
            }
            let gid = self.setup.group_id;
            let me = self.me;
            let allowed = peer(&stream).is_some_and(|c| {
                c.uid == 0 || c.uid == me || gid.is_some_and(|g| peer_in_group(&c, g))
            });
            self.conns.push(Conn {
                stream,
                allowed,
                accepted: Instant::now(),
                input: Vec::with_capacity(MAX_REQUEST_BYTES),
                reply: String::new(),
                phase: Phase::Reading,
                done: false,
            });
        }
    }

    fn progress(&mut self, i: usize, now: Instant) {
        match self.conns[i].phase {
            Phase::Reading => match self.conns[i].read_request(now) {
                ReadOutcome::Pending => {}
                ReadOutcome::Failed(why) => self.conns[i].answer(why, now),
                ReadOutcome::Line(line) => {
                    let reply = self.dispatch(i, &line, now);
                    if let Some(r) = reply {
                        self.conns[i].answer(r, now);
                    }
                }
            },
            Phase::Command { until, .. } if now >= until => self.conns[i].answer(
                format!(
                    "error: no answer from the real-time loop within {} s; the command did not \
                     run (the loop refuses commands that reach it more than {} s after they \
                     were sent)\n",
                    ANSWER_DEADLINE.as_secs(),
                    COMMAND_EXPIRY.as_secs()
                ),
                now,
            ),
            Phase::Command { .. } => {}
            Phase::EStop { n, until } => {
                if self.setup.estop.acknowledged(n) {
                    self.conns[i].answer("ok\n".into(), now);
                } else if now >= until {
                    self.conns[i].answer(
                        format!(
                            "error: the real-time loop has not latched the e-stop within {} s \
                             (stalled?); the request stays pending and latches as soon as the \
                             loop runs, and the drives' own watchdogs remove torque if it does \
                             not\n",
                            ANSWER_DEADLINE.as_secs()
                        ),
                        now,
                    );
                }
            }
            Phase::Writing { .. } => self.conns[i].write_reply(now),
        }
    }

    /// Act on a complete request line; Some(reply) unless the loop is to answer.
    fn dispatch(&mut self, i: usize, line: &str, now: Instant) -> Option<String> {
        let request = match parse_request(line, &self.setup.axes) {
            Ok(r) => r,
            Err(e) => return Some(format!("error: {}\n", e.0)),
        };
        let c = match request {
            Request::Status => return Some(self.setup.status.status_text()),
            Request::Stats => return Some(self.setup.status.stats_text()),
            Request::Command(Command::DebugStall { .. }) if !self.setup.debug_commands => {
                return Some(
                    "refused: debug commands are off (start rtobd with RTOBD_DEBUG_COMMANDS=1)\n"
                        .into(),
                )
            }
            Request::Command(_) if !self.conns[i].allowed => {
                return Some("refused: not permitted (run as root, as the daemon's user, or as a member of [daemon] command-group)\n".into())
            }
            Request::Command(c) => c,
        };
        if c == Command::EStop {
            let n = self.setup.estop.request();
            self.conns[i].phase = Phase::EStop {
                n,
                until: now + ANSWER_DEADLINE,
            };
            return None;
        }
        let id = self.next_id;
        self.next_id += 1;
        let request = CommandRequest {
            id,
            command: c,
            expires_at_ns: Some(crate::bus::monotonic_now_ns() + COMMAND_EXPIRY.as_nanos() as u64),
        };
        let wait = match c {
            Command::DebugStall { ms } => Duration::from_millis(u64::from(ms)) + ANSWER_DEADLINE,
            _ => ANSWER_DEADLINE,
        };
        match self.setup.commands.try_send(request) {
            Ok(()) => {
                self.conns[i].phase = Phase::Command {
                    id,
                    until: now + wait,
                };
                None
            }
            Err(TrySendError::Full(_)) => Some(
                "error: the real-time loop's command queue is full; the command did not run\n"
                    .into(),
            ),
            Err(TrySendError::Disconnected(_)) => {
                Some("error: the real-time loop has stopped; the command did not run\n".into())
            }
        }
    }
}

fn answer_text(result: Result<(), CommandRefusal>) -> String {
    match result {
        Ok(()) => "ok\n".into(),
        Err(r) => format!("refused: {}\n", super::run::refusal_text(r)),
    }
}

enum ReadOutcome {
    Pending,
    Line(String),
    Failed(String),
}

impl Conn {
    fn read_request(&mut self, now: Instant) -> ReadOutcome {
        let mut buf = [0u8; MAX_REQUEST_BYTES + 1];
        loop {
            match self.stream.read(&mut buf) {
                Ok(0) => {
                    // The client closed its side: what came is the request.
                    return if self.input.is_empty() {
                        self.done = true;
                        ReadOutcome::Pending
                    } else {
                        self.line()
                    };
                }
                Ok(n) => {
                    self.input.extend_from_slice(&buf[..n]);
                    if self.input.contains(&b'\n') || self.input.len() > MAX_REQUEST_BYTES {
                        return self.line();
                    }
                }
                Err(e) if e.kind() == ErrorKind::WouldBlock => break,
                Err(e) if e.kind() == ErrorKind::Interrupted => continue,
                Err(_) => {
                    self.done = true;
                    return ReadOutcome::Pending;
                }
            }
        }
        if now.duration_since(self.accepted) >= REQUEST_DEADLINE {
            return ReadOutcome::Failed(format!(
                "error: request not complete within {} s; nothing was run\n",
                REQUEST_DEADLINE.as_secs()
            ));
        }
        ReadOutcome::Pending
    }

    fn line(&mut self) -> ReadOutcome {
        let end = self.input.iter().position(|&b| b == b'\n');
        if end.is_none_or(|e| e > MAX_REQUEST_BYTES) && self.input.len() > MAX_REQUEST_BYTES {
            return ReadOutcome::Failed(format!(
                "error: request longer than {MAX_REQUEST_BYTES} bytes; nothing was run\n"
            ));
        }
        let line = &self.input[..end.unwrap_or(self.input.len())];
        match std::str::from_utf8(line) {
            Ok(l) => ReadOutcome::Line(l.to_owned()),
            Err(_) => ReadOutcome::Failed("error: request is not UTF-8 text\n".into()),
        }
    }

    fn answer(&mut self, reply: String, now: Instant) {
        self.reply = reply;
        self.phase = Phase::Writing {
            sent: 0,
            until: now + REPLY_DEADLINE,
        };
        self.write_reply(now);
    }

    fn write_reply(&mut self, now: Instant) {
        let Phase::Writing { sent, until } = &mut self.phase else {
            return;
        };
        while *sent < self.reply.len() {
            match self.stream.write(&self.reply.as_bytes()[*sent..]) {
                Ok(0) => break,
                Ok(n) => *sent += n,
                Err(e) if e.kind() == ErrorKind::WouldBlock => {
                    if now >= *until {
                        self.done = true;
                    }
                    return;
                }
                Err(e) if e.kind() == ErrorKind::Interrupted => {}
                Err(_) => break,
            }
        }
        self.done = true;
    }

    /// Best effort, without waiting (the connection is being dropped).
    fn write_now(&mut self, text: &str) {
        let _ = self.stream.write(text.as_bytes());
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::daemon::telemetry::StatusSnapshot;
    use crate::model::arm::TipWrench;
    use crate::rt::ControlState;

    #[test]
    fn status_text_names_the_clutch_each_pairs_hand_off_and_each_arms_tip_force() {
        let shared = SharedStatus::new(
            vec!["m".into(), "s".into(), "m2".into(), "s2".into()],
            vec!["left".into(), "right".into()],
            vec!["slave".into()],
            Arc::default(),
        );
        assert_eq!(shared.status_text(), "ok\nstarting: no status yet\n");
        let mut s = StatusSnapshot::idle(4, 1);
        s.control = ControlState {
            clutch_engaged: true,
            handed_off_pairs: 0b10,
        };
        s.arms[0] = TipWrench {
            force_base_n: [1.0, -2.5, 0.125],
            force_valid: true,
            ..TipWrench::default()
        };
        shared.update(s);
        let text = shared.status_text();
        for line in [
            "mode: idle",
            "clutch: engaged",
            "pair left: not handed off",
            "pair right: holds after a hand-off (master let go; a grip resumes it)",
            "arm slave: tip force [+1.000, -2.500, +0.125] N (base frame)",
        ] {
            assert!(
                text.lines().any(|l| l == line),
                "no line {line:?} in\n{text}"
            );
        }
        s.arms[0].force_valid = false;
        shared.update(s);
        assert!(shared
            .status_text()
            .contains("arm slave: tip force not recoverable at this posture (base frame)"));
    }
}
