//! `[[arm]]`: the shipped arm configurations load with their URDFs, and every mistake in
//! the section or in the mapping to the URDF's chain is refused naming the key.

use super::{Config, ConfigError};
use crate::daemon::setup::cycle_parts;
use std::path::{Path, PathBuf};

fn shipped(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("config")
        .join(name)
}

/// The shipped master file with `edits`, written into a directory of its own (with the
/// URDF beside it), loaded.
fn load_edited(test: &str, edits: &[(&str, &str)]) -> Result<Config, ConfigError> {
    let dir = std::env::temp_dir().join(format!("rtobd-arm-{test}-{}", std::process::id()));
    std::fs::create_dir_all(dir.join("urdf")).unwrap();
    std::fs::copy(
        shipped("urdf/master-3dof.urdf"),
        dir.join("urdf/master-3dof.urdf"),
    )
    .unwrap();
    let text = edits.iter().fold(
        std::fs::read_to_string(shipped("master-3dof.toml")).unwrap(),
        |t, (from, to)| super::tests_support::edit(&t, from, to),
    );
    let file = dir.join("arm.toml");
    std::fs::write(&file, text).unwrap();
    let result = Config::load(&file);
    std::fs::remove_dir_all(&dir).unwrap();
    result
}

fn error(test: &str, edits: &[(&str, &str)]) -> ConfigError {
    load_edited(test, edits).expect_err("expected an error")
}

#[test]
fn shipped_arm_files_load_with_their_chains() {
    for (file, arm, joints, mass_kg) in [
        ("master-3dof.toml", "master", 3, 2.0),
        ("slave-7dof.toml", "slave", 7, 7.5),
    ] {
        let c = Config::load(shipped(file)).unwrap_or_else(|e| panic!("{e}"));
        assert!(c.warnings.is_empty(), "{file}: {:?}", c.warnings);
        let a = &c.arms[0];
        assert_eq!((a.name.as_str(), a.joints.len()), (arm, joints));
        let loaded = a.loaded.as_ref().unwrap();
        assert!((loaded.urdf.model.moving_mass_kg() - mass_kg).abs() < 1e-12);
        // Chain order, each joint on the axis named after it.
        for (j, name) in a.joints.iter().zip(&loaded.urdf.joint_names) {
            assert_eq!(&j.urdf_joint, name);
            assert!(c.axes[j.axis].name.ends_with(name.as_str()));
            assert!(c.axes[j.axis].identified.gravity.is_none());
        }
        let parts = cycle_parts(&c).unwrap();
        assert_eq!(parts.arms.len(), 1);
        assert_eq!(parts.arms[0].joint_axes().len(), joints);
        let report = super::report(&c);
        assert!(report.contains(&format!("arm[0] {arm:?}")), "{report}");
    }
}

#[test]
fn mapping_mistakes_name_the_key() {
    let e = error(
        "unmapped",
        &[(
            "    { urdf-joint = \"elbow\", axis = \"m-elbow\", zero-offset-rad = 0.0, rotor-inertia-kg-m2 = 2.0e-5 },\n",
            "",
        )],
    );
    assert_eq!(e.path, "arm[0].joints");
    assert!(
        e.message.contains("URDF joint \"elbow\" has no axis"),
        "{e}"
    );

    let e = error(
        "extra",
        &[("urdf-joint = \"elbow\"", "urdf-joint = \"wrist\"")],
    );
    assert_eq!(e.path, "arm[0].joints");
    assert!(e.message.contains("\"elbow\" has no axis"), "{e}");

    let e = error(
        "unknown-axis",
        &[("axis = \"m-elbow\"", "axis = \"elbow\"")],
    );
    assert_eq!(e.path, "arm[0].joints[2].axis");
    assert!(e.message.contains("\"elbow\" is not an axis"), "{e}");

    let e = error("twice", &[("axis = \"m-elbow\"", "axis = \"m-yaw\"")]);
    assert_eq!(e.path, "arm[0].joints[2].axis");
    assert!(
        e.message.contains("already drives a joint of arm[0]"),
        "{e}"
    );

    let e = error(
        "same-joint",
        &[("urdf-joint = \"elbow\"", "urdf-joint = \"yaw\"")],
    );
    assert_eq!(e.path, "arm[0].joints[2].urdf-joint");

    let e = error(
        "gravity",
        &[(
            "gravity-m-s2 = [0.0, 0.0, -9.80665]",
            "gravity-m-s2 = [0.0, -9.8]",
        )],
    );
    assert_eq!(e.path, "arm[0].gravity-m-s2");

    let e = error(
        "no-file",
        &[(
            "urdf = \"urdf/master-3dof.urdf\"",
            "urdf = \"urdf/none.urdf\"",
        )],
    );
    assert_eq!(e.path, "arm[0].urdf");
    assert!(e.message.contains("cannot read"), "{e}");

    let e = error(
        "not-urdf",
        &[("urdf = \"urdf/master-3dof.urdf\"", "urdf = \"arm.toml\"")],
    );
    assert_eq!(e.path, "arm[0].urdf");
    assert!(
        e.message
            .contains("is not an arm this daemon can use: not a URDF"),
        "{e}"
    );

    // A per-joint gravity model on an arm axis contradicts the arm's g(q).
    let e = error(
        "per-joint-gravity",
        &[(
            "inertia-kg-m2 = 4.3251e-05\n",
            "inertia-kg-m2 = 4.3251e-05\ngravity = { amplitude-motor-nm = 0.02, offset-rad = 0.0 }\n",
        )],
    );
    assert_eq!(e.path, "axis[0].identified.gravity");
    assert!(e.message.contains("whose gravity is the arm's g(q)"), "{e}");

    // So is a simulated link on one: the URDF is the joint's link.
    let e = error(
        "sim-link",
        &[(
            "viscous-nm-s-per-rad = 2.0e-5 }\n\n[[axis]]\nname = \"m-shoulder\"",
            "viscous-nm-s-per-rad = 2.0e-5 }\nlink-load-mass-kg = 1.0\n\n[[axis]]\nname = \"m-shoulder\"",
        )],
    );
    assert_eq!(e.path, "axis[0].sim.link-load-mass-kg");
    assert!(
        e.message.contains("its simulated link is the URDF's"),
        "{e}"
    );
}

/// `rtob-dynamics` needs each joint's rotor inertia, and no more than the axis's whole
/// identified inertia; the shipped arms turn it on and the RTOB then runs on the rotor's.
#[test]
fn rtob_dynamics_needs_the_rotor_inertias() {
    let e = error(
        "no-rotor",
        &[(
            "axis = \"m-shoulder\", zero-offset-rad = 0.0, rotor-inertia-kg-m2 = 2.0e-5",
            "axis = \"m-shoulder\", zero-offset-rad = 0.0",
        )],
    );
    assert_eq!(e.path, "arm[0].joints[1].rotor-inertia-kg-m2");
    assert!(e.message.contains("rtob-dynamics = true needs"), "{e}");

    let e = error(
        "big-rotor",
        &[(
            "axis = \"m-elbow\", zero-offset-rad = 0.0, rotor-inertia-kg-m2 = 2.0e-5",
            "axis = \"m-elbow\", zero-offset-rad = 0.0, rotor-inertia-kg-m2 = 1.0e-3",
        )],
    );
    assert_eq!(e.path, "arm[0].joints[2].rotor-inertia-kg-m2");
    assert!(e.message.contains("more than axis \"m-elbow\""), "{e}");

    let e = error(
        "zero-rotor",
        &[(
            "axis = \"m-elbow\", zero-offset-rad = 0.0, rotor-inertia-kg-m2 = 2.0e-5",
            "axis = \"m-elbow\", zero-offset-rad = 0.0, rotor-inertia-kg-m2 = 0.0",
        )],
    );
    assert_eq!(e.path, "arm[0].joints[2].rotor-inertia-kg-m2");

    // Without it, gravity only, and no rotor inertia needed.
    let c = load_edited(
        "gravity-only",
        &[
            ("rtob-dynamics = true", "rtob-dynamics = false"),
            (
                ", rotor-inertia-kg-m2 = 2.0e-5 },\n    { urdf-joint = \"shoulder\"",
                " },\n    { urdf-joint = \"shoulder\"",
            ),
        ],
    )
    .unwrap();
    assert!(!c.arms[0].rtob_dynamics);
    assert_eq!(c.arms[0].joints[0].rotor_inertia_kg_m2, None);
    assert!(!cycle_parts(&c).unwrap().arms[0].rtob_dynamics);

    let c = Config::load(shipped("master-3dof.toml")).unwrap();
    let parts = cycle_parts(&c).unwrap();
    assert!(parts.arms[0].rtob_dynamics);
    assert!(parts.arms[0]
        .joint_axes()
        .iter()
        .all(|j| j.rotor_inertia_kg_m2 == 2.0e-5));
}

#[test]
fn axis_ranges_beyond_the_urdf_limits_are_warned() {
    let c = load_edited(
        "range",
        &[("position-min-rad = -112.0", "position-min-rad = -200.0")],
    )
    .unwrap();
    assert_eq!(c.warnings.len(), 1, "{:?}", c.warnings);
    assert!(
        c.warnings[0].contains("beyond the URDF's limits [-1.4, 1.4] rad"),
        "{}",
        c.warnings[0]
    );
}

#[test]
fn more_arms_than_a_sample_carries_are_refused() {
    let text = std::fs::read_to_string(shipped("master-3dof.toml")).unwrap();
    let arm = &text[text.find("[[arm]]").unwrap()..];
    let copies = arm.repeat(crate::config::MAX_ARMS);
    let e = error("too-many-arms", &[(arm, &format!("{arm}\n{copies}"))]);
    assert_eq!(e.path, "arm", "{e}");
    assert!(
        e.message
            .contains("9 [[arm]] sections given; allowed: at most 8"),
        "{e}"
    );
}

fn seven_dof_pair(edit: &dyn Fn(String) -> String) -> Result<Config, String> {
    use crate::experiment::{arm_case_config_edited, ArmCase};
    use crate::experiment::{ArmKind, ArmModelChoice, ArmScenario};
    let case = ArmCase {
        arm: ArmKind::Slave7Dof,
        scenario: ArmScenario::Free,
        model: ArmModelChoice::Coupled,
        duration_s: 1.0,
    };
    arm_case_config_edited(&case, edit).map_err(|e| e.to_string())
}

fn seven_dof_pair_error(edit: &dyn Fn(String) -> String) -> String {
    seven_dof_pair(edit).expect_err("expected an error")
}

/// Replace `from` (which must occur once) in a generated pair file.
fn replace<'a>(from: &'a str, to: &'a str) -> impl Fn(String) -> String + 'a {
    move |t: String| {
        assert_eq!(t.matches(from).count(), 1, "{from:?} in\n{t}");
        t.replace(from, to)
    }
}

#[test]
fn an_arm_pair_joins_two_arms_joint_for_joint() {
    let c = seven_dof_pair(&replace(
        "[arm-pair.gains]",
        "position-scale = 0.5\nforce-scale = 2.0\nhand-off = { torque-nm = 0.004, after-s = 0.5, grip-torque-nm = 0.008 }\n\n[arm-pair.gains]",
    ))
    .unwrap();
    assert_eq!(c.pairs.len(), 7);
    for (k, p) in c.pairs.iter().enumerate() {
        let j = k + 1;
        assert_eq!(p.name, format!("arm-j{j}"));
        assert_eq!(c.axes[p.master].name, format!("m-j{j}"));
        assert_eq!(c.axes[p.slave].name, format!("s-j{j}"));
        let g = p.bilateral_gains();
        // The paper's Table I for this joint's own nominal inertias.
        let mut want =
            crate::control::BilateralGains::paper_table1(c.axes[p.master].nominal.inertia_kg_m2);
        want.slave.inertia_kg_m2 = c.axes[p.slave].nominal.inertia_kg_m2;
        (want.position_scale, want.force_scale) = (0.5, 2.0);
        assert_eq!(g, want, "{}", p.name);
        assert_eq!(p.gains_source, super::GainsSource::PaperTable1);
        let h = p.hand_off.unwrap();
        assert_eq!(
            (h.torque_nm, h.after_s, h.grip_torque_nm),
            (0.004, 0.5, 0.008)
        );
    }
    // The daemon's controller gets one pair per joint, and the report names them.
    let parts = cycle_parts(&c).unwrap();
    assert_eq!(parts.pairs.len(), 7);
    assert!(
        super::report(&c).contains("arm-j7"),
        "{}",
        super::report(&c)
    );
}

#[test]
fn arm_pair_mistakes_name_the_key() {
    let e = seven_dof_pair_error(&replace(
        "master = \"master\"\nname = \"arm\"",
        "master = \"left\"\nname = \"arm\"",
    ));
    assert!(
        e.contains("arm-pair[0].master")
            && e.contains("\"left\" is not an [[arm]]; allowed: one of [\"master\", \"slave\"]"),
        "{e}"
    );
    let e = seven_dof_pair_error(&replace(
        "slave = \"slave\"\n\n[arm-pair.gains]",
        "slave = \"master\"\n\n[arm-pair.gains]",
    ));
    assert!(
        e.contains("arm-pair[0].slave") && e.contains("is also the master"),
        "{e}"
    );
    // A slave arm with a joint fewer.
    let e = seven_dof_pair_error(&replace(
        "[[arm.joints]]\naxis = \"s-j7\"\nrotor-inertia-kg-m2 = 0.00002\nurdf-joint = \"j7\"\nzero-offset-rad = 0.0\n",
        "",
    ));
    assert!(
        e.contains("arm-pair[0].slave")
            && e.contains("arm \"slave\" has 6 joints and the master arm \"master\" has 7"),
        "{e}"
    );
    // A joint's axis already in a [[pair]].
    let e = seven_dof_pair_error(&replace(
        "[[arm-pair]]",
        "[[pair]]\nname = \"extra\"\nmaster = \"m-j3\"\nslave = \"s-j3\"\ngains = { preset = \"paper-table1\" }\n\n[[arm-pair]]",
    ));
    assert!(
        e.contains("arm-pair[0].master") && e.contains("axis \"m-j3\" is already in pair[0]"),
        "{e}"
    );
    let e = seven_dof_pair_error(&replace(
        "[arm-pair.gains]",
        "position-scale = 0.0\n\n[arm-pair.gains]",
    ));
    assert!(
        e.contains("arm-pair[0].position-scale") && e.contains("0 is not allowed"),
        "{e}"
    );
    let e = seven_dof_pair_error(&replace(
        "[arm-pair.gains]\npreset = \"paper-table1\"",
        "[arm-pair.gains]\nkp-per-s2 = 1.0",
    ));
    assert!(e.contains("arm-pair[0].gains.preset"), "{e}");
}
