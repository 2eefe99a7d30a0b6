//! The daemon's control law over all axes (pure, real-time safe after construction):
//! estimation, the mode's controller, bumpless transfer and the safe stop.
//!
//! Input per axis and cycle: fresh measured angle (or none). Output: the torque command
//! (motor side, N*m, in nominal-K_t units: the drive is asked for `K_tn*i_ref`) and the
//! estimates. Everything is preallocated in [`Controller::new`].

use crate::control::{
    AccelerationController, BilateralController, BilateralGains, FrictionFeedforward,
    VelocityAcceleration,
};
use crate::model::{GravityModel, NominalParams};
use crate::observer::{JointEstimate, JointEstimator, ObserverConfig, RtobModel};

/// Operating mode; the shared-memory wire format defines it (and its numbers).
pub use crate::ipc::Mode;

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
    /// Velocity-loop gain of identification motions, 1/s.
    pub identify_kv_per_s: f64,
    /// Identification speed reference ramps at most this fast, rad/s^2.
    pub identify_accel_limit_rad_s2: f64,
}

/// One master/slave pair.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PairSpec {
    pub master: usize,
    pub slave: usize,
    pub gains: BilateralGains,
    /// On entering bilateral mode the initial position error is removed at this rate
    /// (motor side), so the slave glides to the master instead of jumping.
    pub align_rate_rad_s: f64,
}

/// How the safe stop behaves.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StopSpec {
    /// Damping during the stop, N*m*s/rad (0: zero torque).
    pub damping_nm_s_per_rad: f64,
    /// After this many cycles of stopping the drives are disabled.
    pub stop_cycles: u32,
}

/// What an axis does in identify mode (one axis at a time is typical; the others hold).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum IdentifyCommand {
    /// Velocity loop to this speed, reference ramped at the axis's acceleration limit,
    /// motor rad/s (the daemon's `rtobctl identify` motions).
    Velocity(f64),
    /// Acceleration control with the DOB, motor rad/s^2 (calibration: the caller closes
    /// its own position or velocity loop around it every cycle).
    Acceleration(f64),
    /// This torque directly, no DOB, no feedforward, N*m in nominal units (calibration:
    /// inertia steps).
    Torque(f64),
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

#[derive(Debug, Clone, Copy)]
struct AxisState {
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
    /// Identification command, and the ramped velocity reference, rad/s.
    identify: Option<IdentifyCommand>,
    identify_ref_rad_s: f64,
}

/// All axes and pairs.
#[derive(Debug, Clone)]
pub struct Controller {
    axes: Vec<AxisState>,
    pairs: Vec<PairSpec>,
    pair_offset_rad: Vec<f64>,
    stop: StopSpec,
    mode: Mode,
    blend_from_nm: Vec<f64>,
    blend_left: u32,
    blend_cycles: u32,
    stop_elapsed: u32,
    period_s: f64,
    /// Loop periods the coming step spans (more than 1 after an overrun).
    step_periods: u32,
}

impl Controller {
    /// Allocates everything. `blend_cycles`: cycles over which a mode change blends from
    /// the previous command to the new one.
    pub fn new(axes: &[AxisSpec], pairs: &[PairSpec], stop: StopSpec, blend_cycles: u32) -> Self {
        let period_s = axes.first().map_or(1e-3, |a| a.observer.period_s);
        Self {
            axes: axes
                .iter()
                .map(|s| AxisState {
                    spec: *s,
                    estimator: JointEstimator::new(&s.observer, s.nominal, s.rtob_model),
                    control: AccelerationController {
                        nominal: s.nominal,
                        current_limit_a: s.current_limit_a,
                    },
                    held_current_a: 0.0,
                    held_feedforward_nm: 0.0,
                    last_theta_rad: 0.0,
                    last_estimate: JointEstimate::default(),
                    periods_since_sample: 0,
                    sample_periods: None,
                    current_sum: 0.0,
                    feedforward_sum: 0.0,
                    identify: None,
                    identify_ref_rad_s: 0.0,
                })
                .collect(),
            pairs: pairs.to_vec(),
            pair_offset_rad: vec![0.0; pairs.len()],
            stop,
            mode: Mode::Idle,
            blend_from_nm: vec![0.0; axes.len()],
            blend_left: 0,
            blend_cycles,
            stop_elapsed: 0,
            period_s,
            step_periods: 1,
        }
    }

    pub fn mode(&self) -> Mode {
        self.mode
    }

    pub fn axis_count(&self) -> usize {
        self.axes.len()
    }

    /// Switch mode bumplessly: the command blends from what was last sent. Entering
    /// bilateral captures each pair's position error and removes it gradually.
    /// Real-time safe.
    pub fn set_mode(&mut self, mode: Mode) {
        if mode == self.mode {
            return;
        }
        for (i, a) in self.axes.iter().enumerate() {
            self.blend_from_nm[i] = a.held_current_a * a.spec.nominal.torque_constant_nm_per_a;
        }
        self.blend_left = self.blend_cycles;
        if mode == Mode::Bilateral {
            for (k, p) in self.pairs.iter().enumerate() {
                let m = &self.axes[p.master];
                let s = &self.axes[p.slave];
                self.pair_offset_rad[k] =
                    p.gains.position_scale * m.last_theta_rad - s.last_theta_rad;
            }
        }
        if mode == Mode::FaultStop {
            self.stop_elapsed = 0;
            self.blend_left = 0;
        }
        if mode != Mode::Identify {
            for a in &mut self.axes {
                a.identify = None;
            }
        }
        self.mode = mode;
    }

    /// Start an identification motion: axis `axis` runs at `omega_rad_s` (ramped). Only in
    /// identify mode. Real-time safe.
    pub fn set_identify_velocity(&mut self, axis: usize, omega_rad_s: Option<f64>) -> bool {
        self.set_identify_command(axis, omega_rad_s.map(IdentifyCommand::Velocity))
    }

    /// Command axis `axis` in identify mode (None: it holds). Only in identify mode; false
    /// otherwise or for an unknown axis. Real-time safe.
    pub fn set_identify_command(&mut self, axis: usize, command: Option<IdentifyCommand>) -> bool {
        if self.mode != Mode::Identify || axis >= self.axes.len() {
            return false;
        }
        self.axes[axis].identify = command;
        true
    }

    /// Give axis `axis`'s RTOB a new model (calibration verification); the RTOB restarts,
    /// velocity and DOB run on. Real-time safe.
    pub fn set_rtob_model(&mut self, axis: usize, model: RtobModel) -> bool {
        let Some(a) = self.axes.get_mut(axis) else {
            return false;
        };
        a.spec.rtob_model = model;
        a.estimator.set_rtob_model(&a.spec.observer, model);
        true
    }

    /// True once a safe stop has run long enough that the drives should be disabled.
    pub fn stop_complete(&self) -> bool {
        self.mode == Mode::FaultStop && self.stop_elapsed >= self.stop.stop_cycles
    }

    /// Forget what was commanded (after the drives were disabled): a re-enable starts
    /// from zero torque, never from a stale command. Real-time safe.
    pub fn reset_commands(&mut self) {
        for a in &mut self.axes {
            a.held_current_a = 0.0;
            a.held_feedforward_nm = 0.0;
            a.current_sum = 0.0;
            a.feedforward_sum = 0.0;
        }
        self.blend_from_nm.fill(0.0);
        self.blend_left = 0;
    }

    /// The next step comes `periods` loop periods after the last (an overrun skipped
    /// `periods - 1`): the estimators divide by the time that really passed. Real-time safe.
    pub fn note_elapsed_periods(&mut self, periods: u32) {
        self.step_periods = periods.max(1);
    }

    /// The coming fresh sample of axis `axis` lies `periods` loop periods after its
    /// previous one (known from the samples' SYNC times; a late reply makes it differ from
    /// the loop's own count). Real-time safe.
    pub fn note_sample_periods(&mut self, axis: usize, periods: u32) {
        if let Some(a) = self.axes.get_mut(axis) {
            a.sample_periods = Some(periods.max(1));
        }
    }

    /// One cycle. `theta_rad[i]` is axis i's measured angle; `None` (no fresh feedback)
    /// leaves its estimators untouched and reuses the last estimate, and the next fresh
    /// sample is treated as spanning all the periods since the last one — a repeated old
    /// angle would read as a stop and the next one as a burst of speed. Writes one output
    /// per axis. Real-time safe.
    pub fn step(&mut self, theta_rad: &[Option<f64>], out: &mut [AxisOutput]) {
        let n = self.axes.len().min(theta_rad.len()).min(out.len());
        let periods = std::mem::replace(&mut self.step_periods, 1);
        for i in 0..n {
            let a = &mut self.axes[i];
            a.periods_since_sample = a.periods_since_sample.saturating_add(periods);
            let p = f64::from(periods);
            a.current_sum += a.held_current_a * p;
            a.feedforward_sum += a.held_feedforward_nm * p;
            if let Some(theta) = theta_rad[i] {
                let span = a.sample_periods.take().unwrap_or(a.periods_since_sample);
                if span > 1 {
                    a.estimator.note_elapsed_periods(span);
                }
                let held = f64::from(a.periods_since_sample.max(1));
                let (current, feedforward) = (a.current_sum / held, a.feedforward_sum / held);
                a.periods_since_sample = 0;
                a.current_sum = 0.0;
                a.feedforward_sum = 0.0;
                a.last_theta_rad = theta;
                a.last_estimate = a.estimator.update(theta, current, feedforward);
            }
            out[i].estimate = a.last_estimate;
        }
        let mut accel = [None::<f64>; 32];
        if self.mode == Mode::Bilateral {
            let step = self.period_s;
            for (k, p) in self.pairs.iter().enumerate() {
                let off = &mut self.pair_offset_rad[k];
                let max = p.align_rate_rad_s * step;
                *off -= off.clamp(-max, max);
                let mut m = out[p.master].estimate;
                m.theta_rad -= *off / p.gains.position_scale;
                let r = BilateralController { gains: p.gains }.update(&m, &out[p.slave].estimate);
                accel[p.master.min(31)] = Some(r.master_accel_rad_s2);
                accel[p.slave.min(31)] = Some(r.slave_accel_rad_s2);
            }
        }
        if self.mode == Mode::FaultStop {
            self.stop_elapsed = self.stop_elapsed.saturating_add(1);
        }
        let blend = if self.blend_left > 0 {
            self.blend_left -= 1;
            Some(self.blend_left as f64 / self.blend_cycles.max(1) as f64)
        } else {
            None
        };
        for i in 0..n {
            let e = out[i].estimate;
            let a = &mut self.axes[i];
            let s = &a.spec;
            let ff = s.friction_feedforward.torque_nm(e.omega_rad_s);
            let hold = || {
                -s.hold_damping_nm_s_per_rad * e.omega_rad_s
                    + s.hold_gravity
                        .map_or(0.0, |g| g.torque_motor_nm(e.theta_rad))
            };
            let (torque, used_ff) = match self.mode {
                Mode::Idle => (0.0, 0.0),
                Mode::FaultStop => (-self.stop.damping_nm_s_per_rad * e.omega_rad_s, 0.0),
                Mode::Hold => (hold() + ff, ff),
                Mode::Bilateral => match accel[i.min(31)] {
                    Some(acc) => (s.nominal.inertia_kg_m2 * acc + e.dob_residual_nm + ff, ff),
                    None => (hold() + ff, ff),
                },
                Mode::Identify => match a.identify {
                    Some(IdentifyCommand::Acceleration(acc)) => {
                        a.identify_ref_rad_s = e.omega_rad_s;
                        (s.nominal.inertia_kg_m2 * acc + e.dob_residual_nm + ff, ff)
                    }
                    Some(IdentifyCommand::Torque(t)) => {
                        a.identify_ref_rad_s = e.omega_rad_s;
                        (t, 0.0)
                    }
                    Some(IdentifyCommand::Velocity(target)) => {
                        let dv = s.identify_accel_limit_rad_s2 * self.period_s;
                        a.identify_ref_rad_s += (target - a.identify_ref_rad_s).clamp(-dv, dv);
                        let acc = VelocityAcceleration {
                            kv_per_s: s.identify_kv_per_s,
                        }
                        .accel_rad_s2(a.identify_ref_rad_s, e.omega_rad_s);
                        (s.nominal.inertia_kg_m2 * acc + e.dob_residual_nm + ff, ff)
                    }
                    None => {
                        a.identify_ref_rad_s = e.omega_rad_s;
                        (hold() + ff, ff)
                    }
                },
            };
            let torque = match blend {
                Some(w) => w * self.blend_from_nm[i] + (1.0 - w) * torque,
                None => torque,
            };
            let cmd = a.control.torque_to_current(torque);
            a.held_current_a = cmd.current_a;
            a.held_feedforward_nm = if cmd.saturated { 0.0 } else { used_ff };
            out[i].requested_torque_nm = torque;
            out[i].current_a = cmd.current_a;
            out[i].torque_nm = cmd.current_a * s.nominal.torque_constant_nm_per_a;
            out[i].saturated = cmd.saturated;
        }
    }
}

/// Convenience for tests and simple setups: an axis spec from a joint's exact parameters.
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{JointParams, ParameterVariation};
    use crate::sim::{Environment, Plant, PlantConfig};

    fn joint() -> JointParams {
        JointParams::paper_default().with_variation(ParameterVariation::paper_default())
    }

    fn observer() -> ObserverConfig {
        ObserverConfig {
            period_s: 1e-3,
            velocity_cutoff_rad_s: 6283.0,
            dob_cutoff_rad_s: 188.5,
            rtob_cutoff_rad_s: 188.5,
            discretization: crate::filter::Discretization::ZeroOrderHold,
        }
    }

    #[test]
    fn missing_feedback_does_not_read_as_a_stop_and_a_burst() {
        // Idle (zero torque), angle ramps at 40 rad/s; samples 100..104 are missing.
        let spec = exact_axis_spec(&joint(), observer());
        let stop = StopSpec {
            damping_nm_s_per_rad: 0.0,
            stop_cycles: 1,
        };
        let mut ctl = Controller::new(&[spec], &[], stop, 1);
        let mut out = [AxisOutput::default()];
        let w = 40.0;
        let mut omega = Vec::new();
        for k in 0..200 {
            let fresh = !(100..105).contains(&k);
            let theta = fresh.then_some(w * k as f64 * 1e-3);
            ctl.step(&[theta], &mut out);
            omega.push(out[0].estimate.omega_rad_s);
        }
        // While missing, the last estimate is held; afterwards the speed is the true one
        // (a repeated angle would have read 0 rad/s, the next sample 6x the speed).
        for (k, o) in omega.iter().enumerate().skip(50) {
            assert!((o - w).abs() < 1e-6 * w, "k={k}: {o} rad/s");
        }
        assert!(
            out[0].estimate.dob_nm.abs() < 1e-9,
            "{}",
            out[0].estimate.dob_nm
        );
    }

    #[test]
    fn over_a_feedback_gap_the_observers_get_the_mean_applied_current() {
        // Torque alternating +-0.05 N*m every cycle, feedback only every second cycle,
        // exact RTOB model, no external torque: the RTOB must read about zero. Were the
        // last held current taken for the whole gap, it would read a 0.05 N*m bias.
        let j = joint();
        let spec = exact_axis_spec(&j, observer());
        let stop = StopSpec {
            damping_nm_s_per_rad: 0.0,
            stop_cycles: 1,
        };
        let mut ctl = Controller::new(&[spec], &[], stop, 1);
        ctl.set_mode(Mode::Identify);
        let mut plant = Plant::new(PlantConfig::new(j));
        let env = Environment::default();
        let mut out = [AxisOutput::default()];
        let mut rtob = Vec::new();
        for k in 0..400 {
            let t = if k % 2 == 0 { 0.05 } else { -0.05 };
            assert!(ctl.set_identify_command(0, Some(IdentifyCommand::Torque(t))));
            let theta = (k % 2 == 0).then(|| plant.encoder_rad());
            ctl.step(&[theta], &mut out);
            assert_eq!(out[0].torque_nm, t);
            plant.advance(out[0].current_a, 1e-3, &env, &spec.nominal);
            if k >= 200 {
                rtob.push(out[0].estimate.rtob_nm);
            }
        }
        let mean = rtob.iter().sum::<f64>() / rtob.len() as f64;
        assert!(mean.abs() < 2e-3, "RTOB mean {mean} N*m");
    }

    /// Plants for two axes driven by the controller's current commands.
    struct Rig {
        plants: Vec<Plant>,
        ctl: Controller,
        out: Vec<AxisOutput>,
    }

    impl Rig {
        fn new(start_rad: [f64; 2], pairs: &[PairSpec]) -> Self {
            let j = joint();
            let spec = exact_axis_spec(&j, observer());
            let plants = start_rad
                .iter()
                .map(|&t| {
                    let mut c = PlantConfig::new(j);
                    c.initial_theta_rad = t;
                    Plant::new(c)
                })
                .collect();
            let stop = StopSpec {
                damping_nm_s_per_rad: 1e-3,
                stop_cycles: 100,
            };
            Self {
                plants,
                ctl: Controller::new(&[spec, spec], pairs, stop, 50),
                out: vec![AxisOutput::default(); 2],
            }
        }

        fn step(&mut self) {
            let theta: Vec<Option<f64>> =
                self.plants.iter().map(|p| Some(p.encoder_rad())).collect();
            self.ctl.step(&theta, &mut self.out);
            let n = NominalParams::paper_default();
            for (p, o) in self.plants.iter_mut().zip(&self.out) {
                p.advance(o.current_a, 1e-3, &Environment::default(), &n);
            }
        }
    }

    fn pair() -> PairSpec {
        PairSpec {
            master: 0,
            slave: 1,
            gains: BilateralGains::paper_table1(2e-5),
            align_rate_rad_s: 20.0,
        }
    }

    #[test]
    fn mode_change_blends_the_command() {
        // Idle (0 N*m) -> hold at a horizontal link (gravity about 26 mN*m in nominal units):
        // the command rises over the 50-cycle blend, never by more than 1/50 of the step
        // (plus what the motion itself changes).
        let mut rig = Rig::new([0.0, 0.0], &[]);
        rig.step();
        rig.ctl.set_mode(Mode::Hold);
        let mut prev = rig.out[0].torque_nm;
        let target = rig.ctl.axes[0]
            .spec
            .hold_gravity
            .unwrap()
            .torque_motor_nm(0.0);
        for _ in 0..60 {
            rig.step();
            let t = rig.out[0].torque_nm;
            assert!(
                (t - prev).abs() <= target / 50.0 + 2e-4,
                "jump {} -> {}",
                prev,
                t
            );
            prev = t;
        }
        assert!(
            (prev - target).abs() < 0.05 * target,
            "settles on gravity: {prev} vs {target}"
        );
    }

    #[test]
    fn bilateral_entry_aligns_gradually() {
        // Master at 0, slave 4 rad (motor) away: with a 20 rad/s alignment rate the slave
        // needs 0.2 s; no current spike, and after 1 s the pair tracks within 0.05 rad.
        let mut rig = Rig::new([0.0, 4.0], &[pair()]);
        rig.step();
        rig.ctl.set_mode(Mode::Bilateral);
        let mut peak = 0.0f64;
        for _ in 0..1000 {
            rig.step();
            peak = peak.max(rig.out[1].current_a.abs());
        }
        let e = rig.plants[0].encoder_rad() - rig.plants[1].encoder_rad();
        assert!(e.abs() < 0.05, "tracking error {e}");
        assert!(
            peak < 1.0,
            "current peak {peak} A: the alignment must not kick"
        );
    }

    #[test]
    fn fault_stop_damps_then_completes() {
        let mut rig = Rig::new([0.0, 0.0], &[]);
        rig.ctl.set_mode(Mode::Hold);
        for _ in 0..100 {
            rig.step();
        }
        rig.ctl.set_mode(Mode::FaultStop);
        for k in 0..100 {
            assert!(!rig.ctl.stop_complete(), "cycle {k}");
            rig.step();
            let e = rig.out[0].estimate;
            assert!(
                (rig.out[0].torque_nm + 1e-3 * e.omega_rad_s).abs() < 1e-12,
                "pure damping"
            );
        }
        assert!(rig.ctl.stop_complete());
        rig.ctl.reset_commands();
        assert_eq!(rig.ctl.axes[0].held_current_a, 0.0);
    }

    #[test]
    fn identify_mode_reaches_the_speed_ramp() {
        let mut rig = Rig::new([40.0, 40.0], &[]);
        rig.step();
        assert!(
            !rig.ctl.set_identify_velocity(0, Some(50.0)),
            "only in identify mode"
        );
        rig.ctl.set_mode(Mode::Identify);
        assert!(rig.ctl.set_identify_velocity(0, Some(50.0)));
        for _ in 0..400 {
            rig.step();
        }
        // 2000 rad/s^2 ramp reaches 50 rad/s in 25 ms; then DOB velocity control holds it.
        let w = rig.out[0].estimate.omega_rad_s;
        assert!((w - 50.0).abs() < 0.5, "speed {w}");
        assert!(
            rig.out[1].estimate.omega_rad_s.abs() < 0.5,
            "the other axis holds"
        );
    }
}
