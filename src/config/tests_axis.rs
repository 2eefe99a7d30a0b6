//! Validation rules and conversions of `[[axis]]` and its sub-sections.

use super::tests_support::{assert_error, base_with, config_of, error_of, BASE};
use super::Config;
use crate::drive::mit::MitLimits;
use crate::drive::{AnyDrive, DriveProtocol, ProtocolKind};
use crate::filter::Discretization;
use crate::model::FrictionParams;
use crate::sim::{Disturbance, Hand, Wall};

/// Unique line of axis 0 / axis 1 after which keys can be added to that axis.
const A0: &str = "node-id = 1\n";
const A1: &str = "node-id = 2\n";
/// Unique lines of axis 0's observer section.
const OBS0: &str = "hold-damping-nm-s-per-rad = 1.0e-4\n";
const DOB0: &str = "dob-cutoff-hz = 30.0\n";

fn add0(extra: &str) -> (&'static str, String) {
    (A0, format!("{A0}{extra}\n"))
}

fn err0(extra: &str) -> super::ConfigError {
    let (from, to) = add0(extra);
    error_of(&[(from, &to)])
}

#[test]
fn hz_and_rad_s_convert_exactly() {
    let c = config_of(&[]);
    let o = c.axes[0].observer_config();
    // 30 Hz is 60*pi rad/s: exactly the library's conversion, 188.4955592153876 to 16
    // significant digits.
    assert_eq!(o.dob_cutoff_rad_s, crate::units::hz_to_rad_s(30.0));
    assert_eq!(o.dob_cutoff_rad_s, 30.0 * std::f64::consts::TAU);
    assert_eq!(format!("{:.13}", o.dob_cutoff_rad_s), "188.4955592153876");
    assert_eq!(o.rtob_cutoff_rad_s, o.dob_cutoff_rad_s);
    assert_eq!(o.velocity_cutoff_rad_s, 100.0 * std::f64::consts::TAU);
    assert_eq!(
        (o.period_s, o.discretization),
        (1e-3, Discretization::ZeroOrderHold)
    );
    assert_eq!(c.axes[1].observer_config().velocity_cutoff_rad_s, 600.0);
}

#[test]
fn cutoff_given_twice_or_not_at_all() {
    let e = error_of(&[(DOB0, "dob-cutoff-hz = 30.0\ndob-cutoff-rad-s = 188.5\n")]);
    assert_error(
        &e,
        "axis[0].observer.dob-cutoff-rad-s",
        &["give either dob-cutoff-hz or dob-cutoff-rad-s, not both"],
    );
    let e = error_of(&[("rtob-cutoff-hz = 20.0\n", "")]);
    assert_error(
        &e,
        "axis[1].observer.rtob-cutoff-hz",
        &["missing; give either rtob-cutoff-hz or rtob-cutoff-rad-s"],
    );
    let e = error_of(&[(
        "velocity-cutoff-rad-s = 600.0",
        "velocity-cutoff-rad-s = -600.0",
    )]);
    assert_error(
        &e,
        "axis[1].observer.velocity-cutoff-rad-s",
        &["-600 rad/s is outside", "0 < velocity-cutoff-rad-s"],
    );
    let e = error_of(&[(DOB0, "dob-cutoff-hz = nan\n")]);
    assert_error(
        &e,
        "axis[0].observer.dob-cutoff-hz",
        &["NaN is not a finite number"],
    );
    assert_eq!(e.line, Some(29));
}

#[test]
fn above_nyquist_is_an_error_unless_allowed() {
    let e = error_of(&[(DOB0, "dob-cutoff-hz = 600.0\n")]);
    assert_error(
        &e,
        "axis[0].observer.dob-cutoff-hz",
        &[
            "600 Hz is above the Nyquist frequency 500 Hz of the 1000 Hz loop",
            "effective bandwidth is",
            "0 < cut-off <= 500 Hz",
            "allow-above-nyquist = true",
        ],
    );
    let c = config_of(&[(DOB0, "dob-cutoff-hz = 600.0\nallow-above-nyquist = true\n")]);
    assert_eq!(c.warnings.len(), 1, "{:?}", c.warnings);
    assert!(
        c.warnings[0].starts_with("axis[0].observer.dob-cutoff-hz: 600 Hz is above"),
        "{}",
        c.warnings[0]
    );
    assert!(c.warnings[0].ends_with("(allowed by allow-above-nyquist)"));
    // 200 Hz is above a quarter of Nyquist (125 Hz): near Nyquist.
    let c = config_of(&[(DOB0, "dob-cutoff-hz = 200.0\n")]);
    assert_eq!(c.warnings.len(), 1, "{:?}", c.warnings);
    assert!(
        c.warnings[0].contains("200 Hz is close to the Nyquist frequency 500 Hz"),
        "{}",
        c.warnings[0]
    );
}

#[test]
fn observer_options() {
    let c = config_of(&[(OBS0, "hold-damping-nm-s-per-rad = 1.0e-4\ndiscretization = \"tustin\"\nfriction-sign-smoothing-rad-s = 0.2\n")]);
    let a = &c.axes[0];
    assert_eq!(a.observer.discretization, Discretization::Tustin);
    assert_eq!(a.rtob_model().friction_sign_smoothing_rad_s, 0.2);
    assert_eq!(a.gravity_hold().damping_nm_s_per_rad, 1.0e-4);
    let e = error_of(&[(OBS0, "")]);
    assert_error(
        &e,
        "axis[0].observer.hold-damping-nm-s-per-rad",
        &["missing"],
    );
    let e = error_of(&[(
        OBS0,
        "hold-damping-nm-s-per-rad = 1.0e-4\nfriction-feedforward = true\n",
    )]);
    assert_error(
        &e,
        "axis[0].observer.friction-feedforward",
        &["no identified friction"],
    );
    let text = base_with(&[(
        "[axis.observer]\nvelocity-cutoff-hz = 100.0\n",
        "[axis.nosuch]\n",
    )]);
    let e = Config::from_toml_str(&text).unwrap_err();
    assert_error(&e, "axis[0].nosuch", &["unknown field `nosuch`"]);
    let text = &BASE.replacen("[axis.observer]", "[axis.observr]", 1);
    assert_eq!(
        Config::from_toml_str(text).unwrap_err().path,
        "axis[0].observr"
    );
}

#[test]
fn axis_count_names_and_ids() {
    let first_axis = BASE.find("[[axis]]").unwrap();
    let e = Config::from_toml_str(&BASE[..first_axis]).unwrap_err();
    assert_error(&e, "axis", &["0 [[axis]] sections given", "1 to 64"]);
    let e = error_of(&[("name = \"slave\"", "name = \"master\"")]);
    assert_error(
        &e,
        "axis[1].name",
        &["\"master\" is also the name of axis[0]"],
    );
    let e = error_of(&[("name = \"master\"\n", "")]);
    assert_error(&e, "axis[0].name", &["missing"]);
    let e = error_of(&[(A1, "node-id = 1\n")]);
    assert_error(&e, "axis[1].node-id", &["1 is also the node id of axis[0]"]);
    let e = error_of(&[(A1, "node-id = 128\n")]);
    assert_error(
        &e,
        "axis[1].node-id",
        &["128 is outside", "1 <= node-id <= 127"],
    );
    let e = error_of(&[(
        "protocol = \"cia402\"\nnode-id = 2",
        "protocol = \"canopen\"\nnode-id = 2",
    )]);
    assert_error(&e, "axis[1].protocol", &["unknown variant `canopen`"]);
    let e = err0("mit-reply-id = 5");
    assert_error(
        &e,
        "axis[0].mit-reply-id",
        &["applies only to protocol = \"mit-cubemars\""],
    );
}

#[test]
fn mechanics_and_limits() {
    let e = error_of(&[("gear-ratio = 0.0125", "gear-ratio = 80.0")]);
    assert_error(
        &e,
        "axis[0].gear-ratio",
        &["80 is outside", "0 < gear-ratio <= 1", "1/80"],
    );
    let e = error_of(&[("gear-efficiency = 0.9", "gear-efficiency = 0.0")]);
    assert_error(&e, "axis[0].gear-efficiency", &["0 < gear-efficiency <= 1"]);
    let e = error_of(&[("increments-per-rev = 8192", "increments-per-rev = 0")]);
    assert_error(
        &e,
        "axis[1].increments-per-rev",
        &["1 <= increments-per-rev <= 2147483647"],
    );
    let e = error_of(&[("position-max-rad = 150.0", "position-max-rad = -150.0")]);
    assert_error(
        &e,
        "axis[1].position-max-rad",
        &["-150 rad is not above position-min-rad = -150 rad"],
    );
    let e = error_of(&[("current-limit-a = 4.0\n", "")]);
    assert_error(&e, "axis[1].current-limit-a", &["missing"]);
    let e = error_of(&[("velocity-limit-rad-s = 250.0", "velocity-limit-rad-s = inf")]);
    assert_error(
        &e,
        "axis[1].velocity-limit-rad-s",
        &["inf is not a finite number"],
    );
    // 20 N*m at the motor is 63291 per mille of 0.316 N*m: beyond the i16 of 0x6071.
    let e = error_of(&[("torque-limit-nm = 1.2", "torque-limit-nm = 20.0")]);
    assert_error(
        &e,
        "axis[0].torque-limit-nm",
        &[
            "beyond the i16 range of 0x6071",
            "torque-limit-nm <= 10.354372 N*m",
        ],
    );
    let c = config_of(&[("torque-limit-nm = 1.2", "torque-limit-nm = 1.5")]);
    assert_eq!(c.warnings.len(), 1);
    assert!(
        c.warnings[0].starts_with(
            "axis[0].torque-limit-nm = 1.5 N*m is more than current-limit-a * K_tn = 1.2 N*m"
        ),
        "{:?}",
        c.warnings
    );
    // 250 rad/s * 1 ms = 0.25 rad: fine; 600 rad/s moves 0.6 rad, more than the 0.5 rad jump.
    let c = config_of(&[(
        "velocity-limit-rad-s = 250.0",
        "velocity-limit-rad-s = 600.0",
    )]);
    assert!(
        c.warnings[0]
            .starts_with("axis[1]: at velocity-limit-rad-s the motor moves 0.6 rad per cycle"),
        "{:?}",
        c.warnings
    );
}

#[test]
fn nominal_and_identified() {
    let e = error_of(&[("inertia-kg-m2 = 3.0e-5", "inertia-kg-m2 = -3.0e-5")]);
    assert_error(
        &e,
        "axis[1].nominal.inertia-kg-m2",
        &["-0.00003 kg*m^2 is outside", "0 < inertia-kg-m2 kg*m^2"],
    );
    let e = error_of(&[(
        "[axis.nominal]\ninertia-kg-m2 = 3.0e-5\ntorque-constant-nm-per-a = 0.24\n",
        "",
    )]);
    assert_error(
        &e,
        "axis[1].nominal",
        &["missing; give an [axis.nominal] section"],
    );
    let c = config_of(&[]);
    let m = c.axes[0].rtob_model();
    assert_eq!(
        (m.inertia_kg_m2, m.torque_constant_nm_per_a),
        (2.0e-5, 0.24)
    );
    assert_eq!((m.friction, m.gravity), (None, None));
    let ident = "[axis.identified]\ninertia-kg-m2 = 2.5e-5\nfriction = { coulomb-nm = 0.008, static-nm = 0.011 }\n\
                 gravity = { amplitude-motor-nm = 0.0245, offset-rad = 0.1 }\ncalibration-file = \"/var/lib/rtobd/master.toml\"\n\n[axis.observer]\nvelocity-cutoff-hz";
    let c = config_of(&[("[axis.observer]\nvelocity-cutoff-hz", ident)]);
    let a = &c.axes[0];
    let m = a.rtob_model();
    assert_eq!(
        (m.inertia_kg_m2, m.torque_constant_nm_per_a),
        (2.5e-5, 0.24)
    );
    assert_eq!(
        m.friction,
        Some(FrictionParams {
            coulomb_nm: 0.008,
            static_nm: 0.011,
            stribeck_velocity_rad_s: 0.0,
            viscous_nm_s_per_rad: 0.0
        })
    );
    let g = m.gravity.unwrap();
    assert_eq!(
        (g.amplitude_motor_nm, g.ratio, g.offset_rad),
        (0.0245, 0.0125, 0.1)
    );
    assert_eq!(a.gravity_hold().gravity, g);
    assert_eq!(
        a.identified
            .calibration_file
            .as_deref()
            .and_then(|p| p.to_str()),
        Some("/var/lib/rtobd/master.toml")
    );
    let bad = ident.replace("static-nm = 0.011", "static-nm = 0.001");
    let e = error_of(&[("[axis.observer]\nvelocity-cutoff-hz", &bad)]);
    assert_error(
        &e,
        "axis[0].identified.friction.static-nm",
        &["0.001 N*m is outside", "0.008 <= static-nm"],
    );
    let bad = ident.replace("coulomb-nm = 0.008", "coulomb-nm = nan");
    let e = error_of(&[("[axis.observer]\nvelocity-cutoff-hz", &bad)]);
    assert_error(
        &e,
        "axis[0].identified.friction.coulomb-nm",
        &["NaN is not a finite number"],
    );
    let bad = ident.replace("amplitude-motor-nm = 0.0245, ", "");
    let e = error_of(&[("[axis.observer]\nvelocity-cutoff-hz", &bad)]);
    assert_error(
        &e,
        "axis[0].identified.gravity.amplitude-motor-nm",
        &["missing"],
    );
}

#[test]
fn cia402_drive_config_builds_a_drive() {
    let c = config_of(&[]);
    let d = c.axes[0].drive_config();
    assert_eq!(
        (d.protocol, d.node_id, d.torque_limit_nm),
        (ProtocolKind::Cia402Cst, 1, 1.2)
    );
    assert_eq!(d.scaling.increments_per_rad, 4096.0 / std::f64::consts::TAU);
    // 25.3 N*m / 80 = 0.31625 N*m -> 316 mN*m.
    assert_eq!(d.scaling.rated_torque_mnm, 316);
    let drive = AnyDrive::from_config(&d).unwrap();
    assert_eq!(
        drive.rx_ids().as_slice(),
        &[0x181, 0x281, 0x081, 0x701, 0x581]
    );
}

#[test]
fn mit_axes() {
    let damiao =
        |id: u8, reply: &str| format!("protocol = \"mit-damiao\"\nnode-id = {id}\n{reply}");
    let c = config_of(&[(
        "protocol = \"cia402\"\nnode-id = 2\n",
        &damiao(
            2,
            "mit-reply-id = 0x12\nmit-limits = { t-max-nm = 5.0, t-min-nm = -5.0 }\n",
        ),
    )]);
    let d = c.axes[1].drive_config();
    assert_eq!(
        (d.protocol, d.mit_reply_id),
        (ProtocolKind::MitDamiao, 0x12)
    );
    assert_eq!(
        d.scaling.mit_limits,
        MitLimits {
            t_min: -5.0,
            t_max: 5.0,
            ..MitLimits::DM_J4310
        }
    );
    assert!(AnyDrive::from_config(&d).is_ok());
    // SYNC + 3 CiA 402 frames + Damiao 8 B command and 8 B reply: 55 + 325 + 2*135.
    assert_eq!(c.bus_load[0].bits_per_cycle, 650);
    let e = error_of(&[(
        "protocol = \"cia402\"\nnode-id = 2\n",
        &damiao(2, "mit-reply-id = 0x800\n"),
    )]);
    assert_error(&e, "axis[1].mit-reply-id", &["0 <= mit-reply-id <= 2047"]);
    let e = error_of(&[(
        "protocol = \"cia402\"\nnode-id = 2\n",
        &damiao(2, "mit-limits = { t-max-nm = -20.0 }\n"),
    )]);
    assert_error(
        &e,
        "axis[1].mit-limits.t-max-nm",
        &["-20 is not above the range's lower end -10"],
    );
    let e = error_of(&[(
        "protocol = \"cia402\"\nnode-id = 2\n",
        &damiao(2, "mit-limits = { t-min-nm = 0.95 }\n"),
    )]);
    assert_error(
        &e,
        "axis[1].torque-limit-nm",
        &["leaves no torque inside the mit-damiao range 0.95..10 N*m"],
    );
    // A reply id that is also CiA 402 node 1's TPDO1.
    let e = error_of(&[(
        "protocol = \"cia402\"\nnode-id = 2\n",
        &damiao(2, "mit-reply-id = 0x181\n"),
    )]);
    assert_error(&e, "axis[1].mit-reply-id", &["0x181 is also a CANopen id"]);
    // Two Damiao motors, ids 0x02 and 0x12, same reply id: their replies look alike.
    let both = [
        (
            "protocol = \"cia402\"\nnode-id = 1\n",
            damiao(0x12, "mit-reply-id = 0x30\n"),
        ),
        (
            "protocol = \"cia402\"\nnode-id = 2\n",
            damiao(2, "mit-reply-id = 0x30\n"),
        ),
    ];
    let e = error_of(&[(both[0].0, &both[0].1), (both[1].0, &both[1].1)]);
    assert_error(
        &e,
        "axis[1].mit-reply-id",
        &["0x30 is shared with axis[0]", "low nibble"],
    );
}

#[test]
fn sim_section_builds_plant_and_environment() {
    let sim = "[axis.sim]\ninertia-variation-percent = 10.0\ntorque-constant-variation-percent = -5.0\n\
               link-load-mass-kg = 1.0\nlink-com-distance-m = 0.1\ncurrent-lag-ms = 0.2\nquantise-encoder = false\nseed = 9\n\
               friction = { coulomb-nm = 0.01 }\n\
               disturbance = { kind = \"opposing\", amplitude-nm = 0.02 }\n\
               wall = { angle-rad = 0.2, stiffness-nm-per-rad = 50.0 }\n\
               hand = { amplitude-rad = 0.3, frequency-hz = 0.5, stiffness-nm-per-rad = 20.0 }\n\n[axis.observer]\nvelocity-cutoff-hz";
    let c = config_of(&[("[axis.observer]\nvelocity-cutoff-hz", sim)]);
    let a = &c.axes[0];
    let p = a.plant_config();
    assert!((p.joint.motor.inertia_kg_m2 - 2.2e-5).abs() < 1e-20);
    assert!((p.joint.motor.torque_constant_nm_per_a - 0.228).abs() < 1e-15);
    assert_eq!(
        (p.current_lag_s, p.quantise_encoder, p.seed),
        (0.2e-3, false, 9)
    );
    assert_eq!(p.joint.encoder_pulses_per_rev, 4096);
    assert_eq!(p.joint.friction, FrictionParams::coulomb_viscous(0.01, 0.0));
    assert_eq!(p.joint.link.mass_kg(), 1.0);
    let env = a.environment();
    assert_eq!(
        env.disturbance,
        Disturbance::Opposing {
            magnitude_nm: 0.02,
            sign_smoothing_rad_s: 0.5
        }
    );
    assert_eq!(
        env.wall,
        Some(Wall {
            angle_rad: 0.2,
            stiffness_nm_per_rad: 50.0,
            damping_nm_s_per_rad: 0.0
        })
    );
    assert_eq!(
        env.hand,
        Some(Hand {
            start_s: 0.0,
            amplitude_rad: 0.3,
            frequency_hz: 0.5,
            offset_rad: 0.0,
            stiffness_nm_per_rad: 20.0,
            damping_nm_s_per_rad: 0.0
        })
    );
    // Defaults: seeds 1, 2 by axis, no environment.
    let c = config_of(&[]);
    assert_eq!(
        (c.axes[0].plant_config().seed, c.axes[1].plant_config().seed),
        (1, 2)
    );
    assert_eq!(c.axes[1].environment(), crate::sim::Environment::default());
    let bad = |from: &str, to: &str| {
        let s = sim.replace(from, to);
        error_of(&[("[axis.observer]\nvelocity-cutoff-hz", &s)])
    };
    assert_error(
        &bad(
            "inertia-variation-percent = 10.0",
            "inertia-variation-percent = -100.0",
        ),
        "axis[0].sim.inertia-variation-percent",
        &[
            "-100 % is outside",
            "-100 < inertia-variation-percent <= 1000 %",
        ],
    );
    assert_error(
        &bad("kind = \"opposing\", ", ""),
        "axis[0].sim.disturbance.kind",
        &["missing"],
    );
    assert_error(
        &bad(
            "amplitude-nm = 0.02 }",
            "amplitude-nm = 0.02, frequency-hz = 3.0 }",
        ),
        "axis[0].sim.disturbance.frequency-hz",
        &["does not apply to kind = \"opposing\""],
    );
    assert_error(
        &bad("kind = \"opposing\"", "kind = \"none\""),
        "axis[0].sim.disturbance.amplitude-nm",
        &["does not apply to kind = \"none\""],
    );
    assert_error(
        &bad("stiffness-nm-per-rad = 50.0", "stiffness-nm-per-rad = 0.0"),
        "axis[0].sim.wall.stiffness-nm-per-rad",
        &["a wall needs a stiffness > 0"],
    );
    assert_error(
        &bad("seed = 9", "seed = 9\ninitial-theta-rad = 300.0"),
        "axis[0].sim.initial-theta-rad",
        &["300 rad is outside", "-200 <= initial-theta-rad <= 200 rad"],
    );
    assert_error(
        &bad("current-lag-ms = 0.2", "current-lag-ms = -inf"),
        "axis[0].sim.current-lag-ms",
        &["-inf is not a finite number"],
    );
    assert_error(
        &bad("hand = { amplitude-rad = 0.3, ", "hand = { "),
        "axis[0].sim.hand.amplitude-rad",
        &["missing"],
    );
    assert_error(
        &bad("wall = { angle-rad", "wall = { angel-rad"),
        "axis[0].sim.wall.angel-rad",
        &["unknown field `angel-rad`"],
    );
}

/// `[axis.sim]`'s drive keys reach the simulated drive, default as documented, and the
/// keys of the other protocol are refused naming the axis's protocol.
#[test]
fn sim_drive_keys_set_the_simulated_drive_and_fit_the_protocol() {
    use crate::sim::drive::SimDriveConfig;
    let at_observer = "[axis.observer]\nvelocity-cutoff-hz";
    let with_sim = |keys: &str| format!("[axis.sim]\n{keys}\n\n{at_observer}");
    // Brake, boot time, own heartbeat and SYNC watchdog of axis 0's simulated drive.
    let cia402_keys = |edits: &[(&str, &str)]| match config_of(edits).axes[0].sim_drive_config() {
        Ok(SimDriveConfig::Cia402(c)) => (
            c.holding_brake,
            c.boot_time_us,
            c.producer_heartbeat_ms,
            c.watchdog_timeout_us,
            c.increments_per_rad,
            c.rated_torque_mnm,
        ),
        other => panic!("axis 0 is CiA 402: {other:?}"),
    };
    // Defaults: brake fitted, boots at once, no heartbeat of its own, the SYNC watchdog
    // of safety.drive-watchdog-ms (100 ms by default); the scaling is the host codec's:
    // 25.3 N*m * 0.0125 = 0.31625 N*m -> 316 mN*m.
    let incr = 4096.0 / std::f64::consts::TAU;
    assert_eq!(cia402_keys(&[]), (true, 0, 0, Some(100_000), incr, 316));
    let keys = "holding-brake = false\nboot-time-ms = 300\nheartbeat-ms = 20\nwatchdog-ms = 7";
    assert_eq!(
        cia402_keys(&[(at_observer, &with_sim(keys))]),
        (false, 300_000, 20, Some(7_000), incr, 316)
    );
    assert_error(
        &error_of(&[(at_observer, &with_sim("command-timeout-ms = 10"))]),
        "axis[0].sim.command-timeout-ms",
        &["applies to MIT drives only", "protocol = \"cia402\""],
    );
    assert_error(
        &error_of(&[(at_observer, &with_sim("boot-time-ms = 60001"))]),
        "axis[0].sim.boot-time-ms",
        &["0 <= boot-time-ms <= 60000"],
    );
    assert_error(
        &error_of(&[(at_observer, &with_sim("watchdog-ms = 0"))]),
        "axis[0].sim.watchdog-ms",
        &["1 <= watchdog-ms <= 60000"],
    );
    let damiao = |sim: &str| {
        config_of(&[
            (
                "protocol = \"cia402\"\nnode-id = 1\n",
                "protocol = \"mit-damiao\"\nnode-id = 1\n",
            ),
            (at_observer, &with_sim(sim)),
        ])
    };
    let SimDriveConfig::Mit(m) = damiao("command-timeout-ms = 10").axes[0]
        .sim_drive_config()
        .unwrap()
    else {
        panic!("axis 0 is MIT");
    };
    assert_eq!(
        (m.motor_id, m.reply_id, m.command_timeout_us),
        (1, 0, 10_000)
    );
    let SimDriveConfig::Mit(m) = damiao("seed = 3").axes[0].sim_drive_config().unwrap() else {
        panic!("axis 0 is MIT");
    };
    assert_eq!(m.command_timeout_us, 50_000, "default");
    let e = Config::from_toml_str(&base_with(&[
        (
            "protocol = \"cia402\"\nnode-id = 1\n",
            "protocol = \"mit-damiao\"\nnode-id = 1\n",
        ),
        (at_observer, &with_sim("holding-brake = true")),
    ]))
    .unwrap_err();
    assert_error(
        &e,
        "axis[0].sim.holding-brake",
        &[
            "applies to CiA 402 drives only",
            "protocol = \"mit-damiao\"",
        ],
    );
}
