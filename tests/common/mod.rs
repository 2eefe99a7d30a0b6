//! A single-axis lockstep loop for the closed-loop tests: a simulated plant behind the
//! daemon's per-axis step ([`AxisLoop`]), in the order the daemon's cycle runs it.

#![allow(dead_code)]

use rtobd::control::{CurrentCommand, FrictionFeedforward};
use rtobd::filter::Discretization;
use rtobd::model::{JointParams, NominalParams};
use rtobd::observer::{JointEstimate, ObserverConfig, RtobModel};
use rtobd::sim::{Environment, Plant, PlantConfig, Truth};
use rtobd::step::{AxisLaw, AxisLoop, AxisSpec};
use rtobd::units::hz_to_rad_s;

pub struct Axis {
    pub plant: Plant,
    pub axis: AxisLoop,
    pub env: Environment,
    pub nominal: NominalParams,
    pub period_s: f64,
    truth: Truth,
}

pub fn observer(rate_hz: f64, cutoff_hz: f64) -> ObserverConfig {
    ObserverConfig {
        period_s: 1.0 / rate_hz,
        velocity_cutoff_rad_s: hz_to_rad_s(1000.0),
        dob_cutoff_rad_s: hz_to_rad_s(cutoff_hz),
        rtob_cutoff_rad_s: hz_to_rad_s(cutoff_hz),
        discretization: Discretization::ZeroOrderHold,
    }
}

/// RTOB model with the joint's true parameters.
pub fn exact_model(joint: &JointParams) -> RtobModel {
    RtobModel::exact(joint, 0.05)
}

impl Axis {
    /// Nominal: the paper's motor; 5 A current limit; no friction feedforward.
    pub fn new(
        plant: PlantConfig,
        obs: ObserverConfig,
        model: RtobModel,
        env: Environment,
    ) -> Self {
        let nominal = NominalParams::paper_default();
        let mut plant = Plant::new(plant);
        let truth = plant.advance(0.0, obs.period_s, &env, &nominal);
        let spec = AxisSpec::without_hold(obs, nominal, model, 5.0);
        Self {
            plant,
            axis: AxisLoop::new(&spec),
            env,
            nominal,
            period_s: obs.period_s,
            truth,
        }
    }

    /// The same axis with this friction feedforward in its acceleration control.
    pub fn with_friction_feedforward(mut self, ff: FrictionFeedforward) -> Self {
        let mut spec = *self.axis.spec();
        spec.friction_feedforward = ff;
        self.axis = AxisLoop::new(&spec);
        self
    }

    /// One cycle of `law`, decided from this cycle's estimate. Returns the estimate and
    /// the truth of the same sampling instant, and the command.
    fn cycle(
        &mut self,
        law: impl FnOnce(&JointEstimate) -> AxisLaw,
    ) -> (JointEstimate, Truth, CurrentCommand) {
        let est = self.axis.estimate(Some(self.plant.encoder_rad()), 1);
        let out = self.axis.apply(law(&est));
        let truth = self.truth;
        self.truth = self
            .plant
            .advance(out.current_a, self.period_s, &self.env, &self.nominal);
        let cmd = CurrentCommand {
            current_a: out.current_a,
            saturated: out.saturated,
        };
        (est, truth, cmd)
    }

    /// One cycle of acceleration control with the DOB: `law(estimate) -> acceleration
    /// reference`.
    pub fn step(
        &mut self,
        law: impl FnOnce(&JointEstimate) -> f64,
    ) -> (JointEstimate, Truth, CurrentCommand) {
        self.cycle(|e| AxisLaw::Acceleration {
            accel_rad_s2: law(e),
        })
    }

    /// One cycle of direct torque control (no DOB): `law(estimate) -> motor torque`.
    pub fn step_torque(
        &mut self,
        law: impl FnOnce(&JointEstimate) -> f64,
    ) -> (JointEstimate, Truth) {
        let (est, truth, _) = self.cycle(|e| AxisLaw::Torque { torque_nm: law(e) });
        (est, truth)
    }
}

pub fn rms(v: &[f64]) -> f64 {
    (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt()
}
