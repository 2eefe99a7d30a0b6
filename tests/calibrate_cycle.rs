//! The calibration workflow through the daemon's real-time cycle ([`CycleCalibAxis`]) on
//! the in-process simulated CAN bus, lockstep: `config/sim.toml`'s axis (paper motor with
//! +10 % J, -5 % K_t, 1,003,846-count encoder quantisation, Stribeck friction, gravity)
//! behind a simulated CiA 402 drive, SDO bring-up, SYNC/PDO exchange, the safety latch.
//!
//! Truth: the simulated joint's own parameters times K_tn/K_t (the DOB's units).
//! Tolerances: Coulomb 2 %, viscous 3 %, gravity 1 %, inertia 2 %. The errors measured
//! here are 0.4 %, 0.6 %, 0.01 % and 0.6 %; their sources are the encoder quantum
//! (6.3 urad: velocity ripple at the constant-speed runs), the DOB's 30 Hz lag during the
//! inertia ramps and the gravity change within a friction run, none of which a longer run
//! removes. A bound of a few times that separates "recovered" from "wrong" (a missing
//! K_tn/K_t scaling alone is 5 %).

#[path = "common/sim_cycle.rs"]
mod sim_cycle;

use rtobd::bus::{SimBus, SimBusMode};
use rtobd::calib::{
    run_friction, run_gravity, run_inertia, verify, CalibAxis, CalibError, CycleCalibAxis,
    FrictionPlan, GravityPlan, Guard, InertiaPlan, SoftLimits, VerifyPlan,
};
use rtobd::config::Config;
use rtobd::daemon::setup::sim_drives;
use rtobd::model::JointParams;
use rtobd::observer::{JointEstimate, RtobModel};
use rtobd::rt::{fault, NoTelemetry};

type Axis = CycleCalibAxis<SimBus, NoTelemetry>;

fn config() -> Config {
    sim_cycle::free_motion_config()
}

/// Axis 0 (master) of config/sim.toml on a lockstep bus, enabled, in identify mode.
fn axis(cfg: &Config) -> Axis {
    let bus = SimBus::new(SimBusMode::Lockstep, sim_drives(cfg).unwrap());
    let (cycle, cmd_tx, ev_rx, specs) = sim_cycle::cycle_on(bus, cfg);
    let mut a = CycleCalibAxis::new(cycle, cmd_tx, ev_rx, 0, specs[0], cfg.axes[0].gearbox.ratio);
    a.start().unwrap();
    a
}

fn truth(cfg: &Config) -> (JointParams, f64) {
    let j = cfg.axes[0].plant_config().joint;
    let scale = cfg.axes[0].nominal.torque_constant_nm_per_a / j.motor.torque_constant_nm_per_a;
    (j, scale)
}

fn rel(a: f64, b: f64) -> f64 {
    (a / b - 1.0).abs()
}

#[test]
fn full_workflow_recovers_the_true_parameters_and_verification_passes() {
    let cfg = config();
    let (j, scale) = truth(&cfg);
    assert!((scale - 0.24 / 0.228).abs() < 1e-12);
    let ax = &cfg.axes[0];
    let limits = ax.soft_limits();
    let rated = ax.rated_torque_motor_nm();
    let ratio = ax.gearbox.ratio;
    let mut a = axis(&cfg);

    let gplan = GravityPlan::default_for(&limits, ratio, rated);
    let g = run_gravity(&mut a, &gplan, &mut Guard::new(limits)).unwrap();
    let k_true = j.gravity_model().amplitude_motor_nm * scale;
    assert!(
        rel(g.fit.amplitude_nm, k_true) < 0.01,
        "K {} vs {k_true}",
        g.fit.amplitude_nm
    );
    assert!(g.fit.offset_rad.abs() < 0.01, "offset {}", g.fit.offset_rad);

    let mut fplan = FrictionPlan::default_at(0.0, rated);
    fplan.start_rad = -0.5 * fplan.max_travel_rad();
    let f = run_friction(&mut a, &fplan, &mut Guard::new(limits)).unwrap();
    let fc = j.friction.coulomb_nm * scale;
    let bv = j.friction.viscous_nm_s_per_rad * scale;
    assert!(
        rel(f.fit.params.coulomb_nm, fc) < 0.02,
        "F_c {} vs {fc}",
        f.fit.params.coulomb_nm
    );
    assert!(
        rel(f.fit.params.viscous_nm_s_per_rad, bv) < 0.03,
        "B_v {} vs {bv}",
        f.fit.params.viscous_nm_s_per_rad
    );

    let iplan = InertiaPlan::default_for(&limits, &ax.nominal, Some(&g.model));
    let i = run_inertia(
        &mut a,
        &iplan,
        &f.fit.params,
        Some(&g.model),
        &mut Guard::new(limits),
    )
    .unwrap();
    let j_true = j.effective_inertia_kg_m2() * scale;
    assert!(
        rel(i.inertia_kg_m2, j_true) < 0.02,
        "J {} vs {j_true}",
        i.inertia_kg_m2
    );

    let model = RtobModel {
        torque_constant_nm_per_a: ax.nominal.torque_constant_nm_per_a,
        inertia_kg_m2: i.inertia_kg_m2,
        friction: Some(f.fit.params),
        friction_sign_smoothing_rad_s: ax.observer.friction_sign_smoothing_rad_s,
        gravity: Some(g.model),
    };
    let mut vplan = VerifyPlan::default_at(0.0, rated);
    vplan.start_rad = -0.5 * vplan.travel_rad();
    let v = verify(&mut a, model, &vplan, &mut Guard::new(limits)).unwrap();
    assert!(v.passed, "{v:?}");
    // Without friction and gravity the same run reads the internal torques: it must fail,
    // or the check could not tell a calibrated axis from an uncalibrated one.
    let bare = RtobModel {
        friction: None,
        gravity: None,
        ..model
    };
    let v0 = verify(&mut a, bare, &vplan, &mut Guard::new(limits)).unwrap();
    assert!(!v0.passed && v0.rms_nm > 3.0 * v.rms_nm, "{v0:?} vs {v:?}");
    let stats = a.cycle_mut().stats().clone();
    assert_eq!((stats.overruns, stats.missed_feedback), (0, 0));
    a.shut_down();
    let t = a.cycle_mut().bus.truth(0).unwrap();
    assert!(!t.enabled && t.applied_torque_nm == 0.0, "{t:?}");
}

/// Injects a drive fault (EMCY 0x2310, over-current) after `at` cycles.
struct FaultAfter<'a> {
    inner: &'a mut Axis,
    at: usize,
    steps: usize,
}

impl CalibAxis for FaultAfter<'_> {
    fn step(&mut self, acc: Option<f64>, torque: Option<f64>) -> Option<JointEstimate> {
        self.steps += 1;
        if self.steps == self.at {
            self.inner.cycle_mut().bus.inject_drive_fault(0, 0x2310);
        }
        self.inner.step(acc, torque)
    }
    fn period_s(&self) -> f64 {
        self.inner.period_s()
    }
    fn gear_ratio(&self) -> f64 {
        self.inner.gear_ratio()
    }
    fn nominal(&self) -> rtobd::model::NominalParams {
        self.inner.nominal()
    }
    fn last_torque_nm(&self) -> f64 {
        self.inner.last_torque_nm()
    }
    fn set_rtob_model(&mut self, model: RtobModel) {
        self.inner.set_rtob_model(model)
    }
    fn stop_reason(&self) -> Option<CalibError> {
        self.inner.stop_reason()
    }
}

#[test]
fn a_drive_fault_mid_run_ends_the_procedure_with_the_fault_and_the_drives_off() {
    let cfg = config();
    let ax = &cfg.axes[0];
    let limits = ax.soft_limits();
    let mut a = axis(&cfg);
    let mut fplan = FrictionPlan::default_at(0.0, ax.rated_torque_motor_nm());
    fplan.start_rad = -0.5 * fplan.max_travel_rad();
    let mut faulty = FaultAfter {
        inner: &mut a,
        at: 3000,
        steps: 0,
    };
    let e = run_friction(&mut faulty, &fplan, &mut Guard::new(limits)).unwrap_err();
    match e {
        CalibError::AxisFault { flags, axis_mask } => {
            assert_ne!(flags & fault::DRIVE_FAULT, 0, "{e}");
            assert_eq!(axis_mask, 1, "{e}");
            assert!(e.to_string().contains("drive fault"), "{e}");
        }
        other => panic!("expected a latched fault, got {other:?}"),
    }
    // The procedure stopped at the fault: no further cycles were commanded by it.
    assert!(faulty.steps < 3010, "{} steps", faulty.steps);
    a.shut_down();
    for i in 0..2 {
        let t = a.cycle_mut().bus.truth(i).unwrap();
        assert!(!t.enabled && t.applied_torque_nm == 0.0, "drive {i}: {t:?}");
    }
}

#[test]
fn a_plan_outside_the_soft_range_is_refused_before_anything_moves() {
    let cfg = config();
    let ax = &cfg.axes[0];
    // A soft range narrower than the plan: refused before anything moves.
    let narrow = SoftLimits {
        position_min_rad: -10.0,
        position_max_rad: 10.0,
        torque_limit_nm: ax.limits.torque_limit_nm,
    };
    let mut a = axis(&cfg);
    let fplan = FrictionPlan::default_at(0.0, ax.rated_torque_motor_nm());
    let e = run_friction(&mut a, &fplan, &mut Guard::new(narrow)).unwrap_err();
    assert!(
        matches!(e, CalibError::PositionLimit { position_rad, .. } if position_rad > 10.0),
        "{e:?}"
    );
    // Nothing latched: the axis is still enabled, in identify mode, and answers.
    assert!(a.step(None, None).is_some());
    assert!(!a.cycle_mut().latch().is_faulted());
}
