//! The daemon's control law over all axes (pure, real-time safe after construction): the
//! mode decides each axis's [`AxisLaw`], pairs couple their axes, and every axis runs
//! through [`AxisLoop`], the one per-axis step; bumpless transfer and the safe stop.
//!
//! Input per axis and cycle: fresh measured angle (or none). Output: the torque command
//! (motor side, N*m, in nominal-K_t units: the drive is asked for `K_tn*i_ref`) and the
//! estimates. Everything is preallocated in [`Controller::new`].

use crate::control::{ArmCoupling, ArmMotion, BilateralController, BilateralGains};
use crate::model::arm::JointArray;
use crate::observer::RtobModel;
pub use crate::step::{exact_axis_spec, AxisLaw, AxisLoop, AxisOutput, AxisSpec};

/// Operating mode; the shared-memory wire format defines it (and its numbers).
pub use crate::wire::Mode;

/// One master/slave pair.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PairSpec {
    pub master: usize,
    pub slave: usize,
    pub gains: BilateralGains,
    /// On entering bilateral mode the initial position error is removed at this rate
    /// (motor side), so the slave glides to the master instead of jumping.
    pub align_rate_rad_s: f64,
    /// Hold the pair when the operator lets go of the master (None: never).
    pub hand_off: Option<HandOff>,
}

/// Hand-off detection. Under bilateral control a master that nobody holds is neutrally
/// stable: gravity compensation and the force servo keep it wherever small errors push
/// it, and a master let go while moving coasts on (the pair presents no friction), the
/// slave following. When the master's RTOB (the hand's torque) stays below
/// `release_torque_nm` for `release_cycles`, the pair holds instead (both sides in
/// gravity hold with its damping, "stop anywhere"); a grip, the master's RTOB above
/// `grip_torque_nm`, resumes bilateral control from where both are, the offset kept (as a
/// clutch release). An operator moving the held master pushes against the hold's damping,
/// which reads as a grip.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HandOff {
    /// |master RTOB| below this is no hand, N*m (motor side).
    pub release_torque_nm: f64,
    /// Consecutive quiet cycles before the pair holds.
    pub release_cycles: u32,
    /// |master RTOB| above this is a grip, N*m; above `release_torque_nm` (hysteresis).
    pub grip_torque_nm: f64,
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

impl IdentifyCommand {
    fn law(self) -> AxisLaw {
        match self {
            Self::Velocity(omega_rad_s) => AxisLaw::Velocity { omega_rad_s },
            Self::Acceleration(accel_rad_s2) => AxisLaw::Acceleration { accel_rad_s2 },
            Self::Torque(torque_nm) => AxisLaw::Torque { torque_nm },
        }
    }
}

use crate::wire::MAX_AXES;

// Each pair owns two axes, so `handed_off_mask` has a bit for every pair.
const _: () = assert!(MAX_AXES / 2 <= u32::BITS as usize);

/// All axes and pairs.
#[derive(Debug, Clone)]
pub struct Controller {
    axes: Vec<AxisLoop>,
    identify: Vec<Option<IdentifyCommand>>,
    pairs: Vec<PairSpec>,
    pair_offset_rad: Vec<f64>,
    /// Per pair: the offset is removed at the align rate (entering bilateral) or kept
    /// (a clutch release: the master was repositioned on purpose).
    pair_offset_kept: Vec<bool>,
    /// Per pair: held after a hand-off.
    pair_handed_off: Vec<bool>,
    /// Per pair: its hand-off group. The pairs whose masters are joints of one arm form
    /// one group (an operator lets go of the whole arm, not of one joint); any other pair
    /// is a group of its own. Groups are numbered by their first pair.
    pair_group: Vec<usize>,
    /// Per group (indexed by its first pair): quiet cycles counted towards a hand-off.
    group_quiet_cycles: Vec<u32>,
    /// The clutch (a console's clutch pedal): while engaged in bilateral mode every pair
    /// holds (slave: stop anywhere; master: free under gravity compensation and damping).
    clutch: bool,
    stop: StopSpec,
    mode: Mode,
    blend_cycles: u32,
    stop_elapsed: u32,
    period_s: f64,
    /// Loop periods the coming step spans (more than 1 after an overrun).
    step_periods: u32,
    /// Arms whose gravity g(q) replaces their axes' per-joint models.
    arms: Vec<ArmCoupling>,
    /// Per arm, what its RTOB dynamics need from cycle to cycle.
    arm_runtime: Vec<ArmRuntime>,
}

/// An arm's state between cycles (motor side, chain order).
#[derive(Debug, Clone, Copy, Default)]
struct ArmRuntime {
    motion: ArmMotion,
    /// g(q) at the previous cycle's angles, N*m.
    gravity_prev_nm: JointArray,
    /// `M(q)q_ddot + C q_dot` at the last known state, N*m (held while the state is
    /// unknown: after a missing sample or an overrun).
    inertial_nm: JointArray,
}

impl Controller {
    /// Allocates everything. `blend_cycles`: cycles over which a mode change blends from
    /// the previous command to the new one. At most [`MAX_AXES`] axes.
    pub fn new(axes: &[AxisSpec], pairs: &[PairSpec], stop: StopSpec, blend_cycles: u32) -> Self {
        assert!(
            axes.len() <= MAX_AXES,
            "{} axes, at most {MAX_AXES}",
            axes.len()
        );
        let period_s = axes.first().map_or(1e-3, |a| a.observer.period_s);
        Self {
            axes: axes.iter().map(AxisLoop::new).collect(),
            identify: vec![None; axes.len()],
            pairs: pairs.to_vec(),
            pair_offset_rad: vec![0.0; pairs.len()],
            pair_offset_kept: vec![false; pairs.len()],
            pair_handed_off: vec![false; pairs.len()],
            pair_group: (0..pairs.len()).collect(),
            group_quiet_cycles: vec![0; pairs.len()],
            clutch: false,
            stop,
            mode: Mode::Idle,
            blend_cycles,
            stop_elapsed: 0,
            period_s,
            step_periods: 1,
            arms: Vec::new(),
            arm_runtime: Vec::new(),
        }
    }

    /// The same controller with `arms`: each cycle, each arm's g(q) at its axes' angles
    /// replaces those axes' gravity models in the RTOB and in gravity hold; an arm with
    /// [`ArmCoupling::rtob_dynamics`] also gives its axes' RTOBs `M(q)q_ddot + C q_dot`,
    /// and their RTOB inertia becomes the rotor's. Every joint's axis must exist.
    pub fn with_arms(mut self, arms: &[ArmCoupling]) -> Self {
        for arm in arms {
            for j in arm.joint_axes() {
                assert!(
                    j.axis < self.axes.len(),
                    "arm joint on axis {} of {}",
                    j.axis,
                    self.axes.len()
                );
            }
        }
        self.arms = arms.to_vec();
        self.arm_runtime = vec![ArmRuntime::default(); arms.len()];
        // One hand-off group per master arm; a pair whose master is in no arm is its own.
        let labels: Vec<usize> = self
            .pairs
            .iter()
            .enumerate()
            .map(|(k, p)| {
                arms.iter()
                    .position(|a| a.drives_axis(p.master).is_some())
                    .map_or(self.pairs.len() + k, |arm| arm)
            })
            .collect();
        self = self.with_hand_off_groups(&labels);
        for i in 0..self.axes.len() {
            let model = self.axes[i].spec().rtob_model;
            let arm_model = self.arm_rtob_model(i, model);
            if arm_model != model {
                self.axes[i].set_rtob_model(arm_model);
            }
        }
        self
    }

    /// The same controller with pairs grouped for hand-off: pairs with equal
    /// `label_of_pair` entries hold together (every master quiet) and resume together
    /// (any master gripped). [`with_arms`](Self::with_arms) groups the pairs of each
    /// master arm. One label per pair.
    pub fn with_hand_off_groups(mut self, label_of_pair: &[usize]) -> Self {
        assert_eq!(label_of_pair.len(), self.pairs.len(), "one label per pair");
        for k in 0..self.pairs.len() {
            self.pair_group[k] = (0..=k)
                .find(|&j| label_of_pair[j] == label_of_pair[k])
                .unwrap_or(k);
        }
        self
    }

    /// The RTOB model axis `axis` runs: `model`, with the rotor's inertia in place of the
    /// effective one on the joint of an arm with RTOB dynamics (the arm model carries
    /// the links' inertia).
    fn arm_rtob_model(&self, axis: usize, model: RtobModel) -> RtobModel {
        self.arms
            .iter()
            .filter(|arm| arm.rtob_dynamics)
            .find_map(|arm| arm.drives_axis(axis))
            .map_or(model, |j| RtobModel {
                inertia_kg_m2: j.rotor_inertia_kg_m2,
                ..model
            })
    }

    pub fn mode(&self) -> Mode {
        self.mode
    }

    /// Axis `i`'s loop (its estimates, held command and nominal inertia).
    pub fn axis(&self, i: usize) -> Option<&AxisLoop> {
        self.axes.get(i)
    }

    pub fn axis_count(&self) -> usize {
        self.axes.len()
    }

    /// Switch mode bumplessly: the command blends from what was last sent (not into a
    /// safe stop, which acts at once). Entering bilateral captures each pair's position
    /// error and removes it gradually. Real-time safe.
    pub fn set_mode(&mut self, mode: Mode) {
        if mode == self.mode {
            return;
        }
        let blend = if mode == Mode::FaultStop {
            0
        } else {
            self.blend_cycles
        };
        for a in &mut self.axes {
            a.begin_blend(blend);
        }
        if mode == Mode::Bilateral {
            self.capture_pair_offsets(false);
            self.pair_handed_off.fill(false);
            self.group_quiet_cycles.fill(0);
        }
        if mode == Mode::FaultStop {
            self.stop_elapsed = 0;
        }
        if mode != Mode::Identify {
            self.identify.fill(None);
        }
        self.mode = mode;
    }

    /// Engage or release the clutch. Engaged: in bilateral mode every pair holds (the
    /// slave stays where it is, the master moves freely under gravity compensation).
    /// Released: the pairs resume from where master and slave are, keeping the offset
    /// between them, so nothing jumps. Both blend like a mode change. Any mode (it acts
    /// in bilateral). Real-time safe.
    pub fn set_clutch(&mut self, engaged: bool) {
        if engaged == self.clutch {
            return;
        }
        self.clutch = engaged;
        if self.mode == Mode::Bilateral {
            for p in &self.pairs {
                self.axes[p.master].begin_blend(self.blend_cycles);
                self.axes[p.slave].begin_blend(self.blend_cycles);
            }
            if !engaged {
                self.capture_pair_offsets(true);
                self.pair_handed_off.fill(false);
                self.group_quiet_cycles.fill(0);
            }
        }
    }

    /// Whether pair `pair` holds after a hand-off (the operator let go of its master).
    pub fn handed_off(&self, pair: usize) -> bool {
        self.pair_handed_off.get(pair).copied().unwrap_or(false)
    }

    /// Bit `k` set: pair `k` holds after a hand-off ([`Self::handed_off`]).
    pub fn handed_off_mask(&self) -> u32 {
        self.pair_handed_off
            .iter()
            .enumerate()
            .filter(|(_, held)| **held)
            .fold(0, |m, (k, _)| m | 1 << k)
    }

    /// Hand-off detection on this cycle's master estimates, per group (a master arm's
    /// pairs together): every master of the group quiet (RTOB below its pair's
    /// `release_torque_nm`) for the longest `release_cycles` of the group and the whole
    /// group holds; any master gripped (above its `grip_torque_nm`) and the whole group
    /// resumes, offsets kept. A group with a pair without hand-off never holds. Blends
    /// both sides of every pair that changes.
    fn update_hand_offs(&mut self, out: &[AxisOutput]) {
        for g in 0..self.pairs.len() {
            if self.pair_group[g] != g {
                continue;
            }
            let mut all_quiet = true;
            let mut any_grip = false;
            let mut release_cycles = 0;
            let mut detects = true;
            for k in (g..self.pairs.len()).filter(|&k| self.pair_group[k] == g) {
                let p = &self.pairs[k];
                let Some(h) = p.hand_off else {
                    detects = false;
                    break;
                };
                let torque = out[p.master].estimate.rtob_nm.abs();
                all_quiet &= torque < h.release_torque_nm;
                any_grip |= torque > h.grip_torque_nm;
                release_cycles = release_cycles.max(h.release_cycles);
            }
            if !detects {
                continue;
            }
            let held = self.pair_handed_off[g];
            let change = if held {
                any_grip
            } else {
                self.group_quiet_cycles[g] = if all_quiet {
                    self.group_quiet_cycles[g].saturating_add(1)
                } else {
                    0
                };
                self.group_quiet_cycles[g] >= release_cycles
            };
            if !change {
                continue;
            }
            self.group_quiet_cycles[g] = 0;
            for k in (g..self.pairs.len()).filter(|&k| self.pair_group[k] == g) {
                let p = self.pairs[k];
                self.pair_handed_off[k] = !held;
                if held {
                    // A grip: resume from where both are, the offset kept.
                    self.pair_offset_rad[k] = p.gains.position_scale
                        * self.axes[p.master].last_theta_rad()
                        - self.axes[p.slave].last_theta_rad();
                    self.pair_offset_kept[k] = true;
                }
                self.axes[p.master].begin_blend(self.blend_cycles);
                self.axes[p.slave].begin_blend(self.blend_cycles);
            }
        }
    }

    /// Whether the clutch is engaged.
    pub fn clutch(&self) -> bool {
        self.clutch
    }

    /// Each pair's present position error becomes its offset: removed at the align rate,
    /// or kept.
    fn capture_pair_offsets(&mut self, kept: bool) {
        for (k, p) in self.pairs.iter().enumerate() {
            self.pair_offset_rad[k] = p.gains.position_scale * self.axes[p.master].last_theta_rad()
                - self.axes[p.slave].last_theta_rad();
            self.pair_offset_kept[k] = kept;
        }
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
        self.identify[axis] = command;
        true
    }

    /// Give axis `axis`'s RTOB a new model (calibration verification); the RTOB restarts,
    /// velocity and DOB run on. Real-time safe.
    pub fn set_rtob_model(&mut self, axis: usize, model: RtobModel) -> bool {
        if axis >= self.axes.len() {
            return false;
        }
        let model = self.arm_rtob_model(axis, model);
        self.axes[axis].set_rtob_model(model);
        true
    }

    /// Number of arms ([`with_arms`](Self::with_arms)).
    pub fn arm_count(&self) -> usize {
        self.arms.len()
    }

    /// The wrench at arm `arm`'s tool implied by its joints' last RTOB estimates (the
    /// force at the instrument tip, what the surgeon should feel), at the last measured
    /// posture; None for an unknown arm. Real-time safe.
    pub fn tip_wrench(&self, arm: usize) -> Option<crate::model::arm::TipWrench> {
        let coupling = self.arms.get(arm)?;
        Some(coupling.tip_wrench(
            |a| self.axes[a].last_theta_rad(),
            |a| self.axes[a].last_estimate().rtob_nm,
        ))
    }

    /// True once a safe stop has run long enough that the drives should be disabled.
    pub fn stop_complete(&self) -> bool {
        self.mode == Mode::FaultStop && self.stop_elapsed >= self.stop.stop_cycles
    }

    /// Forget what was commanded (after the drives were disabled): a re-enable starts
    /// from zero torque, never from a stale command. Real-time safe.
    pub fn reset_commands(&mut self) {
        for a in &mut self.axes {
            a.reset_command();
        }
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
            a.note_sample_periods(periods);
        }
    }

    /// One cycle. `theta_rad[i]` is axis i's measured angle, `None` without fresh
    /// feedback (see [`AxisLoop::estimate`]). Writes one output per axis. Real-time safe.
    pub fn step(&mut self, theta_rad: &[Option<f64>], out: &mut [AxisOutput]) {
        let n = self.axes.len().min(theta_rad.len()).min(out.len());
        let periods = std::mem::replace(&mut self.step_periods, 1);
        for (arm, run) in self.arms.iter().zip(&mut self.arm_runtime) {
            let axes = &self.axes;
            let theta = |a: usize| {
                theta_rad
                    .get(a)
                    .copied()
                    .flatten()
                    .unwrap_or_else(|| axes[a].last_theta_rad())
            };
            let q = arm.urdf_angles_rad(theta);
            let gravity = arm.gravity_motor_nm(&q);
            let inertia = arm
                .dob_inertia_follows_posture
                .then(|| arm.motor_inertias_kg_m2(&q));
            if arm.rtob_dynamics {
                let all_fresh = periods == 1
                    && arm
                        .joint_axes()
                        .iter()
                        .all(|j| matches!(theta_rad.get(j.axis), Some(Some(_))));
                if let Some(s) = run.motion.update(all_fresh.then_some(&q), self.period_s) {
                    let total = arm.model_motor_nm(&s.q_rad, &s.qd_rad_s, &s.qdd_rad_s2);
                    for ((i, t), g) in run
                        .inertial_nm
                        .iter_mut()
                        .zip(total)
                        .zip(run.gravity_prev_nm)
                    {
                        *i = t - g;
                    }
                }
                for (j, i) in arm.joint_axes().iter().zip(run.inertial_nm) {
                    self.axes[j.axis].set_arm_inertial(i);
                }
            }
            if let Some(inertia) = inertia {
                for (j, i) in arm.joint_axes().iter().zip(inertia) {
                    self.axes[j.axis].set_nominal_inertia(i);
                }
            }
            run.gravity_prev_nm = gravity;
            for (j, g) in arm.joint_axes().iter().zip(gravity) {
                self.axes[j.axis].set_arm_gravity(g);
            }
        }
        for i in 0..n {
            out[i].estimate = self.axes[i].estimate(theta_rad[i], periods);
        }
        let mut accel = [None::<f64>; MAX_AXES];
        if self.mode == Mode::Bilateral && !self.clutch {
            let step = self.period_s;
            self.update_hand_offs(out);
            for k in 0..self.pairs.len() {
                if self.pair_handed_off[k] {
                    continue;
                }
                let p = &self.pairs[k];
                let off = &mut self.pair_offset_rad[k];
                if !self.pair_offset_kept[k] {
                    let max = p.align_rate_rad_s * step;
                    *off -= off.clamp(-max, max);
                }
                let mut m = out[p.master].estimate;
                m.theta_rad -= *off / p.gains.position_scale;
                // The force term divides by each side's nominal inertia, the one its
                // acceleration controller multiplies by (it follows the posture on arms
                // with dob-inertia-follows-posture), so the force servo stays kf*tau.
                let mut gains = p.gains;
                gains.master.inertia_kg_m2 = self.axes[p.master].nominal_inertia_kg_m2();
                gains.slave.inertia_kg_m2 = self.axes[p.slave].nominal_inertia_kg_m2();
                let r = BilateralController { gains }.update(&m, &out[p.slave].estimate);
                accel[p.master] = Some(r.master_accel_rad_s2);
                accel[p.slave] = Some(r.slave_accel_rad_s2);
            }
        }
        if self.mode == Mode::FaultStop {
            self.stop_elapsed = self.stop_elapsed.saturating_add(1);
        }
        for i in 0..n {
            let law = match self.mode {
                Mode::Idle => AxisLaw::Zero,
                Mode::FaultStop => AxisLaw::Damping {
                    damping_nm_s_per_rad: self.stop.damping_nm_s_per_rad,
                },
                Mode::Hold => AxisLaw::Hold,
                Mode::Bilateral => accel[i].map_or(AxisLaw::Hold, |accel_rad_s2| {
                    AxisLaw::Acceleration { accel_rad_s2 }
                }),
                Mode::Identify => self.identify[i].map_or(AxisLaw::Hold, IdentifyCommand::law),
            };
            out[i] = self.axes[i].apply(law);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{JointParams, NominalParams, ParameterVariation};
    use crate::observer::ObserverConfig;
    use crate::sim::{Disturbance, Environment, Plant, PlantConfig};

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

    /// Plants for the axes, driven by the controller's current commands.
    struct Rig {
        plants: Vec<Plant>,
        ctl: Controller,
        out: Vec<AxisOutput>,
    }

    impl Rig {
        /// One axis per start angle.
        fn new(start_rad: &[f64], pairs: &[PairSpec]) -> Self {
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
                ctl: Controller::new(&vec![spec; start_rad.len()], pairs, stop, 50),
                out: vec![AxisOutput::default(); start_rad.len()],
            }
        }

        fn step(&mut self) {
            self.step_pushed(false);
        }

        /// One cycle with, if `pushed`, a hand pushing the master (axis 0) forward with
        /// 15 mN*m (above stiction).
        fn step_pushed(&mut self, pushed: bool) {
            self.step_pushing(if pushed { &[0] } else { &[] });
        }

        /// One cycle with a hand pushing each axis of `pushed` forward with 15 mN*m.
        fn step_pushing(&mut self, pushed: &[usize]) {
            let theta: Vec<Option<f64>> =
                self.plants.iter().map(|p| Some(p.encoder_rad())).collect();
            self.ctl.step(&theta, &mut self.out);
            let n = NominalParams::paper_default();
            let push = Environment {
                disturbance: Disturbance::Periodic {
                    amplitude_nm: -0.015,
                    frequency_hz: 1e-9,
                    phase_rad: std::f64::consts::FRAC_PI_2,
                },
                ..Environment::default()
            };
            for (i, (p, o)) in self.plants.iter_mut().zip(&self.out).enumerate() {
                let env = if pushed.contains(&i) {
                    push
                } else {
                    Environment::default()
                };
                p.advance(o.current_a, 1e-3, &env, &n);
            }
        }
    }

    fn pair() -> PairSpec {
        PairSpec {
            master: 0,
            slave: 1,
            gains: BilateralGains::paper_table1(2e-5),
            align_rate_rad_s: 20.0,
            hand_off: None,
        }
    }

    #[test]
    fn mode_change_blends_the_command() {
        // Idle (0 N*m) -> hold at a horizontal link (gravity about 26 mN*m in nominal units):
        // the command rises over the 50-cycle blend, never by more than 1/50 of the step
        // (plus what the motion itself changes).
        let mut rig = Rig::new(&[0.0, 0.0], &[]);
        rig.step();
        rig.ctl.set_mode(Mode::Hold);
        let mut prev = rig.out[0].torque_nm;
        let target = rig.ctl.axes[0]
            .spec()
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
        let mut rig = Rig::new(&[0.0, 4.0], &[pair()]);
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

    /// The clutch: engaged, the slave holds while a hand moves the master; released, the
    /// pair resumes from there with the offset kept (nothing jumps), and the slave then
    /// follows the master's further motion.
    #[test]
    fn the_clutch_holds_the_slave_and_release_keeps_the_offset() {
        let mut rig = Rig::new(&[0.0, 0.0], &[pair()]);
        rig.ctl.set_mode(Mode::Bilateral);
        for _ in 0..500 {
            rig.step_pushed(false);
        }
        // (Bilateral control has no position reference: the pair drifts under gravity,
        // the neutrally stable drift of the paper's scheme, until the clutch holds it.)
        rig.ctl.set_clutch(true);
        assert!(rig.ctl.clutch());
        for _ in 0..100 {
            rig.step_pushed(false);
        }
        let (m0, s0) = (rig.plants[0].encoder_rad(), rig.plants[1].encoder_rad());
        for _ in 0..300 {
            rig.step_pushed(true);
        }
        for _ in 0..200 {
            rig.step_pushed(false);
        }
        let (m1, s1) = (rig.plants[0].encoder_rad(), rig.plants[1].encoder_rad());
        assert!(m1 - m0 > 2.0, "the master moved freely: {} rad", m1 - m0);
        assert!(
            (s1 - s0).abs() < 0.05,
            "the slave held: moved {} rad",
            s1 - s0
        );
        rig.ctl.set_clutch(false);
        let mut peak = 0.0_f64;
        for _ in 0..300 {
            rig.step_pushed(false);
            peak = peak.max(rig.out[1].current_a.abs());
        }
        let s2 = rig.plants[1].encoder_rad();
        assert!(
            (s2 - s1).abs() < 0.05,
            "released: the slave kept its place, moved {} rad",
            s2 - s1
        );
        assert!(peak < 0.5, "release must not kick the slave: {peak} A");
        // Bilateral again with the offset kept: the master's next motion moves the slave.
        let m2 = rig.plants[0].encoder_rad();
        for _ in 0..300 {
            rig.step_pushed(true);
        }
        for _ in 0..500 {
            rig.step_pushed(false);
        }
        let (m3, s3) = (rig.plants[0].encoder_rad(), rig.plants[1].encoder_rad());
        assert!(m3 - m2 > 0.5, "the master moved {} rad", m3 - m2);
        assert!(
            ((s3 - s2) - (m3 - m2)).abs() < 0.05 * (m3 - m2) + 0.02,
            "the slave follows by the same amount: master {} rad, slave {} rad",
            m3 - m2,
            s3 - s2
        );
    }

    /// Two pairs whose masters are one arm's joints (axes 0 and 2; slaves 1 and 3) hand
    /// off as one: a hand on one joint keeps both pairs coupled, letting go of both holds
    /// both, and a grip on either resumes both. Ungrouped, the joint let go holds alone
    /// while its neighbour stays coupled.
    #[test]
    fn an_arms_pairs_hand_off_together() {
        let hand_off = HandOff {
            release_torque_nm: 0.004,
            release_cycles: 300,
            grip_torque_nm: 0.008,
        };
        let spec = |master, slave| PairSpec {
            master,
            slave,
            hand_off: Some(hand_off),
            ..pair()
        };
        let pairs = [spec(0, 1), spec(2, 3)];
        let start = [0.3, 0.3, -0.2, -0.2];
        // Ungrouped: the hand stays on joint 2 only, joint 0's pair holds alone.
        let mut rig = Rig::new(&start, &pairs);
        rig.ctl.set_mode(Mode::Bilateral);
        for _ in 0..1500 {
            rig.step_pushing(&[2]);
        }
        assert_eq!(rig.ctl.handed_off_mask(), 0b01, "ungrouped: joint 0 alone");

        let mut rig = Rig::new(&start, &pairs);
        rig.ctl = rig.ctl.with_hand_off_groups(&[7, 7]);
        rig.ctl.set_mode(Mode::Bilateral);
        for _ in 0..1500 {
            rig.step_pushing(&[2]);
        }
        assert_eq!(
            rig.ctl.handed_off_mask(),
            0,
            "a hand on the arm: both coupled"
        );
        for _ in 0..1500 {
            rig.step_pushing(&[]);
        }
        assert_eq!(rig.ctl.handed_off_mask(), 0b11, "let go: both hold");
        for _ in 0..300 {
            rig.step_pushing(&[0]);
        }
        assert_eq!(
            rig.ctl.handed_off_mask(),
            0,
            "a grip on joint 0 resumes both"
        );
    }

    /// `with_arms` groups the pairs whose masters are joints of one arm, in pair order.
    #[test]
    fn with_arms_groups_the_pairs_of_a_master_arm() {
        use crate::control::ArmJointAxis;
        use crate::model::arm::{ArmJoint, ArmModel, RigidBodyInertia};
        use nalgebra::{Matrix3, Vector3};
        let link = ArmJoint {
            placement_rotation: Matrix3::identity(),
            placement_translation_m: Vector3::new(0.1, 0.0, 0.0),
            axis: Vector3::z(),
            body: RigidBodyInertia {
                mass_kg: 0.1,
                com_m: Vector3::new(0.05, 0.0, 0.0),
                inertia_com_kg_m2: Matrix3::identity() * 1e-5,
            },
        };
        let model = ArmModel::new(&[link, link], Vector3::zeros()).unwrap();
        let joint_on = |axis| ArmJointAxis {
            axis,
            ratio: 0.0125,
            efficiency: 0.9,
            zero_offset_rad: 0.0,
            rotor_inertia_kg_m2: 2e-5,
        };
        // Masters 4 and 0 are the arm's joints; the pair with master 2 is on its own.
        let arm = ArmCoupling::new(model, &[joint_on(4), joint_on(0)]).unwrap();
        let pairs = [
            PairSpec {
                master: 2,
                slave: 3,
                ..pair()
            },
            PairSpec {
                master: 4,
                slave: 5,
                ..pair()
            },
            PairSpec {
                master: 0,
                slave: 1,
                ..pair()
            },
        ];
        let spec = exact_axis_spec(&joint(), observer());
        let stop = StopSpec {
            damping_nm_s_per_rad: 1e-3,
            stop_cycles: 100,
        };
        let ctl = Controller::new(&[spec; 6], &pairs, stop, 50).with_arms(&[arm]);
        assert_eq!(ctl.pair_group, [0, 1, 1]);
    }

    /// A master the operator lets go of while it moves: without hand-off detection the
    /// pair coasts on (180 rad/s here); with it the pair ends in hold and stays (both
    /// sides within 0.01 rad over 2 s). A grip
    /// resumes bilateral control with the offset kept: the slave follows the next motion.
    #[test]
    fn a_master_left_alone_ends_in_hold_and_a_grip_resumes() {
        let hand_off = HandOff {
            release_torque_nm: 0.004,
            release_cycles: 300,
            grip_torque_nm: 0.008,
        };
        let drift_after_letting_go = |detect: bool| {
            let mut spec = pair();
            spec.hand_off = detect.then_some(hand_off);
            let mut rig = Rig::new(&[0.3, 0.3], &[spec]);
            rig.ctl.set_mode(Mode::Bilateral);
            for _ in 0..300 {
                rig.step_pushed(true);
            }
            assert!(!rig.ctl.handed_off(0), "held by the hand");
            for _ in 0..1000 {
                rig.step_pushed(false);
            }
            let held = rig.ctl.handed_off(0);
            let (m0, s0) = (rig.plants[0].encoder_rad(), rig.plants[1].encoder_rad());
            for _ in 0..2000 {
                rig.step_pushed(false);
            }
            let (m1, s1) = (rig.plants[0].encoder_rad(), rig.plants[1].encoder_rad());
            (held, (m1 - m0).abs().max((s1 - s0).abs()), rig)
        };
        let (held, drift, mut rig) = drift_after_letting_go(true);
        let (held_without, drift_without, _) = drift_after_letting_go(false);
        assert!(held && !held_without);
        assert_eq!(rig.ctl.handed_off_mask(), 0b1, "pair 0 holds");
        assert!(drift < 0.01, "held pair moved {drift} rad in 2 s");
        assert!(
            drift_without > 10.0 * drift.max(1e-3),
            "without hand-off the pair should drift: {drift_without} rad"
        );
        // A grip resumes; the slave follows the master's next motion by the same amount.
        let (m2, s2) = (rig.plants[0].encoder_rad(), rig.plants[1].encoder_rad());
        for _ in 0..300 {
            rig.step_pushed(true);
        }
        assert!(!rig.ctl.handed_off(0), "the grip resumed bilateral control");
        assert_eq!(rig.ctl.handed_off_mask(), 0);
        let (m3, s3) = (rig.plants[0].encoder_rad(), rig.plants[1].encoder_rad());
        assert!(m3 - m2 > 0.5, "the master moved {} rad", m3 - m2);
        assert!(
            ((s3 - s2) - (m3 - m2)).abs() < 0.1 * (m3 - m2) + 0.02,
            "the slave follows: master {} rad, slave {} rad",
            m3 - m2,
            s3 - s2
        );
    }

    #[test]
    fn fault_stop_damps_then_completes() {
        let mut rig = Rig::new(&[0.0, 0.0], &[]);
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
        assert_eq!(rig.ctl.axes[0].held_current_a(), 0.0);
    }

    #[test]
    fn identify_mode_reaches_the_speed_ramp() {
        let mut rig = Rig::new(&[40.0, 40.0], &[]);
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
