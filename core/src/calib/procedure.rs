//! Calibration procedures on one axis, cycle by cycle, with soft limits every cycle.

use super::CalibError;
use crate::ident::{
    fit_friction_gravity, fit_gravity, fit_inertia_from_ramp, FrictionFit, FrictionFitOptions,
    GravityFit, IdentError,
};
use crate::model::{FrictionParams, GravityModel, JointParams, NominalParams};
use crate::observer::{JointEstimate, ObserverConfig, RtobModel};
use crate::sim::{Environment, Plant, PlantConfig};
use crate::step::{AxisLaw, AxisLoop, AxisSpec};
use std::f64::consts::{FRAC_PI_2, PI, TAU};
use std::sync::atomic::{AtomicBool, Ordering};

/// PD gains of positioning moves and sweeps (1/s^2, 1/s): 30 rad/s bandwidth, critically
/// damped, far below the 30 Hz DOB.
const KP_PER_S2: f64 = 900.0;
const KD_PER_S: f64 = 60.0;
/// Velocity-loop gain of constant-speed runs, 1/s (5 ms time constant).
const KV_PER_S: f64 = 200.0;
/// Speed of positioning moves, motor rad/s.
const MOVE_SPEED_RAD_S: f64 = 40.0;
/// Rest after a positioning move, s.
const REST_S: f64 = 0.5;

/// `a <= b`, false when either is NaN (a NaN check must fail).
fn le(a: f64, b: f64) -> bool {
    a <= b
}

/// `a < b`, false when either is NaN.
fn lt(a: f64, b: f64) -> bool {
    a < b
}

/// One axis as the procedures drive it.
pub trait CalibAxis {
    /// One control cycle: `accel_ref_rad_s2` = acceleration control with DOB, else
    /// `torque_nm` = direct motor torque (nominal units), neither = rest (the axis's hold:
    /// gravity compensation and damping where it has them, else zero torque). Returns the
    /// estimate of this cycle, None when the axis stopped (fault, disabled; see
    /// [`CalibAxis::stop_reason`]).
    fn step(
        &mut self,
        accel_ref_rad_s2: Option<f64>,
        torque_nm: Option<f64>,
    ) -> Option<JointEstimate>;
    /// Control period, s.
    fn period_s(&self) -> f64;
    /// Gear ratio r = link/motor speed.
    fn gear_ratio(&self) -> f64;
    /// What the DOB believes.
    fn nominal(&self) -> NominalParams;
    /// Torque commanded in the last cycle before current limiting, N*m (nominal units).
    fn last_torque_nm(&self) -> f64;
    /// Give the RTOB a new model (the estimator may restart: let it settle).
    fn set_rtob_model(&mut self, model: RtobModel);
    /// Why `step` returned None (a latched fault), when the axis knows.
    fn stop_reason(&self) -> Option<CalibError> {
        None
    }
}

/// A lockstep simulated axis: plant -> the per-axis step ([`AxisLoop`]), as in the
/// daemon, without its bus: rest is zero torque (no hold gravity, no damping).
pub struct SimCalibAxis {
    plant: Plant,
    axis: AxisLoop,
    env: Environment,
    ratio: f64,
    last_torque_nm: f64,
}

impl SimCalibAxis {
    /// A simulated joint in free motion (no disturbance, wall or hand).
    pub fn new(
        plant: PlantConfig,
        observer: ObserverConfig,
        nominal: NominalParams,
        current_limit_a: f64,
        rtob_model: RtobModel,
    ) -> Self {
        let ratio = plant.joint.gearbox.ratio;
        let spec = AxisSpec::without_hold(observer, nominal, rtob_model, current_limit_a);
        Self {
            plant: Plant::new(plant),
            axis: AxisLoop::new(&spec),
            env: Environment::default(),
            ratio,
            last_torque_nm: 0.0,
        }
    }

    /// The simulated joint's true parameters.
    pub fn joint(&self) -> &JointParams {
        &self.plant.config().joint
    }
}

impl CalibAxis for SimCalibAxis {
    fn step(
        &mut self,
        accel_ref_rad_s2: Option<f64>,
        torque_nm: Option<f64>,
    ) -> Option<JointEstimate> {
        let law = match (accel_ref_rad_s2, torque_nm) {
            (Some(accel_rad_s2), _) => AxisLaw::Acceleration { accel_rad_s2 },
            (None, Some(torque_nm)) => AxisLaw::Torque { torque_nm },
            (None, None) => AxisLaw::Hold,
        };
        let out = self.axis.step(Some(self.plant.encoder_rad()), law);
        self.last_torque_nm = out.requested_torque_nm;
        let spec = self.axis.spec();
        let (period_s, nominal) = (spec.observer.period_s, spec.nominal);
        self.plant
            .advance(out.current_a, period_s, &self.env, &nominal);
        Some(out.estimate)
    }
    fn period_s(&self) -> f64 {
        self.axis.spec().observer.period_s
    }
    fn gear_ratio(&self) -> f64 {
        self.ratio
    }
    fn nominal(&self) -> NominalParams {
        self.axis.spec().nominal
    }
    fn last_torque_nm(&self) -> f64 {
        self.last_torque_nm
    }
    fn set_rtob_model(&mut self, model: RtobModel) {
        self.axis.set_rtob_model(model);
    }
}

/// Soft limits checked every cycle, motor side.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SoftLimits {
    pub position_min_rad: f64,
    pub position_max_rad: f64,
    /// Largest commanded torque magnitude, N*m.
    pub torque_limit_nm: f64,
}

impl SoftLimits {
    fn check_position(&self, position_rad: f64) -> Result<(), CalibError> {
        if (self.position_min_rad..=self.position_max_rad).contains(&position_rad) {
            Ok(())
        } else {
            Err(CalibError::PositionLimit {
                position_rad,
                min_rad: self.position_min_rad,
                max_rad: self.position_max_rad,
            })
        }
    }
}

/// Limits, the abort flag (Ctrl-C) and a progress callback (fraction 0..=1).
pub struct Guard<'a> {
    pub limits: SoftLimits,
    pub abort: Option<&'a AtomicBool>,
    pub progress: Option<&'a mut dyn FnMut(f64)>,
}

impl<'a> Guard<'a> {
    /// Limits only.
    pub fn new(limits: SoftLimits) -> Self {
        Self {
            limits,
            abort: None,
            progress: None,
        }
    }
}

/// Drives an axis cycle by cycle and enforces the guard.
struct Runner<'a, 'g> {
    axis: &'a mut dyn CalibAxis,
    guard: &'a mut Guard<'g>,
    last: JointEstimate,
    t_s: f64,
    total_s: f64,
}

impl<'a, 'g> Runner<'a, 'g> {
    fn new(
        axis: &'a mut dyn CalibAxis,
        guard: &'a mut Guard<'g>,
        total_s: f64,
    ) -> Result<Self, CalibError> {
        let last = match axis.step(None, None) {
            Some(e) => e,
            None => return Err(axis.stop_reason().unwrap_or(CalibError::Aborted)),
        };
        guard.limits.check_position(last.theta_rad)?;
        Ok(Self {
            axis,
            guard,
            last,
            t_s: 0.0,
            total_s,
        })
    }

    fn dt(&self) -> f64 {
        self.axis.period_s()
    }

    fn cycles(&self, duration_s: f64) -> usize {
        (duration_s / self.dt()).round() as usize
    }

    /// One cycle with the soft limits; the axis is stopped on any error.
    fn cycle(
        &mut self,
        accel: Option<f64>,
        torque: Option<f64>,
    ) -> Result<JointEstimate, CalibError> {
        let r = self.cycle_inner(accel, torque);
        if r.is_err() {
            self.stop();
        }
        r
    }

    fn cycle_inner(
        &mut self,
        accel: Option<f64>,
        torque: Option<f64>,
    ) -> Result<JointEstimate, CalibError> {
        if self.guard.abort.is_some_and(|a| a.load(Ordering::Relaxed)) {
            return Err(CalibError::Aborted);
        }
        let Some(est) = self.axis.step(accel, torque) else {
            return Err(self.axis.stop_reason().unwrap_or(CalibError::Aborted));
        };
        self.last = est;
        self.t_s += self.dt();
        self.guard.limits.check_position(est.theta_rad)?;
        let tau = self.axis.last_torque_nm();
        if !le(tau.abs(), self.guard.limits.torque_limit_nm) {
            return Err(CalibError::TorqueSaturated {
                torque_nm: tau,
                limit_nm: self.guard.limits.torque_limit_nm,
            });
        }
        let k = (self.t_s / self.dt()).round() as usize;
        if k.is_multiple_of(100) {
            if let Some(p) = self.guard.progress.as_mut() {
                p((self.t_s / self.total_s).min(1.0));
            }
        }
        Ok(est)
    }

    /// Rest for a few cycles (no limit checks: stopping must not fail).
    fn stop(&mut self) {
        for _ in 0..3 {
            if self.axis.step(None, None).is_none() {
                break;
            }
        }
    }

    /// PD tracking of `theta(t)` with velocity `w(t)`.
    fn track(
        &mut self,
        duration_s: f64,
        reference: impl Fn(f64) -> (f64, f64),
        mut record: impl FnMut(f64, &JointEstimate),
    ) -> Result<(), CalibError> {
        for k in 0..self.cycles(duration_s) {
            let t = k as f64 * self.dt();
            let (th, w) = reference(t);
            let e = self.last;
            let acc = KP_PER_S2 * (th - e.theta_rad) + KD_PER_S * (w - e.omega_rad_s);
            let est = self.cycle(Some(acc), None)?;
            record(t, &est);
        }
        Ok(())
    }

    /// Constant-speed move to `target_rad`, then rest; returns the samples of the move.
    fn move_to(&mut self, target_rad: f64, speed_rad_s: f64) -> Result<(), CalibError> {
        self.sweep(target_rad, speed_rad_s, |_, _| {})?;
        self.track(REST_S, |_| (target_rad, 0.0), |_, _| {})
    }

    fn sweep(
        &mut self,
        target_rad: f64,
        speed_rad_s: f64,
        record: impl FnMut(f64, &JointEstimate),
    ) -> Result<(), CalibError> {
        let start = self.last.theta_rad;
        let dist = target_rad - start;
        let dir = dist.signum();
        let duration = dist.abs() / speed_rad_s;
        self.track(
            duration,
            |t| (start + dir * speed_rad_s * t, dir * speed_rad_s),
            record,
        )
    }

    /// Velocity control `acc = kv*(w_ref - w)`.
    fn velocity(
        &mut self,
        duration_s: f64,
        w_ref: impl Fn(f64) -> f64,
        mut record: impl FnMut(f64, &JointEstimate),
    ) -> Result<(), CalibError> {
        for k in 0..self.cycles(duration_s) {
            let t = k as f64 * self.dt();
            let acc = KV_PER_S * (w_ref(t) - self.last.omega_rad_s);
            let est = self.cycle(Some(acc), None)?;
            record(t, &est);
        }
        Ok(())
    }
}

/// Constant-speed friction runs.
#[derive(Debug, Clone, PartialEq)]
pub struct FrictionPlan {
    /// Speed magnitudes, motor rad/s; each runs up (+) and back (-) from `start_rad`.
    pub speeds_rad_s: Vec<f64>,
    /// Time at speed before measuring, s.
    pub settle_s: f64,
    /// Measuring time at speed, s.
    pub measure_s: f64,
    /// Start position, motor rad.
    pub start_rad: f64,
    /// Reference ramp, rad/s^2.
    pub ramp_rad_s2: f64,
    /// Largest acceptable fit residual, N*m.
    pub max_residual_nm: f64,
    /// Optional terms (a fixed Stribeck velocity: then also slow speeds are needed).
    pub fit: FrictionFitOptions,
}

impl FrictionPlan {
    /// Four speeds up to 100 rad/s, 0.3 s settle, 0.7 s measuring, from `start_rad`.
    pub fn default_at(start_rad: f64, rated_torque_motor_nm: f64) -> Self {
        Self {
            speeds_rad_s: vec![20.0, 40.0, 70.0, 100.0],
            settle_s: 0.3,
            measure_s: 0.7,
            start_rad,
            ramp_rad_s2: 2000.0,
            max_residual_nm: 0.01 * rated_torque_motor_nm,
            fit: FrictionFitOptions::default(),
        }
    }

    /// Largest travel of one run from the start, motor rad.
    pub fn max_travel_rad(&self) -> f64 {
        self.speeds_rad_s
            .iter()
            .map(|s| s.abs() * (self.settle_s + self.measure_s) + s * s / self.ramp_rad_s2)
            .fold(0.0, f64::max)
    }
}

/// One raw friction sample in the measuring window.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrictionSample {
    pub speed_ref_rad_s: f64,
    pub omega_rad_s: f64,
    pub dob_nm: f64,
    pub theta_load_rad: f64,
}

/// Steady state at one speed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrictionPoint {
    pub speed_ref_rad_s: f64,
    pub omega_mean_rad_s: f64,
    pub dob_mean_nm: f64,
    pub dob_std_nm: f64,
}

/// Friction (and the gravity fitted with it).
#[derive(Debug, Clone, PartialEq)]
pub struct FrictionResult {
    pub fit: FrictionFit,
    pub gravity: GravityFit,
    pub points: Vec<FrictionPoint>,
    pub samples: Vec<FrictionSample>,
}

/// Friction from constant-speed runs in both directions.
///
/// Coulomb and viscous are fitted jointly with gravity (`fit_friction_gravity`): at
/// constant speed the link turns, so gravity changes during each run; averaging it out
/// would need whole link turns, which a joint with a limited range cannot make.
pub fn run_friction(
    axis: &mut dyn CalibAxis,
    plan: &FrictionPlan,
    guard: &mut Guard<'_>,
) -> Result<FrictionResult, CalibError> {
    let travel = plan.max_travel_rad();
    guard.limits.check_position(plan.start_rad + travel)?;
    guard.limits.check_position(plan.start_rad)?;
    let ratio = axis.gear_ratio();
    let run_s = plan.settle_s + plan.measure_s;
    let total: f64 = plan
        .speeds_rad_s
        .iter()
        .map(|s| 2.0 * (run_s + 2.0 * s.abs() / plan.ramp_rad_s2 + REST_S))
        .sum::<f64>()
        + 4.0;
    let mut r = Runner::new(axis, guard, total)?;
    r.move_to(plan.start_rad, MOVE_SPEED_RAD_S)?;
    let decimate = r.cycles(0.01).max(1);
    // Buffers sized up front: the loop runs in this thread and should not reallocate.
    let per_run = r.cycles(plan.measure_s) / decimate + 2;
    let mut samples = Vec::with_capacity(2 * plan.speeds_rad_s.len() * per_run);
    let mut points = Vec::with_capacity(2 * plan.speeds_rad_s.len());
    for &speed in &plan.speeds_rad_s {
        for w in [speed.abs(), -speed.abs()] {
            let ramp_s = w.abs() / plan.ramp_rad_s2;
            let a = plan.ramp_rad_s2 * w.signum();
            let mut run = Vec::with_capacity(per_run);
            let mut k = 0usize;
            r.velocity(
                ramp_s + run_s,
                |t| if t < ramp_s { a * t } else { w },
                |t, e| {
                    if t >= ramp_s + plan.settle_s {
                        if k.is_multiple_of(decimate) {
                            run.push(FrictionSample {
                                speed_ref_rad_s: w,
                                omega_rad_s: e.omega_rad_s,
                                dob_nm: e.dob_nm,
                                theta_load_rad: ratio * e.theta_rad,
                            });
                        }
                        k += 1;
                    }
                },
            )?;
            r.velocity(ramp_s, |t| w - a * t, |_, _| {})?;
            r.velocity(0.1, |_| 0.0, |_, _| {})?;
            let n = run.len().max(1) as f64;
            let omega_mean = run.iter().map(|s| s.omega_rad_s).sum::<f64>() / n;
            let dob_mean = run.iter().map(|s| s.dob_nm).sum::<f64>() / n;
            let var = run
                .iter()
                .map(|s| (s.dob_nm - dob_mean).powi(2))
                .sum::<f64>()
                / n;
            if !le(0.5 * w.abs(), omega_mean * w.signum()) {
                r.stop();
                return Err(CalibError::TooLittleMotion {
                    what: "friction run mean speed, rad/s",
                    reached: omega_mean,
                    needed: 0.5 * w,
                });
            }
            points.push(FrictionPoint {
                speed_ref_rad_s: w,
                omega_mean_rad_s: omega_mean,
                dob_mean_nm: dob_mean,
                dob_std_nm: var.sqrt(),
            });
            samples.extend(run);
        }
    }
    r.move_to(plan.start_rad, MOVE_SPEED_RAD_S)?;
    r.stop();
    let rows: Vec<(f64, f64, f64)> = samples
        .iter()
        .map(|s| (s.omega_rad_s, s.dob_nm, s.theta_load_rad))
        .collect();
    let fit = fit_friction_gravity(&rows, plan.fit)?;
    if !le(fit.friction.residual_rms_nm, plan.max_residual_nm) {
        return Err(CalibError::ResidualTooHigh {
            what: "friction fit",
            rms_nm: fit.friction.residual_rms_nm,
            limit_nm: plan.max_residual_nm,
        });
    }
    Ok(FrictionResult {
        fit: fit.friction,
        gravity: fit.gravity,
        points,
        samples,
    })
}

/// Slow sweep up and down for gravity.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GravityPlan {
    /// Sweep start, motor rad.
    pub from_rad: f64,
    /// Sweep end, motor rad.
    pub to_rad: f64,
    /// Sweep speed, motor rad/s (slow: friction must be constant, inertia negligible).
    pub speed_rad_s: f64,
    /// Largest acceptable fit residual, N*m.
    pub max_residual_nm: f64,
}

impl GravityPlan {
    /// Up to +-1 rad at the link around 0, within the soft range, at 0.1 rad/s link speed.
    pub fn default_for(limits: &SoftLimits, ratio: f64, rated_torque_motor_nm: f64) -> Self {
        let span = 1.0 / ratio;
        let margin = 0.05 * (limits.position_max_rad - limits.position_min_rad);
        Self {
            from_rad: (-span).max(limits.position_min_rad + margin),
            to_rad: span.min(limits.position_max_rad - margin),
            speed_rad_s: 0.1 / ratio,
            max_residual_nm: 0.01 * rated_torque_motor_nm,
        }
    }
}

/// One friction-cancelled gravity sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GravitySample {
    pub theta_load_rad: f64,
    pub dob_up_nm: f64,
    pub dob_down_nm: f64,
}

impl GravitySample {
    /// Mean of up and down: friction cancels.
    pub fn mean_nm(&self) -> f64 {
        0.5 * (self.dob_up_nm + self.dob_down_nm)
    }
}

/// Gravity fit and its samples.
#[derive(Debug, Clone, PartialEq)]
pub struct GravityResult {
    pub fit: GravityFit,
    /// Gravity model at the motor in the DOB's units.
    pub model: GravityModel,
    pub samples: Vec<GravitySample>,
}

/// Gravity from a sweep up and down, averaged at matching angles to cancel friction.
pub fn run_gravity(
    axis: &mut dyn CalibAxis,
    plan: &GravityPlan,
    guard: &mut Guard<'_>,
) -> Result<GravityResult, CalibError> {
    guard.limits.check_position(plan.from_rad)?;
    guard.limits.check_position(plan.to_rad)?;
    let ratio = axis.gear_ratio();
    let sweep_s = (plan.to_rad - plan.from_rad).abs() / plan.speed_rad_s;
    let mut r = Runner::new(axis, guard, 2.0 * sweep_s + 4.0 * REST_S + 5.0)?;
    r.move_to(plan.from_rad, MOVE_SPEED_RAD_S)?;
    let skip_s = 0.5;
    let decimate = r.cycles(0.02).max(1);
    let collect = |out: &mut Vec<(f64, f64)>, t: f64, e: &JointEstimate, k: &mut usize| {
        if t >= skip_s {
            if k.is_multiple_of(decimate) {
                out.push((ratio * e.theta_rad, e.dob_nm));
            }
            *k += 1;
        }
    };
    let per_sweep = r.cycles(sweep_s) / decimate + 2;
    let (mut up, mut down) = (Vec::with_capacity(per_sweep), Vec::with_capacity(per_sweep));
    let mut k = 0;
    r.sweep(plan.to_rad, plan.speed_rad_s, |t, e| {
        collect(&mut up, t, e, &mut k)
    })?;
    r.track(REST_S, |_| (plan.to_rad, 0.0), |_, _| {})?;
    k = 0;
    r.sweep(plan.from_rad, plan.speed_rad_s, |t, e| {
        collect(&mut down, t, e, &mut k)
    })?;
    r.track(REST_S, |_| (plan.from_rad, 0.0), |_, _| {})?;
    r.stop();
    down.sort_by(|a, b| a.0.total_cmp(&b.0));
    let samples: Vec<GravitySample> = up
        .iter()
        .filter_map(|&(th, tau_up)| {
            interpolate(&down, th).map(|tau_down| GravitySample {
                theta_load_rad: th,
                dob_up_nm: tau_up,
                dob_down_nm: tau_down,
            })
        })
        .collect();
    let rows: Vec<(f64, f64)> = samples
        .iter()
        .map(|s| (s.theta_load_rad, s.mean_nm()))
        .collect();
    let fit = fit_gravity(&rows)?;
    if !le(fit.residual_rms_nm, plan.max_residual_nm) {
        return Err(CalibError::ResidualTooHigh {
            what: "gravity fit",
            rms_nm: fit.residual_rms_nm,
            limit_nm: plan.max_residual_nm,
        });
    }
    Ok(GravityResult {
        fit,
        model: gravity_model(&fit, ratio),
        samples,
    })
}

/// The motor-side gravity model of a fit.
pub(crate) fn gravity_model(fit: &GravityFit, ratio: f64) -> GravityModel {
    GravityModel {
        amplitude_motor_nm: fit.amplitude_nm,
        ratio,
        offset_rad: fit.offset_rad,
    }
}

/// Linear interpolation in `xy` sorted by x; None outside its range.
fn interpolate(xy: &[(f64, f64)], x: f64) -> Option<f64> {
    let i = xy.partition_point(|p| p.0 < x);
    if i == 0 || i == xy.len() {
        return None;
    }
    let (a, b) = (xy[i - 1], xy[i]);
    let s = if b.0 > a.0 {
        (x - a.0) / (b.0 - a.0)
    } else {
        0.0
    };
    Some(a.1 + s * (b.1 - a.1))
}

/// Constant-torque steps from rest in both directions.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InertiaPlan {
    /// Where the steps start, motor rad (ideally where gravity is zero).
    pub park_rad: f64,
    /// Torque step magnitude, N*m (nominal units).
    pub torque_nm: f64,
    /// Step length, s.
    pub duration_s: f64,
}

impl InertiaPlan {
    /// 0.1 A for 50 ms, parked where `gravity` is zero nearest the middle of the range (or
    /// in the middle without a model).
    pub fn default_for(
        limits: &SoftLimits,
        nominal: &NominalParams,
        gravity: Option<&GravityModel>,
    ) -> Self {
        let mid = 0.5 * (limits.position_min_rad + limits.position_max_rad);
        let park_rad = gravity.map_or(mid, |g| {
            // cos(r*theta + phi) = 0 at r*theta = pi/2 - phi + k*pi.
            let k = ((g.ratio * mid + g.offset_rad - FRAC_PI_2) / PI).round();
            (FRAC_PI_2 - g.offset_rad + k * PI) / g.ratio
        });
        Self {
            park_rad,
            torque_nm: 0.1 * nominal.torque_constant_nm_per_a,
            duration_s: 0.05,
        }
    }
}

/// One velocity ramp sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RampSample {
    pub direction: f64,
    pub t_s: f64,
    pub omega_rad_s: f64,
}

/// One direction's fit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InertiaRun {
    pub direction: f64,
    /// Net torque that drove the ramp, N*m.
    pub net_torque_nm: f64,
    pub inertia_kg_m2: f64,
    pub inertia_std_kg_m2: f64,
    pub residual_rms_rad_s: f64,
}

/// Effective inertia (mean of both directions).
#[derive(Debug, Clone, PartialEq)]
pub struct InertiaResult {
    pub inertia_kg_m2: f64,
    pub inertia_std_kg_m2: f64,
    /// `100*(J/J_n - 1)`.
    pub deviation_from_nominal_percent: f64,
    pub runs: Vec<InertiaRun>,
    pub samples: Vec<RampSample>,
}

/// Inertia from constant-torque steps; the net torque subtracts `friction` (Coulomb, and
/// viscous at the mean speed) and `gravity` at the park angle, both in the DOB's units.
pub fn run_inertia(
    axis: &mut dyn CalibAxis,
    plan: &InertiaPlan,
    friction: &FrictionParams,
    gravity: Option<&GravityModel>,
    guard: &mut Guard<'_>,
) -> Result<InertiaResult, CalibError> {
    guard.limits.check_position(plan.park_rad)?;
    let nominal = axis.nominal();
    let mut r = Runner::new(axis, guard, 20.0)?;
    let skip = 5;
    let mut samples = Vec::new();
    let mut runs = Vec::new();
    for direction in [1.0, -1.0] {
        r.move_to(plan.park_rad, MOVE_SPEED_RAD_S)?;
        let theta0 = r.last.theta_rad;
        let mut ramp = Vec::with_capacity(r.cycles(plan.duration_s) + 1);
        for k in 0..r.cycles(plan.duration_s) {
            let e = r.cycle(None, Some(direction * plan.torque_nm))?;
            if k >= skip {
                ramp.push((k as f64 * r.dt(), e.omega_rad_s));
            }
        }
        r.velocity(0.3, |_| 0.0, |_, _| {})?;
        let w_mean = ramp.iter().map(|s| s.1).sum::<f64>() / ramp.len().max(1) as f64;
        let w_end = ramp.last().map_or(0.0, |s| s.1);
        if !lt(0.0, w_end * direction) {
            r.stop();
            return Err(CalibError::TooLittleMotion {
                what: "inertia step end speed, rad/s",
                reached: w_end,
                needed: direction * f64::EPSILON,
            });
        }
        let g = gravity.map_or(0.0, |g| g.torque_motor_nm(theta0));
        let net = direction * (plan.torque_nm - friction.coulomb_nm)
            - friction.viscous_nm_s_per_rad * w_mean
            - g;
        let fit = fit_inertia_from_ramp(&ramp, net)?;
        if !lt(0.0, fit.inertia_kg_m2) {
            r.stop();
            return Err(CalibError::Fit(IdentError::PhysicallyImplausible {
                parameter: crate::ident::FitParameter::Inertia,
                value: fit.inertia_kg_m2,
            }));
        }
        runs.push(InertiaRun {
            direction,
            net_torque_nm: net,
            inertia_kg_m2: fit.inertia_kg_m2,
            inertia_std_kg_m2: fit.inertia_std_kg_m2,
            residual_rms_rad_s: fit.residual_rms_rad_s,
        });
        samples.extend(ramp.iter().map(|&(t_s, omega_rad_s)| RampSample {
            direction,
            t_s,
            omega_rad_s,
        }));
    }
    r.move_to(plan.park_rad, MOVE_SPEED_RAD_S)?;
    r.stop();
    let j = runs.iter().map(|x| x.inertia_kg_m2).sum::<f64>() / runs.len() as f64;
    let std = (runs
        .iter()
        .map(|x| x.inertia_std_kg_m2.powi(2))
        .sum::<f64>())
    .sqrt()
        / runs.len() as f64;
    Ok(InertiaResult {
        inertia_kg_m2: j,
        inertia_std_kg_m2: std,
        deviation_from_nominal_percent: 100.0 * (j / nominal.inertia_kg_m2 - 1.0),
        runs,
        samples,
    })
}

/// Free-motion check of an identified model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VerifyPlan {
    /// Velocity reference amplitude, motor rad/s.
    pub amplitude_rad_s: f64,
    pub frequency_hz: f64,
    pub periods: u32,
    /// Start position, motor rad (the motion stays within `+2*amplitude/(2*pi*f)`).
    pub start_rad: f64,
    pub rated_torque_motor_nm: f64,
    /// Pass when the RTOB's RMS is below this fraction of rated torque.
    pub max_rms_fraction_of_rated: f64,
}

impl VerifyPlan {
    /// 40 rad/s at 0.25 Hz for two periods; pass below 1 % of rated torque RMS.
    ///
    /// 1 %: the paper joint's friction is about 3 % and gravity 8 % of rated, so a
    /// missing or badly wrong friction or gravity term (Coulomb off by more than about a
    /// third) fails, while encoder quantisation and the unmodelled Stribeck rise stay
    /// well below it.
    pub fn default_at(start_rad: f64, rated_torque_motor_nm: f64) -> Self {
        Self {
            amplitude_rad_s: 40.0,
            frequency_hz: 0.25,
            periods: 2,
            start_rad,
            rated_torque_motor_nm,
            max_rms_fraction_of_rated: 0.01,
        }
    }

    /// Largest travel above `start_rad`, motor rad.
    pub fn travel_rad(&self) -> f64 {
        2.0 * self.amplitude_rad_s / (TAU * self.frequency_hz)
    }
}

/// Verification outcome.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VerifyResult {
    pub rms_nm: f64,
    pub peak_nm: f64,
    pub rms_percent_of_rated: f64,
    pub peak_percent_of_rated: f64,
    pub limit_nm: f64,
    pub passed: bool,
}

/// Free motion with the RTOB using `model`: it must read about zero.
///
/// A free-motion run that reads more than the plan's bound is not an error here
/// (`passed` is false): the caller decides; `rtobd calibrate` then writes nothing.
pub fn verify(
    axis: &mut dyn CalibAxis,
    model: RtobModel,
    plan: &VerifyPlan,
    guard: &mut Guard<'_>,
) -> Result<VerifyResult, CalibError> {
    guard.limits.check_position(plan.start_rad)?;
    guard
        .limits
        .check_position(plan.start_rad + plan.travel_rad())?;
    axis.set_rtob_model(model);
    let duration = f64::from(plan.periods) / plan.frequency_hz;
    let mut r = Runner::new(axis, guard, duration + 4.0)?;
    r.move_to(plan.start_rad, MOVE_SPEED_RAD_S)?;
    let w = TAU * plan.frequency_hz;
    let mut rtob = Vec::with_capacity(r.cycles(duration) + 1);
    r.velocity(
        duration,
        |t| plan.amplitude_rad_s * (w * t).sin(),
        |t, e| {
            if t >= 0.2 {
                rtob.push(e.rtob_nm);
            }
        },
    )?;
    r.velocity(0.3, |_| 0.0, |_, _| {})?;
    r.stop();
    let n = rtob.len().max(1) as f64;
    let rms = (rtob.iter().map(|x| x * x).sum::<f64>() / n).sqrt();
    let peak = rtob.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let limit = plan.max_rms_fraction_of_rated * plan.rated_torque_motor_nm;
    Ok(VerifyResult {
        rms_nm: rms,
        peak_nm: peak,
        rms_percent_of_rated: 100.0 * rms / plan.rated_torque_motor_nm,
        peak_percent_of_rated: 100.0 * peak / plan.rated_torque_motor_nm,
        limit_nm: limit,
        passed: rms < limit,
    })
}

/// What will move, how far and how fast (for the confirmation prompt).
pub fn describe_plan(
    axis_name: &str,
    ratio: f64,
    friction: Option<&FrictionPlan>,
    gravity: Option<&GravityPlan>,
    inertia: Option<&InertiaPlan>,
    limits: &SoftLimits,
) -> String {
    let mut s = format!(
        "Axis `{axis_name}` will move under its own power (motor side, link = {ratio} x motor).\n\
         Soft limits: position [{:.2}, {:.2}] rad, torque {:.3} N*m; any violation stops it.\n",
        limits.position_min_rad, limits.position_max_rad, limits.torque_limit_nm
    );
    if let Some(g) = gravity {
        s += &format!(
            "- gravity: move to {:.2} rad, sweep to {:.2} rad and back at {:.2} rad/s \
             ({:.3} rad/s at the link, {:.0} s per direction)\n",
            g.from_rad,
            g.to_rad,
            g.speed_rad_s,
            g.speed_rad_s * ratio,
            (g.to_rad - g.from_rad).abs() / g.speed_rad_s
        );
    }
    if let Some(f) = friction {
        let speeds: Vec<String> = f.speeds_rad_s.iter().map(|v| format!("{v}")).collect();
        s += &format!(
            "- friction: from {:.2} rad, constant speeds +-[{}] rad/s for {:.2} s each, \
             travelling up to {:.1} rad above the start and back\n",
            f.start_rad,
            speeds.join(", "),
            f.settle_s + f.measure_s,
            f.max_travel_rad()
        );
    }
    if let Some(i) = inertia {
        s += &format!(
            "- inertia: move to {:.2} rad, torque steps of +-{:.4} N*m for {:.0} ms from rest \
             (a few rad of travel)\n",
            i.park_rad,
            i.torque_nm,
            i.duration_s * 1e3
        );
    }
    s
}

#[cfg(test)]
#[path = "tests_procedure.rs"]
mod tests;
