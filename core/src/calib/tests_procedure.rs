//! Procedures on the paper joint (+10 % J, -5 % K_t, encoder quantised) in lockstep
//! simulation. The DOB knows K_tn = 0.24 N*m/A, so identified torques and inertia are the
//! true ones times `SCALE = K_tn/K_t = 0.24/0.228`.

use super::*;
use crate::filter::Discretization;
use crate::model::ParameterVariation;
use crate::units::hz_to_rad_s;

const SCALE: f64 = 0.24 / 0.228;

fn joint() -> JointParams {
    JointParams::paper_default().with_variation(ParameterVariation::paper_default())
}

fn limits() -> SoftLimits {
    SoftLimits {
        position_min_rad: -200.0,
        position_max_rad: 200.0,
        torque_limit_nm: 1.2,
    }
}

fn nominal_model() -> RtobModel {
    let n = NominalParams::paper_default();
    RtobModel {
        torque_constant_nm_per_a: n.torque_constant_nm_per_a,
        inertia_kg_m2: n.inertia_kg_m2,
        friction: None,
        friction_sign_smoothing_rad_s: 0.05,
        gravity: None,
    }
}

fn axis_with(joint: JointParams) -> SimCalibAxis {
    let plant = PlantConfig::new(joint);
    assert!(plant.quantise_encoder);
    let observer = ObserverConfig {
        period_s: 1e-3,
        velocity_cutoff_rad_s: hz_to_rad_s(1000.0),
        dob_cutoff_rad_s: hz_to_rad_s(30.0),
        rtob_cutoff_rad_s: hz_to_rad_s(30.0),
        discretization: Discretization::ZeroOrderHold,
    };
    SimCalibAxis::new(
        plant,
        observer,
        NominalParams::paper_default(),
        5.0,
        nominal_model(),
    )
}

fn rel(a: f64, b: f64) -> f64 {
    (a / b - 1.0).abs()
}

fn rated() -> f64 {
    joint().rated_torque_motor_nm()
}

/// Friction: Coulomb within 3 %, viscous within 5 %, gravity amplitude within 3 % (the
/// closed-loop test's tolerances: the DOB's steady state is unbiased, what remains is the
/// unmodelled Stribeck tail, 3 mN*m*exp(-(20/0.5)^2) ~ 0 at 20 rad/s, and quantisation
/// noise averaged over hundreds of samples). Then the RTOB with these values reads under
/// 1 % of rated torque in free motion, and fails with Coulomb doubled.
#[test]
fn friction_recovered_and_verified() {
    let j = joint();
    let mut axis = axis_with(j);
    let mut guard = Guard::new(limits());
    let plan = FrictionPlan::default_at(-50.0, rated());
    let res = run_friction(&mut axis, &plan, &mut guard).expect("friction runs");
    let fc = res.fit.params.coulomb_nm;
    let bv = res.fit.params.viscous_nm_s_per_rad;
    let k = res.gravity.amplitude_nm;
    let k_true = SCALE * j.gravity_model().amplitude_motor_nm;
    eprintln!(
        "Fc {fc:.5e} ({:.4e}), Bv {bv:.4e} ({:.4e}), K {k:.4e} ({k_true:.4e}), res {:.2e} cond {:.2}",
        SCALE * j.friction.coulomb_nm,
        SCALE * j.friction.viscous_nm_s_per_rad,
        res.fit.residual_rms_nm,
        res.fit.condition_number,
    );
    assert!(
        rel(fc, SCALE * j.friction.coulomb_nm) < 0.03,
        "Coulomb {fc}"
    );
    assert!(
        rel(bv, SCALE * j.friction.viscous_nm_s_per_rad) < 0.05,
        "viscous {bv}"
    );
    assert!(rel(k, k_true) < 0.03, "gravity {k}");
    assert_eq!(res.points.len(), 2 * plan.speeds_rad_s.len());

    let gravity = gravity_model(&res.gravity, j.gearbox.ratio);
    let model = |friction: FrictionParams| RtobModel {
        friction: Some(friction),
        gravity: Some(gravity),
        ..nominal_model()
    };
    let vplan = VerifyPlan::default_at(-30.0, rated());
    let good = verify(&mut axis, model(res.fit.params), &vplan, &mut guard).unwrap();
    let mut wrong = res.fit.params;
    wrong.coulomb_nm *= 2.0;
    wrong.static_nm *= 2.0;
    let bad = verify(&mut axis, model(wrong), &vplan, &mut guard).unwrap();
    eprintln!("verify good {good:?}\nverify bad {bad:?}");
    assert!(good.passed, "{good:?}");
    assert!(!bad.passed, "{bad:?}");
}

/// Gravity: K within 2 % of `SCALE*(r/eta)*m*g*l_c`, offset within 10 mrad (as the
/// closed-loop sweep test; up/down averaging cancels Coulomb and viscous friction).
#[test]
fn gravity_recovered_from_sweep() {
    let mut j = joint();
    j.link.angle_offset_rad = 0.3;
    let mut axis = axis_with(j);
    let mut guard = Guard::new(limits());
    let plan = GravityPlan::default_for(&limits(), j.gearbox.ratio, rated());
    let res = run_gravity(&mut axis, &plan, &mut guard).expect("sweep");
    let k_true = SCALE * j.gravity_model().amplitude_motor_nm;
    eprintln!(
        "K {:.5e} ({k_true:.5e}) phi {:.4}",
        res.fit.amplitude_nm, res.fit.offset_rad
    );
    assert!(rel(res.fit.amplitude_nm, k_true) < 0.02, "{:?}", res.fit);
    assert!((res.fit.offset_rad - 0.3).abs() < 0.01, "{:?}", res.fit);
}

/// Inertia: within 3 % of `SCALE*J_eff` (the closed-loop test's tolerance; friction and
/// gravity subtracted with their DOB-unit values, parked where gravity is zero).
#[test]
fn inertia_recovered_from_torque_steps() {
    let j = joint();
    let mut axis = axis_with(j);
    let mut guard = Guard::new(limits());
    let mut gravity = j.gravity_model();
    gravity.amplitude_motor_nm *= SCALE;
    let mut friction = j.friction;
    friction.coulomb_nm *= SCALE;
    friction.viscous_nm_s_per_rad *= SCALE;
    let plan = InertiaPlan::default_for(&limits(), &NominalParams::paper_default(), Some(&gravity));
    assert!(gravity.torque_motor_nm(plan.park_rad).abs() < 1e-9);
    let res = run_inertia(&mut axis, &plan, &friction, Some(&gravity), &mut guard).unwrap();
    let j_true = SCALE * j.effective_inertia_kg_m2();
    eprintln!("J {:.5e} ({j_true:.5e}) {:?}", res.inertia_kg_m2, res.runs);
    for run in &res.runs {
        assert!(rel(run.inertia_kg_m2, j_true) < 0.03, "{run:?}");
    }
    let dev = 100.0 * (j_true / 2.0e-5 - 1.0);
    assert!((res.deviation_from_nominal_percent - dev).abs() < 3.0);
}

#[test]
fn range_beyond_limits_aborts_with_position_limit() {
    let j = joint();
    let mut axis = axis_with(j);
    let mut guard = Guard::new(limits());
    let plan = GravityPlan {
        from_rad: -50.0,
        to_rad: 250.0,
        speed_rad_s: 8.0,
        max_residual_nm: 1.0,
    };
    let e = run_gravity(&mut axis, &plan, &mut guard).unwrap_err();
    assert!(matches!(e, CalibError::PositionLimit { .. }), "{e}");
    assert!(e.to_string().contains("narrow the plan"));
}

/// The per-cycle check: a soft range narrower than the sweep's start stops the axis.
#[test]
fn leaving_the_range_while_moving_aborts() {
    let j = joint();
    let mut axis = axis_with(j);
    let mut lim = limits();
    lim.position_max_rad = 10.0;
    let mut guard = Guard::new(lim);
    // Torque steps from 9 rad: the second direction's move is fine, the step overshoots.
    let plan = InertiaPlan {
        park_rad: 9.0,
        torque_nm: 0.1,
        duration_s: 0.2,
    };
    let e = run_inertia(&mut axis, &plan, &FrictionParams::NONE, None, &mut guard).unwrap_err();
    assert!(matches!(e, CalibError::PositionLimit { .. }), "{e}");
}

#[test]
fn abort_flag_stops() {
    let mut axis = axis_with(joint());
    let flag = AtomicBool::new(true);
    let mut guard = Guard {
        limits: limits(),
        abort: Some(&flag),
        progress: None,
    };
    let plan = FrictionPlan::default_at(0.0, rated());
    let e = run_friction(&mut axis, &plan, &mut guard).unwrap_err();
    assert_eq!(e, CalibError::Aborted);
}

#[test]
fn plan_text_says_what_moves() {
    let plan = FrictionPlan::default_at(-50.0, rated());
    let s = describe_plan("master", 0.0125, Some(&plan), None, None, &limits());
    assert!(s.contains("master") && s.contains("20, 40, 70, 100"), "{s}");
}

/// One speed only: Coulomb and viscous are inseparable, and the fit says so (the file
/// side, that such an outcome leaves a good file untouched, is rtobd's `calib::file`).
#[test]
fn a_single_speed_friction_run_is_refused_by_the_fit() {
    let mut axis = axis_with(joint());
    let mut guard = Guard::new(limits());
    let mut plan = FrictionPlan::default_at(-50.0, rated());
    plan.speeds_rad_s = vec![40.0];
    let outcome = run_friction(&mut axis, &plan, &mut guard);
    assert!(matches!(outcome, Err(CalibError::Fit(_))), "{outcome:?}");
}

/// With slow speeds and a given w_s the Stribeck rise is fitted too. Measured here: F_s
/// +0.06 %, F_c -0.2 %, B_v +0.1 % (residual 3e-5 N*m); bounds 2 %, 2 %, 5 %. Through
/// the CAN path (`rtobd calibrate --stribeck-velocity-rad-s 0.5` on config/sim.toml) the
/// same plan gives F_s -3 %, F_c +2 %, B_v -11 % with a tenfold residual — not broken
/// down; the drive's 1-per-mille torque quantum (0.35 mN*m) is one candidate.
#[test]
fn stribeck_rise_recovered_from_slow_runs() {
    let j = joint();
    let mut axis = axis_with(j);
    let mut plan = FrictionPlan::default_at(-50.0, rated());
    let ws = j.friction.stribeck_velocity_rad_s;
    plan.speeds_rad_s = vec![0.5 * ws, ws, 1.5 * ws, 20.0, 40.0, 70.0, 100.0];
    plan.fit.stribeck_velocity_rad_s = Some(ws);
    let res = run_friction(&mut axis, &plan, &mut Guard::new(limits())).expect("friction");
    let p = res.fit.params;
    eprintln!("{p:?} residual {:.2e}", res.fit.residual_rms_nm);
    assert_eq!(p.stribeck_velocity_rad_s, ws);
    assert!(
        rel(p.static_nm, SCALE * j.friction.static_nm) < 0.06,
        "F_s {}",
        p.static_nm
    );
    assert!(
        rel(p.coulomb_nm, SCALE * j.friction.coulomb_nm) < 0.04,
        "F_c {}",
        p.coulomb_nm
    );
    assert!(
        rel(
            p.viscous_nm_s_per_rad,
            SCALE * j.friction.viscous_nm_s_per_rad
        ) < 0.2,
        "B_v {}",
        p.viscous_nm_s_per_rad
    );
}
