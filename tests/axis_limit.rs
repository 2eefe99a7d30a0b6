//! The axis limit, [`MAX_AXES`], end to end: the configuration refuses one axis more,
//! and a loop with exactly that many axes delivers every one of them to a shared-memory
//! reader in another thread, through the daemon's own telemetry sink and publisher.

use rtobd::ipc::EstimateSubscriber;
use rtobd::rt::{Command, Mode};
use rtobd::testing::{shm_telemetry, RigBuilder};
use rtobd::wire::MAX_AXES;
use std::time::{Duration, Instant};

#[test]
fn every_axis_up_to_the_limit_reaches_a_reader() {
    assert_eq!(
        MAX_AXES, 64,
        "the documented limit (config, sample layout v3, the u64 faulted-axis mask)"
    );
    let p = format!("rtobd-axis-limit-{}", std::process::id());
    let ipc = rtobd::testing::TestIpcDir::new();
    let (telemetry, publisher, _) = shm_telemetry(&ipc, &p, MAX_AXES, 1000);
    let mut reader = EstimateSubscriber::new(&ipc, &format!("{p}/estimate")).expect("reader");
    let nodes: Vec<u8> = (1..=MAX_AXES as u8).collect();
    // Each joint starts at its own angle and holds it (gravity hold): the reader can
    // tell the axes apart. All within 8 rad at the motor (0.1 rad at the link), where
    // gravity, and so the sag before the hold takes over, is nearly the same.
    let spacing_rad = 8.0 / MAX_AXES as f64;
    let mut b = RigBuilder::cia402(&nodes);
    b.initial_theta_rad = (0..MAX_AXES).map(|k| spacing_rad * k as f64).collect();
    let mut rig = b.build_sim(telemetry);
    rig.cycle.enable_drives();
    rig.send(Command::SetMode(Mode::Hold));
    rig.run(500);
    assert!(
        !rig.cycle.latch().is_faulted(),
        "{}",
        rtobd::rt::describe_faults(rig.cycle.latch().flags())
    );
    let truth: Vec<f64> = (0..MAX_AXES)
        .map(|i| rig.cycle.bus.truth(i).unwrap().plant.theta_rad)
        .collect();
    let cycles = rig.cycle.stats().cycles;
    let end = Instant::now() + Duration::from_secs(10);
    let mut latest = None;
    while Instant::now() < end {
        reader.wait(Duration::from_millis(100));
        while let Some(s) = reader.receive_latest() {
            latest = Some(s);
        }
        if latest.is_some_and(|s| s.cycle + 1 >= cycles) {
            break;
        }
    }
    let s = latest.expect("no sample reached the reader within 10 s");
    assert_eq!(s.axis_count as usize, MAX_AXES);
    assert_eq!(s.active_axes().len(), MAX_AXES);
    // The last sample is of the last cycle; every axis carries its own joint's angle
    // (to the encoder quantum and the one period between sample and truth): they all
    // sagged alike before the hold took over, and stay `spacing_rad` apart.
    assert_eq!(s.cycle + 1, cycles);
    let first = s.axes[0].position_rad;
    for (k, a) in s.active_axes().iter().enumerate() {
        let apart = a.position_rad - first;
        assert!(
            (apart - spacing_rad * k as f64).abs() < 0.01,
            "axis {k}: {apart} rad from axis 0"
        );
    }
    for (k, a) in s.active_axes().iter().enumerate() {
        assert!(
            (a.position_rad - truth[k]).abs() < 1e-3,
            "axis {k}: {} vs truth {}",
            a.position_rad,
            truth[k]
        );
    }
    drop(rig);
    publisher.join().unwrap();
}

#[test]
fn the_configuration_refuses_one_axis_more_than_the_limit() {
    let base =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/config/sim.toml")).unwrap();
    let first_axis =
        &base[base.find("[[axis]]").unwrap()..base.find("[[axis]]\nname = \"slave\"").unwrap()];
    let head = &base[..base.find("[[axis]]").unwrap()];
    let axes: String = (1..=MAX_AXES + 1)
        .map(|n| {
            first_axis
                .replace("name = \"master\"", &format!("name = \"a{n}\""))
                .replace("node-id = 1\n", &format!("node-id = {n}\n"))
        })
        .collect();
    let text = head.replace("mode-at-start = \"bilateral\"", "mode-at-start = \"hold\"") + &axes;
    let e = rtobd::config::Config::from_toml_str(&text).unwrap_err();
    assert_eq!(e.path, "axis", "{e}");
    assert!(
        e.to_string()
            .contains("65 [[axis]] sections given; allowed: 1 to 64"),
        "{e}"
    );
}
