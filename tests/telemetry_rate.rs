//! The daemon's telemetry path at 4 kHz: its real-time sink, publisher thread and iceoryx2
//! services deliver every cycle's sample to the most readers a topic takes at once
//! (`rtob-log` processes and a reader thread here), with no loss counted anywhere.
//!
//! The daemon itself cannot run 4 kHz over a classic 1 Mbit/s bus (check-config refuses
//! the bus load of even one drive), so this runs the daemon's `Cycle` over the simulated
//! bus in lockstep, paced by the wall clock at 4 kHz, with the daemon's own telemetry.

use rtobd::ipc::{EstimateSubscriber, MAX_READERS};
use rtobd::rt::{Command, Mode};
use rtobd::testing::{shm_telemetry, LoggerProcess, RigBuilder};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

const RATE_HZ: u32 = 4000;

#[test]
fn every_reader_gets_every_sample_at_4_khz() {
    let prefix = format!("rtobd-test-4khz-{}", std::process::id());
    let ipc = rtobd::testing::TestIpcDir::new();
    let (telemetry, publisher, counters) = shm_telemetry(&ipc, &prefix, 2, RATE_HZ);
    let rtob_log = std::path::Path::new(env!("CARGO_BIN_EXE_rtob-log"));
    let cycles = 5 * RATE_HZ as usize;
    // Each logger stops after exactly the loop's samples (120 s is only a timeout).
    let mut loggers: Vec<_> = (0..MAX_READERS - 1)
        .map(|_| {
            LoggerProcess::spawn_samples(rtob_log, &ipc.socket(), &prefix, cycles as u64, 120.0)
        })
        .collect();

    // This test's own reader, on its own thread, until the loop has stopped and its
    // queue is empty. It says when it is subscribed.
    let stop = Arc::new(AtomicBool::new(false));
    let (subscribed, subscribed_rx) = std::sync::mpsc::channel();
    let reader = {
        let (stop, service, dir) = (stop.clone(), format!("{prefix}/estimate"), (*ipc).clone());
        std::thread::spawn(move || {
            let mut sub = EstimateSubscriber::new(&dir, &service).expect("reader");
            subscribed.send(()).unwrap();
            let (mut received, mut gaps, mut last) = (0u64, 0u64, None::<u64>);
            loop {
                sub.wait(Duration::from_millis(50));
                // Read before draining: once it is set, every sample is published (the
                // publisher thread has ended), so this drain takes the last ones.
                let stopped = stop.load(Ordering::Acquire);
                while let Some(s) = sub.receive() {
                    if let Some(c) = last {
                        gaps += s.cycle - c - 1;
                    }
                    (last, received) = (Some(s.cycle), received + 1);
                }
                if stopped {
                    return (received, gaps);
                }
            }
        })
    };
    // Every reader subscribed before the first cycle: each gets every sample.
    subscribed_rx
        .recv_timeout(Duration::from_secs(60))
        .expect("the reader thread subscribed");
    for l in &mut loggers {
        l.wait_ready();
    }

    let mut b = RigBuilder::cia402(&[1, 2]);
    b.period_us = 1_000_000 / u64::from(RATE_HZ);
    let mut rig = b.build_sim(telemetry);
    rig.cycle.enable_drives();
    rig.send(Command::SetMode(Mode::Hold));
    // Paced at 4 kHz as the daemon paces itself (src/rt/cycle.rs, `run_once`): on a grid
    // of absolute deadlines, so a wake-up late by less than a period is made up by the
    // next sleep; a cycle a period or more late (the host stalled this test) skips the
    // periods it missed, never runs them as a burst to catch up (a burst of more than a
    // reader's 512-sample buffer would overflow it). The cycle count is fixed, and every
    // cycle publishes one sample.
    let period = Duration::from_micros(b.period_us);
    let t0 = Instant::now();
    let mut due = t0;
    let mut skipped_periods = 0u128;
    for _ in 0..cycles {
        rig.run(1);
        due += period;
        let now = Instant::now();
        match due.checked_duration_since(now) {
            Some(wait) => std::thread::sleep(wait),
            None => {
                // Late: skip the whole periods missed. The next cycle is due at the
                // latest deadline of the grid not after now, so it runs at once, and
                // the one after it on the grid again.
                let missed = (now - due).as_nanos() / period.as_nanos();
                skipped_periods += missed;
                due += period * missed as u32;
            }
        }
    }
    let paced_s = t0.elapsed().as_secs_f64();
    assert!(!rig.cycle.latch().is_faulted());
    drop(rig);
    publisher.join().unwrap();
    stop.store(true, Ordering::Release);

    let (received, gaps) = reader.join().unwrap();
    assert_eq!(gaps, 0, "this test's reader: {received} samples");
    assert_eq!(received, cycles as u64, "this test's reader");
    for (k, l) in loggers.into_iter().enumerate() {
        let r = l.finish();
        assert_eq!(r.drops, 0, "rtob-log {k}:\n{}", r.log);
        assert_eq!(r.samples, cycles as u64, "rtob-log {k}:\n{}", r.log);
    }
    let d = counters.read();
    assert_eq!(
        d.estimates_published, cycles as u64,
        "paced over {paced_s:.2} s, {skipped_periods} periods skipped"
    );
    assert_eq!(
        d.total(),
        0,
        "losses counted by the daemon's telemetry: {d:?}"
    );
}
