//! A whole arm in the per-axis loop: the shipped 3-DOF master URDF simulated with its
//! coupled dynamics (`ArmPlant`, geared DC motors at every joint) and run by the daemon's
//! `Controller` with the arm's g(q) (`ArmCoupling`), in lockstep at 1 kHz.
//!
//! - Gravity hold with g(q) stops the arm anywhere; hold without a gravity model lets
//!   it fall.
//! - The RTOB with g(q) reads the true external torque on each joint (at rest and while a
//!   push moves the arm), where the arm's gravity at the motors is many times the bound.

use nalgebra::Vector3;
use rtobd::control::{ArmCoupling, ArmJointAxis};
use rtobd::filter::Discretization;
use rtobd::model::arm::{JointArray, MAX_ARM_JOINTS};
use rtobd::model::{FrictionParams, MotorParams, NominalParams};
use rtobd::observer::{ObserverConfig, RtobModel};
use rtobd::rt::{AxisOutput, AxisSpec, Controller, Mode, StopSpec};
use rtobd::sim::{ArmMotor, ArmPlant, ArmPlantConfig};
use rtobd::urdf::arm_from_urdf;

const PERIOD_S: f64 = 1e-3;
const RATIO: f64 = 1.0 / 80.0;
const EFFICIENCY: f64 = 0.9;
const SMOOTHING_RAD_S: f64 = 0.05;

fn friction() -> FrictionParams {
    FrictionParams {
        coulomb_nm: 0.004,
        static_nm: 0.006,
        stribeck_velocity_rad_s: 0.5,
        viscous_nm_s_per_rad: 2.0e-5,
    }
}

struct Rig {
    plant: ArmPlant,
    ctl: Controller,
    n: usize,
}

/// What the controller knows of the arm.
#[derive(Clone, Copy, PartialEq)]
enum Model {
    /// Nothing: its axes have no gravity model.
    None,
    /// g(q).
    Gravity,
    /// g(q), and `M(q)q_ddot + C q_dot` in the RTOB.
    Dynamics,
}

/// The 3-DOF master behind 80:1 gearboxes.
fn rig(model: Model, posture_rad: [f64; 3]) -> Rig {
    rig_for(
        "master-3dof",
        &[RATIO; 3],
        EFFICIENCY,
        1e-3,
        model,
        &posture_rad,
    )
}

/// An arm from a shipped URDF with the paper's motor at every joint.
fn rig_for(
    stem: &str,
    ratios: &[f64],
    efficiency: f64,
    hold_damping_nm_s_per_rad: f64,
    model: Model,
    posture_rad: &[f64],
) -> Rig {
    let text = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("config/urdf/{stem}.urdf")),
    )
    .unwrap();
    let arm = arm_from_urdf(&text, Vector3::new(0.0, 0.0, -9.80665)).unwrap();
    let n = arm.model.joint_count();
    assert_eq!((ratios.len(), posture_rad.len()), (n, n));
    let motor = MotorParams::paper_default();
    let motors: [ArmMotor; MAX_ARM_JOINTS] = std::array::from_fn(|i| ArmMotor {
        motor,
        friction: friction(),
        ratio: ratios.get(i).copied().unwrap_or(1.0),
        efficiency,
        zero_offset_rad: 0.0,
    });
    let theta0: JointArray = std::array::from_fn(|i| {
        if i < n {
            posture_rad[i] / ratios[i]
        } else {
            0.0
        }
    });
    let plant = ArmPlant::new(
        ArmPlantConfig {
            model: arm.model,
            motors,
            max_substep_s: 1e-4,
            friction_smoothing_rad_s: SMOOTHING_RAD_S,
        },
        &theta0,
    );
    let mass = arm.model.mass_matrix_kg_m2(plant.q_rad());
    let observer = ObserverConfig {
        period_s: PERIOD_S,
        velocity_cutoff_rad_s: 2.0 * std::f64::consts::PI * 200.0,
        dob_cutoff_rad_s: 2.0 * std::f64::consts::PI * 30.0,
        rtob_cutoff_rad_s: 2.0 * std::f64::consts::PI * 30.0,
        discretization: Discretization::ZeroOrderHold,
    };
    let specs: Vec<AxisSpec> = (0..n)
        .map(|i| {
            let rtob = RtobModel {
                torque_constant_nm_per_a: motor.torque_constant_nm_per_a,
                // The rotor plus the arm inertia this joint sees at the start posture.
                inertia_kg_m2: motor.inertia_kg_m2
                    + ratios[i] * ratios[i] / efficiency * mass[i][i],
                friction: Some(friction()),
                friction_sign_smoothing_rad_s: SMOOTHING_RAD_S,
                gravity: None,
            };
            let mut spec =
                AxisSpec::without_hold(observer, NominalParams::paper_default(), rtob, 5.0);
            spec.hold_damping_nm_s_per_rad = hold_damping_nm_s_per_rad;
            spec
        })
        .collect();
    let stop = StopSpec {
        damping_nm_s_per_rad: 1e-3,
        stop_cycles: 100,
    };
    let mut ctl = Controller::new(&specs, &[], stop, 1);
    if model != Model::None {
        let joints: Vec<ArmJointAxis> = (0..n)
            .map(|axis| ArmJointAxis {
                axis,
                ratio: ratios[axis],
                efficiency,
                zero_offset_rad: 0.0,
                rotor_inertia_kg_m2: motor.inertia_kg_m2,
            })
            .collect();
        let coupling = ArmCoupling::new(arm.model, &joints)
            .unwrap()
            .with_rtob_dynamics(model == Model::Dynamics);
        ctl = ctl.with_arms(&[coupling]);
    }
    ctl.set_mode(Mode::Hold);
    Rig { plant, ctl, n }
}

/// Runs `cycles` periods with `external_nm` (motor side) on the joints; calls `each` with
/// the cycle, the outputs and the plant's truth.
fn run(
    rig: &mut Rig,
    cycles: usize,
    external_nm: impl Fn(usize) -> JointArray,
    mut each: impl FnMut(usize, &[AxisOutput], &[rtobd::sim::ArmJointTruth]),
) {
    let n = rig.n;
    let mut out = vec![AxisOutput::default(); n];
    let mut current = [0.0; MAX_ARM_JOINTS];
    for k in 0..cycles {
        let ext = external_nm(k);
        let truth = rig.plant.advance(&current, &ext, PERIOD_S);
        let theta: Vec<Option<f64>> = truth[..n].iter().map(|t| Some(t.theta_rad)).collect();
        rig.ctl.step(&theta, &mut out);
        for (c, o) in current.iter_mut().zip(&out) {
            *c = o.current_a;
        }
        each(k, &out, &truth[..n]);
    }
}

#[test]
fn gravity_hold_with_the_arm_model_stops_the_arm_anywhere() {
    for posture in [[0.3, 0.5, 1.2], [-0.8, -0.6, 0.4], [1.0, 1.0, 1.8]] {
        let mut held = rig(Model::Gravity, posture);
        let q0 = *held.plant.q_rad();
        run(&mut held, 3000, |_| [0.0; MAX_ARM_JOINTS], |_, _, _| {});
        let drift: f64 = (0..3)
            .map(|i| (held.plant.q_rad()[i] - q0[i]).abs())
            .fold(0.0, f64::max);
        let mut unheld = rig(Model::None, posture);
        run(&mut unheld, 3000, |_| [0.0; MAX_ARM_JOINTS], |_, _, _| {});
        let fall: f64 = (0..3)
            .map(|i| (unheld.plant.q_rad()[i] - q0[i]).abs())
            .fold(0.0, f64::max);
        eprintln!(
            "posture {posture:?}: drift in 3 s with g(q) {drift:.2e} rad, without {fall:.2e} rad"
        );
        assert!(drift < 1e-3, "held arm drifted {drift} rad at {posture:?}");
        assert!(
            fall > 100.0 * drift.max(1e-4),
            "without g(q) it should fall: {fall} rad"
        );
    }
}

#[test]
fn the_rtob_with_the_arm_model_reads_the_true_external_torque() {
    // From 1 s on, a hand pushes joint 1 (the shoulder) with 4 mN*m at the motor.
    let push = |k: usize| {
        let mut e = [0.0; MAX_ARM_JOINTS];
        if k >= 1000 {
            e[1] = 0.004;
        }
        e
    };
    let posture = [0.4, 0.3, 1.0];
    let mut with = rig(Model::Gravity, posture);
    let mut worst_with = [0.0_f64; 3];
    let mut gravity_at_rest = [0.0_f64; 3];
    run(&mut with, 1500, push, |k, out, truth| {
        for (i, (o, t)) in out.iter().zip(truth).enumerate() {
            if (500..1000).contains(&k) || k >= 1300 {
                worst_with[i] = worst_with[i].max((o.estimate.rtob_nm - t.external_nm).abs());
            }
            if k == 999 {
                gravity_at_rest[i] = t.gravity_nm;
            }
        }
    });
    eprintln!("RTOB error with g(q): {worst_with:?} N*m per joint; gravity at the motors {gravity_at_rest:?} N*m");
    // Were g(q) not subtracted, the RTOB would read the gravity torque: far above the bound.
    assert!(
        gravity_at_rest[1].abs() > 10.0 * (0.1 * 0.004 + 2e-4),
        "{gravity_at_rest:?}"
    );
    for (i, worst) in worst_with.iter().enumerate() {
        assert!(
            *worst < 0.1 * 0.004 + 2e-4,
            "joint {i}: RTOB off the true external torque by {worst} N*m"
        );
    }
}

/// A contact force (and, on the 7-DOF arm, a torque) held on the tool while the arm is in
/// hold: the wrench estimated from the joints' RTOBs and the Jacobian at the measured
/// posture against the wrench applied (turned into joint loads by the plant's own posture).
fn tip_wrench_case(
    stem: &str,
    ratios: &[f64],
    efficiency: f64,
    posture: &[f64],
    force_n: [f64; 3],
    torque_nm: [f64; 3],
) -> (f64, f64) {
    let mut rig = rig_for(stem, ratios, efficiency, 2e-3, Model::Gravity, posture);
    let n = rig.n;
    let model = *rig.plant.config();
    let (f, m) = (Vector3::from(force_n), Vector3::from(torque_nm));
    let mut out = vec![AxisOutput::default(); n];
    let mut current = [0.0; MAX_ARM_JOINTS];
    let mut external = [0.0; MAX_ARM_JOINTS];
    let (mut err_f, mut err_m, mut count) = (0.0, 0.0, 0);
    for k in 0..2000 {
        let truth = rig.plant.advance(&current, &external, PERIOD_S);
        let theta: Vec<Option<f64>> = truth[..n].iter().map(|t| Some(t.theta_rad)).collect();
        rig.ctl.step(&theta, &mut out);
        for (c, o) in current.iter_mut().zip(&out) {
            *c = o.current_a;
        }
        // From 0.5 s on the environment pushes the tool: joint i is loaded with
        // -(J^T W)_i, (r/eta) of it at the motor.
        if k >= 500 {
            let j = model.model.tool_jacobian(rig.plant.q_rad());
            for i in 0..n {
                let jt_w: f64 = (0..3)
                    .map(|r| j[(r, i)] * f[r] + j[(3 + r, i)] * m[r])
                    .sum();
                let mo = &model.motors[i];
                external[i] = -mo.ratio / mo.efficiency * jt_w;
            }
        }
        if k >= 1000 {
            let w = rig.ctl.tip_wrench(0).unwrap();
            assert!(w.force_valid, "{w:?}");
            let ef = Vector3::from(w.force_base_n) - f;
            err_f += ef.norm_squared();
            if w.torque_valid {
                err_m += (Vector3::from(w.torque_base_nm) - m).norm_squared();
            }
            count += 1;
        }
    }
    let q_moved = rig
        .plant
        .q_rad()
        .iter()
        .zip(posture)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    let rms_f = (err_f / count as f64).sqrt();
    let rms_m = (err_m / count as f64).sqrt();
    eprintln!("{stem}: tip force {force_n:?} N, torque {torque_nm:?} N*m: RMS error {rms_f:.4} N, {rms_m:.5} N*m over 1 s (the arm moved {q_moved:.4} rad)");
    (rms_f / f.norm(), rms_m / m.norm().max(1e-12))
}

#[test]
fn the_tip_force_comes_from_the_joint_rtobs() {
    // 3 joints: the force only.
    let (rel_f, _) = tip_wrench_case(
        "master-3dof",
        &[RATIO; 3],
        EFFICIENCY,
        &[0.3, 0.5, 1.2],
        [1.0, -0.5, 2.0],
        [0.0; 3],
    );
    assert!(
        rel_f < 0.05,
        "3-DOF tip force off by {:.1} %",
        100.0 * rel_f
    );
    // 7 joints: force and torque.
    let ratios = [1.0 / 160.0, 1.0 / 160.0, 0.01, 0.01, 0.02, 0.02, 0.02];
    let (rel_f, rel_m) = tip_wrench_case(
        "slave-7dof",
        &ratios,
        0.8,
        &[0.2, 0.6, -0.3, -1.2, 0.4, 0.8, 0.1],
        [2.0, 1.0, -3.0],
        [0.1, -0.05, 0.08],
    );
    assert!(
        rel_f < 0.05,
        "7-DOF tip force off by {:.1} %",
        100.0 * rel_f
    );
    assert!(
        rel_m < 0.05,
        "7-DOF tip torque off by {:.1} %",
        100.0 * rel_m
    );
}

/// A hand swings every joint of the 3-DOF arm at once (1.3-1.9 Hz torques at the motors)
/// while it is in hold: the links' inertia and their coupling (off-diagonal M(q), C q_dot)
/// now load each motor. With `M(q)q_ddot + C q_dot` in the RTOB its error is what the
/// 30 Hz filter's lag leaves (about w/g of the signal); with g(q) alone and a constant
/// inertia, the RTOB reads the coupling as external torque.
#[test]
fn the_rtob_with_the_arm_dynamics_reads_the_external_torque_while_the_arm_swings() {
    let amplitude_nm = [0.03, 0.05, 0.03];
    let frequency_hz = [1.3, 1.9, 1.6];
    let push = |k: usize| {
        let t = k as f64 * PERIOD_S;
        let mut e = [0.0; MAX_ARM_JOINTS];
        for ((e, a), f) in e.iter_mut().zip(amplitude_nm).zip(frequency_hz) {
            *e = a * (std::f64::consts::TAU * f * t).sin();
        }
        e
    };
    let rms_error = |model: Model| {
        // Light hold damping, so that the hand really moves the arm.
        let mut r = rig_for(
            "master-3dof",
            &[RATIO; 3],
            EFFICIENCY,
            2e-5,
            model,
            &[0.3, 0.6, 1.0],
        );
        let (mut sum2, mut signal2, mut swing, mut count) = ([0.0; 3], [0.0; 3], 0.0_f64, 0);
        let q0 = *r.plant.q_rad();
        run(&mut r, 4000, push, |k, out, truth| {
            for (t, q) in truth.iter().zip(q0) {
                swing = swing.max((RATIO * t.theta_rad - q).abs());
            }
            if k >= 1000 {
                for i in 0..3 {
                    sum2[i] += (out[i].estimate.rtob_nm - truth[i].external_nm).powi(2);
                    signal2[i] += truth[i].external_nm.powi(2);
                }
                count += 1;
            }
        });
        let rms = |v: [f64; 3]| v.map(|x| (x / f64::from(count)).sqrt());
        (rms(sum2), rms(signal2), swing)
    };
    let (with, signal, swing) = rms_error(Model::Dynamics);
    let (without, _, _) = rms_error(Model::Gravity);
    eprintln!(
        "RTOB error RMS per joint: with M(q)q_ddot + C q_dot {with:?} N*m, with g(q) alone {without:?} N*m (signal {signal:?} N*m; the arm swung up to {swing:.2} rad)"
    );
    for i in 0..3 {
        let w = std::f64::consts::TAU * frequency_hz[i];
        let lag = signal[i] * w / (w * w + (std::f64::consts::TAU * 30.0).powi(2)).sqrt();
        assert!(
            with[i] < 1.5 * lag + 2e-4,
            "joint {i}: {} N*m RMS with the arm's dynamics, the filter lag alone is {lag}",
            with[i]
        );
    }
    assert!(
        (0..3).any(|i| without[i] > 3.0 * with[i]),
        "the dynamics should matter here: {without:?} vs {with:?}"
    );
}
