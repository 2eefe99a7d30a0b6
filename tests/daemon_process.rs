//! The daemon as a process on its built-in simulated drives, in real time: it comes up,
//! holds the loop rate, takes mode changes and an e-stop from rtobctl, clears the fault,
//! and stops safely on SIGTERM. Rates are averages over seconds, never single cycles.

use rtobd::testing::{ChildProcess, LoggerProcess};
use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

/// The daemon as a process, with this test's socket and services.
struct Daemon {
    p: ChildProcess,
    socket: String,
}

/// config/sim.toml with this test's socket and its own shared-memory service names.
fn config(socket: &str, tag: &str) -> String {
    let base =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/config/sim.toml")).unwrap();
    let p = services(tag);
    base.replace(
        "command-socket = \"/dev/shm/rtobd-sim/control.sock\"",
        &format!("command-socket = \"{socket}\""),
    ) + &format!("\n[ipc]\nestimate-service = \"{p}/estimate\"\nstatus-service = \"{p}/status\"\n")
}

/// Shared-memory service prefix of one test (tests run in parallel in one process).
fn services(tag: &str) -> String {
    format!("rtobd-test-{tag}-{}", std::process::id())
}

impl Daemon {
    /// Its shared-memory directory, beside its socket.
    fn ipc(&self) -> rtobd::ipc::IpcDir {
        rtobd::ipc::IpcDir::beside_socket(self.socket.as_ref())
    }

    fn start(name: &str) -> Self {
        Self::start_with(name, &[])
    }

    fn start_with(name: &str, env: &[(&str, String)]) -> Self {
        let dir = std::env::temp_dir().join(format!("rtobd-test-{name}-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let socket = dir.join("control.sock").display().to_string();
        let cfg = dir.join("sim.toml");
        std::fs::write(&cfg, config(&socket, name)).unwrap();
        // systemd sets WATCHDOG_PID to the service's PID along with WATCHDOG_USEC: a shell
        // that execs the daemon knows that PID in advance.
        let mut cmd = if env.iter().any(|(k, _)| *k == "WATCHDOG_USEC") {
            let mut c = Command::new("sh");
            c.args(["-c", "export WATCHDOG_PID=$$; exec \"$0\" \"$@\""])
                .arg(env!("CARGO_BIN_EXE_rtobd"));
            c
        } else {
            Command::new(env!("CARGO_BIN_EXE_rtobd"))
        };
        cmd.arg("--config")
            .arg(&cfg)
            .env("RTOBD_LOG", "info")
            .envs(env.iter().map(|(k, v)| (*k, v.as_str())));
        let mut p = ChildProcess::spawn(cmd, socket.clone());
        p.wait_for("running;", Duration::from_secs(20));
        Daemon { p, socket }
    }

    fn wait_for(&mut self, needle: &str, timeout: Duration) -> String {
        self.p.wait_for(needle, timeout)
    }

    fn drain(&mut self) -> String {
        self.p.drain()
    }

    fn ctl(&self, request: &str) -> (bool, String) {
        self.p
            .ctl(std::path::Path::new(env!("CARGO_BIN_EXE_rtobctl")), request)
    }

    fn field(&self, request: &str, key: &str) -> String {
        let (ok, text) = self.ctl(request);
        assert!(ok, "{request}: {text}");
        text.lines()
            .find_map(|l| l.strip_prefix(key))
            .unwrap_or_else(|| panic!("no `{key}` in {text}"))
            .trim()
            .to_string()
    }
}

#[test]
fn daemon_runs_takes_commands_and_stops_safely() {
    let mut d = Daemon::start_with("main", &[("RTOBD_DEBUG_COMMANDS", "1".into())]);
    d.wait_for("mode idle -> bilateral", Duration::from_secs(5));

    // Shared memory: every cycle's sample reaches a reader that waits on the daemon's
    // wake-ups (a reader the wake-ups miss drains only once per 100 ms wait and loses
    // most samples), values finite, and no loss counted anywhere. The reader has a thread
    // of its own, so it keeps draining while this test waits on rtobctl; it reads until
    // told the last cycle this test needs, then until it has that one.
    let service = format!("{}/estimate", services("main"));
    let ipc = d.ipc();
    let last_needed = std::sync::Arc::new(AtomicU64::new(u64::MAX));
    let (subscribed, subscribed_rx) = std::sync::mpsc::channel();
    let reader = {
        let last_needed = last_needed.clone();
        std::thread::spawn(move || {
            let mut sub = rtobd::ipc::EstimateSubscriber::new(&ipc, &service)
                .expect("subscribe to the daemon's estimates");
            subscribed.send(()).unwrap();
            let mut give_up = None::<Instant>;
            let delivery = read_estimates_until(&mut sub, |d| {
                let last = last_needed.load(Ordering::Relaxed);
                last != u64::MAX
                    && (d.last_cycle.is_some_and(|c| c >= last)
                        || *give_up.get_or_insert_with(|| Instant::now() + Duration::from_secs(10))
                            < Instant::now())
            });
            (delivery, sub.stats().notifications)
        })
    };
    subscribed_rx
        .recv_timeout(Duration::from_secs(60))
        .expect("the reader thread subscribed");

    // Loop rate, stall-proof. The daemon skips the periods a stall of the host misses
    // (it never runs a burst to catch up), so its cycle count over wall time drops with
    // the host's stalls, and the 10 Hz stats snapshot lags this test's clock by a
    // variable amount. Both go away when the daemon's own numbers are compared with each
    // other: in one snapshot, cycle c and the periods skipped up to it, so c + skipped is
    // the number of periods its deadline has advanced (c + skipped periods after its
    // start, cycle c woke, late by less than one period); and the estimate sample of
    // cycle c carries the CLOCK_MONOTONIC time it was made. Periods over time between
    // two snapshots a second or more of the daemon's time apart is the loop rate: 1000
    // Hz whatever the host's stalls, and far off if the loop sleeps the wrong period or
    // not at all. A cycle preempted between its wake-up and its stamp reads late, so each
    // end takes the snapshot least late among several.
    let mut snapshots: Vec<(u64, u64)> = Vec::new(); // (cycle, periods)
    let mut stats = String::new();
    poll_until(
        Duration::from_secs(60),
        "stats snapshots spanning 2000 periods",
        || {
            let (ok, text) = d.ctl("stats");
            assert!(ok, "{text}");
            if let Some((cycle, periods)) = cycle_and_periods(&text) {
                if snapshots.last().is_none_or(|&(c, _)| c != cycle) {
                    snapshots.push((cycle, periods));
                }
                stats = text;
            }
            snapshots.last().map_or(0, |l| l.1 - snapshots[0].1)
        },
        |&span| span >= 2000,
    );
    last_needed.store(snapshots.last().unwrap().0, Ordering::Relaxed);
    let (delivery, notifications) = reader.join().unwrap();
    // (periods, stamp) of the snapshots the reader has the sample of (the first snapshot
    // may be older than the reader).
    let stamped: Vec<(u64, u64)> = snapshots
        .iter()
        .filter_map(|&(c, p)| delivery.stamps.get(&c).map(|&t| (p, t)))
        .collect();
    assert!(!stamped.is_empty(), "snapshots {snapshots:?}");
    let (first, last) = (stamped[0].0, stamped[stamped.len() - 1].0);
    assert!(
        last - first >= 1000,
        "snapshots {snapshots:?}, stamped {stamped:?}"
    );
    let lateness = |&&(p, t): &&(u64, u64)| i128::from(t) - i128::from(p) * 1_000_000;
    let quarter = (last - first) / 4;
    let a = stamped
        .iter()
        .filter(|s| s.0 <= first + quarter)
        .min_by_key(lateness)
        .unwrap();
    let b = stamped
        .iter()
        .filter(|s| s.0 >= last - quarter)
        .min_by_key(lateness)
        .unwrap();
    let rate = (b.0 - a.0) as f64 / ((b.1 - a.1) as f64 * 1e-9);
    assert!(
        (rate - 1000.0).abs() < 20.0,
        "loop rate {rate:.1} Hz (periods over the daemon's time) from {a:?} to {b:?}"
    );
    let mode = d.field("status", "mode:");
    assert_eq!(mode, "bilateral", "{}", d.drain());
    assert_eq!(d.field("status", "faults:"), "none");

    assert!(delivery.finite, "all published estimates finite");
    assert_eq!(
        delivery.axis_counts,
        [2].into(),
        "axis count of every sample"
    );
    assert_eq!(
        delivery.gaps, 0,
        "cycles missing between samples: {delivery:?}"
    );
    assert!(delivery.received >= 1000, "{delivery:?}");
    assert!(notifications > 0, "woken by the daemon");
    // The counters as of the last snapshot above, while the reader was reading.
    for line in [
        "estimates not queued (publisher thread behind): 0",
        "status samples not queued: 0",
        "samples lost in iceoryx2 (loan or send failed): 0",
        "reader wake-ups failed: 0",
        "reader misses (full reader buffers): 0",
    ] {
        assert!(stats.contains(line), "`{line}` in\n{stats}");
    }
    assert!(stats.contains(" to 1 readers"), "{stats}");

    // A stalled loop is late and counts it; the simulated joints (sim-mode = "paced")
    // wait for it, as the vcan suite's SYNC-locked drives do, so a stall of the host is
    // not a swing into a limit: the pair stays in bilateral, whatever the host's load.
    let overruns = |d: &Daemon| -> u64 {
        let field = d.field("stats", "overruns:");
        field.split(' ').next().unwrap().parse().unwrap()
    };
    let before = overruns(&d);
    let (ok, text) = d.ctl("debug-stall 300");
    assert!(ok, "{text}");
    // The 10 Hz snapshot shows the overrun once the stall is over and one is out.
    poll_until(
        Duration::from_secs(10),
        "the stall counted as an overrun",
        || overruns(&d),
        |&n| n > before,
    );
    assert_eq!(d.field("status", "faults:"), "none", "{}", d.drain());
    assert_eq!(d.field("status", "mode:"), "bilateral");

    // Mode change through rtobctl.
    let (ok, text) = d.ctl("mode hold");
    assert!(ok, "{text}\n{}", d.drain());
    d.wait_for("mode bilateral -> hold", Duration::from_secs(2));
    let (ok, text) = d.ctl("mode warp");
    assert!(!ok && text.contains("invalid value 'warp'"), "{text}");

    // E-stop latches, refuses modes, and clears.
    let (ok, text) = d.ctl("estop");
    assert!(ok, "{text}");
    d.wait_for("FAULT: emergency stop", Duration::from_secs(2));
    d.wait_for("drives disabled", Duration::from_secs(2));
    let (ok, text) = d.ctl("mode hold");
    assert!(!ok && text.contains("refused: faulted"), "{text}");
    poll_until(
        Duration::from_secs(10),
        "status shows the e-stop",
        || d.field("status", "faults:"),
        |f| f == "emergency stop",
    );
    let (ok, text) = d.ctl("clear-fault");
    assert!(ok, "{text}");
    d.wait_for("fault cleared", Duration::from_secs(2));
    poll_until(
        Duration::from_secs(10),
        "status shows the fault cleared, in hold",
        || d.ctl("status").1,
        |t| t.lines().any(|l| l == "faults: none") && t.lines().any(|l| l == "mode: hold"),
    );

    // SIGTERM: safe stop, drives disabled, clean exit.
    // SAFETY: signalling our own child.
    unsafe { libc::kill(d.p.child.id() as i32, libc::SIGTERM) };
    d.wait_for("stopped: drives disabled", Duration::from_secs(5));
    let status = d.p.child.wait().unwrap();
    assert!(status.success(), "exit status {status}");
    assert!(
        !std::path::Path::new(&d.socket).exists(),
        "control socket removed"
    );
}

/// What a reader saw of the daemon's estimates.
#[derive(Debug, Default)]
struct Delivery {
    received: u64,
    /// Cycles missing between consecutive samples.
    gaps: u64,
    finite: bool,
    axis_counts: std::collections::BTreeSet<u32>,
    last_cycle: Option<u64>,
    /// Each received cycle's CLOCK_MONOTONIC stamp (ns).
    stamps: std::collections::BTreeMap<u64, u64>,
}

/// Reads estimates as a logger does (block on the wake-up, drain) until `done` holds for
/// what it read (checked after each drain). The cycle counter must rise; every skipped
/// cycle is a gap.
fn read_estimates_until(
    sub: &mut rtobd::ipc::EstimateSubscriber,
    mut done: impl FnMut(&Delivery) -> bool,
) -> Delivery {
    let mut d = Delivery {
        finite: true,
        ..Delivery::default()
    };
    while !done(&d) {
        sub.wait(Duration::from_millis(100));
        while let Some(s) = sub.receive() {
            if let Some(c) = d.last_cycle {
                assert!(s.cycle > c, "cycle counter must rise: {c} then {}", s.cycle);
                d.gaps += s.cycle - c - 1;
            }
            d.last_cycle = Some(s.cycle);
            d.stamps.insert(s.cycle, s.monotonic_ns);
            d.finite &= s.active_axes().iter().all(|a| {
                a.position_rad.is_finite() && a.rtob_nm.is_finite() && a.dob_nm.is_finite()
            });
            d.axis_counts.insert(s.axis_count);
            d.received += 1;
        }
    }
    d
}

/// `rtobctl stats`'s cycle and periods (cycle plus the periods skipped up to it), both
/// from one snapshot; None before the daemon's first snapshot.
fn cycle_and_periods(stats: &str) -> Option<(u64, u64)> {
    if stats.contains("no statistics yet") {
        return None;
    }
    let value = |key: &str| {
        stats
            .lines()
            .find_map(|l| l.strip_prefix(key))
            .unwrap_or_else(|| panic!("no `{key}` in\n{stats}"))
            .trim()
    };
    let cycle: u64 = value("cycles:").parse().unwrap();
    // "overruns: N (S periods skipped)"
    let skipped: u64 = value("overruns:")
        .split_once('(')
        .and_then(|(_, r)| r.split_whitespace().next()?.parse().ok())
        .unwrap_or_else(|| panic!("no skipped periods in\n{stats}"));
    Some((cycle, cycle + skipped))
}

/// Polls `probe` every 50 ms until `done` holds for what it returns, for at most
/// `within` (generous: a loaded host delays the daemon's 10 Hz snapshot and this test
/// alike); the value. Panics with `what` and the last value when it does not come.
fn poll_until<T: std::fmt::Debug>(
    within: Duration,
    what: &str,
    mut probe: impl FnMut() -> T,
    done: impl Fn(&T) -> bool,
) -> T {
    let end = Instant::now() + within;
    loop {
        let v = probe();
        if done(&v) {
            return v;
        }
        assert!(
            Instant::now() < end,
            "{what}: not within {within:?}; last: {v:?}"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// Up to MAX_READERS readers at once, in separate processes, each get every sample; a
/// reader that is stopped (SIGSTOP) for longer than its buffer lasts loses only its own
/// samples, knows how many by the cycle counter, and the daemon counts them.
#[test]
fn every_reader_gets_every_sample_and_a_stalled_reader_loses_only_its_own() {
    let mut d = Daemon::start("readers");
    d.wait_for("mode idle -> bilateral", Duration::from_secs(5));
    let rtob_log = std::path::Path::new(env!("CARGO_BIN_EXE_rtob-log"));
    let prefix = services("readers");
    let others = rtobd::ipc::MAX_READERS - 2;
    // The others stop after a fixed number of samples (60 s is only a timeout), so each
    // must have exactly that many, whenever it started: 6 s at 1 kHz from subscribing,
    // which is well past the stall below.
    const SAMPLES: u64 = 6000;
    let mut logs: Vec<_> = (0..others)
        .map(|_| LoggerProcess::spawn_samples(rtob_log, d.socket.as_ref(), &prefix, SAMPLES, 60.0))
        .collect();
    // The stopped one runs until this test stops it, once it has seen its gap.
    let mut stalled = LoggerProcess::spawn(rtob_log, d.socket.as_ref(), &prefix, 60.0);
    // Every reader is subscribed (each gets every sample from here on) before this test's
    // own reader starts, which then reads without pause.
    for l in logs.iter_mut().chain([&mut stalled]) {
        l.wait_ready();
    }
    let mut sub = rtobd::ipc::EstimateSubscriber::new(&d.ipc(), &format!("{prefix}/estimate"))
        .expect("this test's reader");
    read_estimates_until(&mut sub, |r| r.received >= 100);
    // Stop one for 2000 cycles (as this reader counts them): about four times what its
    // 512-sample buffer holds.
    // SAFETY: signalling our own child.
    unsafe { libc::kill(stalled.pid(), libc::SIGSTOP) };
    let during = read_estimates_until(&mut sub, |r| r.received >= 2000);
    // SAFETY: as above.
    unsafe { libc::kill(stalled.pid(), libc::SIGCONT) };
    // Read on until the stopped one has received a sample after its gap (its live line,
    // once a second, shows the drops): it loses nothing more from then on.
    let give_up = Instant::now() + Duration::from_secs(60);
    let after = read_estimates_until(&mut sub, |r| {
        assert!(Instant::now() < give_up, "the stopped reader never resumed");
        r.received >= 1000 && stalled.reported_drops() > 0
    });
    // Done reading: a reader left unread would miss samples of its own from here on.
    drop(sub);
    assert_eq!(
        (during.gaps, after.gaps),
        (0, 0),
        "this reader lost samples while another was stopped: {during:?} {after:?}"
    );
    stalled.stop();
    let r = stalled.finish();
    let (stalled_drops, err) = (r.drops, r.log);
    for (k, log) in logs.into_iter().enumerate() {
        let r = log.finish();
        assert_eq!(r.drops, 0, "reader {k} lost samples:\n{}", r.log);
        assert_eq!(r.samples, SAMPLES, "reader {k}:\n{}", r.log);
    }
    // Stopped while at least 2000 - 512 samples were published (this reader may have had
    // up to 512 queued when the other was stopped), of which its own buffer took 512:
    // about 1000 lost, and well over 500. It lost only samples published after it was
    // stopped and before it had caught up, which this reader then received (or still had
    // queued: 512 at most).
    assert!(
        (500..=during.received + after.received + 512).contains(&stalled_drops),
        "the stopped reader's drops by cycle counter: {stalled_drops}\n{err}"
    );
    let stats = d.ctl("stats").1;
    let field = |key: &str| -> u64 {
        stats
            .lines()
            .find_map(|l| l.strip_prefix(key))
            .and_then(|v| v.trim().parse().ok())
            .unwrap_or_else(|| panic!("no `{key}` in\n{stats}"))
    };
    // The daemon counted exactly the stopped reader's misses, and lost nothing itself.
    assert_eq!(
        field("reader misses (full reader buffers):"),
        stalled_drops,
        "{stats}"
    );
    assert_eq!(field("estimates not queued (publisher thread behind):"), 0);
    assert_eq!(field("samples lost in iceoryx2 (loan or send failed):"), 0);
}

#[test]
fn bad_config_is_one_clear_message_and_nothing_runs() {
    let dir = std::env::temp_dir().join(format!("rtobd-badcfg-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let cfg = dir.join("bad.toml");
    std::fs::write(
        &cfg,
        config("/tmp/x.sock", "bad").replace("dob-cutoff-hz = 30.0", "dob-cutoff-hz = -3.0"),
    )
    .unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_rtobd"))
        .arg("check-config")
        .arg(&cfg)
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("axis[0].observer.dob-cutoff-hz"), "{err}");
    let out = Command::new(env!("CARGO_BIN_EXE_rtobd"))
        .arg("--config")
        .arg(&cfg)
        .output()
        .unwrap();
    assert!(!out.status.success(), "the daemon refuses to start");
    let good = Command::new(env!("CARGO_BIN_EXE_rtobd"))
        .args([
            "check-config",
            concat!(env!("CARGO_MANIFEST_DIR"), "/config/sim.toml"),
        ])
        .output()
        .unwrap();
    assert!(good.status.success());
    assert!(
        String::from_utf8_lossy(&good.stdout).contains("30 Hz = 188.495559 rad/s"),
        "cut-off in Hz and rad/s printed"
    );
}

/// systemd integration with a fake `NOTIFY_SOCKET`: READY=1 once the loop runs,
/// WATCHDOG=1 keep-alives while it runs, none while the real-time thread is stalled.
#[test]
fn notifies_ready_and_watchdog_only_while_the_loop_runs() {
    use std::os::unix::net::UnixDatagram;
    let dir = std::env::temp_dir().join(format!("rtobd-notify-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("notify.sock");
    let _ = std::fs::remove_file(&path);
    let sock = UnixDatagram::bind(&path).unwrap();
    sock.set_read_timeout(Some(Duration::from_millis(50)))
        .unwrap();
    let env = [
        ("NOTIFY_SOCKET", path.display().to_string()),
        ("WATCHDOG_USEC", "200000".to_string()),
        ("RTOBD_DEBUG_COMMANDS", "1".to_string()),
    ];
    let d = Daemon::start_with("notify", &env);
    // Collect datagrams with their arrival times.
    let collect = |dur: Duration| {
        let mut got = Vec::new();
        let mut buf = [0u8; 512];
        let end = Instant::now() + dur;
        while Instant::now() < end {
            if let Ok(n) = sock.recv(&mut buf) {
                got.push((
                    Instant::now(),
                    String::from_utf8_lossy(&buf[..n]).trim_end().to_string(),
                ));
            }
        }
        got
    };
    let first = collect(Duration::from_secs(2));
    assert!(
        first.iter().any(|(_, m)| m.starts_with("READY=1")),
        "READY=1 sent: {first:?}"
    );
    let keepalives = first
        .iter()
        .filter(|(_, m)| m.trim_end() == "WATCHDOG=1")
        .count();
    // Keep-alive every WATCHDOG_USEC/2 = 100 ms: about 10 in 1-2 s.
    assert!(keepalives >= 5, "keep-alives while running: {keepalives}");

    // Stall the real-time thread for 3 s: the keep-alives stop. Judged by the longest gap
    // between keep-alives while the stall runs, not by a time window: datagrams are
    // timed when this test reads them, which a loaded host delays; a delay shortens a
    // gap by at most itself, and keep-alives that went on through the stall would leave
    // none longer than their 100 ms period.
    let socket = d.socket.clone();
    let stall = std::thread::spawn(move || {
        Command::new(env!("CARGO_BIN_EXE_rtobctl"))
            .args(["--socket", &socket, "debug-stall", "3000"])
            .output()
            .unwrap()
    });
    let mut during = Vec::new();
    while !stall.is_finished() {
        during.extend(collect(Duration::from_millis(100)));
    }
    let out = stall.join().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let after = collect(Duration::from_secs(1));
    assert!(
        after.iter().any(|(_, m)| m.trim_end() == "WATCHDOG=1"),
        "keep-alives resume: {after:?}"
    );
    // Keep-alives from before, during and after the stall, in order of arrival.
    let times: Vec<Instant> = first
        .iter()
        .chain(&during)
        .chain(&after)
        .filter(|(_, m)| m.trim_end() == "WATCHDOG=1")
        .map(|(t, _)| *t)
        .collect();
    let longest_gap = times
        .windows(2)
        .map(|w| w[1] - w[0])
        .max()
        .unwrap_or_default();
    assert!(
        longest_gap >= Duration::from_millis(1500),
        "no keep-alive while stalled: longest gap {longest_gap:?} in {during:?}"
    );
}

/// A copy of config/sim.toml in a fresh directory whose master loads `cal/master.toml`.
fn calibration_setup(tag: &str) -> (std::path::PathBuf, std::path::PathBuf) {
    let dir = std::env::temp_dir().join(format!("rtobd-test-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let socket = dir.join("control.sock").display().to_string();
    let gravity = "gravity = { amplitude-motor-nm = 0.024516625, offset-rad = 0.0 }\n";
    let text = config(&socket, tag).replacen(
        gravity,
        &format!("{gravity}calibration-file = \"cal/master.toml\"\n"),
        1,
    );
    let cfg = dir.join("sim.toml");
    std::fs::write(&cfg, text).unwrap();
    (dir, cfg)
}

fn calibrate(cfg: &std::path::Path, dir: &std::path::Path, extra: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_rtobd"))
        .args(["calibrate", "all", "--axis", "master", "--config"])
        .arg(cfg)
        .arg("--out")
        .arg(dir.join("cal"))
        .args(extra)
        .stdin(Stdio::null())
        .output()
        .unwrap()
}

/// The whole bench workflow on the built-in simulation: calibrate, file, daemon loads it.
/// Truth: config/sim.toml's [axis.sim] joint in DOB units (x 0.24/0.228); lockstep, so
/// the bounds of tests/calibrate_cycle.rs apply (measured errors there are <= 0.6 %).
#[test]
fn calibrate_all_in_simulation_writes_what_check_config_then_loads() {
    let (dir, cfg) = calibration_setup("calib");
    let out = calibrate(&cfg, &dir, &["--yes"]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for needle in [
        "will move under its own power",
        "Coulomb F_c, N*m",
        "inertia J, kg*m^2",
        "verification (free motion, RTOB)",
        "PASS",
    ] {
        assert!(stdout.contains(needle), "{needle:?} not in\n{stdout}");
    }
    let text = std::fs::read_to_string(dir.join("cal/master.toml")).unwrap();
    let file = rtobd::calib::file::CalibrationFile::from_toml_str(&text).unwrap();
    let scale = 0.24 / 0.228;
    let rel = |a: f64, b: f64| (a / b - 1.0).abs();
    let f = file.friction.unwrap();
    assert!(rel(f.coulomb_nm, 0.008 * scale) < 0.02, "{}", f.coulomb_nm);
    assert!(
        rel(f.viscous_nm_s_per_rad, 2e-5 * scale) < 0.03,
        "{}",
        f.viscous_nm_s_per_rad
    );
    let g = file.gravity.unwrap();
    assert!(
        rel(g.amplitude_motor_nm, 0.024516625 * scale) < 0.01,
        "{}",
        g.amplitude_motor_nm
    );
    let j = file.inertia.unwrap();
    assert!(
        rel(j.inertia_kg_m2, 2.5784722222222225e-5 * scale) < 0.02,
        "{}",
        j.inertia_kg_m2
    );
    assert_eq!(file.axis, "master");
    assert_eq!(
        file.raw_data_csv,
        [
            "master-gravity.csv",
            "master-friction.csv",
            "master-inertia.csv"
        ]
    );
    let header = std::fs::read_to_string(dir.join("cal/master-friction.csv")).unwrap();
    assert!(header.starts_with("speed_ref_rad_s,omega_rad_s,dob_nm,theta_load_rad\n"));
    let check = Command::new(env!("CARGO_BIN_EXE_rtobd"))
        .arg("check-config")
        .arg(&cfg)
        .output()
        .unwrap();
    let report = String::from_utf8_lossy(&check.stdout);
    assert!(check.status.success(), "{report}");
    assert!(
        report.contains(&format!(
            "calibration: {} ({}; friction, gravity, inertia)",
            dir.join("cal/master.toml").display(),
            file.date
        )),
        "{report}"
    );
    // A second, refused run (not confirmed) leaves the good file as it was.
    let refused = calibrate(&cfg, &dir, &[]);
    assert!(!refused.status.success());
    assert!(
        String::from_utf8_lossy(&refused.stderr).contains("not confirmed; nothing moved"),
        "{}",
        String::from_utf8_lossy(&refused.stderr)
    );
    assert_eq!(
        std::fs::read_to_string(dir.join("cal/master.toml")).unwrap(),
        text
    );
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn calibrate_refuses_while_the_daemon_owns_the_bus() {
    let d = Daemon::start("calbusy");
    let dir = std::path::Path::new(&d.socket)
        .parent()
        .unwrap()
        .to_path_buf();
    let out = calibrate(&dir.join("sim.toml"), &dir, &["--yes"]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        stderr.contains("rtobd is running") && stderr.contains("systemctl stop rtobd"),
        "{stderr}"
    );
    assert!(!dir.join("cal/master.toml").exists());
}

/// Ctrl-C during a run: a damped stop, an "aborted" error, and no calibration file.
#[test]
fn ctrl_c_stops_a_calibration_and_writes_nothing() {
    let (dir, cfg) = calibration_setup("calint");
    // A slow sweep (160 s of simulated time) so the signal lands mid-run.
    let mut child = Command::new(env!("CARGO_BIN_EXE_rtobd"))
        .args(["calibrate", "gravity", "--axis", "master", "--yes"])
        .args(["--sweep-speed-rad-s", "1", "--config"])
        .arg(&cfg)
        .arg("--out")
        .arg(dir.join("cal"))
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // The handler is installed right after the plan is printed; then let it run a bit.
    let mut stdout = BufReader::new(child.stdout.take().unwrap());
    let mut line = String::new();
    while !line.contains("Ctrl-C stops every axis") {
        line.clear();
        assert!(stdout.read_line(&mut line).unwrap() > 0, "no plan printed");
    }
    std::thread::sleep(Duration::from_millis(300));
    // SAFETY: signalling our own child.
    unsafe { libc::kill(child.id() as i32, libc::SIGINT) };
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{stderr}");
    assert!(stderr.contains("aborted"), "{stderr}");
    assert!(!dir.join("cal/master.toml").exists());
    let reason = std::fs::read_to_string(dir.join("cal/master.toml.failed.txt")).unwrap();
    assert!(reason.contains("aborted"), "{reason}");
    std::fs::remove_dir_all(dir).unwrap();
}

/// `rtobctl top` as a person uses it: in a terminal (tmux, as over SSH) against the
/// running daemon. The screen shows both axes, the mode and the counters, changes while
/// the loop runs, and `q` quits.
#[test]
fn top_shows_the_running_daemon_in_a_terminal() {
    let tmux_present = Command::new("tmux").arg("-V").output().is_ok();
    assert!(
        tmux_present,
        "tmux is needed for this test (scripts/setup.sh installs it)"
    );
    let mut d = Daemon::start("top");
    d.wait_for("mode idle -> bilateral", Duration::from_secs(5));
    let server = format!("rtobd-top-{}", std::process::id());
    let tmux = |args: &[&str]| {
        Command::new("tmux")
            .args(["-L", &server])
            .args(args)
            .output()
            .expect("tmux")
    };
    let p = services("top");
    let top = format!(
        "{} --socket {} top --service {p}/estimate --status-service {p}/status",
        env!("CARGO_BIN_EXE_rtobctl"),
        d.socket
    );
    let out = tmux(&[
        "new-session",
        "-d",
        "-s",
        "top",
        "-x",
        "160",
        "-y",
        "40",
        &top,
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let screen =
        || String::from_utf8_lossy(&tmux(&["capture-pane", "-p", "-t", "top"]).stdout).to_string();
    let cycle_on = |s: &str| -> Option<u64> {
        s.split("cycle ")
            .nth(1)?
            .split_whitespace()
            .next()?
            .parse()
            .ok()
    };
    let needles = [
        "mode bilateral",
        "faults none",
        "master",
        "slave",
        "RTOB N*m",
        "wake-up us p50",
        "bus load",
        "reader misses 0",
        "drops 0",
    ];
    // Everything shows within seconds (the axis names come from the control socket once
    // the daemon has a status to give).
    let end = Instant::now() + Duration::from_secs(15);
    let mut first = screen();
    while needles.iter().any(|n| !first.contains(n)) && Instant::now() < end {
        std::thread::sleep(Duration::from_millis(200));
        first = screen();
    }
    for needle in needles {
        assert!(
            first.contains(needle),
            "`{needle}` not on the screen:\n{first}"
        );
    }
    // The view is live: the cycle on the screen moves on.
    poll_until(
        Duration::from_secs(10),
        &format!("the view is live; first screen:\n{first}\n---\nlast screen"),
        screen,
        |second| cycle_on(second) > cycle_on(&first),
    );
    tmux(&["send-keys", "-t", "top", "q"]);
    let end = Instant::now() + Duration::from_secs(5);
    while tmux(&["has-session", "-t", "top"]).status.success() {
        assert!(Instant::now() < end, "q did not quit:\n{}", screen());
        std::thread::sleep(Duration::from_millis(100));
    }
    tmux(&["kill-server"]);
}

/// A second daemon with the same configuration is refused before it touches anything,
/// naming the first one's PID; the first keeps serving its socket and stops normally.
#[test]
fn a_second_daemon_with_the_same_config_is_refused_and_the_first_is_untouched() {
    let mut d = Daemon::start("twice");
    let cfg = std::path::Path::new(&d.socket).with_file_name("sim.toml");
    let second = Command::new(env!("CARGO_BIN_EXE_rtobd"))
        .arg("--config")
        .arg(&cfg)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&second.stderr);
    assert!(!second.status.success(), "{stderr}");
    let pid = d.p.child.id().to_string();
    assert!(
        stderr.contains(&format!("is held by PID {pid}")) && stderr.contains("control.sock"),
        "{stderr}"
    );
    assert!(!stderr.contains("shared-memory services up"), "{stderr}");
    assert_eq!(d.field("status", "faults:"), "none");
    assert!(std::path::Path::new(&d.socket).exists());
    d.p.signal(libc::SIGTERM);
    d.wait_for("stopped: drives disabled", Duration::from_secs(5));
    assert!(d.p.child.wait().unwrap().success());
    assert!(!std::path::Path::new(&d.socket).exists(), "socket removed");
}

/// SIGHUP (the terminal closed) and SIGQUIT are safe stops like SIGTERM: drives
/// disabled, socket removed, exit 0.
#[test]
fn sighup_and_sigquit_stop_safely() {
    for (tag, sig) in [("hup", libc::SIGHUP), ("quit", libc::SIGQUIT)] {
        let mut d = Daemon::start(tag);
        d.wait_for("mode idle -> bilateral", Duration::from_secs(5));
        d.p.signal(sig);
        d.wait_for("stopped: drives disabled", Duration::from_secs(5));
        let status = d.p.child.wait().unwrap();
        assert!(status.success(), "{tag}: {status:?}\n{}", d.drain());
        assert!(
            !std::path::Path::new(&d.socket).exists(),
            "{tag}: socket removed"
        );
    }
}

/// Clients that misbehave never take the stop button away: 40 idle connections, one
/// that sends 1 MiB and never reads, one that sends its request slowly and never ends
/// the line within the server's 3 s request deadline. Meanwhile `status` answers and
/// `estop` latches; the slow request, reported as not run, never runs, not even when
/// its line is completed after the server gave up on it.
#[test]
fn estop_gets_through_idle_flooding_and_slow_clients_and_a_slow_request_never_runs() {
    use std::io::{Read, Write};
    use std::os::unix::net::UnixStream;
    let mut d = Daemon::start("attack");
    d.wait_for("mode idle -> bilateral", Duration::from_secs(5));
    // The status snapshot is 10 Hz: wait for the first to show bilateral before the
    // attack, so that during it one `status` suffices (each connection while the server
    // is full drops its oldest idle one, and enough would drop the slow client too).
    poll_until(
        Duration::from_secs(10),
        "status shows bilateral",
        || d.ctl("status"),
        |(ok, text)| *ok && text.contains("mode: bilateral"),
    );
    let idle: Vec<UnixStream> = (0..40)
        .map(|_| UnixStream::connect(&d.socket).unwrap())
        .collect();
    let socket = d.socket.clone();
    let flood = std::thread::spawn(move || {
        let mut s = UnixStream::connect(&socket).unwrap();
        let _ = s.write_all(&vec![b'x'; 1 << 20]);
        std::thread::sleep(Duration::from_secs(3));
    });
    let socket = d.socket.clone();
    // The request without its newline, a byte every 200 ms; then it waits for the
    // server's verdict (the reply, then the close), and only then sends the newline.
    // The order is this client's own, so it does not depend on when the server thread
    // gets to run: the line is never complete while the server still reads it.
    let slow = std::thread::spawn(move || {
        let mut s = UnixStream::connect(&socket).unwrap();
        for b in b"mode idle" {
            if s.write_all(&[*b]).is_err() {
                break;
            }
            std::thread::sleep(Duration::from_millis(200));
        }
        let mut reply = String::new();
        let _ = s.read_to_string(&mut reply);
        // The server has closed the connection: the newline goes nowhere.
        let late = s.write_all(b"\n").and_then(|()| s.flush());
        (reply, late)
    });
    let (ok, text) = d.ctl("status");
    assert!(ok && text.contains("mode: bilateral"), "{text}");
    let (reply, late) = slow.join().unwrap();
    assert!(
        reply.contains("request not complete within 3 s; nothing was run"),
        "{reply:?}"
    );
    assert!(late.is_err(), "the connection was closed after the reply");
    assert_eq!(
        d.field("status", "mode:"),
        "bilateral",
        "the slow request did not run"
    );
    let t0 = Instant::now();
    let (ok, text) = d.ctl("estop");
    assert!(ok, "{text}");
    assert!(
        t0.elapsed() < Duration::from_secs(3),
        "estop took {:?}",
        t0.elapsed()
    );
    d.wait_for("FAULT: emergency stop", Duration::from_secs(2));
    // No mode change ran before the e-stop (the loop logs every one): the slow request
    // did not run late either.
    let log = d.drain();
    let before_estop = &log[..log.find("FAULT: emergency stop").unwrap()];
    assert!(
        !before_estop.contains("mode bilateral -> idle"),
        "the slow request ran:\n{log}"
    );
    flood.join().unwrap();
    drop(idle);
    // The flood was answered and cut off, not executed; the status (10 Hz) shows the
    // latched stop once its next snapshot is out.
    let (ok, text) = d.ctl("stats");
    assert!(ok, "{text}");
    poll_until(
        Duration::from_secs(10),
        "status shows the e-stop",
        || d.field("status", "faults:"),
        |f| f == "emergency stop",
    );
}

/// A commanded value beyond the configured limits is refused with the limit named.
#[test]
fn an_identification_speed_beyond_the_velocity_limit_is_refused() {
    let d = Daemon::start("bounds");
    let (ok, text) = d.ctl("identify-velocity master 1e308");
    assert!(!ok, "{text}");
    assert!(
        text.contains("1e308 rad/s is not below master's velocity limit 450 rad/s"),
        "{text}"
    );
}

/// rtobctl sends nothing to a socket served by a user that is not root, the caller or
/// `rtobd`: another local user's fake daemon never sees an e-stop that then "succeeds".
/// Needs root (to serve the fake as another user): `scripts/test.sh` runs it as root.
#[test]
#[ignore = "needs root to serve a socket as another user; scripts/test.sh runs it as root"]
fn rtobctl_refuses_a_socket_served_by_another_user() {
    use std::os::unix::process::CommandExt;
    assert_eq!(unsafe { libc::geteuid() }, 0, "run as root");
    let dir = std::env::temp_dir().join(format!("rtobd-test-fake-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::set_permissions(&dir, std::os::unix::fs::PermissionsExt::from_mode(0o777)).unwrap();
    let socket = dir.join("control.sock");
    let served = dir.join("served");
    let mut fake = Command::new("python3")
        .args([
            "-c",
            "import socket,sys\ns=socket.socket(socket.AF_UNIX)\ns.bind(sys.argv[1])\ns.listen()\n\
             open(sys.argv[2],'w').close()\nc,_=s.accept()\nc.sendall(b'ok\\n')\n",
        ])
        .arg(&socket)
        .arg(&served)
        .uid(65534)
        .gid(65534)
        .spawn()
        .unwrap();
    let end = Instant::now() + Duration::from_secs(10);
    while !served.exists() {
        assert!(Instant::now() < end, "the fake server did not start");
        std::thread::sleep(Duration::from_millis(20));
    }
    let out = Command::new(env!("CARGO_BIN_EXE_rtobctl"))
        .arg("--socket")
        .arg(&socket)
        .arg("estop")
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("served by uid 65534") && stderr.contains("not sending `estop`"),
        "{stderr}"
    );
    let _ = fake.kill();
    let _ = fake.wait();
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Telemetry across users, with real (numeric) users: the daemon runs as root with the
/// command group `users` (readers trust only a daemon of root, theirs or the `rtobd`
/// user's; the packaged service as `rtobd` is scripts/systemd-test.sh's); a reader in
/// that group (uid 61002) gets every sample, one outside it (uid 61003) is refused at
/// once, with a message naming the directory, its group and the fix. `setpriv`
/// (util-linux) switches the users.
#[test]
#[ignore = "needs root to run readers as other users; scripts/test.sh runs it as root"]
fn readers_in_the_daemons_group_get_every_sample_and_others_are_refused() {
    use std::os::unix::fs::{MetadataExt, PermissionsExt};
    assert_eq!(unsafe { libc::geteuid() }, 0, "run as root");
    let group = "users";
    let gid = rtobd::daemon::server::group_id(group).expect("Debian's group `users`");
    // Short (the shared memory path is at most 56 bytes), on a RAM file system, removed
    // whatever the outcome.
    let dir = rtobd::testing::TestIpcDir::new();
    let run_dir = dir.path().parent().unwrap().join("run");
    let socket = run_dir.join("control.sock");
    let cfg = dir.path().parent().unwrap().join("sim.toml");
    std::fs::write(
        &cfg,
        config(&socket.display().to_string(), "xu").replace(
            "[daemon]\n",
            &format!("[daemon]\ncommand-group = \"{group}\"\n"),
        ),
    )
    .unwrap();
    // The readers' binaries, copied where the other users can run them wherever this
    // checkout is (a root-owned 0755 directory: nobody can swap what root runs).
    let bin_dir = dir.path().parent().unwrap().join("bin");
    std::fs::create_dir(&bin_dir).unwrap();
    std::fs::set_permissions(
        dir.path().parent().unwrap(),
        PermissionsExt::from_mode(0o755),
    )
    .unwrap();
    std::fs::set_permissions(&bin_dir, PermissionsExt::from_mode(0o755)).unwrap();
    let rtob_log = bin_dir.join("rtob-log");
    std::fs::copy(env!("CARGO_BIN_EXE_rtob-log"), &rtob_log).unwrap();
    std::fs::set_permissions(&rtob_log, PermissionsExt::from_mode(0o755)).unwrap();
    let as_user = |uid: u32, groups: &str| {
        let mut c = Command::new("setpriv");
        c.arg(format!("--reuid={uid}"))
            .arg(format!("--regid={uid}"))
            .arg(if groups.is_empty() {
                "--clear-groups".to_string()
            } else {
                format!("--groups={groups}")
            });
        c
    };
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_rtobd"));
    cmd.arg("--config").arg(&cfg).env("RTOBD_LOG", "info");
    let mut daemon = ChildProcess::spawn(cmd, socket.display().to_string());
    daemon.wait_for("mode idle -> bilateral", Duration::from_secs(20));
    let p = services("xu");
    let read = |mut c: Command| {
        c.arg(&rtob_log)
            .arg("--socket")
            .arg(&socket)
            .args(["--service", &format!("{p}/estimate")])
            .args(["--status-service", &format!("{p}/status")])
            .args(["--samples", "2000", "--duration", "30"])
            .output()
            .unwrap()
    };
    let out = read(as_user(61002, &gid.to_string()));
    let log = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{log}");
    assert!(
        log.contains("rtob-log: 2000 estimate samples") && log.contains("drops 0,"),
        "a member of the group gets every sample, none lost:\n{log}"
    );
    let out = read(as_user(61003, ""));
    let log = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "an outsider must be refused:\n{log}");
    assert!(
        log.contains(&format!("cannot enter {}", run_dir.display()))
            && log.contains(&format!("group {group} (mode 750)"))
            && log.contains(&format!("usermod -aG {group}")),
        "the refusal names the directory, its group and the fix:\n{log}"
    );
    let meta = std::fs::metadata(run_dir.join("iceoryx2")).unwrap();
    assert_eq!(
        (meta.uid(), meta.gid(), meta.mode() & 0o7777),
        (0, gid, 0o770),
        "the shared-memory directory: the daemon's, the group's to enter"
    );
    daemon.signal(libc::SIGTERM);
    let _ = daemon.child.wait();
}

/// A directory someone else made where the daemon's shared memory will be (under
/// /dev/shm before the daemon started) serves no reader: uid 61001 makes one, open to all,
/// and a reader refuses it, naming its owner.
#[test]
#[ignore = "needs root to make a directory as another user; scripts/test.sh runs it as root"]
fn a_shared_memory_directory_of_another_user_is_refused() {
    use std::os::unix::fs::PermissionsExt;
    assert_eq!(unsafe { libc::geteuid() }, 0, "run as root");
    let dir = rtobd::testing::TestIpcDir::new();
    let squatted = dir.path().parent().unwrap().join("squat");
    std::fs::create_dir(&squatted).unwrap();
    let ipc = squatted.join("iceoryx2");
    std::fs::create_dir(&ipc).unwrap();
    std::fs::set_permissions(&ipc, PermissionsExt::from_mode(0o777)).unwrap();
    std::os::unix::fs::chown(&ipc, Some(61001), Some(61001)).unwrap();
    let reader = rtobd::ipc::EstimateSubscriber::new(&rtobd::ipc::IpcDir::at(&ipc), "x/estimate");
    let Err(e) = reader else {
        panic!("a reader opened another user's directory")
    };
    let text = e.to_string();
    assert!(
        text.contains("belongs to uid 61001 with mode 777") && text.contains("not a daemon's"),
        "{text}"
    );
}
