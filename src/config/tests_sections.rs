//! Validation rules of `[daemon]`, `[bus]`, `[safety]`, `[ipc]`, `[[pair]]`, `[clutch]`
//! and the bus load: each asserts the exact key path and a key fragment of the message.

use super::tests_support::{assert_error, config_of, error_of, BASE};
use super::{BusKind, Config, GainsSource, StartMode, StopMode};
use crate::control::BilateralGains;
use crate::drive::DriveClock;
use crate::sim::SimBusMode;

const RATE: &str = "loop-rate-hz = 1000";
const BUS: &str = "kind = \"sim\"\n";
/// Edit target after which a new section can be appended to `[bus]`.
const AFTER_BUS: &str = "bus-load-warn = 0.8\n";
const PAIR_GAINS: &str = "gains = { preset = \"paper-table1\" }";

#[test]
fn base_is_valid_with_documented_defaults() {
    let c = Config::from_toml_str(BASE).unwrap();
    assert!(c.warnings.is_empty(), "{:?}", c.warnings);
    let d = &c.daemon;
    assert_eq!((d.loop_rate_hz, d.realtime_priority), (1000, 80));
    assert!(d.cpu_affinity.is_empty() && !d.require_realtime);
    assert_eq!(d.mode_at_start, StartMode::Idle);
    assert_eq!(d.command_socket.to_str(), Some("/run/rtobd/control.sock"));
    assert_eq!(d.command_group, None);
    assert_eq!(
        (d.period_ns(), d.receive_deadline_ns()),
        (1_000_000, 600_000)
    );
    let b = &c.bus.interfaces[0];
    assert_eq!(
        (c.bus.kind, b.interface.as_str(), b.bitrate_bps),
        (BusKind::Sim, "can0", 1_000_000)
    );
    assert_eq!(
        (b.fd, b.data_bitrate_bps, c.bus.sim_mode),
        (false, None, SimBusMode::RealTime)
    );
    assert_eq!(
        (b.name.as_str(), b.key.as_str(), c.bus.interfaces.len()),
        ("can0", "bus", 1)
    );
    let s = &c.safety;
    assert_eq!(
        (s.feedback_missing_cycles, s.heartbeat_timeout_ms),
        (3, 100)
    );
    assert_eq!((s.host_heartbeat_ms, s.drive_watchdog_ms), (50, 100));
    assert_eq!(
        (s.max_position_jump_rad, s.stop_mode),
        (0.5, StopMode::Damping)
    );
    assert_eq!(c.stop_damping_nm_s_per_rad(1), Some(2.0e-4));
    let i = &c.ipc;
    assert_eq!(
        [i.estimate_service.as_str(), &i.status_service],
        ["rtobd/estimate", "rtobd/status"]
    );
    assert_eq!(i.status_rate_hz, 10.0);
}

#[test]
fn daemon_rules() {
    let e = error_of(&[(RATE, "loop-rate-hz = 1500")]);
    assert_error(
        &e,
        "daemon.loop-rate-hz",
        &[
            "1500 Hz is not an allowed loop rate",
            "250, 500, 1000, 2000, 4000 or 10000",
        ],
    );
    assert_eq!(e.line, Some(3));
    let e = error_of(&[(RATE, "loop-rate-hz = 1000\nrealtime-priority = 0")]);
    assert_error(
        &e,
        "daemon.realtime-priority",
        &["0 is outside", "1 <= realtime-priority <= 99"],
    );
    let e = error_of(&[(RATE, "loop-rate-hz = 1000\ncpu-affinity = [2, 2]")]);
    assert_error(&e, "daemon.cpu-affinity[1]", &["CPU 2 is listed twice"]);
    let e = error_of(&[(RATE, "loop-rate-hz = 1000\ncpu-affinity = [-1]")]);
    assert_error(&e, "daemon.cpu-affinity[0]", &["0 <= cpu-affinity <= 1023"]);
    let e = error_of(&[(RATE, "loop-rate-hz = 1000\ncommand-socket = \"run/x.sock\"")]);
    assert_error(&e, "daemon.command-socket", &["not an absolute path"]);
    let e = error_of(&[(RATE, "loop-rate-hz = 1000\ncommand-group = \"\"")]);
    assert_error(&e, "daemon.command-group", &["empty"]);
    let e = error_of(&[(
        RATE,
        "loop-rate-hz = 1000\nreceive-deadline-fraction = 0.95",
    )]);
    assert_error(
        &e,
        "daemon.receive-deadline-fraction",
        &[
            "0.95 of the period is outside",
            "0.1 <= receive-deadline-fraction <= 0.9",
        ],
    );
    let text = super::tests_support::base_with(&[(
        RATE,
        "loop-rate-hz = 1000\nmode-at-start = \"bilateral\"",
    )]);
    let no_pair = &text[..text.find("[[pair]]").unwrap()];
    let e = Config::from_toml_str(no_pair).unwrap_err();
    assert_error(&e, "daemon.mode-at-start", &["needs at least one [[pair]]"]);
    let c = config_of(&[(
        RATE,
        "loop-rate-hz = 1000\ncpu-affinity = [1, 3]\ncommand-group = \"rtobd\"",
    )]);
    assert_eq!(c.daemon.cpu_affinity, vec![1, 3]);
    assert_eq!(c.daemon.command_group.as_deref(), Some("rtobd"));
}

#[test]
fn bus_rules() {
    let e = error_of(&[(BUS, "")]);
    assert_error(&e, "bus.kind", &["missing", "\"socketcan\""]);
    let e = error_of(&[(BUS, "kind = \"sim\"\nbitrate = 2000000\n")]);
    assert_error(
        &e,
        "bus.bitrate",
        &["2000000 is outside", "125000 <= bitrate <= 1000000"],
    );
    let e = error_of(&[(BUS, "kind = \"sim\"\ndata-bitrate = 2000000\n")]);
    assert_error(&e, "bus.data-bitrate", &["bus.fd = false"]);
    let e = error_of(&[(BUS, "kind = \"sim\"\nfd = true\ndata-bitrate = 500000\n")]);
    assert_error(
        &e,
        "bus.data-bitrate",
        &["1000000 <= data-bitrate <= 8000000"],
    );
    let e = error_of(&[(
        BUS,
        "kind = \"socketcan\"\ninterface = \"can_interface_00\"\n",
    )]);
    assert_error(&e, "bus.interface", &["1 to 15 characters"]);
    let e = error_of(&[("bus-load-warn = 0.8", "bus-load-warn = 0.0")]);
    assert_error(&e, "bus.bus-load-warn", &["0 < bus-load-warn <= 1"]);
    let e = error_of(&[(
        "bus-load-warn = 0.8",
        "bus-load-warn = 0.8\nsdo-timeout-ms = 5",
    )]);
    assert_error(&e, "bus.sdo-timeout-ms", &["10 <= sdo-timeout-ms <= 10000"]);
    let c = config_of(&[(
        "bus-load-warn = 0.8",
        "bus-load-warn = 0.8\nsdo-timeout-ms = 1500",
    )]);
    assert_eq!(
        (c.bus.sdo_timeout_ms, c.bus.sdo_timeout_ns()),
        (1500, 1_500_000_000)
    );
    assert_eq!(config_of(&[]).bus.sdo_timeout_ms, 200);
    let c = config_of(&[(
        BUS,
        "kind = \"socketcan\"\nfd = true\ndata-bitrate = 5000000\nsim-mode = \"lockstep\"\n",
    )]);
    assert_eq!(
        (
            c.bus.kind,
            c.bus.interfaces[0].data_bitrate_bps,
            c.bus.sim_mode
        ),
        (BusKind::Socketcan, Some(5_000_000), SimBusMode::Lockstep)
    );
    // BRS follows data-bitrate unless said otherwise.
    assert!(c.bus.interfaces[0].bit_rate_switch);
    assert_eq!(c.bus.interfaces[0].data_phase_bitrate_bps(), 5_000_000);
    let c = config_of(&[(BUS, "kind = \"sim\"\nfd = true\n")]);
    assert!(!c.bus.interfaces[0].bit_rate_switch);
    assert_eq!(c.bus.interfaces[0].data_phase_bitrate_bps(), 1_000_000);
    let c = config_of(&[(
        BUS,
        "kind = \"sim\"\nfd = true\ndata-bitrate = 5000000\nbit-rate-switch = false\n",
    )]);
    assert!(!c.bus.interfaces[0].bit_rate_switch);
    assert_eq!(c.bus.interfaces[0].data_phase_bitrate_bps(), 1_000_000);
    let e = error_of(&[(BUS, "kind = \"sim\"\nbit-rate-switch = true\n")]);
    assert_error(&e, "bus.bit-rate-switch", &["bus.fd = false"]);
    let e = error_of(&[(BUS, "kind = \"sim\"\nfd = true\nbit-rate-switch = true\n")]);
    assert_error(&e, "bus.bit-rate-switch", &["needs bus.data-bitrate"]);
}

#[test]
fn a_socket_path_the_kernel_cannot_bind_is_refused() {
    let long = format!("/run/{}/c.sock", "d".repeat(100));
    let e = error_of(&[(
        RATE,
        &format!("loop-rate-hz = 1000\ncommand-socket = \"{long}\""),
    )]);
    assert_error(
        &e,
        "daemon.command-socket",
        &["is 112 bytes long", "at most 107"],
    );
    let e = error_of(&[(
        RATE,
        "loop-rate-hz = 1000\ncommand-socket = \"/run/a\\u0000b\"",
    )]);
    assert_error(&e, "daemon.command-socket", &["contains a NUL character"]);
    // A socket the kernel can bind, in a directory too long for the shared memory beside
    // it: iceoryx2's event sockets there would not fit a socket address.
    let bindable = format!("/run/{}/c.sock", "d".repeat(95));
    assert_eq!(bindable.len(), 107);
    let e = error_of(&[(
        RATE,
        &format!("loop-rate-hz = 1000\ncommand-socket = \"{bindable}\""),
    )]);
    assert_error(
        &e,
        "daemon.command-socket",
        &["holds the shared memory", "is 109 bytes, more than 56"],
    );
    // The longest directory that holds both: /run/ + 42 + /iceoryx2 = 56 bytes.
    let ok = format!("/run/{}/control.sock", "d".repeat(42));
    let c = config_of(&[(
        RATE,
        &format!("loop-rate-hz = 1000\ncommand-socket = \"{ok}\""),
    )]);
    assert_eq!(c.daemon.command_socket.to_str(), Some(ok.as_str()));
    let one_more = format!("/run/{}/control.sock", "d".repeat(43));
    let e = error_of(&[(
        RATE,
        &format!("loop-rate-hz = 1000\ncommand-socket = \"{one_more}\""),
    )]);
    assert_error(&e, "daemon.command-socket", &["is 57 bytes, more than 56"]);
}

#[test]
fn simulated_drives_clock_follows_sim_mode_and_a_contradiction_is_refused() {
    let clock_of = |mode: &str| {
        config_of(&[(BUS, &format!("kind = \"sim\"\nsim-mode = \"{mode}\"\n"))])
            .bus
            .drive_clock
    };
    assert_eq!(clock_of("paced"), DriveClock::SyncLocked);
    assert_eq!(clock_of("realtime"), DriveClock::Wall);
    assert_eq!(clock_of("lockstep"), DriveClock::Wall);
    let c = config_of(&[(BUS, "kind = \"sim\"\nsim-mode = \"paced\"\n")]);
    assert_eq!(c.bus.sim_mode, SimBusMode::Paced);
    assert!(c.warnings.is_empty(), "{:?}", c.warnings);
    let e = error_of(&[(
        BUS,
        "kind = \"sim\"\nsim-mode = \"paced\"\ndrive-clock = \"wall\"\n",
    )]);
    assert_error(
        &e,
        "bus.drive-clock",
        &[
            "\"wall\" contradicts bus.sim-mode",
            "remove bus.drive-clock",
        ],
    );
}

#[test]
fn bus_load_error_carries_the_numbers() {
    // 2 CiA 402 axes: 55 + 2*(95 + 135 + 95) = 705 bits per cycle; at 2 kHz on 1 Mbit/s
    // the bus carries 500.
    let e = error_of(&[(RATE, "loop-rate-hz = 2000")]);
    assert_error(
        &e,
        "bus.bitrate",
        &[
            "bus load 141 %",
            "705 worst-case bits",
            "carries 500",
            "7 frames per cycle at 2000 Hz on 1000000 bit/s",
            "2 axes",
        ],
    );
    let c = config_of(&[]);
    assert_eq!(c.bus_load[0].bits_per_cycle, 705);
    assert!((c.bus_load[0].utilisation - 0.705).abs() < 1e-12);
}

/// The lockstep simulation has no bit timing: an overloaded bus runs there, with a warning
/// saying that a real bus would refuse it; paced, it is refused as on hardware.
#[test]
fn an_overloaded_bus_runs_only_in_lockstep_simulation() {
    let overload = (RATE, "loop-rate-hz = 2000");
    let c = config_of(&[overload, (BUS, "kind = \"sim\"\nsim-mode = \"lockstep\"\n")]);
    assert!((c.bus_load[0].utilisation - 1.41).abs() < 1e-12);
    assert_eq!(c.warnings.len(), 1, "{:?}", c.warnings);
    assert!(
        c.warnings[0].starts_with("bus load 141 %")
            && c.warnings[0].contains("a real bus, paced or realtime simulation refuses it"),
        "{}",
        c.warnings[0]
    );
    let e = error_of(&[overload, (BUS, "kind = \"sim\"\nsim-mode = \"paced\"\n")]);
    assert_error(&e, "bus.bitrate", &["bus load 141 %"]);
}

#[test]
fn bus_load_above_threshold_warns() {
    let c = config_of(&[("bus-load-warn = 0.8", "")]);
    assert_eq!(c.warnings.len(), 1, "{:?}", c.warnings);
    assert!(
        c.warnings[0].starts_with("bus load 70.5 % is above bus.bus-load-warn = 70 %"),
        "{}",
        c.warnings[0]
    );
}

#[test]
fn safety_rules() {
    let s = |line: &str| {
        vec![(
            AFTER_BUS,
            format!("bus-load-warn = 0.8\n\n[safety]\n{line}\n"),
        )]
    };
    let err = |line: &str| {
        let edits = s(line);
        error_of(&[(edits[0].0, edits[0].1.as_str())])
    };
    assert_error(
        &err("feedback-missing-cycles = 0"),
        "safety.feedback-missing-cycles",
        &["1 <= feedback-missing-cycles <= 100"],
    );
    assert_error(
        &err("heartbeat-timeout-ms = 0"),
        "safety.heartbeat-timeout-ms",
        &["1 <= heartbeat-timeout-ms <= 65535"],
    );
    assert_error(
        &err("host-heartbeat-ms = 100"),
        "safety.drive-watchdog-ms",
        &["100 ms is not above safety.host-heartbeat-ms = 100 ms"],
    );
    assert_error(
        &err("max-position-jump-rad = nan"),
        "safety.max-position-jump-rad",
        &["NaN is not a finite number"],
    );
    assert_error(
        &err("max-position-jump-rad = -1.0"),
        "safety.max-position-jump-rad",
        &["0 < max-position-jump-rad <= 100 rad"],
    );
    assert_error(
        &err("stop-mode = \"zero-torque\"\nstop-damping-nm-s-per-rad = 1e-3"),
        "safety.stop-damping-nm-s-per-rad",
        &["never uses it"],
    );
    assert_error(
        &err("stop-damping-nm-s-per-rad = 0.0"),
        "safety.stop-damping-nm-s-per-rad",
        &["0 N*m*s/rad is outside"],
    );
    let edits = s("host-heartbeat-ms = 60");
    let c = config_of(&[(edits[0].0, edits[0].1.as_str())]);
    assert_eq!(c.warnings.len(), 1);
    assert!(
        c.warnings[0].contains("less than twice safety.host-heartbeat-ms = 60 ms"),
        "{:?}",
        c.warnings
    );
    let edits = s("stop-mode = \"zero-torque\"");
    assert_eq!(
        config_of(&[(edits[0].0, edits[0].1.as_str())]).stop_damping_nm_s_per_rad(0),
        None
    );
    let edits = s("stop-damping-nm-s-per-rad = 3e-3");
    assert_eq!(
        config_of(&[(edits[0].0, edits[0].1.as_str())]).stop_damping_nm_s_per_rad(0),
        Some(3e-3)
    );
}

#[test]
fn ipc_rules() {
    let ipc = |body: &str| format!("bus-load-warn = 0.8\n\n[ipc]\n{body}\n");
    let e = error_of(&[(AFTER_BUS, &ipc("event-service = \"rtobd/event\""))]);
    assert_error(
        &e,
        "ipc.event-service",
        &[
            "is not a setting",
            "\"rtobd/estimate/event\"",
            "remove the key",
        ],
    );
    let e = error_of(&[(AFTER_BUS, &ipc("status-service = \"rtobd/estimate/event\""))]);
    assert_error(
        &e,
        "ipc.status-service",
        &["collides with ipc.estimate-service \"rtobd/estimate\""],
    );
    let e = error_of(&[(AFTER_BUS, &ipc("status-rate-hz = 2000.0"))]);
    assert_error(
        &e,
        "ipc.status-rate-hz",
        &["2000 Hz is outside", "0 < status-rate-hz <= 1000 Hz"],
    );
    let e = error_of(&[(AFTER_BUS, &ipc("estimate-service = \" \""))]);
    assert_error(&e, "ipc.estimate-service", &["empty"]);
}

#[test]
fn pair_references_and_gains() {
    let e = error_of(&[("master = \"master\"", "master = \"left\"")]);
    assert_error(
        &e,
        "pair[0].master",
        &["\"left\" is not an axis", "[\"master\", \"slave\"]"],
    );
    let e = error_of(&[("slave = \"slave\"", "slave = \"master\"")]);
    assert_error(&e, "pair[0].slave", &["also the master"]);
    let second = format!("{PAIR_GAINS}\n\n[[pair]]\nname = \"b\"\nmaster = \"slave\"\nslave = \"master\"\ngains = {{ preset = \"paper-table1\" }}");
    let e = error_of(&[(PAIR_GAINS, &second)]);
    assert_error(
        &e,
        "pair[1].master",
        &["axis \"slave\" is already in pair[0]", "at most one pair"],
    );
    let e = error_of(&[(
        PAIR_GAINS,
        "gains = { preset = \"paper-table1\", kf = 2.0 }",
    )]);
    assert_error(
        &e,
        "pair[0].gains.kf",
        &["does not apply to preset = \"paper-table1\""],
    );
    let e = error_of(&[(
        PAIR_GAINS,
        "gains = { preset = \"four-channel\", kp-per-s2 = 2500.0, kd-per-s = 100.0 }",
    )]);
    assert_error(&e, "pair[0].gains.kf", &["missing"]);
    let e = error_of(&[(
        PAIR_GAINS,
        "gains = { preset = \"four-channel\", master = { kp-per-s2 = 1.0 } }",
    )]);
    assert_error(
        &e,
        "pair[0].gains.master",
        &["cannot be combined with preset = \"four-channel\""],
    );
    let e = error_of(&[(
        PAIR_GAINS,
        "gains = { master = { kp-per-s2 = 1.0, kd-per-s = 1.0, kf = 1.0 } }",
    )]);
    assert_error(&e, "pair[0].gains.slave", &["missing"]);
    let e = error_of(&[(PAIR_GAINS, "gains = { kp-per-s2 = 1.0 }")]);
    assert_error(&e, "pair[0].gains.preset", &["missing"]);
    let e = error_of(&[(PAIR_GAINS, "gains = { master = { kp-per-s2 = inf, kd-per-s = 1.0, kf = 1.0 }, slave = { kp-per-s2 = 1.0, kd-per-s = 1.0, kf = 1.0 } }")]);
    assert_error(
        &e,
        "pair[0].gains.master.kp-per-s2",
        &["inf is not a finite number"],
    );
    let e = error_of(&[(PAIR_GAINS, "gains = {}")]);
    assert_error(&e, "pair[0].gains.preset", &["missing"]);
    let e = error_of(&[(
        PAIR_GAINS,
        "gains = { preset = \"paper-table1\" }\nposition-scale = 0.0",
    )]);
    assert_error(&e, "pair[0].position-scale", &["must be non-zero"]);
    let e = error_of(&[(
        PAIR_GAINS,
        "gains = { preset = \"paper-table1\" }\nforce-scale = -inf",
    )]);
    assert_error(&e, "pair[0].force-scale", &["-inf is not a finite number"]);
    let e = error_of(&[("name = \"teleop\"", "name = \"\"")]);
    assert_error(&e, "pair[0].name", &["empty"]);
    // Hand-off: every value positive, the grip above the release.
    let e = error_of(&[(
        "gains = { preset = \"paper-table1\" }",
        "gains = { preset = \"paper-table1\" }\nhand-off = { torque-nm = 0.004, after-s = 0.5, grip-torque-nm = 0.003 }",
    )]);
    assert_error(
        &e,
        "pair[0].hand-off.grip-torque-nm",
        &["is not above torque-nm = 0.004 N*m"],
    );
    let e = error_of(&[(
        "gains = { preset = \"paper-table1\" }",
        "gains = { preset = \"paper-table1\" }\nhand-off = { torque-nm = 0.004, grip-torque-nm = 0.008 }",
    )]);
    assert_error(&e, "pair[0].hand-off.after-s", &["missing"]);
    let c = config_of(&[(
        "gains = { preset = \"paper-table1\" }",
        "gains = { preset = \"paper-table1\" }\nhand-off = { torque-nm = 0.004, after-s = 0.5, grip-torque-nm = 0.008 }",
    )]);
    let h = c.pairs[0].hand_off.unwrap();
    assert_eq!(
        (h.torque_nm, h.after_s, h.grip_torque_nm),
        (0.004, 0.5, 0.008)
    );
    let parts = crate::daemon::setup::cycle_parts(&c).unwrap();
    let spec = parts.pairs[0].hand_off.unwrap();
    let cycles = (0.5 * f64::from(c.daemon.loop_rate_hz)).ceil() as u32;
    assert_eq!((spec.release_cycles, spec.grip_torque_nm), (cycles, 0.008));
    assert!(config_of(&[]).pairs[0].hand_off.is_none());
}

#[test]
fn gains_presets_convert_with_each_sides_inertia() {
    let c = config_of(&[]);
    let g = c.pairs[0].bilateral_gains();
    let mut expect = BilateralGains::paper_table1(2.0e-5);
    expect.slave.inertia_kg_m2 = 3.0e-5;
    assert_eq!(g, expect);
    assert_eq!(c.pairs[0].gains_source, GainsSource::PaperTable1);
    let c = config_of(&[(PAIR_GAINS, "gains = { preset = \"four-channel\", kp-per-s2 = 2500.0, kd-per-s = 100.0, kf = 1.0 }\nposition-scale = 0.2\nforce-scale = 5.0")]);
    let mut expect = BilateralGains::four_channel(2500.0, 100.0, 1.0, 2.0e-5);
    expect.slave.inertia_kg_m2 = 3.0e-5;
    expect.position_scale = 0.2;
    expect.force_scale = 5.0;
    assert_eq!(c.pairs[0].bilateral_gains(), expect);
    let c = config_of(&[(PAIR_GAINS, "gains = { master = { kp-per-s2 = -1.0, kd-per-s = -2.0, kf = 0.5 }, slave = { kp-per-s2 = 3.0, kd-per-s = 4.0, kf = 0.25 } }")]);
    let g = c.pairs[0].bilateral_gains();
    assert_eq!(
        (g.master.kp_per_s2, g.master.kd_per_s, g.master.kf),
        (-1.0, -2.0, 0.5)
    );
    assert_eq!(
        (
            g.slave.kp_per_s2,
            g.slave.kd_per_s,
            g.slave.kf,
            g.slave.inertia_kg_m2
        ),
        (3.0, 4.0, 0.25, 3.0e-5)
    );
    assert_eq!(c.pairs[0].gains_source, GainsSource::Explicit);
}

#[test]
fn unknown_keys_are_refused_everywhere() {
    let e = error_of(&[(RATE, "loop-rate-hz = 1000\nloop-rate = 1000")]);
    assert_error(
        &e,
        "daemon.loop-rate",
        &["unknown field `loop-rate`", "check the spelling"],
    );
    let e = error_of(&[(
        "bus-load-warn = 0.8",
        "bus-load-warn = 0.8\nbitrate-bps = 1000000",
    )]);
    assert_error(&e, "bus.bitrate-bps", &["unknown field `bitrate-bps`"]);
    let e = error_of(&[(
        PAIR_GAINS,
        "gains = { preset = \"paper-table1\" }\nforce-scael = 1.0",
    )]);
    assert_error(&e, "pair[0].force-scael", &["unknown field"]);
    let e = error_of(&[(PAIR_GAINS, "gains = { preset = \"paper-table2\" }")]);
    assert_error(
        &e,
        "pair[0].gains.preset",
        &["unknown variant `paper-table2`"],
    );
}

#[test]
fn clutch_pedal_is_validated_naming_the_key() {
    use super::tests_support::base_with;
    let with_pedal = |pedal: &str| {
        Config::from_toml_str(&(base_with(&[]) + &format!("\n[clutch]\npedal = {pedal}\n")))
    };
    let c =
        with_pedal("{ can-id = 0x18A, byte = 1, bit = 7, pressed-when = 0, timeout-ms = 50.0 }")
            .unwrap();
    assert_eq!(
        c.clutch.pedal,
        Some(crate::control::PedalInput {
            can_id: 0x18A,
            byte: 1,
            bit: 7,
            pressed_when_set: false,
            timeout_ns: 50_000_000,
        })
    );
    for (pedal, key, needle) in [
        (
            "{ byte = 0, bit = 0, timeout-ms = 50.0 }",
            "clutch.pedal.can-id",
            "11-bit id",
        ),
        (
            "{ can-id = 0x800, byte = 0, bit = 0, timeout-ms = 50.0 }",
            "clutch.pedal.can-id",
            "0 <= can-id <= 2047",
        ),
        (
            "{ can-id = 0x18A, byte = 8, bit = 0, timeout-ms = 50.0 }",
            "clutch.pedal.byte",
            "0 <= byte <= 7",
        ),
        (
            "{ can-id = 0x18A, byte = 0, bit = 8, timeout-ms = 50.0 }",
            "clutch.pedal.bit",
            "0 <= bit <= 7",
        ),
        (
            "{ can-id = 0x18A, byte = 0, bit = 0, pressed-when = 2, timeout-ms = 50.0 }",
            "clutch.pedal.pressed-when",
            "normally open",
        ),
        (
            "{ can-id = 0x18A, byte = 0, bit = 0 }",
            "clutch.pedal.timeout-ms",
            "longest gap",
        ),
        (
            "{ can-id = 0x18A, byte = 0, bit = 0, timeout-ms = 0.0 }",
            "clutch.pedal.timeout-ms",
            "0 ms is outside",
        ),
        (
            "{ can-id = 0x18A, byte = 0, bit = 0, timeout-ms = 20000.0 }",
            "clutch.pedal.timeout-ms",
            "20000 ms is outside",
        ),
        // TPDO1 of node 1, the master's drive.
        (
            "{ can-id = 0x181, byte = 0, bit = 0, timeout-ms = 50.0 }",
            "clutch.pedal.can-id",
            "axis[0] (\"master\") answers on",
        ),
    ] {
        let e = with_pedal(pedal).unwrap_err();
        assert_error(&e, key, &[needle]);
    }
}
