//! One simulated joint: RK4 integration, zero-order-hold current, stiction, encoder.

use super::{Environment, EnvironmentTorques, Rng};
use crate::model::{JointParams, NominalParams};

/// How a joint is simulated.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlantConfig {
    /// True physical parameters (nominal plus variation).
    pub joint: JointParams,
    /// RK4 substep, s; the period is split into `ceil(T/substep)` equal steps.
    pub max_substep_s: f64,
    /// First-order current-loop time constant, s; 0 = ideal current source.
    pub current_lag_s: f64,
    /// Standard deviation of current noise, A, drawn once per period.
    pub current_noise_std_a: f64,
    /// `tanh` width of the kinetic friction sign in the integrator, rad/s.
    pub friction_smoothing_rad_s: f64,
    /// Below this speed with a driving torque under breakaway, the joint sticks, rad/s.
    pub stick_velocity_rad_s: f64,
    /// Quantise the encoder (false: ideal position sensor).
    pub quantise_encoder: bool,
    /// Initial motor angle, rad.
    pub initial_theta_rad: f64,
    /// Noise seed.
    pub seed: u64,
}

impl PlantConfig {
    /// 10 us substeps, ideal current loop, smoothing and stick thresholds of 0.01 rad/s.
    pub fn new(joint: JointParams) -> Self {
        Self {
            joint,
            max_substep_s: 1e-5,
            current_lag_s: 0.0,
            current_noise_std_a: 0.0,
            friction_smoothing_rad_s: 0.01,
            stick_velocity_rad_s: 0.01,
            quantise_encoder: true,
            initial_theta_rad: 0.0,
            seed: 1,
        }
    }
}

/// Ground truth at the end of a period (left limit: before the next command applies).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Truth {
    pub t_s: f64,
    pub theta_rad: f64,
    pub omega_rad_s: f64,
    pub accel_rad_s2: f64,
    /// Current actually flowing, A.
    pub current_a: f64,
    /// Friction torque (kinetic, or the sticking torque while stuck), N*m.
    pub friction_nm: f64,
    /// Gravity torque at the motor, N*m.
    pub gravity_nm: f64,
    pub environment: EnvironmentTorques,
    /// The DOB's target `K_tn*i - J_n*theta_ddot` (eq. 33), N*m.
    pub disturbance_nm: f64,
    /// The RTOB's target: disturbance + wall + hand, N*m.
    pub external_nm: f64,
    pub stuck: bool,
    /// Torque the engaged holding brake reacts, N*m (0 while released): everything
    /// that would move the joint, so the joint stands still whatever the load.
    pub brake_nm: f64,
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct State {
    theta: f64,
    omega: f64,
    current: f64,
}

/// What a coupled joint's arm says about it (motor side), set before the drive advances.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CoupledJointState {
    pub theta_rad: f64,
    pub omega_rad_s: f64,
    pub accel_rad_s2: f64,
    /// The arm's gravity at this motor, N*m.
    pub gravity_nm: f64,
    pub friction_nm: f64,
    /// The arm's tip contact at this motor, load convention, N*m.
    pub tip_contact_nm: f64,
}

/// A simulated joint. Deterministic for a given [`PlantConfig::seed`].
///
/// A joint of a simulated arm is *coupled* ([`Plant::couple`]): the arm integrates the
/// chain (`ArmPlant`) and sets this joint's state; [`Plant::advance`] then only keeps
/// time, takes the drive's current and evaluates the environment, so the drive above it
/// works unchanged.
#[derive(Debug, Clone)]
pub struct Plant {
    config: PlantConfig,
    inertia_kg_m2: f64,
    state: State,
    stuck: bool,
    brake_engaged: bool,
    t_s: f64,
    rng: Rng,
    coupled: Option<CoupledJointState>,
    /// Coupled: the environment's load torque at the last advance, N*m.
    environment_nm: f64,
}

impl Plant {
    pub fn new(config: PlantConfig) -> Self {
        Self {
            inertia_kg_m2: config.joint.effective_inertia_kg_m2(),
            state: State {
                theta: config.initial_theta_rad,
                omega: 0.0,
                current: 0.0,
            },
            stuck: true,
            brake_engaged: false,
            t_s: 0.0,
            rng: Rng::new(config.seed),
            config,
            coupled: None,
            environment_nm: 0.0,
        }
    }

    /// Make this joint part of a simulated arm, which integrates it from now on.
    pub fn couple(&mut self) {
        self.coupled = Some(CoupledJointState {
            theta_rad: self.state.theta,
            ..CoupledJointState::default()
        });
    }

    /// Whether an arm integrates this joint.
    pub fn is_coupled(&self) -> bool {
        self.coupled.is_some()
    }

    /// The arm's state of this joint (coupled joints only; ignored otherwise).
    pub fn set_coupled_state(&mut self, s: CoupledJointState) {
        if self.coupled.is_some() {
            self.coupled = Some(s);
            self.state.theta = s.theta_rad;
            self.state.omega = s.omega_rad_s;
        }
    }

    /// Coupled: the environment's load torque at the last advance, N*m (what the arm
    /// applies to this joint next).
    pub fn environment_nm(&self) -> f64 {
        self.environment_nm
    }

    /// The current flowing now, A.
    pub fn current_a(&self) -> f64 {
        self.state.current
    }

    pub fn config(&self) -> &PlantConfig {
        &self.config
    }

    pub fn time_s(&self) -> f64 {
        self.t_s
    }

    /// Engage or release the holding brake. An engaged brake is ideal: it holds any
    /// load torque (a drive's spring-applied brake is sized to hold the joint), so the
    /// joint stops at once and stays at its angle; the current still follows its
    /// reference. On release the joint starts from rest, subject to stiction.
    pub fn set_brake(&mut self, engaged: bool) {
        if engaged {
            self.state.omega = 0.0;
        }
        if self.brake_engaged && !engaged {
            self.stuck = true;
        }
        self.brake_engaged = engaged;
    }

    /// Whether the holding brake is engaged.
    pub fn brake_engaged(&self) -> bool {
        self.brake_engaged
    }

    /// Encoder reading of the motor angle, rad (floor to whole counts when quantised).
    pub fn encoder_rad(&self) -> f64 {
        if self.config.quantise_encoder {
            let q = self.config.joint.encoder_rad_per_pulse();
            (self.state.theta / q).floor() * q
        } else {
            self.state.theta
        }
    }

    /// Hold `current_ref_a` for `period_s`, integrate, return the truth at the end.
    /// `nominal` defines the DOB target in [`Truth::disturbance_nm`].
    pub fn advance(
        &mut self,
        current_ref_a: f64,
        period_s: f64,
        env: &Environment,
        nominal: &NominalParams,
    ) -> Truth {
        let n = (period_s / self.config.max_substep_s).ceil().max(1.0) as usize;
        let h = period_s / n as f64;
        let noise = self.config.current_noise_std_a * self.rng.normal();
        let drive_a = current_ref_a + noise;
        if let Some(c) = self.coupled {
            self.state.current = drive_a;
            self.t_s += period_s;
            let j = &self.config.joint;
            let mut environment = env.torques(j, self.t_s, c.theta_rad, c.omega_rad_s);
            self.environment_nm = environment.total_nm();
            environment.tip_contact_nm = c.tip_contact_nm;
            return Truth {
                t_s: self.t_s,
                theta_rad: c.theta_rad,
                omega_rad_s: c.omega_rad_s,
                accel_rad_s2: c.accel_rad_s2,
                current_a: drive_a,
                friction_nm: c.friction_nm,
                gravity_nm: c.gravity_nm,
                environment,
                disturbance_nm: nominal.torque_constant_nm_per_a * drive_a
                    - nominal.inertia_kg_m2 * c.accel_rad_s2,
                external_nm: environment.total_nm(),
                stuck: self.brake_engaged,
                brake_nm: 0.0,
            };
        }
        for _ in 0..n {
            self.substep(drive_a, h, env);
        }
        self.truth(env, nominal)
    }

    fn substep(&mut self, current_ref_a: f64, h: f64, env: &Environment) {
        let t0 = self.t_s;
        if self.config.current_lag_s <= 0.0 {
            self.state.current = current_ref_a;
        }
        if self.brake_engaged {
            self.state.current = self.current_after(self.state.current, current_ref_a, h);
            self.t_s = t0 + h;
            return;
        }
        if self.stuck {
            let mut s = self.state;
            s.omega = 0.0;
            if self.driving_torque(&s, t0, env).abs() <= self.config.joint.friction.static_nm {
                self.state.current = self.current_after(s.current, current_ref_a, h);
                self.t_s = t0 + h;
                return;
            }
            self.stuck = false;
        }
        let s0 = self.state;
        let f = |s: &State, t: f64| self.derivative(s, t, current_ref_a, env);
        let k1 = f(&s0, t0);
        let k2 = f(&s0.add(&k1, h / 2.0), t0 + h / 2.0);
        let k3 = f(&s0.add(&k2, h / 2.0), t0 + h / 2.0);
        let k4 = f(&s0.add(&k3, h), t0 + h);
        let mut s1 = s0;
        s1.theta += h / 6.0 * (k1.theta + 2.0 * k2.theta + 2.0 * k3.theta + k4.theta);
        s1.omega += h / 6.0 * (k1.omega + 2.0 * k2.omega + 2.0 * k3.omega + k4.omega);
        s1.current += h / 6.0 * (k1.current + 2.0 * k2.current + 2.0 * k3.current + k4.current);
        self.t_s = t0 + h;
        let crossed = s0.omega * s1.omega < 0.0;
        let slow = s1.omega.abs() < self.config.stick_velocity_rad_s;
        if crossed || slow {
            let mut rest = s1;
            rest.omega = 0.0;
            if self.driving_torque(&rest, self.t_s, env).abs()
                <= self.config.joint.friction.static_nm
            {
                s1.omega = 0.0;
                self.stuck = true;
            }
        }
        self.state = s1;
    }

    fn current_after(&self, current: f64, reference: f64, h: f64) -> f64 {
        let tau = self.config.current_lag_s;
        if tau <= 0.0 {
            reference
        } else {
            reference + (current - reference) * (-h / tau).exp()
        }
    }

    /// Torque that tries to move the joint, everything but friction, N*m.
    fn driving_torque(&self, s: &State, t: f64, env: &Environment) -> f64 {
        let j = &self.config.joint;
        j.motor.torque_nm(s.current)
            - j.motor.damping_nm_s_per_rad * s.omega
            - j.gravity_motor_nm(s.theta)
            - env.torques(j, t, s.theta, s.omega).total_nm()
    }

    fn kinetic_friction_nm(&self, omega: f64) -> f64 {
        self.config
            .joint
            .friction
            .torque_nm(omega, self.config.friction_smoothing_rad_s)
    }

    fn derivative(&self, s: &State, t: f64, current_ref_a: f64, env: &Environment) -> State {
        let accel = (self.driving_torque(s, t, env) - self.kinetic_friction_nm(s.omega))
            / self.inertia_kg_m2;
        let di = if self.config.current_lag_s > 0.0 {
            (current_ref_a - s.current) / self.config.current_lag_s
        } else {
            0.0
        };
        State {
            theta: s.omega,
            omega: accel,
            current: di,
        }
    }

    fn truth(&self, env: &Environment, nominal: &NominalParams) -> Truth {
        let j = &self.config.joint;
        let s = self.state;
        let environment = env.torques(j, self.t_s, s.theta, s.omega);
        let drive = self.driving_torque(&s, self.t_s, env);
        let brake_nm = if self.brake_engaged { drive } else { 0.0 };
        let (friction_nm, accel) = if self.brake_engaged {
            (0.0, 0.0)
        } else if self.stuck {
            (drive, 0.0)
        } else {
            let f = self.kinetic_friction_nm(s.omega);
            (f, (drive - f) / self.inertia_kg_m2)
        };
        Truth {
            t_s: self.t_s,
            theta_rad: s.theta,
            omega_rad_s: s.omega,
            accel_rad_s2: accel,
            current_a: s.current,
            friction_nm,
            gravity_nm: j.gravity_motor_nm(s.theta),
            environment,
            disturbance_nm: nominal.torque_constant_nm_per_a * s.current
                - nominal.inertia_kg_m2 * accel,
            external_nm: environment.total_nm(),
            stuck: self.stuck || self.brake_engaged,
            brake_nm,
        }
    }
}

impl State {
    fn add(&self, d: &State, h: f64) -> State {
        State {
            theta: self.theta + h * d.theta,
            omega: self.omega + h * d.omega,
            current: self.current + h * d.current,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{FrictionParams, LinkParams};

    fn bare_motor() -> JointParams {
        let mut j = JointParams::paper_default();
        j.link = LinkParams::massless();
        j.friction = FrictionParams::NONE;
        j
    }

    #[test]
    fn constant_current_gives_closed_form_motion() {
        // No friction, no gravity: theta = 0.5*(Kt*i/J)*t^2 exactly (RK4 is exact for a
        // quadratic).
        let j = bare_motor();
        let mut cfg = PlantConfig::new(j);
        cfg.quantise_encoder = false;
        let mut p = Plant::new(cfg);
        let nominal = NominalParams::paper_default();
        let env = Environment::default();
        let mut truth = Truth::default();
        for _ in 0..100 {
            truth = p.advance(0.1, 1e-3, &env, &nominal);
        }
        let alpha = 0.24 * 0.1 / j.effective_inertia_kg_m2();
        assert!(
            (truth.theta_rad - 0.5 * alpha * 0.01).abs() < 1e-9 * alpha,
            "{} vs {}",
            truth.theta_rad,
            0.5 * alpha * 0.01
        );
        assert!((truth.omega_rad_s - alpha * 0.1).abs() < 1e-9 * alpha);
        assert!((truth.accel_rad_s2 - alpha).abs() < 1e-9 * alpha);
        // Nominal == true: the DOB target is zero.
        assert!(truth.disturbance_nm.abs() < 1e-12);
    }

    #[test]
    fn viscous_spin_down_matches_exponential() {
        let mut j = bare_motor();
        j.friction = FrictionParams::coulomb_viscous(0.0, 2e-5);
        let mut cfg = PlantConfig::new(j);
        cfg.quantise_encoder = false;
        let mut p = Plant::new(cfg);
        let nominal = NominalParams::paper_default();
        let env = Environment::default();
        // Spin up with 0.05 A for 10 ms, then coast: omega(t) = omega0*exp(-B*t/J).
        for _ in 0..10 {
            p.advance(0.05, 1e-3, &env, &nominal);
        }
        let w0 = p.advance(0.0, 1e-3, &env, &nominal).omega_rad_s;
        let mut w = w0;
        for _ in 0..20 {
            w = p.advance(0.0, 1e-3, &env, &nominal).omega_rad_s;
        }
        let expect = w0 * (-2e-5 * 0.02 / j.effective_inertia_kg_m2()).exp();
        assert!((w - expect).abs() < 1e-9 * w0, "{w} vs {expect}");
    }

    #[test]
    fn stiction_holds_below_breakaway_and_releases_above() {
        let mut j = bare_motor();
        j.friction = FrictionParams {
            coulomb_nm: 0.008,
            static_nm: 0.011,
            stribeck_velocity_rad_s: 0.5,
            viscous_nm_s_per_rad: 0.0,
        };
        let nominal = NominalParams::paper_default();
        let env = Environment::default();
        let mut p = Plant::new(PlantConfig::new(j));
        // 0.04 A * 0.24 = 0.0096 N*m < 0.011: stays put, friction reads the applied torque.
        let t = p.advance(0.04, 1e-3, &env, &nominal);
        assert!(t.stuck && t.theta_rad == 0.0);
        assert!((t.friction_nm - 0.0096).abs() < 1e-12);
        // 0.05 A -> 0.012 N*m > 0.011: breaks away.
        let t = p.advance(0.05, 1e-3, &env, &nominal);
        assert!(!t.stuck && t.omega_rad_s > 0.0);
    }

    #[test]
    fn current_lag_is_first_order() {
        let mut cfg = PlantConfig::new(bare_motor());
        cfg.current_lag_s = 1e-3;
        let mut p = Plant::new(cfg);
        let t = p.advance(
            1.0,
            1e-3,
            &Environment::default(),
            &NominalParams::paper_default(),
        );
        assert!((t.current_a - (1.0 - (-1.0f64).exp())).abs() < 1e-9);
    }

    #[test]
    fn engaged_brake_holds_against_gravity_and_release_lets_the_joint_fall() {
        // The paper joint with its 1.5 kg link, horizontal at theta = 0: gravity alone
        // exceeds stiction, so without the brake it falls within a few ms.
        let j = JointParams::paper_default();
        let nominal = NominalParams::paper_default();
        let env = Environment::default();
        let mut p = Plant::new(PlantConfig::new(j));
        p.set_brake(true);
        let mut t = Truth::default();
        for _ in 0..500 {
            t = p.advance(0.0, 1e-3, &env, &nominal);
        }
        assert_eq!(
            (t.theta_rad, t.omega_rad_s, t.accel_rad_s2),
            (0.0, 0.0, 0.0)
        );
        // The brake reacts exactly the gravity torque (nothing else acts).
        assert_eq!(t.brake_nm, -j.gravity_motor_nm(0.0));
        assert!(t.brake_nm.abs() > j.friction.static_nm);
        assert_eq!(t.friction_nm, 0.0);
        p.set_brake(false);
        let t = p.advance(0.0, 1e-2, &env, &nominal);
        assert_eq!(t.brake_nm, 0.0);
        assert!(t.theta_rad < 0.0 && t.omega_rad_s < 0.0, "{t:?}");
        // Engaging while moving stops the joint where it is.
        let theta = t.theta_rad;
        p.set_brake(true);
        let t = p.advance(0.0, 1e-3, &env, &nominal);
        assert_eq!((t.theta_rad, t.omega_rad_s), (theta, 0.0));
    }

    #[test]
    fn encoder_floors_to_counts() {
        let mut cfg = PlantConfig::new(bare_motor());
        let q = cfg.joint.encoder_rad_per_pulse();
        cfg.initial_theta_rad = 10.7 * q;
        let p = Plant::new(cfg);
        assert!((p.encoder_rad() - 10.0 * q).abs() < 1e-18);
    }

    #[test]
    fn same_seed_same_run() {
        let mut cfg = PlantConfig::new(JointParams::paper_default());
        cfg.current_noise_std_a = 0.01;
        let run = |cfg: PlantConfig| {
            let mut p = Plant::new(cfg);
            let n = NominalParams::paper_default();
            (0..50)
                .map(|_| p.advance(0.2, 1e-3, &Environment::default(), &n).theta_rad)
                .collect::<Vec<_>>()
        };
        assert_eq!(run(cfg), run(cfg));
        let mut other = cfg;
        other.seed = 2;
        assert_ne!(run(cfg), run(other));
    }
}
