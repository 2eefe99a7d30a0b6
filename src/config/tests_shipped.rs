//! The shipped files (the arm files: tests_arm.rs): they load, `sim.toml` is exactly the paper scenario that
//! `rtobd sim` runs, and `rtobd.toml` shows every key the schema accepts.

use super::check::{join, num};
use super::schema_probe::leaf_keys;
use super::{report, BusKind, Config, RawConfig};
use crate::drive::{AnyDrive, DriveProtocol, ProtocolKind};
use crate::experiment::{Case, DisturbanceKind};
use crate::units::rad_s_to_hz;
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

fn shipped(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("config")
        .join(name)
}

/// Keys the hardware example cannot use at the same time as the ones it does use, or
/// that the schema reads only to refuse them clearly; each must still appear in one of
/// its comments.
const ALTERNATIVES: [&str; 46] = [
    "ipc.event-service",
    "bus.data-bitrate",
    "bus.bit-rate-switch",
    "axis.mit-reply-id",
    "axis.sim.command-timeout-ms",
    "axis.mit-limits.p-min-rad",
    "axis.mit-limits.p-max-rad",
    "axis.mit-limits.v-min-rad-s",
    "axis.mit-limits.v-max-rad-s",
    "axis.mit-limits.kp-max-nm-per-rad",
    "axis.mit-limits.kd-max-nm-s-per-rad",
    "axis.mit-limits.t-min-nm",
    "axis.mit-limits.t-max-nm",
    "pair.gains.master.kp-per-s2",
    "pair.gains.master.kd-per-s",
    "pair.gains.master.kf",
    "pair.gains.slave.kp-per-s2",
    "pair.gains.slave.kd-per-s",
    "pair.gains.slave.kf",
    "arm.name",
    "arm.urdf",
    "arm.gravity-m-s2",
    "arm.joints.urdf-joint",
    "arm.joints.axis",
    "arm.joints.zero-offset-rad",
    "arm.rtob-dynamics",
    "arm.dob-inertia-follows-posture",
    "arm.joints.rotor-inertia-kg-m2",
    "arm-pair.name",
    "arm-pair.master",
    "arm-pair.slave",
    "arm-pair.gains.preset",
    "arm-pair.gains.kp-per-s2",
    "arm-pair.gains.kd-per-s",
    "arm-pair.gains.kf",
    "arm-pair.gains.master.kp-per-s2",
    "arm-pair.gains.master.kd-per-s",
    "arm-pair.gains.master.kf",
    "arm-pair.gains.slave.kp-per-s2",
    "arm-pair.gains.slave.kd-per-s",
    "arm-pair.gains.slave.kf",
    "arm-pair.position-scale",
    "arm-pair.force-scale",
    "arm-pair.hand-off.torque-nm",
    "arm-pair.hand-off.after-s",
    "arm-pair.hand-off.grip-torque-nm",
];

/// Dotted paths (no indices) of every non-table value in a document.
fn file_leaf_keys(value: &toml::Value, path: &str, out: &mut BTreeSet<String>) {
    match value {
        toml::Value::Table(t) => {
            for (k, v) in t {
                file_leaf_keys(v, &join(path, k), out);
            }
        }
        toml::Value::Array(items)
            if items.iter().all(toml::Value::is_table) && !items.is_empty() =>
        {
            for v in items {
                file_leaf_keys(v, path, out);
            }
        }
        _ => {
            out.insert(path.to_owned());
        }
    }
}

#[test]
fn hardware_example_uses_every_key() {
    let text = std::fs::read_to_string(shipped("rtobd.toml")).unwrap();
    let doc: toml::Value = toml::Value::Table(toml::from_str(&text).unwrap());
    let mut used = BTreeSet::new();
    file_leaf_keys(&doc, "", &mut used);
    let schema = leaf_keys::<RawConfig>();
    assert!(schema.len() > 100, "probe found only {} keys", schema.len());
    let unknown: Vec<_> = used.difference(&schema).collect();
    assert!(
        unknown.is_empty(),
        "keys the schema does not know: {unknown:?}"
    );
    let alternatives: BTreeSet<String> = ALTERNATIVES.iter().map(|s| s.to_string()).collect();
    let missing: Vec<_> = schema
        .difference(&used)
        .filter(|k| !alternatives.contains(*k))
        .collect();
    assert!(
        missing.is_empty(),
        "config/rtobd.toml does not show: {missing:?}"
    );
    let comments: Vec<&str> = text
        .lines()
        .filter(|l| l.trim_start().starts_with('#'))
        .collect();
    for key in ALTERNATIVES {
        assert!(schema.contains(key), "{key} is not in the schema");
        assert!(
            !used.contains(key),
            "{key} is used, drop it from ALTERNATIVES"
        );
        let name = key.rsplit('.').next().unwrap();
        assert!(
            comments.iter().any(|c| c.contains(&format!("{name} ="))),
            "{key} is not shown in a comment"
        );
    }
}

#[test]
fn hardware_example_loads_cleanly() {
    let c = Config::load(shipped("rtobd.toml")).unwrap_or_else(|e| panic!("{e}"));
    // The only warnings: calibration files a fresh install does not have yet.
    let (calib, other): (Vec<&String>, Vec<&String>) = c
        .warnings
        .iter()
        .partition(|w| w.contains(".identified.calibration-file: "));
    assert!(other.is_empty(), "{other:?}");
    let absent = c
        .axes
        .iter()
        .filter_map(|a| a.identified.calibration_file.as_ref())
        .filter(|p| !p.exists())
        .count();
    assert_eq!((calib.len(), absent), (2, 2), "{calib:?}");
    assert_eq!(
        (
            c.bus.kind,
            c.bus.interfaces[0].interface.as_str(),
            c.bus.interfaces[0].bitrate_bps
        ),
        (BusKind::Socketcan, "can0", 1_000_000)
    );
    let ids: Vec<_> = c.axes.iter().map(|a| (a.protocol, a.node_id)).collect();
    assert_eq!(
        ids,
        [(ProtocolKind::Cia402Cst, 1), (ProtocolKind::Cia402Cst, 2)]
    );
    let mut ids = Vec::new();
    for a in &c.axes {
        let drive = AnyDrive::from_config(&a.drive_config()).unwrap();
        ids.extend_from_slice(drive.rx_ids().as_slice());
    }
    // The clutch pedal's frame passes the receive filter too.
    ids.push(0x18A);
    ids.sort_unstable();
    let sc = c.socketcan_configs();
    assert_eq!(sc.len(), 1);
    assert_eq!(
        (
            sc[0].interface.as_str(),
            sc[0].fd,
            sc[0].receive_ids.clone()
        ),
        ("can0", false, ids)
    );
    assert_eq!(
        Config::load(shipped("sim.toml"))
            .unwrap()
            .socketcan_configs(),
        []
    );
    // The Hz axis and the rad/s axis describe the same filters to 0.1 rad/s.
    let (m, s) = (c.axes[0].observer_config(), c.axes[1].observer_config());
    assert!((m.dob_cutoff_rad_s - s.dob_cutoff_rad_s).abs() < 0.01);
    assert!((m.velocity_cutoff_rad_s - s.velocity_cutoff_rad_s).abs() < 0.01);
    assert_eq!(c.daemon.cpu_affinity, [1]);
    assert_eq!(c.stop_damping_nm_s_per_rad(0), Some(2.0e-4));
}

#[test]
fn sim_file_is_the_paper_scenario() {
    let c = Config::load(shipped("sim.toml")).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(c.bus.kind, BusKind::Sim);
    // Only the deliberate 1000 Hz velocity filters, one per axis.
    assert_eq!(c.warnings.len(), 2, "{:?}", c.warnings);
    assert!(c
        .warnings
        .iter()
        .all(|w| w.contains("velocity-cutoff-hz: 1000 Hz is above")));
    let paper = Case::new(1000.0, 30.0, Some(DisturbanceKind::Periodic), 4.0).scenario();
    assert_eq!(c.pairs[0].bilateral_gains(), paper.gains);
    for (a, p) in [(&c.axes[0], &paper.master), (&c.axes[1], &paper.slave)] {
        assert_eq!(a.observer_config(), paper.observer);
        assert_eq!(a.nominal(), p.nominal);
        let mut plant = a.plant_config();
        plant.joint.motor.resistance_ohm = p.plant.joint.motor.resistance_ohm; // not simulated
        assert_eq!(plant, p.plant);
        assert_eq!(a.environment(), p.environment);
        assert_eq!(a.friction_feedforward(), p.friction_feedforward);
        assert_eq!(a.limits.current_limit_a, p.current_limit_a);
        // The file rounds the identified J and K_t to readable decimals.
        let (m, e) = (a.rtob_model(), p.rtob_model);
        assert!((m.inertia_kg_m2 - e.inertia_kg_m2).abs() < 1e-20);
        assert!((m.torque_constant_nm_per_a - e.torque_constant_nm_per_a).abs() < 1e-15);
        assert_eq!(
            (m.friction, m.friction_sign_smoothing_rad_s),
            (e.friction, e.friction_sign_smoothing_rad_s)
        );
        assert_eq!(m.gravity, e.gravity);
    }
}

#[test]
fn report_shows_the_derived_numbers() {
    let c = Config::load(shipped("sim.toml")).unwrap();
    let r = report(&c);
    let g = 188.4955592153876_f64;
    let eff = (1.0 - (-g * 1e-3).exp()) / 1e-3;
    for fragment in [
        "loop: 1000 Hz, period 1000 us, receive deadline 600 us, Nyquist 500 Hz",
        "bus: sim can0 at 1000000 bit/s, load 70.5 % (705 of 1000 worst-case bits per cycle; warn above 75 %)",
        "velocity  1000 Hz = 6283.185307 rad/s, g*T = 6.283185, effective",
        &format!("dob       30 Hz = 188.495559 rad/s, g*T = 0.188496, effective {} Hz = {} rad/s", num(rad_s_to_hz(eff)), num(eff)),
        "pair[0] \"teleop\": master \"master\", slave \"slave\", gains paper-table1",
        "master kp -1.751837 1/s^2, kd -12.861871 1/s, kf 1",
        "warnings: 2",
    ] {
        assert!(r.contains(fragment), "{fragment:?} not in\n{r}");
    }
}

#[test]
fn load_and_lookup_name_the_file() {
    let dir = std::env::temp_dir().join(format!("rtobd-config-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("bad.toml");
    std::fs::write(&bad, "[daemon]\nloop-rate-hz = 999\n").unwrap();
    let e = Config::load(&bad).unwrap_err();
    assert_eq!(e.file.as_deref(), Some(bad.as_path()));
    assert!(
        e.to_string().starts_with(&format!(
            "{}: daemon.loop-rate-hz (line 2): 999 Hz",
            bad.display()
        )),
        "{e}"
    );
    let (c, used) = Config::lookup(Some(&shipped("sim.toml"))).unwrap();
    assert_eq!((used, c.axes.len()), (shipped("sim.toml"), 2));
    let e = Config::lookup(Some(&dir.join("absent.toml"))).unwrap_err();
    assert!(e.message.contains("absent.toml does not exist"), "{e}");
    let e = Config::load(dir.join("absent.toml")).unwrap_err();
    assert!(
        e.message.starts_with("cannot read the configuration"),
        "{e}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// config/console.toml: 28 axes on four buses, each bus's load as the arithmetic in its
/// header says (compact CiA 402 on the classic bus, Damiao CAN FD with BRS on three).
#[test]
fn the_console_fills_four_buses_as_its_header_says() {
    let c = Config::load(shipped("console.toml")).unwrap_or_else(|e| panic!("{e}"));
    assert!(c.warnings.is_empty(), "{:?}", c.warnings);
    let per_bus: Vec<(String, usize, u32)> = c
        .bus
        .interfaces
        .iter()
        .enumerate()
        .map(|(k, b)| {
            let n = c.axes.iter().filter(|a| a.bus == k).count();
            (
                b.name.clone(),
                n,
                (c.bus_load[k].utilisation * 1e4).round() as u32,
            )
        })
        .collect();
    let want = [
        ("base", 4, 9750),
        ("left", 8, 8928),
        ("right", 8, 8928),
        ("wrists", 8, 8928),
    ];
    assert_eq!(per_bus, want.map(|(n, a, u)| (n.to_owned(), a, u)).to_vec());
    let cia402 = c
        .axes
        .iter()
        .filter(|a| a.protocol == ProtocolKind::Cia402Cst)
        .count();
    assert_eq!((c.axes.len(), cia402, c.pairs.len()), (28, 4, 14));
}
