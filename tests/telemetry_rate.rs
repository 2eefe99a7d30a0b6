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
    let (telemetry, publisher, counters) = shm_telemetry(&prefix, 2, RATE_HZ);
    let rtob_log = std::path::Path::new(env!("CARGO_BIN_EXE_rtob-log"));
    let loggers: Vec<_> = (0..MAX_READERS - 1)
        .map(|_| LoggerProcess::spawn(rtob_log, &prefix, 7.0))
        .collect();

    // This test's own reader, on its own thread, until the loop has stopped and its
    // queue is empty.
    let stop = Arc::new(AtomicBool::new(false));
    let reader = {
        let (stop, service) = (stop.clone(), format!("{prefix}/estimate"));
        std::thread::spawn(move || {
            let mut sub = EstimateSubscriber::new(&service).expect("reader");
            let (mut received, mut gaps, mut last) = (0u64, 0u64, None::<u64>);
            let mut idle_since = None::<Instant>;
            loop {
                sub.wait(Duration::from_millis(50));
                let mut got = false;
                while let Some(s) = sub.receive() {
                    if let Some(c) = last {
                        gaps += s.cycle - c - 1;
                    }
                    (last, received, got) = (Some(s.cycle), received + 1, true);
                }
                if got || !stop.load(Ordering::Relaxed) {
                    idle_since = None;
                } else if idle_since.get_or_insert_with(Instant::now).elapsed()
                    > Duration::from_millis(500)
                {
                    return (received, gaps);
                }
            }
        })
    };

    let mut b = RigBuilder::cia402(&[1, 2]);
    b.period_us = 1_000_000 / u64::from(RATE_HZ);
    let mut rig = b.build_sim(telemetry);
    rig.cycle.enable_drives();
    rig.send(Command::SetMode(Mode::Hold));
    // Paced by absolute deadlines: a late cycle runs at once, none is skipped, so every
    // cycle number is published.
    let period = Duration::from_micros(b.period_us);
    let cycles = 5 * RATE_HZ as usize;
    let t0 = Instant::now();
    for k in 1..=cycles {
        rig.run(1);
        let due = t0 + period * k as u32;
        if let Some(wait) = due.checked_duration_since(Instant::now()) {
            std::thread::sleep(wait);
        }
    }
    let paced_s = t0.elapsed().as_secs_f64();
    assert!(!rig.cycle.latch().is_faulted());
    drop(rig);
    publisher.join().unwrap();
    stop.store(true, Ordering::Relaxed);

    let (received, gaps) = reader.join().unwrap();
    assert_eq!(gaps, 0, "this test's reader: {received} samples");
    assert!(
        received >= cycles as u64 / 2,
        "{received} of {cycles} samples"
    );
    for (k, l) in loggers.into_iter().enumerate() {
        let r = l.finish();
        assert_eq!(r.drops, 0, "rtob-log {k}:\n{}", r.log);
        // Each logger connected within the first second or two of the 5 s run.
        assert!(
            r.samples >= 2 * u64::from(RATE_HZ),
            "rtob-log {k}: {}\n{}",
            r.samples,
            r.log
        );
    }
    let d = counters.read();
    assert_eq!(
        d.estimates_published, cycles as u64,
        "paced over {paced_s:.2} s"
    );
    assert_eq!(
        d.total(),
        0,
        "losses counted by the daemon's telemetry: {d:?}"
    );
}
