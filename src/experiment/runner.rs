//! Lockstep closed loop of one master/slave pair: each side is a simulated plant behind
//! the daemon's per-axis step ([`AxisLoop`]), the pair closed by the bilateral law.

use crate::control::{
    BilateralController, BilateralGains, BilateralOutput, CurrentCommand, FrictionFeedforward,
};
use crate::model::{JointParams, NominalParams};
use crate::observer::{JointEstimate, ObserverConfig, RtobModel};
use crate::sim::{Environment, Plant, PlantConfig, Truth};
use crate::step::{AxisLaw, AxisLoop, AxisSpec};

/// One side of the pair.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AxisSetup {
    pub plant: PlantConfig,
    pub nominal: NominalParams,
    pub rtob_model: RtobModel,
    pub environment: Environment,
    pub friction_feedforward: FrictionFeedforward,
    pub current_limit_a: f64,
}

impl AxisSetup {
    /// A side whose RTOB knows the true parameters exactly (the paper's "substituting the
    /// accurate values"), friction and gravity compensated in the RTOB.
    pub fn exact(
        joint_true: JointParams,
        nominal: NominalParams,
        environment: Environment,
    ) -> Self {
        Self {
            plant: PlantConfig::new(joint_true),
            nominal,
            rtob_model: RtobModel::exact(&joint_true, 0.05),
            environment,
            friction_feedforward: FrictionFeedforward {
                enabled: false,
                model: joint_true.friction,
                sign_smoothing_rad_s: 0.05,
            },
            current_limit_a: 5.0,
        }
    }
}

/// A bilateral run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PairScenario {
    pub observer: ObserverConfig,
    pub master: AxisSetup,
    pub slave: AxisSetup,
    pub gains: BilateralGains,
    pub duration_s: f64,
}

/// Per-cycle record of one side (estimate next to truth).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct AxisTrace {
    pub theta_rad: Vec<f64>,
    pub dob_nm: Vec<f64>,
    pub dob_true_nm: Vec<f64>,
    pub rtob_nm: Vec<f64>,
    /// What an ideal RTOB of this configuration reads: the true external torque, plus the
    /// true gravity when the RTOB model leaves gravity in.
    pub rtob_target_nm: Vec<f64>,
    pub current_a: Vec<f64>,
    pub saturated_cycles: usize,
}

/// Result of a bilateral run.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PairTrace {
    pub period_s: f64,
    pub t_s: Vec<f64>,
    pub master: AxisTrace,
    pub slave: AxisTrace,
    /// `alpha_p*theta_m - theta_s` from the true angles, rad.
    pub position_error_rad: Vec<f64>,
    /// `tau_m + alpha_f*tau_s` from the true hand and wall torques, N*m.
    pub force_sum_true_nm: Vec<f64>,
}

impl AxisSetup {
    /// The per-axis step's spec of this side (no hold: the pair is always bilateral).
    pub fn axis_spec(&self, observer: &ObserverConfig) -> AxisSpec {
        AxisSpec {
            observer: *observer,
            nominal: self.nominal,
            rtob_model: self.rtob_model,
            friction_feedforward: self.friction_feedforward,
            hold_gravity: None,
            hold_damping_nm_s_per_rad: 0.0,
            current_limit_a: self.current_limit_a,
            identify_kv_per_s: 0.0,
            identify_accel_limit_rad_s2: 0.0,
        }
    }
}

struct Side {
    plant: Plant,
    axis: AxisLoop,
    setup: AxisSetup,
}

impl Side {
    fn new(setup: AxisSetup, observer: &ObserverConfig) -> Self {
        Self {
            plant: Plant::new(setup.plant),
            axis: AxisLoop::new(&setup.axis_spec(observer)),
            setup,
        }
    }
}

/// Everything one lockstep cycle produced.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PairSample {
    pub master: SideSample,
    pub slave: SideSample,
    pub bilateral: BilateralOutput,
}

/// One side's estimate, truth and command of one cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SideSample {
    pub estimate: JointEstimate,
    /// Truth at the sampling instant (before the new command applies).
    pub truth: Truth,
    pub command: CurrentCommand,
}

/// A master/slave pair stepping in lockstep: measure, estimate, control, hold the
/// command for one period.
pub struct PairLoop {
    master: Side,
    slave: Side,
    bilateral: BilateralController,
    period_s: f64,
    truth_master: Truth,
    truth_slave: Truth,
}

impl PairLoop {
    pub fn new(s: &PairScenario) -> Self {
        let period_s = s.observer.period_s;
        let mut master = Side::new(s.master, &s.observer);
        let mut slave = Side::new(s.slave, &s.observer);
        let truth_master = master.advance(period_s);
        let truth_slave = slave.advance(period_s);
        Self {
            master,
            slave,
            bilateral: BilateralController { gains: s.gains },
            period_s,
            truth_master,
            truth_slave,
        }
    }

    /// One control cycle.
    pub fn step(&mut self) -> PairSample {
        let est_m = self.master.estimate();
        let est_s = self.slave.estimate();
        let out = self.bilateral.update(&est_m, &est_s);
        let cmd_m = self.master.command(out.master_accel_rad_s2);
        let cmd_s = self.slave.command(out.slave_accel_rad_s2);
        let sample = PairSample {
            master: SideSample {
                estimate: est_m,
                truth: self.truth_master,
                command: cmd_m,
            },
            slave: SideSample {
                estimate: est_s,
                truth: self.truth_slave,
                command: cmd_s,
            },
            bilateral: out,
        };
        self.truth_master = self.master.advance(self.period_s);
        self.truth_slave = self.slave.advance(self.period_s);
        sample
    }
}

impl Side {
    fn estimate(&mut self) -> JointEstimate {
        self.axis.estimate(Some(self.plant.encoder_rad()), 1)
    }

    fn command(&mut self, accel_rad_s2: f64) -> CurrentCommand {
        let out = self.axis.apply(AxisLaw::Acceleration { accel_rad_s2 });
        CurrentCommand {
            current_a: out.current_a,
            saturated: out.saturated,
        }
    }

    fn advance(&mut self, period_s: f64) -> Truth {
        self.plant.advance(
            self.axis.held_current_a(),
            period_s,
            &self.setup.environment,
            &self.setup.nominal,
        )
    }
}

impl AxisTrace {
    fn record(&mut self, s: &SideSample, gravity_left_in: bool) {
        self.theta_rad.push(s.truth.theta_rad);
        self.dob_nm.push(s.estimate.dob_nm);
        self.dob_true_nm.push(s.truth.disturbance_nm);
        self.rtob_nm.push(s.estimate.rtob_nm);
        self.rtob_target_nm.push(
            s.truth.external_nm
                + if gravity_left_in {
                    s.truth.gravity_nm
                } else {
                    0.0
                },
        );
        self.current_a.push(s.command.current_a);
        self.saturated_cycles += usize::from(s.command.saturated);
    }
}

/// Run a pair for the scenario's duration and record every cycle.
pub fn run_pair(s: &PairScenario) -> PairTrace {
    let period = s.observer.period_s;
    let cycles = (s.duration_s / period).round() as usize;
    let mut pair = PairLoop::new(s);
    let mut trace = PairTrace {
        period_s: period,
        ..Default::default()
    };
    let contact = |t: &Truth| t.environment.hand_nm + t.environment.wall_nm;
    for _ in 0..cycles {
        let x = pair.step();
        trace
            .master
            .record(&x.master, s.master.rtob_model.gravity.is_none());
        trace
            .slave
            .record(&x.slave, s.slave.rtob_model.gravity.is_none());
        trace.t_s.push(x.master.truth.t_s);
        trace
            .position_error_rad
            .push(s.gains.position_scale * x.master.truth.theta_rad - x.slave.truth.theta_rad);
        trace
            .force_sum_true_nm
            .push(contact(&x.master.truth) + s.gains.force_scale * contact(&x.slave.truth));
    }
    trace
}
