//! The arm model against Pinocchio, the field's reference implementation, on the shipped
//! URDFs: inverse dynamics (RNEA), gravity, mass matrix (CRBA), Coriolis/centrifugal
//! torques, forward dynamics solved from M(q) and the bias torques (checked against
//! Pinocchio's ABA), and the tool frame's pose and geometric Jacobian, at a few hundred
//! random states each.
//!
//! The reference numbers are tests/data/arm/*.json, written by scripts/arm-reference.py
//! (Pinocchio 4.1.0 from PyPI `pin`); each records the SHA-256 of the URDF it was
//! computed from, so a changed URDF without regenerated data fails here.

use nalgebra::{DMatrix, DVector, Vector3};
use rtobd::model::arm::{JointArray, MAX_ARM_JOINTS};
use rtobd::model::{FrictionParams, MotorParams};
use rtobd::sim::{ArmMotor, ArmPlant, ArmPlantConfig};
use rtobd::urdf::{arm_from_urdf, UrdfArm};
use serde_json::Value;
use sha2::{Digest, Sha256};
use std::path::Path;

/// Largest relative difference allowed: |ours - pinocchio| <= TOL * max(|pinocchio|, scale),
/// where scale is the largest magnitude of that quantity over the sample (so entries that
/// are zero up to rounding are compared at the quantity's own scale).
const TOL: f64 = 1e-9;

struct Reference {
    arm: UrdfArm,
    json: Value,
}

fn load(stem: &str) -> Reference {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let json: Value = serde_json::from_str(
        &std::fs::read_to_string(root.join(format!("tests/data/arm/{stem}.json"))).unwrap(),
    )
    .unwrap();
    let urdf_path = root.join(json["urdf"].as_str().unwrap());
    let urdf = std::fs::read(&urdf_path).unwrap();
    let digest: String = Sha256::digest(&urdf)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect();
    assert_eq!(
        digest,
        json["urdf_sha256"].as_str().unwrap(),
        "{} changed since its reference data was made: run \
         `$(bash scripts/pinocchio-venv.sh) scripts/arm-reference.py`",
        urdf_path.display()
    );
    let g: Vec<f64> = serde_json::from_value(json["gravity_m_s2"].clone()).unwrap();
    let arm = arm_from_urdf(
        std::str::from_utf8(&urdf).unwrap(),
        Vector3::new(g[0], g[1], g[2]),
    )
    .unwrap();
    Reference { arm, json }
}

fn array(v: &Value) -> JointArray {
    let values: Vec<f64> = serde_json::from_value(v.clone()).unwrap();
    let mut a = [0.0; MAX_ARM_JOINTS];
    a[..values.len()].copy_from_slice(&values);
    a
}

/// Compares `ours` with `theirs` entry by entry; returns the worst relative difference.
fn compare(what: &str, sample: usize, ours: &[f64], theirs: &[f64], scale: f64) -> f64 {
    assert_eq!(ours.len(), theirs.len());
    let mut worst: f64 = 0.0;
    for (i, (a, b)) in ours.iter().zip(theirs).enumerate() {
        let rel = (a - b).abs() / b.abs().max(scale);
        assert!(
            rel <= TOL,
            "{what}, sample {sample}, entry {i}: rtobd {a:e}, Pinocchio {b:e} (relative {rel:e})"
        );
        worst = worst.max(rel);
    }
    worst
}

fn check(stem: &str, joints: &[&str], moving_mass_kg: f64) {
    let Reference { arm, json } = load(stem);
    let n = arm.model.joint_count();
    assert_eq!(arm.joint_names, joints);
    let pin_names: Vec<String> = serde_json::from_value(json["joint_names"].clone()).unwrap();
    assert_eq!(arm.joint_names, pin_names, "same chain order as Pinocchio");
    assert!((arm.model.moving_mass_kg() - moving_mass_kg).abs() < 1e-12);
    assert!((json["moving_mass_kg"].as_f64().unwrap() - moving_mass_kg).abs() < 1e-12);

    let samples = json["samples"].as_array().unwrap();
    assert!(samples.len() >= 200, "a few hundred states");
    let scale_of = |key: &str| {
        samples
            .iter()
            .flat_map(|s| serde_json::from_value::<Vec<Value>>(s[key].clone()).unwrap())
            .flat_map(|v| match v {
                Value::Array(row) => row.iter().map(|x| x.as_f64().unwrap().abs()).collect(),
                x => vec![x.as_f64().unwrap().abs()],
            })
            .fold(0.0, f64::max)
    };
    // The simulated arm with ideal motors (no rotor inertia, friction or damping; r = 1,
    // K_t = 1 N*m/A): its acceleration is Pinocchio's forward dynamics (ABA).
    let ideal = ArmMotor {
        motor: MotorParams {
            inertia_kg_m2: 0.0,
            torque_constant_nm_per_a: 1.0,
            back_emf_v_s_per_rad: 1.0,
            resistance_ohm: 1.0,
            damping_nm_s_per_rad: 0.0,
        },
        friction: FrictionParams::NONE,
        ratio: 1.0,
        efficiency: 1.0,
        zero_offset_rad: 0.0,
    };
    let plant = ArmPlant::new(
        ArmPlantConfig {
            model: arm.model,
            motors: [ideal; MAX_ARM_JOINTS],
            max_substep_s: 1e-4,
            friction_smoothing_rad_s: 0.01,
        },
        &[0.0; MAX_ARM_JOINTS],
    );
    let mut worst = [0.0_f64; 7];
    for (k, s) in samples.iter().enumerate() {
        let (q, qd, qdd) = (
            array(&s["q_rad"]),
            array(&s["qd_rad_s"]),
            array(&s["qdd_rad_s2"]),
        );
        let tau = arm.model.inverse_dynamics_nm(&q, &qd, &qdd);
        let want = array(&s["inverse_dynamics_nm"]);
        worst[0] = worst[0].max(compare(
            "RNEA",
            k,
            &tau[..n],
            &want[..n],
            scale_of("inverse_dynamics_nm"),
        ));
        let g = arm.model.gravity_torques_nm(&q);
        worst[1] = worst[1].max(compare(
            "gravity",
            k,
            &g[..n],
            &array(&s["gravity_nm"])[..n],
            scale_of("gravity_nm"),
        ));
        let c = arm.model.coriolis_torques_nm(&q, &qd);
        worst[2] = worst[2].max(compare(
            "Coriolis",
            k,
            &c[..n],
            &array(&s["coriolis_nm"])[..n],
            scale_of("coriolis_nm"),
        ));
        let m = arm.model.mass_matrix_kg_m2(&q);
        let rows: Vec<Vec<f64>> = serde_json::from_value(s["mass_matrix_kg_m2"].clone()).unwrap();
        let m_scale = scale_of("mass_matrix_kg_m2");
        for (i, row) in rows.iter().enumerate() {
            worst[3] = worst[3].max(compare(&format!("M row {i}"), k, &m[i][..n], row, m_scale));
        }
        // Forward dynamics from our M and bias: q_ddot = M^-1 (tau - C q_dot - g).
        let tau_in = array(&s["aba_tau_nm"]);
        let mass = DMatrix::from_fn(n, n, |i, j| m[i][j]);
        let bias = DVector::from_fn(n, |i, _| tau_in[i] - c[i] - g[i]);
        let qdd_ours = mass
            .cholesky()
            .expect("M(q) positive definite")
            .solve(&bias);
        worst[4] = worst[4].max(compare(
            "forward dynamics",
            k,
            qdd_ours.as_slice(),
            &array(&s["aba_qdd_rad_s2"])[..n],
            scale_of("aba_qdd_rad_s2"),
        ));
        // The tool frame (the chain's last link): pose and Jacobian.
        let pose = arm.model.tool_pose(&q);
        let origin: Vec<f64> = serde_json::from_value(s["tool_origin_m"].clone()).unwrap();
        let rotation: Vec<Vec<f64>> = serde_json::from_value(s["tool_rotation"].clone()).unwrap();
        let jac: Vec<Vec<f64>> = serde_json::from_value(s["tool_jacobian"].clone()).unwrap();
        let j = arm.model.tool_jacobian(&q);
        let mut tool = compare("tool origin", k, pose.origin_m.as_slice(), &origin, 1.0);
        for (r, row) in rotation.iter().enumerate() {
            let ours: Vec<f64> = (0..3).map(|c| pose.rotation[(r, c)]).collect();
            tool = tool.max(compare("tool rotation", k, &ours, row, 1.0));
        }
        for (r, row) in jac.iter().enumerate() {
            let ours: Vec<f64> = (0..n).map(|c| j[(r, c)]).collect();
            tool = tool.max(compare("tool Jacobian", k, &ours, row, 1.0));
        }
        worst[6] = worst[6].max(tool);
        let qdd_plant = plant.acceleration(&q, &qd, &tau_in, &[0.0; MAX_ARM_JOINTS]);
        worst[5] = worst[5].max(compare(
            "simulated arm",
            k,
            &qdd_plant[..n],
            &array(&s["aba_qdd_rad_s2"])[..n],
            scale_of("aba_qdd_rad_s2"),
        ));
    }
    eprintln!(
        "{stem}: {} states, worst relative difference RNEA {:.1e}, gravity {:.1e}, Coriolis {:.1e}, M {:.1e}, forward dynamics {:.1e}, simulated arm {:.1e}, tool pose and Jacobian {:.1e}",
        samples.len(),
        worst[0], worst[1], worst[2], worst[3], worst[4], worst[5], worst[6]
    );
}

#[test]
fn master_3dof_matches_pinocchio() {
    check("master-3dof", &["yaw", "shoulder", "elbow"], 2.0);
}

#[test]
fn slave_7dof_matches_pinocchio() {
    check(
        "slave-7dof",
        &["j1", "j2", "j3", "j4", "j5", "j6", "j7"],
        7.5,
    );
}

/// `[[arm]] dob-inertia-follows-posture`: after a cycle at a posture, every axis's DOB and
/// acceleration controller use `J_m + (r^2/eta) M_ii(q)` with Pinocchio's M(q).
#[test]
fn the_dob_inertia_follows_the_posture_with_pinocchios_mass_matrix() {
    use rtobd::control::{ArmCoupling, ArmJointAxis};
    use rtobd::filter::Discretization;
    use rtobd::model::NominalParams;
    use rtobd::observer::{ObserverConfig, RtobModel};
    use rtobd::rt::{AxisOutput, AxisSpec, Controller, StopSpec};
    let Reference { arm, json } = load("slave-7dof");
    let n = arm.model.joint_count();
    let ratios = [1.0 / 160.0, 1.0 / 160.0, 0.01, 0.01, 0.02, 0.02, 0.02];
    let (efficiency, rotor) = (0.8, 2.0e-5);
    let observer = ObserverConfig {
        period_s: 1e-3,
        velocity_cutoff_rad_s: 1000.0,
        dob_cutoff_rad_s: 300.0,
        rtob_cutoff_rad_s: 200.0,
        discretization: Discretization::ZeroOrderHold,
    };
    let rtob = RtobModel {
        torque_constant_nm_per_a: 0.24,
        inertia_kg_m2: 1e-4,
        friction: None,
        friction_sign_smoothing_rad_s: 0.05,
        gravity: None,
    };
    let specs =
        vec![AxisSpec::without_hold(observer, NominalParams::paper_default(), rtob, 5.0); n];
    let joints: Vec<ArmJointAxis> = (0..n)
        .map(|axis| ArmJointAxis {
            axis,
            ratio: ratios[axis],
            efficiency,
            zero_offset_rad: 0.0,
            rotor_inertia_kg_m2: rotor,
        })
        .collect();
    let stop = StopSpec {
        damping_nm_s_per_rad: 0.0,
        stop_cycles: 1,
    };
    let coupling = ArmCoupling::new(arm.model, &joints)
        .unwrap()
        .with_dob_inertia_following_posture(true);
    let mut ctl = Controller::new(&specs, &[], stop, 1).with_arms(&[coupling]);
    let mut out = vec![AxisOutput::default(); n];
    let mut worst = 0.0_f64;
    for s in json["samples"].as_array().unwrap().iter().take(20) {
        let q = array(&s["q_rad"]);
        let theta: Vec<Option<f64>> = (0..n).map(|i| Some(q[i] / ratios[i])).collect();
        ctl.step(&theta, &mut out);
        let rows: Vec<Vec<f64>> = serde_json::from_value(s["mass_matrix_kg_m2"].clone()).unwrap();
        for i in 0..n {
            let expect = rotor + ratios[i] * ratios[i] / efficiency * rows[i][i];
            let got = ctl.axis(i).unwrap().nominal_inertia_kg_m2();
            worst = worst.max((got - expect).abs() / expect);
        }
    }
    eprintln!("DOB inertia vs rotor + (r^2/eta) M_ii from Pinocchio: worst relative {worst:.1e}");
    assert!(worst < 1e-9, "{worst}");
}
