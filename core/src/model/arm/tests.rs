//! Closed-form checks of the arm dynamics (the Pinocchio comparison on the shipped URDFs
//! is `tests/arm_dynamics.rs` in the daemon crate, which parses the files).

use super::*;
use nalgebra::{Matrix3, Vector3};

const G: f64 = 9.80665;

fn rod(mass_kg: f64, com_x_m: f64, izz_kg_m2: f64) -> RigidBodyInertia {
    RigidBodyInertia {
        mass_kg,
        com_m: Vector3::new(com_x_m, 0.0, 0.0),
        inertia_com_kg_m2: Matrix3::from_diagonal(&Vector3::new(1e-6, izz_kg_m2, izz_kg_m2)),
    }
}

fn joint(translation_m: Vector3<f64>, body: RigidBodyInertia) -> ArmJoint {
    ArmJoint {
        placement_rotation: Matrix3::identity(),
        placement_translation_m: translation_m,
        axis: Vector3::z(),
        body,
    }
}

fn array(values: &[f64]) -> JointArray {
    let mut a = [0.0; MAX_ARM_JOINTS];
    a[..values.len()].copy_from_slice(values);
    a
}

/// The textbook planar double pendulum in the x-y plane, gravity along -y, angles from +x.
#[test]
fn planar_double_pendulum_matches_the_closed_form() {
    let (m1, l1, c1, i1) = (1.3, 0.4, 0.17, 0.021);
    let (m2, c2, i2) = (0.7, 0.13, 0.008);
    let arm = ArmModel::new(
        &[
            joint(Vector3::zeros(), rod(m1, c1, i1)),
            joint(Vector3::new(l1, 0.0, 0.0), rod(m2, c2, i2)),
        ],
        Vector3::new(0.0, -G, 0.0),
    )
    .unwrap();
    let (q1, q2, qd1, qd2) = (0.6_f64, -1.1_f64, 0.9, -2.3);
    let q = array(&[q1, q2]);

    let g = arm.gravity_torques_nm(&q);
    let g2 = m2 * c2 * G * (q1 + q2).cos();
    let g1 = (m1 * c1 + m2 * l1) * G * q1.cos() + g2;
    assert!(
        (g[0] - g1).abs() < 1e-12 && (g[1] - g2).abs() < 1e-12,
        "{g:?}"
    );
    assert_eq!(&g[2..], &[0.0; MAX_ARM_JOINTS - 2]);

    let m = arm.mass_matrix_kg_m2(&q);
    let m22 = i2 + m2 * c2 * c2;
    let m12 = m22 + m2 * l1 * c2 * q2.cos();
    let m11 = i1 + m1 * c1 * c1 + i2 + m2 * (l1 * l1 + c2 * c2 + 2.0 * l1 * c2 * q2.cos());
    for (got, want) in [
        (m[0][0], m11),
        (m[0][1], m12),
        (m[1][0], m12),
        (m[1][1], m22),
    ] {
        assert!((got - want).abs() < 1e-12, "{m:?}");
    }

    let c = arm.coriolis_torques_nm(&q, &array(&[qd1, qd2]));
    let h = m2 * l1 * c2 * q2.sin();
    let c1_want = -h * (2.0 * qd1 * qd2 + qd2 * qd2);
    let c2_want = h * qd1 * qd1;
    assert!(
        (c[0] - c1_want).abs() < 1e-12 && (c[1] - c2_want).abs() < 1e-12,
        "{c:?}"
    );
}

/// The paper's joint as a one-body arm: `m*g*l_c*cos(q)` and `J_L = I_zz + m*l_c^2`.
#[test]
fn one_link_arm_is_the_papers_link() {
    let link = crate::model::JointParams::paper_default().link;
    let arm = ArmModel::new(
        &[joint(
            Vector3::zeros(),
            rod(link.mass_kg(), link.com_distance_m, link.inertia_zz_kg_m2),
        )],
        Vector3::new(0.0, -link.gravity_m_s2, 0.0),
    )
    .unwrap();
    for q in [-2.0, -0.3, 0.0, 0.8, 2.9] {
        let g = arm.gravity_torques_nm(&array(&[q]))[0];
        assert!((g - link.gravity_load_nm(q)).abs() < 1e-12);
        let m = arm.mass_matrix_kg_m2(&array(&[q]))[0][0];
        assert!((m - link.inertia_about_axis_kg_m2()).abs() < 1e-15);
    }
}

/// A spatial chain with skewed axes, rotated placements and full inertia tensors.
fn spatial_arm() -> ArmModel {
    let body = |m: f64, c: [f64; 3], d: [f64; 3], off: [f64; 3]| RigidBodyInertia {
        mass_kg: m,
        com_m: Vector3::from(c),
        inertia_com_kg_m2: Matrix3::new(
            d[0], off[0], off[1], off[0], d[1], off[2], off[1], off[2], d[2],
        ),
    };
    let j = |rpy: [f64; 3], xyz: [f64; 3], axis: [f64; 3], b| ArmJoint {
        placement_rotation: rotation_from_rpy(rpy[0], rpy[1], rpy[2]),
        placement_translation_m: Vector3::from(xyz),
        axis: Vector3::from(axis),
        body: b,
    };
    ArmModel::new(
        &[
            j(
                [0.1, -0.2, 0.3],
                [0.0, 0.0, 0.1],
                [0.0, 0.0, 1.0],
                body(
                    2.0,
                    [0.01, 0.02, 0.1],
                    [0.02, 0.025, 0.012],
                    [1e-3, -2e-3, 5e-4],
                ),
            ),
            j(
                [1.2, 0.0, -0.4],
                [0.05, 0.0, 0.2],
                [0.0, 1.0, 0.0],
                body(
                    1.5,
                    [0.2, -0.01, 0.0],
                    [0.004, 0.02, 0.021],
                    [2e-4, 1e-4, -3e-4],
                ),
            ),
            j(
                [-0.7, 0.3, 0.0],
                [0.4, 0.02, 0.0],
                [0.3, 0.9, 0.1],
                body(
                    0.8,
                    [0.15, 0.03, -0.02],
                    [0.002, 0.009, 0.01],
                    [0.0, 1e-4, 0.0],
                ),
            ),
            j(
                [0.0, 0.5, 1.0],
                [0.3, 0.0, 0.05],
                [1.0, 0.0, 0.0],
                body(0.3, [0.0, 0.0, 0.05], [5e-4, 5e-4, 2e-4], [0.0, 0.0, 0.0]),
            ),
        ],
        Vector3::new(0.0, 0.0, -G),
    )
    .unwrap()
}

#[test]
fn inverse_dynamics_is_mass_matrix_plus_coriolis_plus_gravity() {
    let arm = spatial_arm();
    let q = array(&[0.3, -1.2, 2.1, 0.4]);
    let qd = array(&[1.1, -0.4, 2.0, -3.0]);
    let qdd = array(&[-2.0, 0.5, 1.5, 4.0]);
    let tau = arm.inverse_dynamics_nm(&q, &qd, &qdd);
    let m = arm.mass_matrix_kg_m2(&q);
    let c = arm.coriolis_torques_nm(&q, &qd);
    let g = arm.gravity_torques_nm(&q);
    for i in 0..4 {
        let m_qdd: f64 = (0..4).map(|j| m[i][j] * qdd[j]).sum();
        assert!((tau[i] - (m_qdd + c[i] + g[i])).abs() < 1e-12, "joint {i}");
    }
}

/// M(q) is the Hessian of the kinetic energy: `q_dot^T M q_dot / 2` equals the sum over
/// bodies of `m*|v_com|^2/2 + omega^T I omega/2`, here from finite-difference velocities
/// of forward kinematics computed independently of the dynamics code.
#[test]
fn mass_matrix_gives_the_kinetic_energy_of_the_bodies() {
    let arm = spatial_arm();
    let q = [0.3, -1.2, 2.1, 0.4];
    let qd = [1.1, -0.4, 2.0, -3.0];
    // World pose of each body at q.
    let poses = |q: &[f64; 4]| {
        let mut rot = Matrix3::identity();
        let mut pos = Vector3::zeros();
        let mut out = [(Matrix3::identity(), Vector3::zeros()); 4];
        for (i, j) in arm.joints().iter().enumerate() {
            pos += rot * j.placement_translation_m;
            rot *= arm.body_rotation(i, q[i]);
            out[i] = (rot, pos);
        }
        out
    };
    let h = 1e-6;
    let plus = poses(&std::array::from_fn(|i| q[i] + h * qd[i]));
    let minus = poses(&std::array::from_fn(|i| q[i] - h * qd[i]));
    let mut energy = 0.0;
    for (i, j) in arm.joints().iter().enumerate() {
        let com = |(r, p): (Matrix3<f64>, Vector3<f64>)| p + r * j.body.com_m;
        let v = (com(plus[i]) - com(minus[i])) / (2.0 * h);
        let r = poses(&q)[i].0;
        let r_dot = (plus[i].0 - minus[i].0) / (2.0 * h);
        let w = r.transpose() * r_dot; // body-frame angular velocity, skew-symmetric
        let omega = Vector3::new(w[(2, 1)], w[(0, 2)], w[(1, 0)]);
        energy += 0.5 * j.body.mass_kg * v.norm_squared()
            + 0.5 * omega.dot(&(j.body.inertia_com_kg_m2 * omega));
    }
    let m = arm.mass_matrix_kg_m2(&array(&q));
    let from_m: f64 = (0..4)
        .flat_map(|a| (0..4).map(move |b| (a, b)))
        .map(|(a, b)| 0.5 * qd[a] * m[a][b] * qd[b])
        .sum();
    assert!(
        (energy - from_m).abs() < 1e-8 * energy,
        "{energy} vs {from_m}"
    );
}

#[test]
fn welding_two_point_masses_gives_the_closed_form() {
    let point = |m: f64, x: f64| RigidBodyInertia {
        mass_kg: m,
        com_m: Vector3::new(x, 0.0, 0.0),
        inertia_com_kg_m2: Matrix3::zeros(),
    };
    let w = point(1.0, 0.0).welded(&point(3.0, 0.4));
    assert_eq!(w.mass_kg, 4.0);
    assert!((w.com_m.x - 0.3).abs() < 1e-15);
    // About the common centre: 1*0.3^2 + 3*0.1^2 = 0.12 about y and z, 0 about x.
    assert!((w.inertia_com_kg_m2[(1, 1)] - 0.12).abs() < 1e-15);
    assert!((w.inertia_com_kg_m2[(2, 2)] - 0.12).abs() < 1e-15);
    assert!(w.inertia_com_kg_m2[(0, 0)].abs() < 1e-15);
    // Turned 90 deg about z and moved: the centre lands at (0.1, 0.3, 0), the rod along y.
    let r = rotation_from_rpy(0.0, 0.0, std::f64::consts::FRAC_PI_2);
    let t = w.transformed(&r, &Vector3::new(0.1, 0.0, 0.0));
    assert!((t.com_m - Vector3::new(0.1, 0.3, 0.0)).norm() < 1e-15);
    assert!((t.inertia_com_kg_m2[(0, 0)] - 0.12).abs() < 1e-15);
    assert!(t.inertia_com_kg_m2[(1, 1)].abs() < 1e-15);
}

#[test]
fn impossible_chains_are_refused_naming_the_joint() {
    let good = joint(Vector3::zeros(), rod(1.0, 0.1, 0.01));
    let g = Vector3::new(0.0, 0.0, -G);
    assert_eq!(
        ArmModel::new(&[], g),
        Err(ArmModelError::JointCount { count: 0 })
    );
    assert_eq!(
        ArmModel::new(&[good; MAX_ARM_JOINTS + 1], g),
        Err(ArmModelError::JointCount { count: 9 })
    );
    let zero_axis = ArmJoint {
        axis: Vector3::zeros(),
        ..good
    };
    assert_eq!(
        ArmModel::new(&[good, zero_axis], g),
        Err(ArmModelError::Axis { joint: 1 })
    );
    let sheared = ArmJoint {
        placement_rotation: Matrix3::from_diagonal(&Vector3::new(1.0, 2.0, 1.0)),
        ..good
    };
    assert_eq!(
        ArmModel::new(&[sheared], g),
        Err(ArmModelError::Placement { joint: 0 })
    );
    let mut body = rod(1.0, 0.1, 0.01);
    body.inertia_com_kg_m2 = Matrix3::from_diagonal(&Vector3::new(0.1, 0.01, 0.01));
    assert_eq!(
        ArmModel::new(&[ArmJoint { body, ..good }], g),
        Err(ArmModelError::Body {
            joint: 0,
            problem: inertia::InertiaError::NotPhysical
        })
    );
    body.mass_kg = -1.0;
    assert_eq!(
        ArmModel::new(&[ArmJoint { body, ..good }], g),
        Err(ArmModelError::Body {
            joint: 0,
            problem: inertia::InertiaError::Mass
        })
    );
    assert_eq!(
        ArmModel::new(&[good], Vector3::new(f64::NAN, 0.0, 0.0)),
        Err(ArmModelError::Gravity)
    );
    // Axes are stored normalised.
    let long = ArmJoint {
        axis: Vector3::new(0.0, 0.0, 5.0),
        ..good
    };
    assert_eq!(
        ArmModel::new(&[long], g).unwrap().joints()[0].axis,
        Vector3::z()
    );
}

/// The geometric Jacobian against finite differences of the tool pose (computed by
/// forward kinematics alone), with a tool frame off the last body.
#[test]
fn tool_jacobian_is_the_derivative_of_the_tool_pose() {
    let arm = spatial_arm().with_tip(
        rotation_from_rpy(0.2, -0.4, 1.0),
        Vector3::new(0.03, -0.02, 0.11),
    );
    let q = array(&[0.3, -1.2, 2.1, 0.4]);
    let j = arm.tool_jacobian(&q);
    let h = 1e-6;
    for i in 0..4 {
        let (mut plus, mut minus) = (q, q);
        plus[i] += h;
        minus[i] -= h;
        let (p, m) = (arm.tool_pose(&plus), arm.tool_pose(&minus));
        let v = (p.origin_m - m.origin_m) / (2.0 * h);
        let r_dot = (p.rotation - m.rotation) / (2.0 * h);
        let w = r_dot * arm.tool_pose(&q).rotation.transpose(); // [omega]x in the base frame
        let omega = Vector3::new(w[(2, 1)], w[(0, 2)], w[(1, 0)]);
        for k in 0..3 {
            assert!((j[(k, i)] - v[k]).abs() < 1e-8, "linear {k} of joint {i}");
            assert!(
                (j[(3 + k, i)] - omega[k]).abs() < 1e-8,
                "angular {k} of joint {i}"
            );
        }
    }
    assert!(j.column(5).iter().all(|x| *x == 0.0));
}

/// A force at the tool, turned into joint load torques `-J_v^T F`, comes back exactly
/// (4 joints: force only, torque flagged); at a stretched-out singular posture nothing
/// is claimed.
#[test]
fn tip_force_is_recovered_from_joint_torques_and_singular_postures_are_flagged() {
    let arm = spatial_arm().with_tip(Matrix3::identity(), Vector3::new(0.0, 0.0, 0.1));
    let q = array(&[0.3, -1.2, 2.1, 0.4]);
    let force = Vector3::new(1.5, -2.0, 0.7);
    let jv = arm.tool_jacobian(&q).fixed_rows::<3>(0).into_owned();
    let tau = -(jv.transpose() * force);
    let mut load = [0.0; MAX_ARM_JOINTS];
    load[..MAX_ARM_JOINTS].copy_from_slice(tau.as_slice());
    let w = arm.tip_wrench(&q, &load);
    assert!(w.force_valid && !w.torque_valid);
    for k in 0..3 {
        assert!((w.force_base_n[k] - force[k]).abs() < 1e-9, "{w:?}");
    }
    assert_eq!(w.torque_base_nm, [0.0; 3]);
    let r = arm.tool_pose(&q).rotation;
    let in_tool = r.transpose() * force;
    for k in 0..3 {
        assert!((w.force_tool_n[k] - in_tool[k]).abs() < 1e-9);
    }
    // One revolute joint about z with the tool on its axis: no force can be seen.
    let on_axis = ArmModel::new(
        &[joint(Vector3::zeros(), rod(1.0, 0.1, 0.01)); 3],
        Vector3::new(0.0, 0.0, -G),
    )
    .unwrap();
    let w = on_axis.tip_wrench(&[0.0; MAX_ARM_JOINTS], &[1.0; MAX_ARM_JOINTS]);
    assert!(!w.force_valid && !w.torque_valid);
    assert_eq!(w.force_base_n, [0.0; 3]);
}
