//! Test helpers: a small valid configuration and exact-match edits of it.

use super::{Config, ConfigError};

/// Two CiA 402 axes and a pair; valid, and without warnings. Every value line occurs once,
/// so [`edit`] can target either axis.
pub const BASE: &str = r#"
[daemon]
loop-rate-hz = 1000

[bus]
kind = "sim"
bus-load-warn = 0.8

[[axis]]
name = "master"
protocol = "cia402"
node-id = 1
increments-per-rev = 4096
gear-ratio = 0.0125
gear-efficiency = 0.9
rated-torque-output-nm = 25.3
current-limit-a = 5.0
torque-limit-nm = 1.2
position-min-rad = -200.0
position-max-rad = 200.0
velocity-limit-rad-s = 300.0

[axis.nominal]
inertia-kg-m2 = 2.0e-5
torque-constant-nm-per-a = 0.24

[axis.observer]
velocity-cutoff-hz = 100.0
dob-cutoff-hz = 30.0
rtob-cutoff-hz = 30.0
hold-damping-nm-s-per-rad = 1.0e-4

[[axis]]
name = "slave"
protocol = "cia402"
node-id = 2
increments-per-rev = 8192
gear-ratio = 0.01
rated-torque-output-nm = 20.0
current-limit-a = 4.0
torque-limit-nm = 0.9
position-min-rad = -150.0
position-max-rad = 150.0
velocity-limit-rad-s = 250.0

[axis.nominal]
inertia-kg-m2 = 3.0e-5
torque-constant-nm-per-a = 0.24

[axis.observer]
velocity-cutoff-rad-s = 600.0
dob-cutoff-hz = 25.0
rtob-cutoff-hz = 20.0
hold-damping-nm-s-per-rad = 2.0e-4

[[pair]]
name = "teleop"
master = "master"
slave = "slave"
gains = { preset = "paper-table1" }
"#;

/// `text` with the one occurrence of `from` replaced by `to` (panics unless exactly one,
/// so a test cannot pass because its edit silently did nothing).
pub fn edit(text: &str, from: &str, to: &str) -> String {
    assert_eq!(
        text.matches(from).count(),
        1,
        "edit target {from:?} must occur once"
    );
    text.replacen(from, to, 1)
}

/// [`BASE`] with edits applied in order.
pub fn base_with(edits: &[(&str, &str)]) -> String {
    edits
        .iter()
        .fold(BASE.to_owned(), |t, (from, to)| edit(&t, from, to))
}

/// The error of an edited [`BASE`] (panics if it validates).
pub fn error_of(edits: &[(&str, &str)]) -> ConfigError {
    match Config::from_toml_str(&base_with(edits)) {
        Ok(_) => panic!("expected an error for edits {edits:?}"),
        Err(e) => e,
    }
}

/// Assert `e` is at `path` and its message contains every fragment.
#[track_caller]
pub fn assert_error(e: &ConfigError, path: &str, fragments: &[&str]) {
    assert_eq!(e.path, path, "{e}");
    for f in fragments {
        assert!(e.message.contains(f), "{f:?} not in: {e}");
    }
}

/// The configuration of an edited [`BASE`] (panics on an error).
pub fn config_of(edits: &[(&str, &str)]) -> Config {
    Config::from_toml_str(&base_with(edits)).unwrap_or_else(|e| panic!("{e}"))
}
