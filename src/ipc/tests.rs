//! Tests over real iceoryx2 shared memory, each in a directory of its own
//! (`testing::TestIpcDir`, under /dev/shm) with its own service names, so parallel tests
//! and runs never collide.

use super::record::{csv_header, CsvRecorder, CycleTracker, McapRecorder, Table};
use super::*;
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicU32, Ordering};
use std::time::{Duration, Instant};

/// Counts heap allocations per thread, to check that steady-state publishing allocates
/// nothing. Only in the library's test binary.
struct CountingAllocator;

thread_local! {
    static ALLOCATIONS: Cell<u64> = const { Cell::new(0) };
    static DEALLOCATIONS: Cell<u64> = const { Cell::new(0) };
}

fn count_allocation() {
    let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
}

/// (allocations, deallocations) made by this thread so far.
fn allocations_on_this_thread() -> (u64, u64) {
    (ALLOCATIONS.with(Cell::get), DEALLOCATIONS.with(Cell::get))
}

// SAFETY: forwards every call unchanged to the system allocator.
unsafe impl GlobalAlloc for CountingAllocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count_allocation();
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        count_allocation();
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count_allocation();
        unsafe { System.realloc(ptr, layout, new_size) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        let _ = DEALLOCATIONS.try_with(|c| c.set(c.get() + 1));
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

/// A shared-memory directory and a service name unique to this process and call.
struct TestNames {
    dir: crate::testing::TestIpcDir,
    data: String,
}

impl TestNames {
    fn new(tag: &str) -> Self {
        static COUNTER: AtomicU32 = AtomicU32::new(0);
        let n = COUNTER.fetch_add(1, Ordering::Relaxed);
        Self {
            dir: crate::testing::TestIpcDir::new(),
            data: format!("rtobd-test/{}/{n}/{tag}", std::process::id()),
        }
    }

    fn names(&self) -> &str {
        &self.data
    }

    fn dir(&self) -> &IpcDir {
        &self.dir
    }
}

/// A sample whose every value is derived from `cycle`, so a reader can check it.
fn counting_sample(cycle: u64, axes: u32) -> EstimateSample {
    let mut s = EstimateSample {
        axis_count: axes,
        cycle,
        monotonic_ns: 1_000_000_000 + cycle * 1_000_000,
        mode: Mode::Bilateral.as_u32(),
        fault_flags: if cycle.is_multiple_of(7) {
            fault::DRIVE_FAULT
        } else {
            0
        },
        ..EstimateSample::default()
    };
    for (k, a) in s.axes[..axes as usize].iter_mut().enumerate() {
        let x = cycle as f64 + k as f64 * 0.125;
        *a = AxisEstimate {
            position_rad: x,
            velocity_rad_s: -x,
            current_cmd_a: x * 0.5,
            dob_nm: x * 0.25,
            rtob_nm: x * 1e-3,
            gravity_nm: x + 1.0,
            friction_nm: x - 1.0,
            torque_cmd_nm: x * 2.0,
        };
    }
    s
}

#[test]
fn publish_subscribe_round_trip_preserves_values_and_order() {
    let names = TestNames::new("roundtrip");
    let mut publisher = EstimatePublisher::new(names.dir(), names.names()).unwrap();
    let mut subscriber = EstimateSubscriber::new(names.dir(), names.names()).unwrap();
    assert_eq!(subscriber.receive(), None);

    let mut received = Vec::new();
    for cycle in 0..200u64 {
        let reached = publisher.publish(&counting_sample(cycle, 3)).unwrap();
        assert_eq!(reached, 1);
        if cycle % 10 == 9 {
            while let Some(s) = subscriber.receive() {
                received.push(s);
            }
        }
    }
    assert_eq!(received.len(), 200);
    for (k, s) in received.iter().enumerate() {
        assert_eq!(*s, counting_sample(k as u64, 3), "sample {k}");
    }
    assert!(received.windows(2).all(|w| w[1].cycle == w[0].cycle + 1));
    assert_eq!(publisher.stats().published, 200);
    assert_eq!(publisher.stats().deliveries, 200);
    assert_eq!(publisher.stats().lost(), 0);
    assert_eq!(publisher.stats().reader_misses, 0);
    assert_eq!(subscriber.stats().received, 200);
}

#[test]
fn status_round_trip() {
    let names = TestNames::new("status");
    let mut subscriber = StatusSubscriber::new(names.dir(), names.names()).unwrap();
    let mut publisher = StatusPublisher::new(names.dir(), names.names()).unwrap();
    let status = StatusSample {
        mode: Mode::FaultStop.as_u32(),
        fault_flags: fault::BUS_OFF | fault::ESTOP,
        faulted_axis_mask: 1 << 63 | 0b101,
        cycles: 123_456,
        overruns: 3,
        wakeup_latency_max_ns: 81_000,
        bus_load_pct: 41.5,
        last_fault_cycle: 123_000,
        estimates_not_queued: 7,
        reader_misses: 11,
        estimate_readers: 2,
        ..StatusSample::default()
    };
    publisher.publish(&status).unwrap();
    assert_eq!(subscriber.receive_latest(), Some(status));
}

#[test]
fn a_subscriber_that_never_reads_neither_blocks_nor_fails_the_publisher() {
    let names = TestNames::new("slow");
    let mut publisher = EstimatePublisher::new(names.dir(), names.names()).unwrap();
    let mut lazy = EstimateSubscriber::new(names.dir(), names.names()).unwrap();

    let buffer = <EstimateSample as Topic>::SUBSCRIBER_BUFFER as u64;
    let start = Instant::now();
    for cycle in 0..10_000u64 {
        // Reached while the reader's buffer has room, then not.
        let reached = usize::from(cycle < buffer);
        assert_eq!(
            publisher.publish(&counting_sample(cycle, 8)),
            Ok(reached),
            "cycle {cycle}"
        );
    }
    let elapsed = start.elapsed();
    let stats = publisher.stats();
    assert_eq!((stats.lost(), stats.notify_failures), (0, 0));
    // Every sample after the reader's buffer filled missed it, and each miss is counted.
    assert_eq!(stats.reader_misses, 10_000 - buffer);
    assert_eq!(stats.deliveries, buffer);
    assert_eq!(stats.readers, 1);
    // 10 000 sends take about 0.1 s here; a publisher that waited for the reader would
    // never finish, so only a bound far above any slow host's time says anything.
    assert!(elapsed < Duration::from_secs(60), "took {elapsed:?}");

    // The reader keeps the first SUBSCRIBER_BUFFER samples; its cycle counter shows the
    // gap after them.
    let mut kept = Vec::new();
    while let Some(s) = lazy.receive() {
        kept.push(s.cycle);
    }
    let expected: Vec<u64> = (0..buffer).collect();
    assert_eq!(kept, expected);
    publisher.publish(&counting_sample(10_000, 8)).unwrap();
    assert_eq!(lazy.receive().map(|s| s.cycle), Some(10_000));
}

/// iceoryx2 0.10's `loan_uninit` puts each loaned sample's bookkeeping in an `Rc`: one
/// small heap allocation per publish, freed again by `send`. This pins that down: at most
/// one allocation per call, every one freed within the call (no growth), so a thread-cache
/// malloc serves it without system calls. More allocations per call fail this test.
#[test]
fn steady_state_publish_allocates_at_most_one_block_and_frees_it() {
    let names = TestNames::new("alloc");
    let mut publisher = EstimatePublisher::new(names.dir(), names.names()).unwrap();
    let mut subscriber = EstimateSubscriber::new(names.dir(), names.names()).unwrap();
    // The first publish after a reader connects sets up the connection (allocates).
    publisher.publish(&counting_sample(0, 8)).unwrap();
    // Fewer calls than the reader buffers, so every one reaches it.
    let calls = <EstimateSample as Topic>::SUBSCRIBER_BUFFER as u64 - 2;
    let (a0, d0) = allocations_on_this_thread();
    for cycle in 1..=calls {
        assert_eq!(publisher.publish(&counting_sample(cycle, 8)), Ok(1));
    }
    let (a1, d1) = allocations_on_this_thread();
    let (allocs, frees) = (a1 - a0, d1 - d0);
    assert!(
        allocs <= calls,
        "publish allocated {allocs} times in {calls} calls"
    );
    assert_eq!(allocs, frees, "publish keeps heap blocks");
    assert!(subscriber.receive_latest().is_some());
}

#[test]
fn wait_blocks_until_the_publisher_notifies() {
    let names = TestNames::new("wait");
    let mut subscriber = EstimateSubscriber::new(names.dir(), names.names()).unwrap();

    // Nothing published: wait times out with no samples.
    let t = Instant::now();
    assert!(!subscriber.wait(Duration::from_millis(50)));
    assert!(t.elapsed() >= Duration::from_millis(40));

    // The publisher lives on its own thread (iceoryx2 ports are !Send: created there).
    let data = names.data.clone();
    let dir = names.dir().clone();
    let (ready_tx, ready_rx) = std::sync::mpsc::channel();
    let handle = std::thread::spawn(move || {
        let mut p = EstimatePublisher::new(&dir, &data).unwrap();
        ready_tx.send(()).unwrap();
        std::thread::sleep(Duration::from_millis(100));
        p.publish(&counting_sample(42, 1)).unwrap()
    });
    ready_rx.recv().unwrap();
    let t = Instant::now();
    assert!(subscriber.wait(Duration::from_secs(10)));
    let waited = t.elapsed();
    assert!(waited < Duration::from_secs(5), "woke after {waited:?}");
    assert_eq!(subscriber.receive().map(|s| s.cycle), Some(42));
    assert_eq!(handle.join().unwrap(), 1);
    assert!(subscriber.stats().notifications >= 1);
}

#[test]
fn readers_with_another_layout_or_settings_are_refused() {
    let names = TestNames::new("mismatch");
    let _publisher = EstimatePublisher::new(names.dir(), names.names()).unwrap();
    // Same service name, different payload type: iceoryx2 refuses to open it.
    assert!(matches!(
        StatusSubscriber::new(names.dir(), names.names()),
        Err(IpcError::Service { .. })
    ));
    // One publisher per topic.
    assert!(matches!(
        EstimatePublisher::new(names.dir(), names.names()),
        Err(IpcError::Port { .. }) | Err(IpcError::Service { .. })
    ));
    assert!(matches!(
        EstimatePublisher::new(names.dir(), ""),
        Err(IpcError::InvalidServiceName { .. })
    ));
}

/// Environment variable naming the service the helper subscriber process opens.
const CHILD_ENV: &str = "RTOBD_IPC_TEST_CHILD_SERVICE";
/// ... and the shared-memory directory it opens it in.
const CHILD_DIR_ENV: &str = "RTOBD_IPC_TEST_CHILD_DIR";

/// Not a test on its own: when run as a child process by
/// `a_killed_subscriber_process_does_not_affect_the_publisher` it opens a subscriber,
/// reports readiness on stdout and waits to be killed. Without the variable it does nothing.
#[test]
fn child_subscriber_process_helper() {
    let Ok(data) = std::env::var(CHILD_ENV) else {
        return;
    };
    let dir = IpcDir::at(std::env::var(CHILD_DIR_ENV).unwrap());
    let mut s = EstimateSubscriber::new(&dir, &data).unwrap();
    println!("CHILD-READY");
    use std::io::Write;
    std::io::stdout().flush().unwrap();
    // Take one sample and then hold it: the killed process keeps a borrowed sample and a
    // full buffer in shared memory.
    let held = loop {
        if s.wait(Duration::from_millis(100)) {
            if let Some(x) = s.receive() {
                break x;
            }
        }
    };
    println!("CHILD-GOT {}", held.cycle);
    std::io::stdout().flush().unwrap();
    std::thread::sleep(Duration::from_secs(60));
}

#[test]
fn a_killed_subscriber_process_does_not_affect_the_publisher() {
    use std::io::{BufRead, BufReader};
    use std::process::{Command, Stdio};

    let names = TestNames::new("dead");
    let mut publisher = EstimatePublisher::new(names.dir(), names.names()).unwrap();
    let mut child = Command::new(std::env::current_exe().unwrap())
        .args([
            "--exact",
            "ipc::tests::child_subscriber_process_helper",
            "--nocapture",
            "--test-threads=1",
        ])
        .env(CHILD_ENV, &names.data)
        .env(CHILD_DIR_ENV, names.dir().path())
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut lines = BufReader::new(child.stdout.take().unwrap()).lines();
    // libtest prints the test name first, on the same line as the child's output.
    let mut wait_for = |marker: &str| loop {
        let line = lines.next().expect("child exited").unwrap();
        if line.contains(marker) {
            break line;
        }
    };
    wait_for("CHILD-READY");
    // Publish until the child has taken a sample (it connects asynchronously).
    let mut cycle = 0u64;
    let deadline = Instant::now() + Duration::from_secs(20);
    loop {
        publisher.publish(&counting_sample(cycle, 2)).unwrap();
        cycle += 1;
        if publisher.stats().deliveries > 0 {
            break;
        }
        assert!(Instant::now() < deadline, "child never connected");
        std::thread::sleep(Duration::from_millis(1));
    }
    wait_for("CHILD-GOT");
    child.kill().unwrap();
    child.wait().unwrap();

    for _ in 0..10_000 {
        assert!(
            publisher.publish(&counting_sample(cycle, 2)).is_ok(),
            "cycle {cycle}"
        );
        cycle += 1;
    }
    let stats = publisher.stats();
    assert_eq!((stats.lost(), stats.notify_failures), (0, 0));
    // The dead reader counts as a reader whose full buffer misses every sample until its
    // resources are removed: here, or already by iceoryx2 itself when another node was
    // created meanwhile (the tests running in parallel create many).
    if stats.readers == 1 {
        assert!(stats.reader_misses > 0, "{stats:?}");
    }
    // The count is of every dead iceoryx2 node on this machine (any process's, any
    // service's), so only what it did to this service is checked, below.
    publisher.remove_dead_readers();
    publisher.publish(&counting_sample(cycle, 2)).unwrap();
    cycle += 1;
    let after = publisher.stats();
    for _ in 0..100 {
        publisher.publish(&counting_sample(cycle, 2)).unwrap();
        cycle += 1;
    }
    let later = publisher.stats();
    assert_eq!(
        (after.readers, later.readers, later.reader_misses),
        (0, 0, after.reader_misses)
    );
    // A new reader still gets fresh data.
    let mut fresh = EstimateSubscriber::new(names.dir(), names.names()).unwrap();
    publisher.publish(&counting_sample(cycle, 2)).unwrap();
    assert_eq!(fresh.receive().map(|s| s.cycle), Some(cycle));
}

/// `counting_sample` with `arms` arms: arm k's base-frame force `[k+1, -cycle, 0.5]` N,
/// torque `[0, 0, 0.25 k]` N*m, tool-frame values negated, force valid.
fn sample_with_arms(cycle: u64, axes: u32, arms: u32) -> EstimateSample {
    let mut s = counting_sample(cycle, axes);
    s.arm_count = arms;
    for (k, a) in s.arms[..arms as usize].iter_mut().enumerate() {
        let force = [k as f64 + 1.0, -(cycle as f64), 0.5];
        let torque = [0.0, 0.0, 0.25 * k as f64];
        *a = ArmEstimate {
            force_base_n: force,
            torque_base_nm: torque,
            force_tool_n: force.map(|v| -v),
            torque_tool_nm: torque.map(|v| -v),
            valid: TIP_FORCE_VALID,
            reserved: 0,
        };
    }
    s
}

#[test]
fn csv_header_is_exact() {
    assert_eq!(csv_header(0, 0), "t_s,monotonic_ns,cycle,mode,fault_flags");
    assert_eq!(
        csv_header(1, 0),
        "t_s,monotonic_ns,cycle,mode,fault_flags,axis0_position_rad,axis0_velocity_rad_s,\
         axis0_current_cmd_a,axis0_dob_nm,axis0_rtob_nm,axis0_gravity_nm,axis0_friction_nm,\
         axis0_torque_cmd_nm"
    );
    let h2 = csv_header(2, 0);
    assert!(h2.ends_with(",axis1_friction_nm,axis1_torque_cmd_nm"));
    assert_eq!(h2.split(',').count(), 5 + 2 * 8);
    assert_eq!(csv_header(100, 100), csv_header(MAX_AXES, MAX_ARMS));
    assert_eq!(
        csv_header(1, 1).strip_prefix(csv_header(1, 0).as_str()),
        Some(
            ",arm0_tip_force_x_n,arm0_tip_force_y_n,arm0_tip_force_z_n,arm0_tip_torque_x_nm,\
             arm0_tip_torque_y_nm,arm0_tip_torque_z_nm,arm0_tip_force_tool_x_n,\
             arm0_tip_force_tool_y_n,arm0_tip_force_tool_z_n,arm0_tip_torque_tool_x_nm,\
             arm0_tip_torque_tool_y_nm,arm0_tip_torque_tool_z_nm,arm0_tip_valid"
        )
    );
    assert_eq!(
        csv_header(MAX_AXES, MAX_ARMS).split(',').count(),
        5 + 64 * 8 + 8 * 13
    );
}

#[test]
fn csv_rows_carry_every_arms_tip_wrench() {
    let mut rec = CsvRecorder::new(Vec::new(), 1, 2).unwrap();
    rec.write(&sample_with_arms(9, 1, 2)).unwrap();
    let text = String::from_utf8(rec.finish().unwrap()).unwrap();
    let row = text.lines().nth(1).unwrap();
    // Axis 0 of cycle 9 (8 values; 9 * 1e-3 in shortest round-trip form), then arm 0 and
    // arm 1: base force, base torque, tool force, tool torque, valid bits.
    assert_eq!(
        row,
        "0.000000000,1009000000,9,2,0,9,-9,4.5,2.25,0.009000000000000001,10,8,18,\
         1,-9,0.5,0,0,0,-1,9,-0.5,-0,-0,-0,1,\
         2,-9,0.5,0,0,0.25,-2,9,-0.5,-0,-0,-0.25,1"
    );
    let table = Table::parse(&text).unwrap();
    assert_eq!(table.arms(), vec![0, 1]);
    assert_eq!(table.column("arm1_tip_force_x_n").unwrap(), &[2.0]);
}

#[test]
fn csv_rows_round_trip_through_the_reader() {
    let mut rec = CsvRecorder::new(Vec::new(), 2, 0).unwrap();
    let mut nan = counting_sample(5, 2);
    nan.axes[1].dob_nm = f64::NAN;
    for s in [counting_sample(3, 2), counting_sample(4, 2), nan] {
        rec.write(&s).unwrap();
    }
    let text = String::from_utf8(rec.finish().unwrap()).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some(csv_header(2, 0).as_str()));
    assert!(lines
        .next()
        .unwrap()
        .starts_with("0.000000000,1003000000,3,2,0,3,-3,1.5,"));
    let table = Table::parse(&text).unwrap();
    assert_eq!(table.rows(), 3);
    assert_eq!(table.axes(), vec![0, 1]);
    assert_eq!(table.column("t_s").unwrap(), &[0.0, 0.001, 0.002]);
    assert_eq!(table.column("cycle").unwrap(), &[3.0, 4.0, 5.0]);
    assert_eq!(
        table.column("axis1_rtob_nm").unwrap()[1],
        (4.0 + 0.125) * 1e-3
    );
    assert!(table.column("axis1_dob_nm").unwrap()[2].is_nan());
}

#[test]
fn mcap_recording_reads_back_with_the_mcap_crate() {
    let mut rec = McapRecorder::new(std::io::Cursor::new(Vec::new())).unwrap();
    let t0 = 1_700_000_000_000_000_000u64;
    for cycle in 0..250u64 {
        let mut s = counting_sample(cycle, 2);
        if cycle == 0 {
            s.axes[0].rtob_nm = f64::INFINITY;
        }
        rec.estimate(&s, t0 + cycle * 1_000_000).unwrap();
        if cycle % 100 == 0 {
            rec.status(&StatusSample::default(), t0 + cycle * 1_000_000)
                .unwrap();
        }
        if cycle == 125 {
            rec.flush().unwrap();
        }
    }
    let bytes = rec.finish().unwrap().into_inner();

    assert_eq!(&bytes[..8], b"\x89MCAP0\r\n");
    assert_eq!(&bytes[bytes.len() - 8..], b"\x89MCAP0\r\n");
    let summary = mcap::Summary::read(&bytes)
        .unwrap()
        .expect("a summary section");
    let id_of = |topic: &str| {
        summary
            .channels
            .values()
            .find(|c| c.topic == topic)
            .map(|c| c.id)
            .unwrap()
    };
    let (estimate_id, status_id) = (id_of(record::ESTIMATE_TOPIC), id_of(record::STATUS_TOPIC));
    let stats = summary.stats.as_ref().unwrap();
    assert_eq!(stats.message_count, 253);
    assert_eq!(stats.channel_message_counts[&estimate_id], 250);
    assert_eq!(stats.channel_message_counts[&status_id], 3);
    let mut channels: Vec<_> = summary
        .channels
        .values()
        .map(|c| {
            let schema = c.schema.as_ref().unwrap();
            (
                c.topic.clone(),
                c.message_encoding.clone(),
                schema.name.clone(),
                schema.encoding.clone(),
            )
        })
        .collect();
    channels.sort();
    assert_eq!(
        channels,
        vec![
            (
                record::ESTIMATE_TOPIC.to_string(),
                "json".to_string(),
                "rtobd.EstimateSample".to_string(),
                "jsonschema".to_string()
            ),
            (
                record::STATUS_TOPIC.to_string(),
                "json".to_string(),
                "rtobd.StatusSample".to_string(),
                "jsonschema".to_string()
            ),
        ]
    );
    // rtob-log flushes once a second: each flush closes a chunk.
    assert_eq!(summary.chunk_indexes.len(), 2);

    // Every message in order, with its times; the first estimate's JSON exactly.
    let messages: Vec<_> = mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(|m| m.unwrap())
        .collect();
    assert_eq!(messages.len(), 253);
    let estimates: Vec<_> = messages
        .iter()
        .filter(|m| m.channel.id == estimate_id)
        .collect();
    assert!(estimates
        .iter()
        .enumerate()
        .all(|(k, m)| m.sequence == k as u32 && m.log_time == t0 + k as u64 * 1_000_000));
    let first = String::from_utf8(estimates[0].data.to_vec()).unwrap();
    assert!(first.starts_with(r#"{"layout_version":3,"cycle":0,"monotonic_ns":1000000000,"mode":2,"mode_name":"bilateral","fault_flags":4,"faults":["DRIVE_FAULT"],"axes":[{"position_rad":0.0,"#), "{first}");
    assert!(first.contains(r#""rtob_nm":null"#), "{first}");
    assert_eq!(first.matches("position_rad").count(), 2);
    assert!(first.ends_with(r#""arms":[]}"#), "{first}");
}

#[test]
fn json_messages_carry_the_tip_wrench_and_the_faulted_axes() {
    let mut out = Vec::new();
    record::estimate_json(&mut out, &sample_with_arms(4, 1, 1));
    let text = String::from_utf8(out).unwrap();
    assert!(
        text.ends_with(
            r#""arms":[{"force_base_n":[1.0,-4.0,0.5],"torque_base_nm":[0.0,0.0,0.0],"force_tool_n":[-1.0,4.0,-0.5],"torque_tool_nm":[-0.0,-0.0,-0.0],"force_valid":true,"torque_valid":false}]}"#
        ),
        "{text}"
    );
    // A 64-bit mask is beyond JSON's exact integers: the axes are listed.
    let mut out = Vec::new();
    let status = StatusSample {
        faulted_axis_mask: 1 << 63 | 1 << 40 | 0b10,
        clutch_engaged: 1,
        handed_off_pairs: 0b110,
        ..StatusSample::default()
    };
    record::status_json(&mut out, &status);
    let text = String::from_utf8(out).unwrap();
    assert!(
        text.contains(r#""faulted_axes":[1,40,63],"clutch_engaged":true,"handed_off_pairs":[1,2]"#),
        "{text}"
    );
    assert!(!text.contains("faulted_axis_mask"), "{text}");
}

#[test]
fn cycle_tracker_counts_gaps_and_restarts() {
    let mut t = CycleTracker::default();
    assert_eq!(t.observe(10), 0);
    assert_eq!(t.observe(11), 0);
    assert_eq!(t.observe(15), 3);
    assert_eq!(t.observe(2), 0);
    assert_eq!(t.observe(3), 0);
    assert_eq!((t.drops, t.restarts), (3, 1));
}

#[test]
fn plot_csv_renders_pngs() {
    let dir = std::env::temp_dir().join(format!("rtobd-ipc-plot-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let csv = dir.join("rec.csv");
    let mut rec = CsvRecorder::new(std::fs::File::create(&csv).unwrap(), 2, 1).unwrap();
    for cycle in 0..300 {
        rec.write(&sample_with_arms(cycle, 2, 1)).unwrap();
    }
    rec.finish().unwrap();
    let written = record::plot_csv(&csv, &dir.join("png")).unwrap();
    let names: Vec<_> = written
        .iter()
        .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    assert_eq!(
        names,
        ["axis0.png", "axis1.png", "rtob.png", "arm0_tip.png"]
    );
    for p in &written {
        let bytes = std::fs::read(p).unwrap();
        assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
