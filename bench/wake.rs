//! Where the daemon's wake-up latency goes: one variant of the loop for some seconds, on
//! a SCHED_FIFO thread pinned to one CPU with memory locked (the daemon's own
//! `make_current_thread_realtime`), its wake-up latency written as a histogram file in
//! the daemon's `--latency-histogram` format. bench/latency.sh runs the variants in
//! alternation with cyclictest and the daemon, and compares them.
//!
//! - `sleep`: the loop's sleep and nothing else: rtobd's `sleep_until_ns` on an absolute
//!   deadline grid and its clock read, as cyclictest does it. Against cyclictest this
//!   compares the programs; against the cycle, what the cycle's work costs the next
//!   wake-up.
//! - `cycle`: the daemon's own [`Cycle::run_once`] over the in-process simulated bus in
//!   real time (its drives simulated up to the deadline before the sleep), two drives
//!   in bilateral control, no telemetry threads: the loop without the daemon's other
//!   threads. Also writes the simulation's time before each sleep (`sim` lines) and how
//!   often it ran past the deadline.
//!
//! Usage: `cargo bench --bench wake -- VARIANT RATE_HZ CPU SECONDS OUT_FILE`
//! (1 kHz: two CiA 402 drives; 4 kHz: two MIT motors over CAN FD, as the daemon's
//! bench/config/pair-4khz.toml, since a classic bus cannot carry a pair at 4 kHz).

use rtobd::bus::{monotonic_now_ns, sleep_until_ns, SimBus, SimBusMode};
use rtobd::drive::FrameKind;
use rtobd::rt::sched::make_current_thread_realtime;
use rtobd::rt::{Command, Histogram, Mode, NoTelemetry};
use rtobd::testing::RigBuilder;
use std::fmt::Write as _;
use std::path::PathBuf;

const PRIORITY: u8 = 80;

struct Args {
    variant: String,
    rate_hz: u64,
    cpu: usize,
    seconds: f64,
    out: PathBuf,
}

fn args() -> Args {
    // cargo bench appends `--bench`; only the positional arguments count.
    let a: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| !a.starts_with("--"))
        .collect();
    let usage = "usage: wake sleep|cycle RATE_HZ CPU SECONDS OUT_FILE";
    if a.len() != 5 {
        eprintln!("{usage}");
        std::process::exit(2);
    }
    let parse_err = |what: &str| -> ! {
        eprintln!("{what} is not a number; {usage}");
        std::process::exit(2)
    };
    Args {
        variant: a[0].clone(),
        rate_hz: a[1].parse().unwrap_or_else(|_| parse_err("RATE_HZ")),
        cpu: a[2].parse().unwrap_or_else(|_| parse_err("CPU")),
        seconds: a[3].parse().unwrap_or_else(|_| parse_err("SECONDS")),
        out: PathBuf::from(&a[4]),
    }
}

/// The bare loop: sleep to the deadline, read the clock, record.
fn sleep_only(period_ns: u64, cycles: u64) -> Histogram {
    let mut h = Histogram::default();
    let mut deadline = monotonic_now_ns() + period_ns;
    for _ in 0..cycles {
        sleep_until_ns(deadline);
        let woke = monotonic_now_ns();
        let late = woke.saturating_sub(deadline);
        h.record(late);
        // As the daemon: skip missed periods, never burst.
        deadline += (late / period_ns + 1) * period_ns;
    }
    h
}

/// The daemon's cycle over the simulated bus in real time.
fn daemon_cycle(rate_hz: u64, cycles: u64) -> (Histogram, Histogram, u64, u64, Option<u64>) {
    let mut b = if rate_hz > 1000 {
        let mut b = RigBuilder::mit_damiao(&[1, 2]).pair();
        b.frame_kind = FrameKind::Fd { brs: true };
        b
    } else {
        RigBuilder::cia402(&[1, 2]).pair()
    };
    b.period_us = 1_000_000 / rate_hz;
    // The drives' SYNC watchdog at the rig's 200 ms, as their RPDO and host-heartbeat
    // watchdogs, instead of three periods: in real time a host stall of a few ms would
    // otherwise fault them (0x8100, SYNC lost) and end the measured work.
    b.sync_watchdog_ms = Some(u32::from(b.drive_watchdog_ms));
    let bus = SimBus::new(SimBusMode::RealTime, b.sim_drives());
    let mut rig = b.build(bus, NoTelemetry);
    rig.cycle.enable_drives();
    rig.send(Command::SetMode(Mode::Bilateral));
    // Start-up (enable, alignment) is not measured.
    let warm_up = rate_hz;
    for _ in 0..warm_up {
        rig.cycle.run_once();
    }
    let (w0, t0) = (
        rig.cycle.stats().wakeup_latency.clone(),
        rig.cycle.bus.timing().clone(),
    );
    // A host stall longer than the simulated drives' watchdog faults them, as it would
    // real drives: the cycle then goes on in its safe state (less work per cycle), and
    // the fault is reported with the figures rather than ending the measurement.
    let mut fault_cycle = None;
    for k in 0..cycles {
        rig.cycle.run_once();
        if fault_cycle.is_none() && rig.cycle.latch().is_faulted() {
            fault_cycle = Some(k);
        }
    }
    if let Some(k) = fault_cycle {
        eprintln!(
            "wake: the cycle faulted after {k} of {cycles} measured cycles ({}); the rest ran in fault-stop",
            rtobd::rt::describe_faults(rig.cycle.latch().flags())
        );
    }
    let wake = difference(&rig.cycle.stats().wakeup_latency, &w0);
    let t = rig.cycle.bus.timing();
    let sim = difference(&t.before_sleep, &t0.before_sleep);
    (
        wake,
        sim,
        t.made_late - t0.made_late,
        rig.cycle.stats().overruns,
        fault_cycle,
    )
}

/// `after - before`, bucket by bucket (the histograms of one run at two times).
fn difference(after: &Histogram, before: &Histogram) -> Histogram {
    let mut d = Histogram::default();
    let old: Vec<(u64, u64, u64)> = before.buckets().collect();
    for (lo, hi, n) in after.buckets() {
        let was = old.iter().find(|b| b.0 == lo).map_or(0, |&(_, _, n)| n);
        // Record in the bucket's middle: the same bucket, whatever its width.
        for _ in 0..n.saturating_sub(was) {
            d.record((lo + hi) / 2);
        }
    }
    d
}

fn lines(text: &mut String, kind: &str, h: &Histogram) {
    for (lo, hi, n) in h.buckets() {
        let _ = writeln!(text, "{kind} {} {} {n}", lo / 1000, hi / 1000);
    }
}

fn main() {
    let a = args();
    let period_ns = 1_000_000_000 / a.rate_hz;
    let cycles = (a.seconds * a.rate_hz as f64) as u64;
    let worker = std::thread::Builder::new()
        .name("wake-rt".into())
        .spawn(move || {
            let report = make_current_thread_realtime(PRIORITY, &[a.cpu]);
            if !report.all_granted(&[a.cpu]) {
                eprintln!("wake: real-time refused: {}", report.refusals.join("; "));
                std::process::exit(1);
            }
            let mut text = format!(
                "# bench/wake.rs {} at {} Hz on CPU {}: kind lower_us upper_us count\n",
                a.variant, a.rate_hz, a.cpu
            );
            match a.variant.as_str() {
                "sleep" => lines(&mut text, "wake", &sleep_only(period_ns, cycles)),
                "cycle" => {
                    let (wake, sim, made_late, overruns, fault) = daemon_cycle(a.rate_hz, cycles);
                    lines(&mut text, "wake", &wake);
                    lines(&mut text, "sim", &sim);
                    let _ = writeln!(text, "# sim-made-late {made_late} overruns {overruns}");
                    if let Some(k) = fault {
                        let _ = writeln!(text, "# faulted-after {k}");
                    }
                }
                other => {
                    eprintln!("wake: unknown variant {other:?}: sleep or cycle");
                    std::process::exit(2);
                }
            }
            text
        })
        .expect("spawn the measuring thread");
    let text = worker.join().expect("measuring thread");
    if let Err(e) = std::fs::write(&a.out, text) {
        eprintln!("wake: writing {}: {e}", a.out.display());
        std::process::exit(1);
    }
}
