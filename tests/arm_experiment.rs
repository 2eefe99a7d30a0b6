//! The arm experiments (`rtobd experiment`, docs/experiments.md) on their goals: master/
//! slave pairs of the shipped arms at 1 kHz through the daemon's cycle in lockstep, judged
//! against the simulated truth (deterministic: lockstep simulation, fixed seeds).
//!
//! - With the coupled model every joint's RTOB error stays below 1 % of its rated torque
//!   RMS, in free motion and under a periodic disturbance; the per-joint cosine model is
//!   measurably worse on the 3-DOF arm, and on the 7-DOF arm its ignored inertial coupling
//!   closes a loop of gain above one through the pair's force servo (velocity-limit fault).
//! - Against a wall, the tip force from the slave's RTOBs follows the true contact force.

use rtobd::experiment::{
    arm_case_config_edited, run_arm_case, run_arm_case_with, ArmCase, ArmKind, ArmMetrics,
    ArmModelChoice, ArmScenario, ArmTrace,
};

const SETTLE_S: f64 = 0.5;

fn run(arm: ArmKind, scenario: ArmScenario, model: ArmModelChoice) -> (ArmTrace, ArmMetrics) {
    let case = ArmCase {
        arm,
        scenario,
        model,
        duration_s: 3.0,
    };
    let t = run_arm_case(&case).unwrap_or_else(|e| panic!("{e}"));
    let m = ArmMetrics::of(&t, SETTLE_S);
    eprintln!(
        "{}: RTOB err % rated {:?}, tip force err {:.3} N of {:.3} N RMS, swing {:.2} rad, fault {:?}",
        case.name(),
        m.rtob_error_rms_pct_rated
            .iter()
            .map(|x| (x * 100.0).round() / 100.0)
            .collect::<Vec<_>>(),
        m.tip_force_error_rms_n,
        m.tip_force_true_rms_n,
        m.max_swing_rad,
        t.fault
    );
    (t, m)
}

fn worst(m: &ArmMetrics) -> f64 {
    m.rtob_error_rms_pct_rated
        .iter()
        .copied()
        .fold(0.0, f64::max)
}

#[test]
fn the_coupled_model_keeps_every_joint_within_1_percent_of_rated() {
    use ArmModelChoice::*;
    for scenario in [ArmScenario::Free, ArmScenario::Periodic] {
        let (t, coupled) = run(ArmKind::Master3Dof, scenario, Coupled);
        assert!(t.fault.is_none());
        assert!(coupled.max_swing_rad > 0.2, "the hand moved the arm");
        assert!(
            worst(&coupled) < 1.0,
            "{:?}",
            coupled.rtob_error_rms_pct_rated
        );
        let (t, per_joint) = run(ArmKind::Master3Dof, scenario, PerJointCosine);
        assert!(t.fault.is_none());
        assert!(
            worst(&per_joint) > 2.0 * worst(&coupled),
            "per-joint {} % vs coupled {} %",
            worst(&per_joint),
            worst(&coupled)
        );
    }
    let (t, coupled) = run(ArmKind::Slave7Dof, ArmScenario::Free, Coupled);
    assert!(t.fault.is_none(), "{:?}", t.fault);
    assert!(coupled.max_swing_rad > 0.1, "the hand moved the arm");
    assert!(
        worst(&coupled) < 1.0,
        "{:?}",
        coupled.rtob_error_rms_pct_rated
    );
    let (t, _) = run(ArmKind::Slave7Dof, ArmScenario::Free, PerJointCosine);
    let (after_s, why) = t
        .fault
        .expect("the per-joint model destabilises the 7-DOF pair");
    assert!(after_s < 0.5 && why.contains("velocity limit"), "{why}");
}

#[test]
fn the_tip_force_follows_the_wall_force() {
    let (t, m) = run(
        ArmKind::Master3Dof,
        ArmScenario::Contact,
        ArmModelChoice::Coupled,
    );
    assert!(t.fault.is_none());
    assert_eq!(t.tip_force_invalid_cycles, 0);
    assert!(m.tip_force_true_rms_n > 2.0, "the slave touched the wall");
    let relative = m.tip_force_error_rms_n / m.tip_force_true_rms_n;
    assert!(
        relative < 0.15,
        "tip force off by {:.1} % RMS",
        100.0 * relative
    );
    let (_, per_joint) = run(
        ArmKind::Master3Dof,
        ArmScenario::Contact,
        ArmModelChoice::PerJointCosine,
    );
    assert!(per_joint.tip_force_error_rms_n > m.tip_force_error_rms_n);
}

/// `[[arm-pair]] position-scale = 0.5` on the 3-DOF pair: every slave joint follows half
/// its master joint's angle (motor angles, and here the URDF angles: equal gear ratios and
/// zero offsets), after gliding there at the pair's alignment rate on entering bilateral.
#[test]
fn an_arm_pair_scaled_by_half_moves_each_slave_joint_half_its_master_joint() {
    let case = ArmCase {
        arm: ArmKind::Master3Dof,
        scenario: ArmScenario::Free,
        model: ArmModelChoice::Coupled,
        duration_s: 4.0,
    };
    let cfg = arm_case_config_edited(&case, &|t| {
        t.replace(
            "[arm-pair.gains]",
            "position-scale = 0.5\n\n[arm-pair.gains]",
        )
    })
    .unwrap_or_else(|e| panic!("{e}"));
    assert!(cfg
        .pairs
        .iter()
        .all(|p| p.bilateral_gains().position_scale == 0.5));
    let t = run_arm_case_with(&case, &cfg).unwrap_or_else(|e| panic!("{e}"));
    assert!(t.fault.is_none(), "{:?}", t.fault);
    let n = cfg.pairs.len();
    let last_s = 1.0;
    let from = t.q_rad[0].len() - (last_s / t.period_s) as usize;
    for k in 0..n {
        let (m, s) = (&t.q_rad[k][from..], &t.q_rad[n + k][from..]);
        let swing =
            m.iter().copied().fold(f64::MIN, f64::max) - m.iter().copied().fold(f64::MAX, f64::min);
        let worst = m
            .iter()
            .zip(s)
            .map(|(m, s)| (0.5 * m - s).abs())
            .fold(0.0, f64::max);
        eprintln!("joint {k}: master swing {swing:.3} rad, worst |q_m/2 - q_s| {worst:.2e} rad");
        assert!(
            swing > 0.1,
            "joint {k}: the hand moved the master ({swing} rad)"
        );
        assert!(
            worst < 1e-3,
            "joint {k}: slave off half the master by {worst} rad"
        );
    }
}
