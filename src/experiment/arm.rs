//! Arm experiments: a master/slave pair of the shipped 3-DOF or 7-DOF arm (the same URDF
//! on both sides, joint-space bilateral control joint by joint) at 1 kHz, through the
//! daemon's own path in lockstep: the shipped arm file turned into a pair file, `Config`,
//! `cycle_parts`, the simulated bus with both coupled arms, drive bring-up and
//! `Cycle::run_once`. The operator's hand pulls every master joint; each case adds
//! nothing (free motion), a periodic disturbance on every joint of both arms, or a wall
//! under the slave's tool tip.
//!
//! Each case runs with the coupled arm model (g(q) and `M(q)q_ddot + C q_dot` in the RTOB,
//! as the shipped files configure it) and with the per-joint model the single-joint
//! daemon has: `K*cos(r*theta + phi)` fitted exactly to each joint's gravity with the other
//! joints at the start posture (what a per-joint identification there would find) and the
//! RTOB inertia constant at the start posture's `M_ii`. Errors are against the simulated
//! truth at the sampling instant: every joint's external torque, and the wall's force on
//! the tip.

use super::rms_and_peak;
use crate::config::Config;
use crate::control::ArmCoupling;
use crate::daemon::lifecycle::bring_up;
use crate::daemon::setup::{cycle_parts, sim_bus, CycleParts};
use crate::filter::{Discretization, LowPass};
use crate::model::arm::{JointArray, MAX_ARM_JOINTS};
use crate::model::GravityModel;
use crate::rt::{describe_faults, Command, Cycle, Mode, NoTelemetry};
use crate::sim::{SimBusMode, TipWall, ARM_FRICTION_SMOOTHING_RAD_S};
use crate::units::hz_to_rad_s;
use nalgebra::Vector3;

/// The shipped arms, compiled in so that the experiment needs no files.
const MASTER_3DOF_TOML: &str = include_str!("../../config/master-3dof.toml");
const MASTER_3DOF_URDF: &str = include_str!("../../config/urdf/master-3dof.urdf");
const SLAVE_7DOF_TOML: &str = include_str!("../../config/slave-7dof.toml");
const SLAVE_7DOF_URDF: &str = include_str!("../../config/urdf/slave-7dof.urdf");

/// Loop rate of every arm case, Hz.
pub const ARM_RATE_HZ: u32 = 1000;
/// Observer cut-offs of every arm case, Hz: the shipped files' are for their slower loops
/// (250 and 500 Hz); at 1 kHz the DOB can be faster, which the pair's force servo needs
/// on joints whose links weigh several times their rotors.
pub const VELOCITY_CUTOFF_HZ: f64 = 150.0;
pub const DOB_CUTOFF_HZ: f64 = 60.0;
pub const RTOB_CUTOFF_HZ: f64 = 60.0;
/// Gravity hold after the drives are up, before bilateral control starts, s: the drives
/// come up holding (hold takes the arm off its brakes with g(q) at once, as the daemon's
/// `mode-at-start = "hold"` does), then the pair goes bilateral.
const HOLD_BEFORE_S: f64 = 0.3;
/// Plant time the operator's stroke starts at, s (the hand grips the handle still
/// until then): after bilateral control has started.
const HAND_START_S: f64 = 0.4;

/// Which shipped arm both sides are.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ArmKind {
    Master3Dof,
    Slave7Dof,
}

impl ArmKind {
    pub fn name(&self) -> &'static str {
        match self {
            Self::Master3Dof => "3dof",
            Self::Slave7Dof => "7dof",
        }
    }

    /// Start posture (URDF angles, rad): away from singularities, so that the tip force
    /// is recoverable, and with every joint loaded by gravity differently.
    pub fn start_posture_rad(&self) -> &'static [f64] {
        match self {
            Self::Master3Dof => &[0.3, 0.6, 1.2],
            Self::Slave7Dof => &[0.2, 0.6, -0.3, -1.2, 0.4, 0.8, 0.1],
        }
    }

    /// Amplitude of the periodic disturbance at every motor, N*m: the paper's 20 mN*m on
    /// the 3-DOF arm; 5 mN*m on the 7-DOF arm, whose 160:1 shoulder allows 100 rad/s at the
    /// motor: the pair's force servo moves its common mode as a rotor-sized inertia, and
    /// 2 x 20 mN*m at 3 Hz would swing it at 106 rad/s.
    pub fn disturbance_nm(&self) -> f64 {
        match self {
            Self::Master3Dof => 0.02,
            Self::Slave7Dof => 0.005,
        }
    }

    fn files(&self) -> (&'static str, &'static str, &'static str) {
        match self {
            Self::Master3Dof => (MASTER_3DOF_TOML, MASTER_3DOF_URDF, "master-3dof"),
            Self::Slave7Dof => (SLAVE_7DOF_TOML, SLAVE_7DOF_URDF, "slave-7dof"),
        }
    }
}

/// What acts besides the operator's hand.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ArmScenario {
    /// The hand alone moves the pair.
    Free,
    /// A 3 Hz disturbance at every motor of both arms ([`ArmKind::disturbance_nm`]).
    Periodic,
    /// A wall under the slave's tool tip, reached a third of the way into the hand's
    /// stroke.
    Contact,
}

impl ArmScenario {
    pub fn name(&self) -> &'static str {
        match self {
            Self::Free => "free",
            Self::Periodic => "periodic",
            Self::Contact => "contact",
        }
    }
}

/// The model the RTOBs run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ArmModelChoice {
    /// g(q) and `M(q)q_ddot + C q_dot` from the URDF.
    Coupled,
    /// Per joint `K*cos(r*theta + phi)` and a constant inertia, fitted at the start.
    PerJointCosine,
    /// [`Self::Coupled`], and the DOB's nominal inertia follows the posture
    /// (`dob-inertia-follows-posture`).
    CoupledPostureDob,
}

impl ArmModelChoice {
    pub fn name(&self) -> &'static str {
        match self {
            Self::Coupled => "coupled",
            Self::PerJointCosine => "per-joint",
            Self::CoupledPostureDob => "coupled-posture-dob",
        }
    }
}

/// One arm run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmCase {
    pub arm: ArmKind,
    pub scenario: ArmScenario,
    pub model: ArmModelChoice,
    /// Simulated seconds of bilateral control.
    pub duration_s: f64,
}

impl ArmCase {
    /// e.g. `arm_7dof_contact_coupled`.
    pub fn name(&self) -> String {
        format!(
            "arm_{}_{}_{}",
            self.arm.name(),
            self.scenario.name(),
            self.model.name()
        )
    }
}

/// Every arm, scenario and model.
pub fn arm_suite(duration_s: f64) -> Vec<ArmCase> {
    let mut cases = Vec::new();
    for arm in [ArmKind::Master3Dof, ArmKind::Slave7Dof] {
        for scenario in [
            ArmScenario::Free,
            ArmScenario::Periodic,
            ArmScenario::Contact,
        ] {
            for model in [
                ArmModelChoice::Coupled,
                ArmModelChoice::PerJointCosine,
                ArmModelChoice::CoupledPostureDob,
            ] {
                cases.push(ArmCase {
                    arm,
                    scenario,
                    model,
                    duration_s,
                });
            }
        }
    }
    cases
}

/// Per-cycle record of one run (bilateral control only).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ArmTrace {
    pub period_s: f64,
    pub t_s: Vec<f64>,
    /// Per axis (masters first, then slaves, joint order): the RTOB estimate and its
    /// target (the true external torque at the motor), N*m.
    pub rtob_nm: Vec<Vec<f64>>,
    pub rtob_true_nm: Vec<Vec<f64>>,
    /// Per axis, the true link angle, rad.
    pub q_rad: Vec<Vec<f64>>,
    /// The slave's tip force from its RTOBs and the true wall force, base frame, N.
    pub tip_force_n: Vec<[f64; 3]>,
    pub tip_force_true_n: Vec<[f64; 3]>,
    /// Cycles in which the tip force estimate was flagged invalid (singular posture).
    pub tip_force_invalid_cycles: usize,
    /// Rated torque at each axis's motor, N*m.
    pub rated_motor_nm: Vec<f64>,
    pub axis_names: Vec<String>,
    pub saturated_cycles: usize,
    /// The run left bilateral control (a fault latched): after how many seconds, and why.
    /// The trace ends there.
    pub fault: Option<(f64, String)>,
}

/// Errors of one run against the truth.
#[derive(Debug, Clone, PartialEq)]
pub struct ArmMetrics {
    /// Per axis (as [`ArmTrace`]), N*m.
    pub rtob_error_rms_nm: Vec<f64>,
    pub rtob_target_rms_nm: Vec<f64>,
    /// `rtob_error_rms_nm` in % of the axis's rated motor torque.
    pub rtob_error_rms_pct_rated: Vec<f64>,
    /// RMS of `|F_est - F_true|`, N.
    pub tip_force_error_rms_n: f64,
    /// RMS of `|F_true|`, N.
    pub tip_force_true_rms_n: f64,
    /// RMS of `|LP(F_true) - F_true|`, N, with `LP` the RTOB's own first-order low-pass
    /// at [`RTOB_CUTOFF_HZ`]: what an estimate with a perfect model would still miss,
    /// the observer's bandwidth alone.
    pub tip_force_low_pass_rms_n: f64,
    /// Largest swing of any joint from its start, rad (how much the hand moved the arm).
    pub max_swing_rad: f64,
}

impl ArmMetrics {
    /// Statistics from `settle_s` into bilateral control on.
    pub fn of(t: &ArmTrace, settle_s: f64) -> Self {
        let skip = (settle_s / t.period_s).round() as usize;
        let zeros = vec![0.0; t.t_s.len()];
        let rms = |estimate: &[f64], truth: &[f64]| rms_and_peak(estimate, truth, skip).0;
        let err: Vec<f64> = t
            .rtob_nm
            .iter()
            .zip(&t.rtob_true_nm)
            .map(|(e, r)| rms(e, r))
            .collect();
        let target = t.rtob_true_nm.iter().map(|r| rms(r, &zeros)).collect();
        let pct = err
            .iter()
            .zip(&t.rated_motor_nm)
            .map(|(e, r)| 100.0 * e / r)
            .collect();
        let tip_err: Vec<f64> = t
            .tip_force_n
            .iter()
            .zip(&t.tip_force_true_n)
            .map(|(e, r)| (Vector3::from(*e) - Vector3::from(*r)).norm())
            .collect();
        let tip_true: Vec<f64> = t
            .tip_force_true_n
            .iter()
            .map(|f| Vector3::from(*f).norm())
            .collect();
        let mut low_pass = [0; 3].map(|_| {
            LowPass::new(
                hz_to_rad_s(RTOB_CUTOFF_HZ),
                t.period_s,
                Discretization::default(),
            )
        });
        let tip_lag: Vec<f64> = t
            .tip_force_true_n
            .iter()
            .map(|f| {
                let mut d = [0.0; 3];
                for ((d, lp), f) in d.iter_mut().zip(&mut low_pass).zip(f) {
                    *d = lp.update(*f) - f;
                }
                Vector3::from(d).norm()
            })
            .collect();
        let tip_lag = rms(&tip_lag, &zeros);
        let (tip_err, tip_true) = (rms(&tip_err, &zeros), rms(&tip_true, &zeros));
        let max_swing_rad = t
            .q_rad
            .iter()
            .map(|q| {
                let q0 = q.first().copied().unwrap_or(0.0);
                q.iter().map(|x| (x - q0).abs()).fold(0.0, f64::max)
            })
            .fold(0.0, f64::max);
        Self {
            rtob_error_rms_nm: err,
            rtob_target_rms_nm: target,
            rtob_error_rms_pct_rated: pct,
            tip_force_error_rms_n: tip_err,
            tip_force_true_rms_n: tip_true,
            tip_force_low_pass_rms_n: tip_lag,
            max_swing_rad,
        }
    }
}

/// Why an arm case could not run.
#[derive(Debug, thiserror::Error)]
pub enum ArmExperimentError {
    #[error("arm experiment configuration: {0}")]
    Config(String),
    #[error("arm experiment: {0}")]
    Run(String),
}

/// The hand on master joint `k` of `n`: amplitude (link rad) and frequency (Hz), slow and
/// different per joint so that every joint moves and the posture changes.
/// The 7-DOF arm's shoulder (160:1, 100 rad/s at the motor) allows 0.63 rad/s at the link:
/// its strokes are smaller.
fn hand_motion(k: usize, n: usize) -> (f64, f64) {
    let k = k as f64;
    if n <= 3 {
        (0.3 - 0.03 * k, 0.35 + 0.07 * k)
    } else {
        (0.15 - 0.01 * k, 0.3 + 0.05 * k)
    }
}

/// The shipped arm file turned into a pair file: every axis twice (`m-...` master, node
/// `k+1`; `s-...` slave, node `n+k+1`), two `[[arm]]`s on the same URDF joined by an
/// `[[arm-pair]]` (a pair per joint) with the paper's gains, 1 kHz lockstep, the
/// scenario's hand and disturbances.
fn pair_file(case: &ArmCase, urdf_path: &std::path::Path) -> Result<String, ArmExperimentError> {
    let (text, _, _) = case.arm.files();
    let bad = |e: String| ArmExperimentError::Config(e);
    let mut doc: toml::Table = text.parse().map_err(|e| bad(format!("{e}")))?;
    let daemon = doc
        .get_mut("daemon")
        .and_then(|d| d.as_table_mut())
        .ok_or_else(|| bad("no [daemon]".into()))?;
    daemon.insert("loop-rate-hz".into(), i64::from(ARM_RATE_HZ).into());
    daemon.insert("mode-at-start".into(), "hold".into());
    daemon.remove("command-socket");
    let bus = doc
        .get_mut("bus")
        .and_then(|d| d.as_table_mut())
        .ok_or_else(|| bad("no [bus]".into()))?;
    bus.insert("sim-mode".into(), "lockstep".into());
    let axes = doc
        .get("axis")
        .and_then(|a| a.as_array())
        .ok_or_else(|| bad("no [[axis]]".into()))?
        .clone();
    let arm = doc
        .get("arm")
        .and_then(|a| a.as_array())
        .and_then(|a| a.first())
        .and_then(|a| a.as_table())
        .ok_or_else(|| bad("no [[arm]]".into()))?
        .clone();
    let n = axes.len();
    let mut new_axes = Vec::with_capacity(2 * n);
    let joint_name = |a: &toml::Value| {
        let name = a.get("name").and_then(|v| v.as_str()).unwrap_or_default();
        name.split_once('-').map_or(name, |(_, j)| j).to_owned()
    };
    for (side, node0) in [("m", 1), ("s", n + 1)] {
        for (k, a) in axes.iter().enumerate() {
            let mut a = a.as_table().cloned().ok_or_else(|| bad("axis".into()))?;
            let j = joint_name(&toml::Value::Table(a.clone()));
            let ratio = a
                .get("gear-ratio")
                .and_then(|v| v.as_float())
                .ok_or_else(|| bad(format!("axis {j}: no gear-ratio")))?;
            let q0 = *case
                .arm
                .start_posture_rad()
                .get(k)
                .ok_or_else(|| bad(format!("no start posture for joint {k}")))?;
            a.insert("name".into(), format!("{side}-{j}").into());
            let observer = a
                .entry("observer")
                .or_insert_with(|| toml::Value::Table(toml::Table::new()))
                .as_table_mut()
                .ok_or_else(|| bad("axis.observer".into()))?;
            for (key, hz) in [
                ("velocity-cutoff-hz", VELOCITY_CUTOFF_HZ),
                ("dob-cutoff-hz", DOB_CUTOFF_HZ),
                ("rtob-cutoff-hz", RTOB_CUTOFF_HZ),
            ] {
                observer.insert(key.into(), hz.into());
            }
            // The RTOB's friction is the simulated joints' (the paper's "accurate values"),
            // including the width of the kinetic friction's sign.
            observer.insert(
                "friction-sign-smoothing-rad-s".into(),
                ARM_FRICTION_SMOOTHING_RAD_S.into(),
            );
            a.insert("node-id".into(), ((node0 + k) as i64).into());
            let sim = a
                .entry("sim")
                .or_insert_with(|| toml::Value::Table(toml::Table::new()))
                .as_table_mut()
                .ok_or_else(|| bad("axis.sim".into()))?;
            sim.insert("initial-theta-rad".into(), (q0 / ratio).into());
            if side == "m" {
                let (amplitude, frequency) = hand_motion(k, n);
                let hand: toml::Table = format!(
                    "amplitude-rad = {amplitude}\nfrequency-hz = {frequency}\noffset-rad = {q0}\n\
                     start-s = {HAND_START_S}\nstiffness-nm-per-rad = 20.0\ndamping-nm-s-per-rad = 3.0\n"
                )
                .parse()
                .map_err(|e| bad(format!("{e}")))?;
                sim.insert("hand".into(), hand.into());
            }
            if case.scenario == ArmScenario::Periodic {
                let phase = 0.7 * k as f64 + if side == "s" { 1.0 } else { 0.0 };
                let amplitude = case.arm.disturbance_nm();
                let d: toml::Table = format!(
                    "kind = \"periodic\"\namplitude-nm = {amplitude}\nfrequency-hz = 3.0\nphase-rad = {phase}\n"
                )
                .parse()
                .map_err(|e| bad(format!("{e}")))?;
                sim.insert("disturbance".into(), d.into());
            }
            new_axes.push(toml::Value::Table(a));
        }
    }
    // The two arms joined joint for joint, as a console's file does.
    let arm_pair: toml::Table =
        "name = \"arm\"\nmaster = \"master\"\nslave = \"slave\"\ngains = { preset = \"paper-table1\" }\n"
            .parse()
            .map_err(|e| bad(format!("{e}")))?;
    let mut arms = Vec::new();
    for (side, name) in [("m", "master"), ("s", "slave")] {
        let mut arm = arm.clone();
        arm.insert("name".into(), name.into());
        arm.insert("urdf".into(), urdf_path.display().to_string().into());
        arm.insert(
            "dob-inertia-follows-posture".into(),
            (case.model == ArmModelChoice::CoupledPostureDob).into(),
        );
        let joints = arm
            .get_mut("joints")
            .and_then(|j| j.as_array_mut())
            .ok_or_else(|| bad("arm.joints".into()))?;
        for j in joints.iter_mut() {
            let t = j.as_table_mut().ok_or_else(|| bad("arm.joints".into()))?;
            let axis = t.get("axis").and_then(|v| v.as_str()).unwrap_or_default();
            let joint = axis.split_once('-').map_or(axis, |(_, j)| j).to_owned();
            t.insert("axis".into(), format!("{side}-{joint}").into());
        }
        arms.push(toml::Value::Table(arm));
    }
    doc.insert("axis".into(), new_axes.into());
    doc.insert("arm".into(), arms.into());
    doc.insert("arm-pair".into(), vec![toml::Value::Table(arm_pair)].into());
    toml::to_string(&doc).map_err(|e| bad(format!("{e}")))
}

/// Load the case's pair file (written with the URDF into a private temporary directory).
pub fn arm_case_config(case: &ArmCase) -> Result<Config, ArmExperimentError> {
    arm_case_config_edited(case, &|text| text)
}

/// [`arm_case_config`] with the pair file's text passed through `edit` first.
pub fn arm_case_config_edited(
    case: &ArmCase,
    edit: &dyn Fn(String) -> String,
) -> Result<Config, ArmExperimentError> {
    // One directory per call: the same case may be loaded by several threads at once.
    static CALLS: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    let call = CALLS.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let (_, urdf, stem) = case.arm.files();
    let dir = std::env::temp_dir().join(format!(
        "rtobd-arm-experiment-{}-{}-{call}",
        case.name(),
        std::process::id()
    ));
    let io = |e: std::io::Error| ArmExperimentError::Config(format!("{}: {e}", dir.display()));
    std::fs::create_dir_all(&dir).map_err(io)?;
    let urdf_path = dir.join(format!("{stem}.urdf"));
    std::fs::write(&urdf_path, urdf).map_err(io)?;
    let file = dir.join("pair.toml");
    std::fs::write(&file, edit(pair_file(case, &urdf_path)?)).map_err(io)?;
    let cfg = Config::load(&file).map_err(|e| ArmExperimentError::Config(e.to_string()));
    std::fs::remove_dir_all(&dir).map_err(io)?;
    cfg
}

/// The per-joint model of the comparison: no arm coupling in the controller; each axis's
/// gravity `K*cos(r*theta + phi)` fitted to its joint's g(q) with the other joints at the
/// start posture `q0`, in the RTOB and in hold; the RTOB inertia the rotor's plus the
/// start posture's `(r^2/eta)*M_ii` (what identification there would find).
fn per_joint_parts(parts: &mut CycleParts, q0: &[JointArray]) {
    let arms = std::mem::take(&mut parts.arms);
    for (arm, q0) in arms.iter().zip(q0) {
        let mass = arm.model.mass_matrix_kg_m2(q0);
        for (k, j) in arm.joint_axes().iter().enumerate() {
            let at = |qk: f64| {
                let mut q = *q0;
                q[k] = qk;
                arm.model.gravity_torques_nm(&q)[k]
            };
            // g_k(q_k) = A cos q_k + B sin q_k = K cos(q_k + phi), K = |(A, -B)|.
            let (a, b) = (at(0.0), at(std::f64::consts::FRAC_PI_2));
            let model = GravityModel {
                amplitude_motor_nm: j.motor_torque_nm(a.hypot(b)),
                ratio: j.ratio,
                offset_rad: (-b).atan2(a) - j.zero_offset_rad,
            };
            let spec = &mut parts.axes[j.axis];
            spec.rtob_model.inertia_kg_m2 =
                j.rotor_inertia_kg_m2 + j.ratio * j.ratio / j.efficiency * mass[k][k];
            spec.rtob_model.gravity = Some(model);
            spec.hold_gravity = Some(model.in_nominal_units(
                spec.nominal.torque_constant_nm_per_a,
                spec.rtob_model.torque_constant_nm_per_a,
            ));
        }
    }
}

/// Run one case.
pub fn run_arm_case(case: &ArmCase) -> Result<ArmTrace, ArmExperimentError> {
    run_arm_case_with(case, &arm_case_config(case)?)
}

/// [`run_arm_case`] on `cfg`, the case's pair file as [`arm_case_config_edited`] loads
/// it with some keys changed.
pub fn run_arm_case_with(case: &ArmCase, cfg: &Config) -> Result<ArmTrace, ArmExperimentError> {
    let run_err = |e: String| ArmExperimentError::Run(format!("{}: {e}", case.name()));
    let mut parts = cycle_parts(cfg).map_err(|e| run_err(e.to_string()))?;
    let couplings: Vec<ArmCoupling> = parts.arms.clone();
    if couplings.len() != 2 {
        return Err(run_err(format!("{} arms, expected 2", couplings.len())));
    }
    let mut bus = sim_bus(cfg, SimBusMode::Lockstep).map_err(|e| run_err(e.to_string()))?;
    let q0: Vec<JointArray> = (0..2)
        .map(|i| {
            bus.arm(i)
                .map_or([0.0; MAX_ARM_JOINTS], |a| *a.plant().q_rad())
        })
        .collect();
    if case.model == ArmModelChoice::PerJointCosine {
        per_joint_parts(&mut parts, &q0);
    }
    let slave = &couplings[1];
    if case.scenario == ArmScenario::Contact {
        bus.arm_mut(1)
            .ok_or_else(|| run_err("no slave arm".into()))?
            .set_tip_wall(Some(contact_wall(slave, &q0[1])));
    }
    bring_up(&mut bus, &parts, cfg.bus.sdo_timeout_ns()).map_err(|e| run_err(format!("{e:?}")))?;
    let (commands, command_rx) = crossbeam_channel::bounded(16);
    let (events, _event_rx) = crossbeam_channel::bounded(100_000);
    let mut cycle: Cycle<_, NoTelemetry> = parts.build_cycle(bus, NoTelemetry, command_rx, events);
    cycle.enable_drives();
    for _ in 0..1000 {
        if cycle.all_enabled() {
            break;
        }
        cycle.run_once();
    }
    if !cycle.all_enabled() {
        return Err(run_err("the drives did not enable".into()));
    }
    let hz = f64::from(cfg.daemon.loop_rate_hz);
    commands
        .send(Command::SetMode(Mode::Hold).into())
        .map_err(|e| run_err(e.to_string()))?;
    for _ in 0..(HOLD_BEFORE_S * hz) as usize {
        cycle.run_once();
    }
    commands
        .send(Command::SetMode(Mode::Bilateral).into())
        .map_err(|e| run_err(e.to_string()))?;
    let n_axes = cfg.axes.len();
    let mut t = ArmTrace {
        period_s: 1.0 / hz,
        rtob_nm: vec![Vec::new(); n_axes],
        rtob_true_nm: vec![Vec::new(); n_axes],
        q_rad: vec![Vec::new(); n_axes],
        rated_motor_nm: cfg.axes.iter().map(|a| a.rated_torque_motor_nm()).collect(),
        axis_names: cfg.axes.iter().map(|a| a.name.clone()).collect(),
        ..Default::default()
    };
    for k in 0..(case.duration_s * hz).round() as usize {
        cycle.run_once();
        if k > 0 && cycle.mode() != Mode::Bilateral {
            let latch = cycle.latch();
            let axes: Vec<&str> = (0..n_axes)
                .filter(|a| latch.axis_mask() & (1 << a) != 0)
                .map(|a| cfg.axes[a].name.as_str())
                .collect();
            t.fault = Some((
                k as f64 / hz,
                format!("{} on {}", describe_faults(latch.flags()), axes.join(", ")),
            ));
            break;
        }
        t.t_s.push(k as f64 / hz);
        let outputs = cycle.outputs();
        for (a, (out, axis)) in outputs.iter().zip(&cfg.axes).enumerate() {
            let truth = cycle
                .bus
                .truth(a)
                .ok_or_else(|| run_err(format!("no truth for axis {a}")))?
                .plant;
            t.rtob_nm[a].push(out.estimate.rtob_nm);
            t.rtob_true_nm[a].push(truth.external_nm);
            t.q_rad[a].push(axis.gearbox.ratio * truth.theta_rad);
            t.saturated_cycles += usize::from(out.saturated);
        }
        let wrench = slave.tip_wrench(
            |a| outputs[a].estimate.theta_rad,
            |a| outputs[a].estimate.rtob_nm,
        );
        t.tip_force_invalid_cycles += usize::from(!wrench.force_valid);
        t.tip_force_n.push(wrench.force_base_n);
        let truth_force = cycle
            .bus
            .arm(1)
            .map_or([0.0; 3], |a| a.plant().tip_force_base_n());
        t.tip_force_true_n.push(truth_force);
    }
    Ok(t)
}

/// A wall across the slave tip's path: the tip's displacement when the first joint the
/// hand moves off-vertical (the shoulder, chain joint 1) turns by a third of the hand's
/// stroke; 500 N/m and 25 N*s/m (soft tissue: compliant and well damped).
fn contact_wall(slave: &ArmCoupling, q0: &JointArray) -> TipWall {
    let model = &slave.model;
    let n = model.joint_count();
    let tip0 = model.tool_pose(q0).origin_m;
    let (amplitude, _) = hand_motion(1, n);
    let mut q = *q0;
    q[1] += amplitude / 3.0;
    let d = model.tool_pose(&q).origin_m - tip0;
    let contact = tip0 + d;
    TipWall::new(
        [contact[0], contact[1], contact[2]],
        [-d[0], -d[1], -d[2]],
        500.0,
        25.0,
    )
    .expect("a displaced tip gives a normal")
}

/// The arm table: per run, the RTOB error of every joint (RMS, % of its rated motor
/// torque; masters, then slaves), the worst joint in mN*m, the tip-force error against
/// the true contact force (contact runs), and how the run ended.
pub fn arm_markdown_table(rows: &[(ArmCase, ArmTrace, ArmMetrics)]) -> String {
    let mut s = String::from(
        "| case | RTOB err RMS per joint, % rated: master / slave | worst joint (mN·m RMS, % rated) | tip force err RMS / true RMS (N) | run |\n|---|---|---|---|---|\n",
    );
    for (case, trace, m) in rows {
        let n = m.rtob_error_rms_pct_rated.len() / 2;
        let list = |v: &[f64]| {
            v.iter()
                .map(|x| format!("{x:.2}"))
                .collect::<Vec<_>>()
                .join(" ")
        };
        let run = match &trace.fault {
            Some((t, why)) => format!("**fault after {:.3} s**: {why}", t),
            None => format!("{:.1} s, swing {:.2} rad", case.duration_s, m.max_swing_rad),
        };
        let per_joint = if trace.fault.is_some() {
            "–".to_owned()
        } else {
            format!(
                "{} / {}",
                list(&m.rtob_error_rms_pct_rated[..n]),
                list(&m.rtob_error_rms_pct_rated[n..])
            )
        };
        let worst = m
            .rtob_error_rms_nm
            .iter()
            .zip(&m.rtob_error_rms_pct_rated)
            .zip(&trace.axis_names)
            .fold(None::<(f64, f64, &str)>, |w, ((e, p), name)| match w {
                Some((we, _, _)) if we >= *e => w,
                _ => Some((*e, *p, name)),
            });
        let worst = match worst {
            Some((e, p, name)) if trace.fault.is_none() => {
                format!("{:.2} ({p:.2} %, {name})", 1e3 * e)
            }
            _ => "–".to_owned(),
        };
        let tip = if case.scenario == ArmScenario::Contact && trace.fault.is_none() {
            format!(
                "{:.3} / {:.3} ({:.1} %; low-pass alone {:.1} %)",
                m.tip_force_error_rms_n,
                m.tip_force_true_rms_n,
                100.0 * m.tip_force_error_rms_n / m.tip_force_true_rms_n,
                100.0 * m.tip_force_low_pass_rms_n / m.tip_force_true_rms_n
            )
        } else {
            "–".to_owned()
        };
        s.push_str(&format!(
            "| {} | {per_joint} | {worst} | {tip} | {run} |\n",
            case.name()
        ));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_low_pass_floor_of_a_force_step_is_the_filters_own_lag() {
        // A 1 N step at the first sample: the RTOB's ZOH low-pass gives 1 - p^(k+1) at
        // sample k, so its shortfall is p^(k+1), p = exp(-2*pi*60 Hz*1 ms).
        let n = 100;
        let t = ArmTrace {
            period_s: 1e-3,
            t_s: vec![0.0; n],
            tip_force_n: vec![[1.0, 0.0, 0.0]; n],
            tip_force_true_n: vec![[1.0, 0.0, 0.0]; n],
            ..Default::default()
        };
        let m = ArmMetrics::of(&t, 0.0);
        let p = (-std::f64::consts::TAU * 60.0 * 1e-3).exp();
        let sum2: f64 = (0..n).map(|k| p.powi(2 * (k as i32 + 1))).sum();
        let want = (sum2 / n as f64).sqrt();
        assert!(
            (m.tip_force_low_pass_rms_n - want).abs() < 1e-12 * want,
            "{m:?} vs {want}"
        );
        assert_eq!(
            (m.tip_force_error_rms_n, m.tip_force_true_rms_n),
            (0.0, 1.0)
        );
    }
}
