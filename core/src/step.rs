//! THE per-axis step: estimation with the current actually held, the control law the
//! caller chose, the current limit, and the command (pure, real-time safe after
//! [`AxisLoop::new`]).
//!
//! Every user runs its axes through this one implementation: the daemon's
//! [`Controller`](crate::controller::Controller) (and so its cycle, calibration over a bus and the
//! benchmarks), the paper experiments, the simulated calibration axis and the test rigs.
//! What differs between them is only which [`AxisLaw`] they ask for each cycle.
//!
//! A step has two halves because a bilateral pair needs both axes' estimates before
//! either law can be computed: [`AxisLoop::estimate`], then [`AxisLoop::apply`];
//! [`AxisLoop::step`] does both for a lone axis.

use crate::control::{
    AccelerationController, FrictionFeedforward, GravityHold, VelocityAcceleration,
};
use crate::model::{GravityModel, NominalParams};
use crate::observer::{JointEstimate, JointEstimator, ObserverConfig, RtobModel};

/// Everything one axis needs, decided at configuration time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AxisSpec {
    pub observer: ObserverConfig,
    pub nominal: NominalParams,
    pub rtob_model: RtobModel,
    pub friction_feedforward: FrictionFeedforward,
    /// Gravity used by hold mode (None: hold is pure damping).
    pub hold_gravity: Option<GravityModel>,
    pub hold_damping_nm_s_per_rad: f64,
    pub current_limit_a: f64,
    /// Velocity-loop gain of [`AxisLaw::Velocity`], 1/s.
    pub identify_kv_per_s: f64,
    /// [`AxisLaw::Velocity`]'s speed reference ramps at most this fast, rad/s^2.
    pub identify_accel_limit_rad_s2: f64,
}

impl AxisSpec {
    /// An axis with no hold gravity, no hold damping and no friction feedforward: its
    /// rest ([`AxisLaw::Hold`]) is zero torque (simulated calibration, test rigs).
    pub fn without_hold(
        observer: ObserverConfig,
        nominal: NominalParams,
        rtob_model: RtobModel,
        current_limit_a: f64,
    ) -> Self {
        Self {
            observer,
            nominal,
            rtob_model,
            friction_feedforward: FrictionFeedforward {
                enabled: false,
                model: crate::model::FrictionParams::NONE,
                sign_smoothing_rad_s: 0.05,
            },
            hold_gravity: None,
            hold_damping_nm_s_per_rad: 0.0,
            current_limit_a,
            identify_kv_per_s: 200.0,
            identify_accel_limit_rad_s2: 2000.0,
        }
    }
}

/// What the control law asks of one axis this cycle. Torques are motor side, N*m, in
/// nominal units (the drive is asked for `K_tn*i_ref`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum AxisLaw {
    /// No torque.
    Zero,
    /// Gravity hold, "stop anywhere" (eq. 27: [`GravityHold`] with the axis's gravity
    /// model and damping; pure damping without a model), plus friction feedforward.
    Hold,
    /// A braking stop: `-K_D*omega`, nothing else.
    Damping { damping_nm_s_per_rad: f64 },
    /// Acceleration control with the DOB (eq. 26): `J_n*acc + DOB residual`, plus
    /// friction feedforward.
    Acceleration { accel_rad_s2: f64 },
    /// A velocity loop around acceleration control: the reference ramps to
    /// `omega_rad_s` at the axis's acceleration limit (identification motions).
    Velocity { omega_rad_s: f64 },
    /// This torque, without DOB or feedforward (inertia identification steps).
    Torque { torque_nm: f64 },
}

/// Per-axis output of one cycle.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct AxisOutput {
    pub estimate: JointEstimate,
    /// What the control law asked for before current limiting, N*m (nominal units).
    pub requested_torque_nm: f64,
    /// Torque to command, N*m (nominal units: `K_tn*i_ref`).
    pub torque_nm: f64,
    /// The current that torque means, A.
    pub current_a: f64,
    /// The command hit the current limit.
    pub saturated: bool,
}

/// One axis's estimators, controller and held command.
#[derive(Debug, Clone, Copy)]
pub struct AxisLoop {
    spec: AxisSpec,
    estimator: JointEstimator,
    control: AccelerationController,
    held_current_a: f64,
    held_feedforward_nm: f64,
    last_theta_rad: f64,
    /// The estimate of the last fresh sample (reused while feedback is missing).
    last_estimate: JointEstimate,
    /// Loop periods since the last fresh sample.
    periods_since_sample: u32,
    /// The caller's count of periods between this sample and the last, if it knows it.
    sample_periods: Option<u32>,
    /// Sums of the held current (A*periods) and feedforward (N*m*periods) since the last
    /// fresh sample: over a gap the observers get the mean of what was really applied.
    current_sum: f64,
    feedforward_sum: f64,
    /// [`AxisLaw::Velocity`]'s ramped reference, rad/s (follows the speed otherwise).
    velocity_ref_rad_s: f64,
    /// Bumpless transfer: blend from this torque over the next `blend_left` of
    /// `blend_cycles` cycles.
    blend_from_nm: f64,
    blend_left: u32,
    blend_cycles: u32,
    /// The arm's gravity at this axis's motor for the coming step (set each cycle by the
    /// controller of an arm axis), N*m; replaces the per-joint model in RTOB and hold.
    arm_gravity_nm: Option<f64>,
    /// The arm's gravity at the last fresh sample (the RTOB's time alignment).
    arm_gravity_at_sample_nm: Option<f64>,
    /// The arm's inertia and Coriolis torque at this motor at the previous sample
    /// instant, N*m (an arm with RTOB dynamics): the RTOB subtracts it with the gravity.
    arm_inertial_nm: Option<f64>,
}

impl AxisLoop {
    pub fn new(spec: &AxisSpec) -> Self {
        Self {
            spec: *spec,
            estimator: JointEstimator::new(&spec.observer, spec.nominal, spec.rtob_model),
            control: AccelerationController {
                nominal: spec.nominal,
                current_limit_a: spec.current_limit_a,
            },
            held_current_a: 0.0,
            held_feedforward_nm: 0.0,
            last_theta_rad: 0.0,
            last_estimate: JointEstimate::default(),
            periods_since_sample: 0,
            sample_periods: None,
            current_sum: 0.0,
            feedforward_sum: 0.0,
            velocity_ref_rad_s: 0.0,
            blend_from_nm: 0.0,
            blend_left: 0,
            blend_cycles: 0,
            arm_gravity_nm: None,
            arm_gravity_at_sample_nm: None,
            arm_inertial_nm: None,
        }
    }

    /// The arm's gravity torque at this axis's motor for the coming step, N*m (physical,
    /// at the angles of this cycle): used instead of the axis's own gravity model by the
    /// RTOB and by gravity hold. Real-time safe.
    pub fn set_arm_gravity(&mut self, gravity_motor_nm: f64) {
        self.arm_gravity_nm = Some(gravity_motor_nm);
    }

    /// The arm's `M(q)q_ddot + C q_dot` at this axis's motor at the previous sample
    /// instant, N*m: the RTOB subtracts it with the arm's gravity (whose time alignment
    /// it shares). Real-time safe.
    pub fn set_arm_inertial(&mut self, inertial_motor_nm: f64) {
        self.arm_inertial_nm = Some(inertial_motor_nm);
    }

    /// The nominal inertia `J_n` of the DOB and the acceleration controller from this cycle
    /// on (an arm joint's `J_m + (r^2/eta) M_ii(q)`), kg*m^2. Real-time safe.
    pub fn set_nominal_inertia(&mut self, inertia_kg_m2: f64) {
        self.estimator.set_dob_inertia(inertia_kg_m2);
        self.control.nominal.inertia_kg_m2 = inertia_kg_m2;
    }

    /// The nominal inertia the DOB and the acceleration controller use now, kg*m^2.
    pub fn nominal_inertia_kg_m2(&self) -> f64 {
        self.control.nominal.inertia_kg_m2
    }

    pub fn spec(&self) -> &AxisSpec {
        &self.spec
    }

    /// The estimate of the last fresh sample.
    pub fn last_estimate(&self) -> &JointEstimate {
        &self.last_estimate
    }

    /// The last fresh angle, rad.
    pub fn last_theta_rad(&self) -> f64 {
        self.last_theta_rad
    }

    /// The current held since the last command, A.
    pub fn held_current_a(&self) -> f64 {
        self.held_current_a
    }

    /// The torque held since the last command, N*m (nominal units).
    pub fn held_torque_nm(&self) -> f64 {
        self.held_current_a * self.spec.nominal.torque_constant_nm_per_a
    }

    /// The coming fresh sample lies `periods` loop periods after the previous one (known
    /// from the samples' SYNCs; a late reply makes it differ from the loop's count).
    pub fn note_sample_periods(&mut self, periods: u32) {
        self.sample_periods = Some(periods.max(1));
    }

    /// Give the RTOB a new model (calibration verification): the RTOB restarts, velocity
    /// and DOB run on.
    pub fn set_rtob_model(&mut self, model: RtobModel) {
        self.spec.rtob_model = model;
        self.estimator.set_rtob_model(&self.spec.observer, model);
    }

    /// Forget what was commanded (after the drive was disabled): a re-enable starts from
    /// zero torque, never from a stale command.
    pub fn reset_command(&mut self) {
        self.held_current_a = 0.0;
        self.held_feedforward_nm = 0.0;
        self.current_sum = 0.0;
        self.feedforward_sum = 0.0;
        self.blend_from_nm = 0.0;
        self.blend_left = 0;
    }

    /// Blend the command from the torque held now to the new law's over `cycles` cycles
    /// (a mode change); 0 cancels a blend.
    pub fn begin_blend(&mut self, cycles: u32) {
        self.blend_from_nm = self.held_torque_nm();
        self.blend_left = cycles;
        self.blend_cycles = cycles;
    }

    /// Estimation for a step `periods` loop periods after the previous one (more than 1
    /// after an overrun). `theta_rad` is the fresh measured angle; `None` (no fresh
    /// feedback) leaves the estimators untouched and returns the last estimate, and the
    /// next fresh sample spans all the periods since the last one: a repeated old angle
    /// would read as a stop and the next one as a burst of speed.
    pub fn estimate(&mut self, theta_rad: Option<f64>, periods: u32) -> JointEstimate {
        self.periods_since_sample = self.periods_since_sample.saturating_add(periods);
        let p = f64::from(periods);
        self.current_sum += self.held_current_a * p;
        self.feedforward_sum += self.held_feedforward_nm * p;
        if let Some(theta) = theta_rad {
            let span = self
                .sample_periods
                .take()
                .unwrap_or(self.periods_since_sample);
            if span > 1 {
                self.estimator.note_elapsed_periods(span);
            }
            let held = f64::from(self.periods_since_sample.max(1));
            let (current, feedforward) = (self.current_sum / held, self.feedforward_sum / held);
            self.periods_since_sample = 0;
            self.current_sum = 0.0;
            self.feedforward_sum = 0.0;
            self.last_theta_rad = theta;
            let inertial = self.arm_inertial_nm.unwrap_or(0.0);
            let gravity = self
                .arm_gravity_nm
                .map(|now| (self.arm_gravity_at_sample_nm.unwrap_or(now) + inertial, now));
            self.arm_gravity_at_sample_nm = self.arm_gravity_nm;
            self.last_estimate =
                self.estimator
                    .update_with_gravity(theta, current, feedforward, gravity);
        }
        self.last_estimate
    }

    /// The law's torque at the last estimate and the friction feedforward inside it.
    fn law_torque_nm(&mut self, law: AxisLaw) -> (f64, f64) {
        let (e, s, control) = (self.last_estimate, self.spec, self.control);
        let ff = s.friction_feedforward.torque_nm(e.omega_rad_s);
        let dob = |acc: f64| control.torque_nm(acc, e.dob_residual_nm, ff);
        if !matches!(law, AxisLaw::Velocity { .. }) {
            self.velocity_ref_rad_s = e.omega_rad_s;
        }
        match law {
            AxisLaw::Zero => (0.0, 0.0),
            AxisLaw::Hold => {
                let hold = match (self.arm_gravity_nm, s.hold_gravity) {
                    // The arm's physical gravity, commanded in nominal units (K_tn*i).
                    (Some(arm_nm), _) => {
                        arm_nm * s.nominal.torque_constant_nm_per_a
                            / s.rtob_model.torque_constant_nm_per_a
                            - s.hold_damping_nm_s_per_rad * e.omega_rad_s
                    }
                    (None, Some(gravity)) => GravityHold {
                        damping_nm_s_per_rad: s.hold_damping_nm_s_per_rad,
                        gravity,
                    }
                    .torque_nm(e.theta_rad, e.omega_rad_s),
                    (None, None) => -s.hold_damping_nm_s_per_rad * e.omega_rad_s,
                };
                (hold + ff, ff)
            }
            AxisLaw::Damping {
                damping_nm_s_per_rad,
            } => (-damping_nm_s_per_rad * e.omega_rad_s, 0.0),
            AxisLaw::Acceleration { accel_rad_s2 } => (dob(accel_rad_s2), ff),
            AxisLaw::Velocity { omega_rad_s } => {
                let dv = s.identify_accel_limit_rad_s2 * s.observer.period_s;
                self.velocity_ref_rad_s += (omega_rad_s - self.velocity_ref_rad_s).clamp(-dv, dv);
                let acc = VelocityAcceleration {
                    kv_per_s: s.identify_kv_per_s,
                }
                .accel_rad_s2(self.velocity_ref_rad_s, e.omega_rad_s);
                (dob(acc), ff)
            }
            AxisLaw::Torque { torque_nm } => (torque_nm, 0.0),
        }
    }

    /// The law at the last estimate, blended while a mode change blends, through the
    /// current limit: the command to send, held until the next one. A saturated command
    /// holds no feedforward (the observers must not subtract friction compensation that
    /// was cut off).
    pub fn apply(&mut self, law: AxisLaw) -> AxisOutput {
        let (law_nm, feedforward_nm) = self.law_torque_nm(law);
        let torque = if self.blend_left > 0 {
            self.blend_left -= 1;
            let w = f64::from(self.blend_left) / f64::from(self.blend_cycles.max(1));
            w * self.blend_from_nm + (1.0 - w) * law_nm
        } else {
            law_nm
        };
        let cmd = self.control.torque_to_current(torque);
        self.held_current_a = cmd.current_a;
        self.held_feedforward_nm = if cmd.saturated { 0.0 } else { feedforward_nm };
        AxisOutput {
            estimate: self.last_estimate,
            requested_torque_nm: torque,
            torque_nm: cmd.current_a * self.spec.nominal.torque_constant_nm_per_a,
            current_a: cmd.current_a,
            saturated: cmd.saturated,
        }
    }

    /// [`Self::estimate`] then [`Self::apply`], one period after the previous step.
    pub fn step(&mut self, theta_rad: Option<f64>, law: AxisLaw) -> AxisOutput {
        self.estimate(theta_rad, 1);
        self.apply(law)
    }
}

/// An axis spec from a joint's exact parameters (tests, experiments, simple setups):
/// nominal = the paper's motor, RTOB and hold gravity from the true joint in the DOB's
/// units, friction feedforward off.
pub fn exact_axis_spec(joint: &crate::model::JointParams, observer: ObserverConfig) -> AxisSpec {
    let nominal = NominalParams::paper_default();
    let k = nominal.torque_constant_nm_per_a / joint.motor.torque_constant_nm_per_a;
    let mut gravity = joint.gravity_model();
    gravity.amplitude_motor_nm *= k;
    AxisSpec {
        observer,
        nominal,
        rtob_model: RtobModel::exact(joint, 0.05),
        friction_feedforward: FrictionFeedforward {
            enabled: false,
            model: joint.friction,
            sign_smoothing_rad_s: 0.05,
        },
        hold_gravity: Some(gravity),
        hold_damping_nm_s_per_rad: 2e-4,
        current_limit_a: 5.0,
        identify_kv_per_s: 200.0,
        identify_accel_limit_rad_s2: 2000.0,
    }
}
