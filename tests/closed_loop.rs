//! Closed-loop accuracy in lockstep simulation against simulated truth (deterministic).

mod common;

use common::{exact_model, observer, rms, Axis};
use rtobd::control::{FrictionFeedforward, GravityHold, PdAcceleration, VelocityAcceleration};
use rtobd::experiment::{run_pair, Case, PairMetrics};
use rtobd::ident::{fit_friction_gravity, FrictionFitOptions};
use rtobd::model::{FrictionParams, JointParams, LinkParams, ParameterVariation};
use rtobd::sim::{Disturbance, Environment, Hand, PlantConfig, Wall};

fn varied_joint() -> JointParams {
    JointParams::paper_default().with_variation(ParameterVariation::paper_default())
}

/// Holding position with a constant disturbance on a frictionless, massless joint: DOB and
/// RTOB both settle on the disturbance exactly (the DOB's steady state is unbiased).
#[test]
fn dob_and_rtob_steady_state_equal_constant_disturbance() {
    let mut joint = JointParams::paper_default();
    joint.link = LinkParams::massless();
    joint.friction = FrictionParams::NONE;
    let joint = joint.with_variation(ParameterVariation::paper_default());
    // A constant 0.03 N*m load: a periodic disturbance at 0 Hz with phase pi/2.
    let env = Environment {
        disturbance: Disturbance::Periodic {
            amplitude_nm: 0.03,
            frequency_hz: 0.0,
            phase_rad: std::f64::consts::FRAC_PI_2,
        },
        ..Default::default()
    };
    let mut cfg = PlantConfig::new(joint);
    cfg.quantise_encoder = false;
    let mut axis = Axis::new(cfg, observer(1000.0, 30.0), exact_model(&joint), env);
    let pd = PdAcceleration {
        kp_per_s2: 900.0,
        kd_per_s: 60.0,
    };
    let mut last = None;
    for _ in 0..3000 {
        last = Some(axis.step(|e| pd.accel_rad_s2(0.0, 0.0, 0.0, e.theta_rad, e.omega_rad_s)));
    }
    let (est, truth, _) = last.unwrap();
    // DOB target at rest: Kt_n*i = (Kt_n/Kt)*0.03 since the true Kt is 5 % lower.
    let dob_expect = 0.24 / 0.228 * 0.03;
    assert!(
        (truth.disturbance_nm - dob_expect).abs() < 1e-9,
        "truth {}",
        truth.disturbance_nm
    );
    assert!((est.dob_nm - dob_expect).abs() < 1e-9, "DOB {}", est.dob_nm);
    assert!((est.rtob_nm - 0.03).abs() < 1e-9, "RTOB {}", est.rtob_nm);
    assert!(
        est.theta_rad.abs() < 1e-6,
        "held in place: {}",
        est.theta_rad
    );
}

/// Constant velocity with friction, gravity, parameter variation and quantisation; a 2 Hz
/// external torque of 0.02 N*m. With exact models the RTOB error is the first-order
/// filter's lag on the sinusoid: |1 - g/(jw+g)| * A / sqrt(2) RMS (0.00188 N*m at 30 Hz),
/// plus the varying gravity's own lag. Bound: within 25 % of that prediction.
#[test]
fn rtob_with_exact_models_reads_external_torque() {
    let joint = varied_joint();
    let (a, f) = (0.02, 2.0);
    let env = Environment {
        disturbance: Disturbance::Periodic {
            amplitude_nm: a,
            frequency_hz: f,
            phase_rad: 0.0,
        },
        ..Default::default()
    };
    let mut axis = Axis::new(
        PlantConfig::new(joint),
        observer(1000.0, 30.0),
        exact_model(&joint),
        env,
    );
    let v = VelocityAcceleration { kv_per_s: 200.0 };
    let (mut err, mut ext) = (Vec::new(), Vec::new());
    for k in 0..4000 {
        let (est, truth, cmd) = axis.step(|e| v.accel_rad_s2(40.0, e.omega_rad_s));
        assert!(!cmd.saturated);
        if k >= 1000 {
            err.push(est.rtob_nm - truth.external_nm);
            ext.push(truth.external_nm);
        }
    }
    let (w, g) = (std::f64::consts::TAU * f, std::f64::consts::TAU * 30.0);
    let lag = a / 2f64.sqrt() * w / (w * w + g * g).sqrt();
    let got = rms(&err);
    assert!(
        (rms(&ext) - a / 2f64.sqrt()).abs() < 1e-3,
        "signal RMS {}",
        rms(&ext)
    );
    assert!(
        got < 1.25 * lag && got > 0.75 * lag,
        "RTOB error RMS {got:.6} vs filter-lag prediction {lag:.6}"
    );
}

/// With gravity left in the RTOB model it becomes the paper's gravity sensor: on a slow
/// constant-velocity sweep (no external torque) it reads `(r/eta)*m*g*l_c*cos(theta_L)`.
/// The 30 Hz filter's lag on a gravity signal of 0.3 rad/s link rate is < 0.2 % of its
/// amplitude; bound: 2 % of the gravity amplitude RMS.
#[test]
fn rtob_without_gravity_model_reads_gravity() {
    let joint = varied_joint();
    let mut model = exact_model(&joint);
    model.gravity = None;
    let mut axis = Axis::new(
        PlantConfig::new(joint),
        observer(1000.0, 30.0),
        model,
        Environment::default(),
    );
    let v = VelocityAcceleration { kv_per_s: 200.0 };
    let mut err = Vec::new();
    for k in 0..5000 {
        let (est, truth, _) = axis.step(|e| v.accel_rad_s2(24.0, e.omega_rad_s));
        if k >= 500 {
            err.push(est.rtob_nm - truth.gravity_nm);
        }
    }
    let amplitude = joint.gravity_model().amplitude_motor_nm;
    assert!(
        rms(&err) < 0.02 * amplitude,
        "gravity error RMS {} vs amplitude {amplitude}",
        rms(&err)
    );
}

/// Bilateral contact: the hand pushes the master to 0.25 rad while the slave meets a wall
/// at 0.15 rad. In steady state both goals of 4-channel control hold: master and slave
/// stop together (position error -> 0) and the hand torque balances the wall torque
/// (force sum -> 0). With viscous friction only, bounds: force sum below 2 % of the
/// contact torque, position error below 1 mrad at the link.
#[test]
fn bilateral_contact_reaches_action_reaction() {
    let trace = run_contact(true);
    let tail = trace.t_s.len() - 500;
    let wall = rms(&trace.slave.rtob_target_nm[tail..]);
    let force_sum = rms(&trace.force_sum_true_nm[tail..]);
    let pos_link = rms(&trace.position_error_rad[tail..]) / 80.0;
    assert!(
        wall > 0.005,
        "the slave must be in contact: wall torque {wall}"
    );
    assert!(
        force_sum < 0.02 * wall,
        "force sum {force_sum} vs contact {wall}"
    );
    assert!(pos_link < 1e-3, "position error {pos_link} rad at the link");
}

/// The same with the paper joint's dry friction: at standstill each side may hold up to
/// the breakaway torque F_s that no velocity-based friction model can see, so the true
/// sum may be off by up to 2*F_s. The loop does not rest either: a non-zero estimated sum
/// makes the DOB ramp the current until the joint breaks away, a stick-slip cycle whose
/// size is set by the breakaway-to-Coulomb drop, so the estimated sum stays below
/// 2*(F_s - F_c). (Measured: 1.25 mN*m estimated, against 6 mN*m allowed.)
#[test]
fn bilateral_contact_with_stiction_is_bounded_by_breakaway() {
    let trace = run_contact(false);
    let tail = trace.t_s.len() - 500;
    let wall = rms(&trace.slave.rtob_target_nm[tail..]);
    let est_sum: Vec<f64> = trace.master.rtob_nm[tail..]
        .iter()
        .zip(&trace.slave.rtob_nm[tail..])
        .map(|(m, s)| m + s)
        .collect();
    assert!(wall > 0.005, "in contact: {wall}");
    let f = JointParams::paper_default().friction;
    assert!(
        rms(&est_sum) < 2.0 * (f.static_nm - f.coulomb_nm),
        "estimated force sum {}",
        rms(&est_sum)
    );
    let fs = f.static_nm;
    let true_sum = rms(&trace.force_sum_true_nm[tail..]);
    assert!(
        true_sum <= 2.0 * fs,
        "true force sum {true_sum} exceeds 2*F_s = {}",
        2.0 * fs
    );
}

fn run_contact(viscous_only: bool) -> rtobd::experiment::PairTrace {
    let mut s = Case::new(1000.0, 30.0, None, 3.0).scenario();
    s.master.environment.hand = Some(Hand {
        start_s: 0.0,
        amplitude_rad: 0.0,
        frequency_hz: 0.0,
        offset_rad: 0.25,
        stiffness_nm_per_rad: 20.0,
        damping_nm_s_per_rad: 0.5,
    });
    s.slave.environment.wall = Some(Wall {
        angle_rad: 0.15,
        stiffness_nm_per_rad: 50.0,
        damping_nm_s_per_rad: 0.5,
    });
    if viscous_only {
        for side in [&mut s.master, &mut s.slave] {
            let viscous = FrictionParams::coulomb_viscous(
                0.0,
                side.plant.joint.friction.viscous_nm_s_per_rad,
            );
            side.plant.joint.friction = viscous;
            side.rtob_model.friction = Some(viscous);
        }
    }
    run_pair(&s)
}

/// Free-motion bilateral tracking with the paper's Table I gains and periodic disturbances
/// at 10 kHz, g = 1000 Hz: the slave follows within 0.1 mrad RMS at the link, and the
/// RTOBs read the disturbances to better than 1 % of rated torque RMS.
#[test]
fn bilateral_free_motion_tracks_and_estimates() {
    let case = Case::new(
        10000.0,
        1000.0,
        Some(rtobd::experiment::DisturbanceKind::Periodic),
        2.0,
    );
    let m = PairMetrics::of(&run_pair(&case.scenario()), 0.5);
    let rated = JointParams::paper_default().rated_torque_motor_nm();
    assert!(
        m.position_error_rms_rad / 80.0 < 1e-4,
        "tracking {} rad",
        m.position_error_rms_rad / 80.0
    );
    assert!(
        m.slave.rtob_rms_nm < 0.01 * rated,
        "slave RTOB {}",
        m.slave.rtob_rms_nm
    );
    assert!(
        m.master.rtob_rms_nm < 0.01 * rated,
        "master RTOB {}",
        m.master.rtob_rms_nm
    );
}

#[test]
fn lockstep_runs_are_deterministic() {
    let case = Case::new(
        1000.0,
        30.0,
        Some(rtobd::experiment::DisturbanceKind::Opposing),
        1.0,
    );
    let a = run_pair(&case.scenario());
    let b = run_pair(&case.scenario());
    assert_eq!(a, b);
    assert!(a.slave.rtob_nm.iter().all(|x| x.is_finite()));
}

/// Friction feedforward helps a slow DOB: velocity ripple at 30 Hz DOB cut-off around a
/// speed reversal is smaller with the feedforward of the true friction model than without.
#[test]
fn friction_feedforward_reduces_tracking_error_with_slow_dob() {
    let joint = varied_joint();
    let run = |enabled: bool| {
        let ff = FrictionFeedforward {
            enabled,
            model: joint.friction,
            sign_smoothing_rad_s: 0.05,
        };
        let mut axis = Axis::new(
            PlantConfig::new(joint),
            observer(1000.0, 30.0),
            exact_model(&joint),
            Environment::default(),
        )
        .with_friction_feedforward(ff);
        let pd = PdAcceleration {
            kp_per_s2: 400.0,
            kd_per_s: 40.0,
        };
        let mut err = Vec::new();
        for k in 0..3000 {
            let t = k as f64 * 1e-3;
            let w = std::f64::consts::TAU;
            let (r, rd, rdd) = (
                10.0 * (w * t).sin(),
                10.0 * w * (w * t).cos(),
                -10.0 * w * w * (w * t).sin(),
            );
            let (_, truth, _) =
                axis.step(|e| pd.accel_rad_s2(r, rd, rdd, e.theta_rad, e.omega_rad_s));
            if k >= 1000 {
                err.push(r - truth.theta_rad);
            }
        }
        rms(&err)
    };
    let (with, without) = (run(true), run(false));
    assert!(
        with < 0.7 * without,
        "with feedforward {with} vs without {without}"
    );
}

/// The paper's friction identification: constant-velocity runs in both directions, the
/// steady-state DOB output averaged per speed, Coulomb + viscous (+ gravity) fitted by
/// least squares. The DOB sees torque in nominal-K_t units, so the fit returns the true
/// friction scaled by K_tn/K_t = 1/0.95; recovered within 3 % (Coulomb) and 5 % (viscous).
#[test]
fn friction_identification_from_constant_velocity_dob() {
    let joint = varied_joint();
    let mut samples = Vec::new();
    for &speed in &[
        -200.0, -150.0, -100.0, -60.0, -30.0, 30.0, 60.0, 100.0, 150.0, 200.0,
    ] {
        let mut axis = Axis::new(
            PlantConfig::new(joint),
            observer(1000.0, 30.0),
            exact_model(&joint),
            Environment::default(),
        );
        let v = VelocityAcceleration { kv_per_s: 200.0 };
        for k in 0..1500 {
            let (est, truth, _) = axis.step(|e| v.accel_rad_s2(speed, e.omega_rad_s));
            if k >= 500 && k % 10 == 0 {
                samples.push((
                    est.omega_rad_s,
                    est.dob_nm,
                    joint.load_angle_rad(truth.theta_rad),
                ));
            }
        }
    }
    let fit =
        fit_friction_gravity(&samples, FrictionFitOptions::default()).expect("well-posed fit");
    let scale = 0.24 / 0.228;
    let fc = fit.friction.params.coulomb_nm;
    let bv = fit.friction.params.viscous_nm_s_per_rad;
    assert!(
        (fc / (scale * joint.friction.coulomb_nm) - 1.0).abs() < 0.03,
        "Coulomb {fc}"
    );
    assert!(
        (bv / (scale * joint.friction.viscous_nm_s_per_rad) - 1.0).abs() < 0.05,
        "viscous {bv}"
    );
    let k_true = scale * joint.gravity_model().amplitude_motor_nm;
    assert!(
        (fit.gravity.amplitude_nm / k_true - 1.0).abs() < 0.03,
        "gravity {}",
        fit.gravity.amplitude_nm
    );
}

/// "Stop anywhere" (eq. 27): with `u = -K_D*w + (r/eta)*tau_g(theta)` the arm stays where
/// it is left. A hand pushes the link from 0.2 rad towards 0.5 rad for 1 s and lets go;
/// the arm must have moved, then come to rest and stay within 1 mrad at the link over the
/// last second, at an angle where uncompensated gravity (23 mN*m) would far exceed the
/// breakaway friction (11 mN*m) and drop it.
#[test]
fn gravity_hold_stops_anywhere() {
    let joint = varied_joint();
    let mut cfg = PlantConfig::new(joint);
    cfg.initial_theta_rad = 0.2 / joint.gearbox.ratio;
    let push = Hand {
        start_s: 0.0,
        amplitude_rad: 0.0,
        frequency_hz: 0.0,
        offset_rad: 0.5,
        stiffness_nm_per_rad: 5.0,
        damping_nm_s_per_rad: 0.0,
    };
    let mut axis = Axis::new(
        cfg,
        observer(1000.0, 30.0),
        exact_model(&joint),
        Environment {
            hand: Some(push),
            ..Default::default()
        },
    );
    // The identified gravity is what the DOB sees: K_tn/K_t times the true one.
    let mut gravity = joint.gravity_model();
    gravity.amplitude_motor_nm *= 0.24 / 0.228;
    let hold = GravityHold {
        damping_nm_s_per_rad: 2e-4,
        gravity,
    };
    // The current is scaled by K_tn, so command torque in nominal units.
    let mut link = Vec::new();
    for k in 0..4000 {
        if k == 1000 {
            axis.env.hand = None;
        }
        let (_, truth) = axis.step_torque(|e| hold.torque_nm(e.theta_rad, e.omega_rad_s));
        link.push(joint.load_angle_rad(truth.theta_rad));
    }
    let released = link[1000];
    assert!(released > 0.25, "the push moved the arm: {released}");
    let rest = &link[3000..];
    let (lo, hi) = rest
        .iter()
        .fold((f64::MAX, f64::MIN), |(lo, hi), &x| (lo.min(x), hi.max(x)));
    assert!(
        hi - lo < 1e-3,
        "arm drifts {} rad at the link while held",
        hi - lo
    );
    assert!(
        joint.gravity_motor_nm(rest[0] / joint.gearbox.ratio).abs()
            > 2.0 * joint.friction.static_nm
    );
}

/// Gravity identification from a slow sweep: up and down at 0.1 rad/s at the link over
/// [-1, 1] rad, the DOB averaged at matching angles so that Coulomb and viscous friction
/// cancel, then `K*cos(theta_L + phi)` fitted. The link is mounted 0.3 rad off horizontal.
/// Recovered: K within 2 % of `(K_tn/K_t)*(r/eta)*m*g*l_c` (the DOB's units), phi within
/// 10 mrad.
#[test]
fn gravity_identification_from_slow_sweep() {
    let mut joint = varied_joint();
    joint.link.angle_offset_rad = 0.3;
    let r = joint.gearbox.ratio;
    let speed = 0.1 / r; // motor rad/s
    let span_cycles = (2.0 / 0.1 * 1000.0) as usize; // 20 s per direction at 1 kHz
    let sweep = |start_link: f64, direction: f64| {
        let mut cfg = PlantConfig::new(joint);
        cfg.initial_theta_rad = start_link / r;
        let mut axis = Axis::new(
            cfg,
            observer(1000.0, 30.0),
            exact_model(&joint),
            Environment::default(),
        );
        let pd = PdAcceleration {
            kp_per_s2: 900.0,
            kd_per_s: 60.0,
        };
        let mut out = Vec::new();
        for k in 0..span_cycles + 500 {
            // Hold for 0.5 s, then ramp the reference at constant speed.
            let t = (k as f64 - 500.0).max(0.0) * 1e-3;
            let reference = start_link / r + direction * speed * t;
            let w_ref = if k >= 500 { direction * speed } else { 0.0 };
            let (est, _, _) =
                axis.step(|e| pd.accel_rad_s2(reference, w_ref, 0.0, e.theta_rad, e.omega_rad_s));
            if k >= 1000 && k % 20 == 0 {
                out.push((r * est.theta_rad, est.dob_nm));
            }
        }
        out
    };
    let up = sweep(-1.0, 1.0);
    let down = sweep(1.0, -1.0);
    // Average each up sample with the down sample nearest in angle.
    let samples: Vec<(f64, f64)> = up
        .iter()
        .map(|&(th, tau_up)| {
            let &(_, tau_down) = down
                .iter()
                .min_by(|a, b| (a.0 - th).abs().total_cmp(&(b.0 - th).abs()))
                .unwrap();
            (th, 0.5 * (tau_up + tau_down))
        })
        .collect();
    let fit = rtobd::ident::fit_gravity(&samples).expect("sweep spans 2 rad");
    let k_true = 0.24 / 0.228 * joint.gravity_model().amplitude_motor_nm;
    assert!(
        (fit.amplitude_nm / k_true - 1.0).abs() < 0.02,
        "K {} vs {k_true}",
        fit.amplitude_nm
    );
    assert!(
        (fit.offset_rad - 0.3).abs() < 0.01,
        "offset {}",
        fit.offset_rad
    );
}

/// Inertia identification from an acceleration test: from rest with the link vertical
/// (no gravity torque), a constant 0.1 A for 50 ms in each direction; the velocity ramp's slope gives J = tau/slope, with tau the
/// nominal motor torque minus the friction and gravity models (in the DOB's K_tn units).
/// The result is the effective inertia J_m + r^2*J_L/eta scaled by K_tn/K_t; recovered
/// within 3 % (the viscous term, ignored in tau, bends the ramp by about 1 %).
#[test]
fn inertia_identification_from_acceleration_test() {
    let joint = varied_joint();
    let scale = 0.24 / 0.228;
    let mut fits = Vec::new();
    for direction in [1.0, -1.0] {
        let mut cfg = PlantConfig::new(joint);
        cfg.initial_theta_rad = std::f64::consts::FRAC_PI_2 / joint.gearbox.ratio;
        let mut axis = Axis::new(
            cfg,
            observer(1000.0, 30.0),
            exact_model(&joint),
            Environment::default(),
        );
        let current = 0.1 * direction;
        let mut ramp = Vec::new();
        for k in 0..50 {
            let (est, _) = axis.step_torque(|_| current * 0.24);
            if k >= 5 {
                ramp.push((k as f64 * 1e-3, est.omega_rad_s));
            }
        }
        let tau = scale
            * (joint.motor.torque_constant_nm_per_a * current
                - direction * joint.friction.coulomb_nm
                - joint.gravity_motor_nm(cfg.initial_theta_rad));
        fits.push(
            rtobd::ident::fit_inertia_from_ramp(&ramp, tau)
                .expect("clean ramp")
                .inertia_kg_m2,
        );
    }
    let j_true = scale * joint.effective_inertia_kg_m2();
    for j in fits {
        assert!((j / j_true - 1.0).abs() < 0.03, "J {j:.4e} vs {j_true:.4e}");
    }
}
