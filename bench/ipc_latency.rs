//! Telemetry latency and cost, on the daemon's own path. Run: `cargo bench --bench
//! ipc_latency` (about 50 s).
//!
//! 1. End to end, at 1 kHz: the daemon (`rtobd` on `config/sim.toml`, its built-in
//!    simulated drives in real time) publishes; a reader in this process, another process
//!    than the daemon's, takes `now - sample.monotonic_ns` for every sample: first
//!    blocking on the event service (`wait`), then polling without sleeping. The stamp is
//!    taken in the cycle just before the sample is queued for the publisher thread, so the
//!    latency covers the queue, the publisher thread's wake-up, iceoryx2 and the reader's
//!    wake-up.
//! 2. At 4 kHz, the same for a blocking reader, with the daemon's cycle and telemetry
//!    paced by this process over the simulated bus (the daemon cannot run 4 kHz over a
//!    classic CAN bus; see tests/telemetry_rate.rs).
//! 3. The cost inside the cycle: the real-time sink's `on_cycle` (a 1056-byte copy and a
//!    `try_send`), and, for comparison, what a direct iceoryx2 publish costs (loan, send,
//!    notify one reader): the work the publisher thread keeps off the real-time thread.
//!
//! Prints p50/p99/p99.9/max in microseconds; bench/results.md has the table.

use rtobd::ipc::{EstimatePublisher, EstimateSample, EstimateSubscriber};
use rtobd::rt::{AxisOutput, Command, Mode, Telemetry};
use rtobd::testing::{shm_telemetry, ChildProcess, RigBuilder};
use std::process::Command as Process;
use std::time::{Duration, Instant};

fn now_ns() -> u64 {
    rtobd::bus::monotonic_now_ns()
}

/// p50, p99, p99.9, max of `ns`, in us.
fn quantiles_us(ns: &mut [u64]) -> [f64; 4] {
    ns.sort_unstable();
    let q = |p: f64| ns[((ns.len() - 1) as f64 * p).round() as usize] as f64 / 1000.0;
    [q(0.5), q(0.99), q(0.999), q(1.0)]
}

fn row(what: &str, ns: &mut [u64], gaps: u64) {
    let [p50, p99, p999, max] = quantiles_us(ns);
    println!(
        "| {what} | {} | {gaps} | {p50:.1} | {p99:.1} | {p999:.1} | {max:.1} |",
        ns.len()
    );
}

/// Latencies of every sample for `span`, blocking on the event service or polling.
fn read(sub: &mut EstimateSubscriber, span: Duration, blocking: bool) -> (Vec<u64>, u64) {
    let (mut lat, mut gaps, mut last) = (Vec::with_capacity(50_000), 0u64, None::<u64>);
    let end = Instant::now() + span;
    while Instant::now() < end {
        if blocking {
            sub.wait(Duration::from_millis(100));
        }
        while let Some(s) = sub.receive() {
            lat.push(now_ns().saturating_sub(s.monotonic_ns));
            if let Some(c) = last {
                gaps += s.cycle.saturating_sub(c + 1);
            }
            last = Some(s.cycle);
        }
    }
    (lat, gaps)
}

/// The 1 kHz rows; returns the daemon's loss counters after the run.
fn daemon_at_1khz() -> String {
    let dir = std::env::temp_dir().join(format!("rtobd-bench-ipc-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let socket = dir.join("control.sock").display().to_string();
    let prefix = format!("rtobd-bench-ipc-{}", std::process::id());
    let base =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/config/sim.toml")).unwrap();
    let cfg = base.replace(
        "command-socket = \"/dev/shm/rtobd-sim/control.sock\"",
        &format!("command-socket = \"{socket}\""),
    ) + &format!(
        "\n[ipc]\nestimate-service = \"{prefix}/estimate\"\nstatus-service = \"{prefix}/status\"\n"
    );
    let cfg_path = dir.join("sim.toml");
    std::fs::write(&cfg_path, cfg).unwrap();
    let mut cmd = Process::new(env!("CARGO_BIN_EXE_rtobd"));
    cmd.arg("--config").arg(&cfg_path).env("RTOBD_LOG", "info");
    let mut daemon = ChildProcess::spawn(cmd, socket);
    daemon.wait_for("mode idle -> bilateral", Duration::from_secs(20));
    let ipc = rtobd::ipc::IpcDir::beside_socket(daemon.socket.as_ref());
    let mut sub = EstimateSubscriber::new(&ipc, &format!("{prefix}/estimate")).unwrap();
    read(&mut sub, Duration::from_secs(1), true); // connected, warm
    let (mut blocking, g1) = read(&mut sub, Duration::from_secs(20), true);
    let (mut polling, g2) = read(&mut sub, Duration::from_secs(20), false);
    row(
        "rtobd 1 kHz, blocking reader (wait on the event)",
        &mut blocking,
        g1,
    );
    row("rtobd 1 kHz, polling reader (no sleep)", &mut polling, g2);
    let (_, stats) = daemon.ctl(std::path::Path::new(env!("CARGO_BIN_EXE_rtobctl")), "stats");
    let losses: Vec<&str> = stats
        .lines()
        .filter(|l| l.contains("not queued") || l.contains("misses") || l.contains("lost"))
        .collect();
    let counters = losses.join("; ");
    daemon.signal(libc::SIGTERM);
    let _ = daemon.child.wait();
    counters
}

fn paced_at_4khz() {
    let prefix = format!("rtobd-bench-ipc4-{}", std::process::id());
    let ipc = rtobd::testing::TestIpcDir::new();
    let (telemetry, publisher, _) = shm_telemetry(&ipc, &prefix, 2, 4000);
    let (service, dir) = (format!("{prefix}/estimate"), (*ipc).clone());
    let reader = std::thread::spawn(move || {
        let mut sub = EstimateSubscriber::new(&dir, &service).unwrap();
        read(&mut sub, Duration::from_secs(1), true);
        read(&mut sub, Duration::from_secs(10), true)
    });
    let mut b = RigBuilder::cia402(&[1, 2]);
    b.period_us = 250;
    let mut rig = b.build_sim(telemetry);
    rig.cycle.enable_drives();
    rig.send(Command::SetMode(Mode::Hold));
    let t0 = Instant::now();
    for k in 1..=12 * 4000u32 {
        rig.run(1);
        if let Some(w) =
            (t0 + Duration::from_micros(250) * k).checked_duration_since(Instant::now())
        {
            std::thread::sleep(w);
        }
    }
    let (mut lat, gaps) = reader.join().unwrap();
    drop(rig);
    publisher.join().unwrap();
    row("cycle paced at 4 kHz, blocking reader", &mut lat, gaps);
}

fn cost_in_cycle() {
    const CALLS: usize = 200_000;
    let prefix = format!("rtobd-bench-ipc-cost-{}", std::process::id());
    let ipc = rtobd::testing::TestIpcDir::new();
    let (mut telemetry, publisher, _) = shm_telemetry(&ipc, &prefix, 2, 1000);
    let axes = [AxisOutput::default(); 2];
    let mut ns = Vec::with_capacity(CALLS);
    for cycle in 0..CALLS as u64 {
        let t0 = now_ns();
        telemetry.on_cycle(cycle, t0, Mode::Hold, 0, &axes, &[]);
        ns.push(now_ns() - t0);
        if cycle % 100 == 0 {
            // Leave the publisher thread time to drain, as at a real loop rate.
            std::thread::sleep(Duration::from_micros(200));
        }
    }
    drop(telemetry);
    publisher.join().unwrap();
    row(
        "real-time sink on_cycle (copy + try_send), per call",
        &mut ns,
        0,
    );

    let service = format!("{prefix}-direct/estimate");
    let mut p = EstimatePublisher::new(&ipc, &service).unwrap();
    let mut sub = EstimateSubscriber::new(&ipc, &service).unwrap();
    let sample = EstimateSample::default();
    let mut ns = Vec::with_capacity(CALLS);
    for _ in 0..CALLS {
        let t0 = now_ns();
        let _ = p.publish(&sample);
        ns.push(now_ns() - t0);
        sub.receive();
    }
    row(
        "iceoryx2 publish (loan, send, notify 1 reader), per call",
        &mut ns,
        0,
    );
}

fn main() {
    if std::env::args().any(|a| a == "--list") {
        return; // `cargo bench -- --list` and `cargo test --benches` probes
    }
    println!("| path | samples | gaps | p50 us | p99 us | p99.9 us | max us |");
    println!("|---|---|---|---|---|---|---|");
    let counters = daemon_at_1khz();
    paced_at_4khz();
    cost_in_cycle();
    println!("\nThe daemon's counters after the 1 kHz run: {counters}");
}
