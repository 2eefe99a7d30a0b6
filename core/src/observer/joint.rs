//! Per-axis estimation pipeline: velocity -> DOB -> RTOB, with time-aligned inputs.

use super::{PseudoDerivativeObserver, VelocityEstimator};
use crate::filter::{Discretization, LowPass};
use crate::model::{FrictionParams, GravityModel, JointParams, NominalParams};

/// Observer cut-offs (rad/s) and discretisation for one axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObserverConfig {
    /// Sampling period T, s.
    pub period_s: f64,
    /// Pseudo-differentiation cut-off g_v, rad/s.
    pub velocity_cutoff_rad_s: f64,
    /// DOB cut-off g_dis, rad/s.
    pub dob_cutoff_rad_s: f64,
    /// RTOB cut-off g_reac, rad/s.
    pub rtob_cutoff_rad_s: f64,
    pub discretization: Discretization,
}

/// What the RTOB knows of the joint (identified values).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RtobModel {
    /// Identified torque constant `K_tn + dK_t`, N*m/A.
    pub torque_constant_nm_per_a: f64,
    /// Identified inertia `J_n + dJ` (effective, motor side), kg*m^2.
    pub inertia_kg_m2: f64,
    /// Identified friction; `None` leaves friction in the estimate ("without friction
    /// compensation").
    pub friction: Option<FrictionParams>,
    /// `tanh` smoothing of the friction sign, rad/s (avoids chatter at standstill).
    pub friction_sign_smoothing_rad_s: f64,
    /// Identified gravity; `None` leaves gravity in, so the RTOB reads the gravity torque.
    pub gravity: Option<GravityModel>,
}

impl RtobModel {
    /// The model perfect identification would give: the joint's true torque constant,
    /// effective inertia, friction and gravity.
    pub fn exact(joint: &JointParams, friction_sign_smoothing_rad_s: f64) -> Self {
        Self {
            torque_constant_nm_per_a: joint.motor.torque_constant_nm_per_a,
            inertia_kg_m2: joint.effective_inertia_kg_m2(),
            friction: Some(joint.friction),
            friction_sign_smoothing_rad_s,
            gravity: Some(joint.gravity_model()),
        }
    }

    /// Friction torque the model predicts at `omega_rad_s`, N*m (0 without a model).
    pub fn friction_nm(&self, omega_rad_s: f64) -> f64 {
        self.friction.map_or(0.0, |f| {
            f.torque_nm(omega_rad_s, self.friction_sign_smoothing_rad_s)
        })
    }

    /// Gravity torque the model predicts at motor angle `theta_rad`, N*m (0 without one).
    pub fn gravity_nm(&self, theta_rad: f64) -> f64 {
        self.gravity.map_or(0.0, |g| g.torque_motor_nm(theta_rad))
    }
}

/// One axis's estimates for one cycle.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct JointEstimate {
    /// Measured motor angle, rad.
    pub theta_rad: f64,
    /// Filtered motor velocity, rad/s.
    pub omega_rad_s: f64,
    /// DOB output: total disturbance relative to the nominal plant, N*m.
    pub dob_nm: f64,
    /// DOB estimate of the disturbance the applied feedforward did not cover, N*m: what
    /// the acceleration controller must add (equals `dob_nm` without feedforward).
    pub dob_residual_nm: f64,
    /// RTOB output: external (reaction) torque, load convention, N*m.
    pub rtob_nm: f64,
    /// Gravity model at the measured angle, N*m.
    pub gravity_nm: f64,
    /// Friction model at the filtered velocity, N*m.
    pub friction_nm: f64,
}

/// Velocity estimate, DOB and RTOB of one axis.
///
/// Time alignment: the backward-difference acceleration seen by the observers is centred
/// on the previous sample instant and delayed by the velocity filter. The known torques
/// (`K_t*i`, friction, gravity) are therefore evaluated at that instant — the current as
/// the mean of the last two held commands — and passed through the same velocity filter.
/// Without this, every change of the current command reads as a spurious disturbance of
/// `K_t*di/2`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointEstimator {
    nominal: NominalParams,
    rtob_model: RtobModel,
    velocity: VelocityEstimator,
    dob_input: LowPass,
    residual_input: LowPass,
    rtob_input: LowPass,
    dob: PseudoDerivativeObserver,
    dob_residual: PseudoDerivativeObserver,
    rtob: PseudoDerivativeObserver,
    current_prev_a: f64,
    feedforward_prev_nm: f64,
    theta_prev_rad: f64,
    primed: bool,
}

impl JointEstimator {
    pub fn new(config: &ObserverConfig, nominal: NominalParams, rtob_model: RtobModel) -> Self {
        let velocity = VelocityEstimator::new(
            config.velocity_cutoff_rad_s,
            config.period_s,
            config.discretization,
        );
        let align = LowPass::from_coeffs(velocity.coeffs());
        let dob = PseudoDerivativeObserver::new(
            config.dob_cutoff_rad_s,
            nominal.inertia_kg_m2,
            config.period_s,
            config.discretization,
        );
        Self {
            nominal,
            rtob_model,
            velocity,
            dob_input: align,
            residual_input: align,
            rtob_input: align,
            dob,
            dob_residual: dob,
            rtob: PseudoDerivativeObserver::new(
                config.rtob_cutoff_rad_s,
                rtob_model.inertia_kg_m2,
                config.period_s,
                config.discretization,
            ),
            current_prev_a: 0.0,
            feedforward_prev_nm: 0.0,
            theta_prev_rad: 0.0,
            primed: false,
        }
    }

    pub fn rtob_model(&self) -> &RtobModel {
        &self.rtob_model
    }

    pub fn nominal(&self) -> &NominalParams {
        &self.nominal
    }

    /// The DOBs' nominal inertia from the next update on (it follows an arm's posture); the
    /// estimates carry on without a step. Real-time safe.
    pub fn set_dob_inertia(&mut self, inertia_kg_m2: f64) {
        self.nominal.inertia_kg_m2 = inertia_kg_m2;
        self.dob.set_inertia(inertia_kg_m2);
        self.dob_residual.set_inertia(inertia_kg_m2);
    }

    /// Swap the RTOB's model (calibration verification) while the velocity estimate and
    /// the DOBs, which control may be using, run on undisturbed. The RTOB restarts from
    /// zero and settles with its own cut-off. Real-time safe.
    pub fn set_rtob_model(&mut self, config: &ObserverConfig, rtob_model: RtobModel) {
        self.rtob_model = rtob_model;
        self.rtob = PseudoDerivativeObserver::new(
            config.rtob_cutoff_rad_s,
            rtob_model.inertia_kg_m2,
            config.period_s,
            config.discretization,
        );
    }

    /// The next sample comes `periods` sampling periods after the last (an overrun
    /// skipped some). Real-time safe.
    pub fn note_elapsed_periods(&mut self, periods: u32) {
        self.velocity.note_elapsed_periods(periods);
        self.dob.note_elapsed_periods(periods);
        self.dob_residual.note_elapsed_periods(periods);
        self.rtob.note_elapsed_periods(periods);
    }

    /// Feed sample k: the measured motor angle, the current command that was held over
    /// the period ending now, and the feedforward torque that command contained (N*m,
    /// 0 without feedforward). Real-time safe: no allocation, constant time.
    pub fn update(
        &mut self,
        theta_rad: f64,
        current_held_a: f64,
        feedforward_held_nm: f64,
    ) -> JointEstimate {
        self.update_with_gravity(theta_rad, current_held_a, feedforward_held_nm, None)
    }

    /// [`Self::update`] with gravity computed by the caller, replacing the RTOB model's own
    /// (an arm's g(q), which depends on the other joints' angles): `Some((at the previous
    /// sample, at this one))`, N*m at the motor. Real-time safe.
    pub fn update_with_gravity(
        &mut self,
        theta_rad: f64,
        current_held_a: f64,
        feedforward_held_nm: f64,
        gravity_nm: Option<(f64, f64)>,
    ) -> JointEstimate {
        let v = self.velocity.update(theta_rad);
        if !self.primed {
            self.primed = true;
            self.current_prev_a = current_held_a;
            self.feedforward_prev_nm = feedforward_held_nm;
            self.theta_prev_rad = theta_rad;
        }
        let current_mid_a = 0.5 * (current_held_a + self.current_prev_a);
        let feedforward_mid_nm = 0.5 * (feedforward_held_nm + self.feedforward_prev_nm);
        let m = &self.rtob_model;
        let (gravity_prev_nm, gravity_now_nm) = gravity_nm
            .unwrap_or_else(|| (m.gravity_nm(self.theta_prev_rad), m.gravity_nm(theta_rad)));
        let nominal_torque = self.nominal.torque_constant_nm_per_a * current_mid_a;
        let dob_u = self.dob_input.update(nominal_torque);
        let residual_u = self
            .residual_input
            .update(nominal_torque - feedforward_mid_nm);
        let rtob_u = self.rtob_input.update(
            m.torque_constant_nm_per_a * current_mid_a
                - m.friction_nm(v.previous_instant_rad_s)
                - gravity_prev_nm,
        );
        self.current_prev_a = current_held_a;
        self.feedforward_prev_nm = feedforward_held_nm;
        self.theta_prev_rad = theta_rad;
        JointEstimate {
            theta_rad,
            omega_rad_s: v.filtered_rad_s,
            dob_nm: self.dob.update(dob_u, v.filtered_rad_s),
            dob_residual_nm: self.dob_residual.update(residual_u, v.filtered_rad_s),
            rtob_nm: self.rtob.update(rtob_u, v.filtered_rad_s),
            gravity_nm: gravity_now_nm,
            friction_nm: m.friction_nm(v.filtered_rad_s),
        }
    }
}
