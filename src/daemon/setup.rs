//! From a validated configuration to the real-time cycle's parts (configuration time:
//! allocates, may fail with a message naming the axis).

use crate::bus::BusSet;
use crate::bus::SimBus;
use crate::config::{BusKind, Config, StartMode, StopMode};
use crate::control::{ArmCoupling, ArmJointAxis};
use crate::drive::cia402::startup::{CstStartupConfig, HostLossReaction};
use crate::drive::cia402::NodeId;
use crate::drive::{AnyDrive, ProtocolKind};
use crate::model::arm::MAX_ARM_JOINTS;
use crate::rt::{
    AxisLimits, AxisSpec, CommandRequest, Controller, Cycle, CycleConfig, Event, HandOff, Mode,
    PairSpec, StopSpec, Telemetry,
};
use crate::sim::drive::{SimDrive, SimDriveConfig};
use crate::sim::{
    ArmMotor, ArmPlant, ArmPlantConfig, SimArm, SimBusMode, ARM_FRICTION_SMOOTHING_RAD_S,
    ARM_SUBSTEP_S,
};
use crossbeam_channel::{Receiver, Sender};

/// The host's own CANopen node id (its heartbeat producer; the drives consume it).
pub const HOST_NODE_ID: u8 = 127;
/// Rate at which entering bilateral mode removes the master/slave offset, motor rad/s.
pub const ALIGN_RATE_RAD_S: f64 = 20.0;
/// Length of the safe stop before the drives are disabled, s.
pub const STOP_DURATION_S: f64 = 0.2;
/// Cycles a mode change blends over, as a time, s.
pub const BLEND_S: f64 = 0.05;

/// Everything the cycle needs, built from a config.
pub struct CycleParts {
    pub axes: Vec<AxisSpec>,
    pub pairs: Vec<PairSpec>,
    pub stop: StopSpec,
    pub blend_cycles: u32,
    pub cycle: CycleConfig,
    pub drives: Vec<(AnyDrive, AxisLimits)>,
    /// The bus of each axis, and of the clutch pedal.
    pub axis_bus: Vec<usize>,
    pub pedal_bus: usize,
    /// Start-up plans of the CiA 402 axes, each with its bus.
    pub cia402_startup: Vec<(usize, CstStartupConfig)>,
    pub start_mode: Mode,
    /// Arms whose g(q) replaces their axes' gravity models.
    pub arms: Vec<ArmCoupling>,
}

impl CycleParts {
    /// The real-time cycle over `bus` (allocates: configuration time). The drives start
    /// disabled; `commands` and `events` are the cycle's ends of its channels.
    pub fn build_cycle<B: BusSet, T: Telemetry>(
        &self,
        bus: B,
        telemetry: T,
        commands: Receiver<CommandRequest>,
        events: Sender<Event>,
    ) -> Cycle<B, T> {
        let controller = Controller::new(&self.axes, &self.pairs, self.stop, self.blend_cycles)
            .with_arms(&self.arms);
        Cycle::new(
            bus,
            telemetry,
            self.cycle,
            self.drives.clone(),
            controller,
            commands,
            events,
        )
        .on_buses(&self.axis_bus, self.pedal_bus)
    }
}

/// Why the parts could not be built (the config validated, but a drive refused it).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{0}")]
pub struct SetupError(pub String);

/// Build the cycle's parts.
pub fn cycle_parts(cfg: &Config) -> Result<CycleParts, SetupError> {
    let loop_hz = f64::from(cfg.daemon.loop_rate_hz);
    let mut axes = Vec::new();
    let mut drives = Vec::new();
    let mut cia402_startup = Vec::new();
    for a in &cfg.axes {
        let rtob = a.rtob_model();
        // Hold commands torque in nominal-K_t units (the drive converts with K_tn); the
        // identified gravity is in true N*m when K_t was identified: rescale.
        let hold_gravity = a.identified.gravity.map(|g| {
            g.in_nominal_units(
                a.nominal.torque_constant_nm_per_a,
                rtob.torque_constant_nm_per_a,
            )
        });
        axes.push(AxisSpec {
            observer: a.observer_config(),
            nominal: a.nominal(),
            rtob_model: rtob,
            friction_feedforward: a.friction_feedforward(),
            hold_gravity,
            hold_damping_nm_s_per_rad: a.observer.hold_damping_nm_s_per_rad,
            current_limit_a: a.limits.current_limit_a,
            identify_kv_per_s: 200.0,
            identify_accel_limit_rad_s2: 2000.0,
        });
        let drive = AnyDrive::from_config(&a.drive_config())
            .map_err(|e| SetupError(format!("axis `{}`: {e:?}", a.name)))?;
        drives.push((drive, a.limits));
        if a.protocol == ProtocolKind::Cia402Cst {
            cia402_startup.push((
                a.bus,
                CstStartupConfig {
                    node: NodeId::new(a.node_id)
                        .map_err(|e| SetupError(format!("axis `{}`: {e:?}", a.name)))?,
                    producer_heartbeat_ms: (cfg.safety.heartbeat_timeout_ms / 3).max(1),
                    host_node: NodeId::new(HOST_NODE_ID).expect("constant in range"),
                    host_heartbeat_timeout_ms: cfg.safety.drive_watchdog_ms,
                    host_loss_reaction: HostLossReaction::FaultSignal,
                    cycle_period_us: (1e6 / loop_hz).round() as u32,
                    rpdo_timeout_ms: cfg.safety.drive_watchdog_ms,
                    disable_unused_pdos: true,
                    boot_timeout_ms: cfg.bus.boot_timeout_ms,
                    pdo_mapping: a.pdo_mapping,
                },
            ));
        }
    }
    let pairs = cfg
        .pairs
        .iter()
        .map(|p| PairSpec {
            master: p.master,
            slave: p.slave,
            gains: p.bilateral_gains(),
            align_rate_rad_s: ALIGN_RATE_RAD_S,
            hand_off: p.hand_off.map(|h| HandOff {
                release_torque_nm: h.torque_nm,
                release_cycles: (h.after_s * loop_hz).ceil().max(1.0) as u32,
                grip_torque_nm: h.grip_torque_nm,
            }),
        })
        .collect();
    let damping = match cfg.safety.stop_mode {
        StopMode::ZeroTorque => 0.0,
        StopMode::Damping => cfg.safety.stop_damping_nm_s_per_rad.unwrap_or(1e-3),
    };
    let status_every = (loop_hz / cfg.ipc.status_rate_hz).round().max(1.0) as u64;
    let arms = arm_couplings(cfg)?;
    Ok(CycleParts {
        axes,
        pairs,
        stop: StopSpec {
            damping_nm_s_per_rad: damping,
            stop_cycles: (STOP_DURATION_S * loop_hz) as u32,
        },
        blend_cycles: (BLEND_S * loop_hz) as u32,
        cycle: CycleConfig {
            period_ns: cfg.daemon.period_ns(),
            receive_window_ns: cfg.daemon.receive_deadline_ns(),
            host_node: HOST_NODE_ID,
            host_heartbeat_period_ns: u64::from(cfg.safety.host_heartbeat_ms) * 1_000_000,
            drive_heartbeat_timeout_ns: u64::from(cfg.safety.heartbeat_timeout_ms) * 1_000_000,
            status_every,
            overrun_storm: cfg.safety.overrun_storm_cycles,
            drive_clock: cfg.bus.drive_clock,
            clutch_pedal: cfg.clutch.pedal,
        },
        drives,
        axis_bus: cfg.axes.iter().map(|a| a.bus).collect(),
        pedal_bus: cfg.clutch.pedal_bus,
        cia402_startup,
        start_mode: match cfg.daemon.mode_at_start {
            StartMode::Idle => Mode::Idle,
            StartMode::Hold => Mode::Hold,
            StartMode::Bilateral => Mode::Bilateral,
        },
        arms,
    })
}

/// Each `[[arm]]` as the controller uses it (its URDF must have been read: configurations
/// loaded from a file).
pub fn arm_couplings(cfg: &Config) -> Result<Vec<ArmCoupling>, SetupError> {
    cfg.arms
        .iter()
        .map(|arm| {
            let loaded = arm.loaded.as_ref().ok_or_else(|| {
                SetupError(format!(
                    "arm `{}`: its URDF {} was not read (load the configuration from its file)",
                    arm.name,
                    arm.urdf.display()
                ))
            })?;
            let joints: Vec<ArmJointAxis> = arm
                .joints
                .iter()
                .map(|j| {
                    let axis = &cfg.axes[j.axis];
                    ArmJointAxis {
                        axis: j.axis,
                        ratio: axis.gearbox.ratio,
                        efficiency: axis.gearbox.efficiency,
                        zero_offset_rad: j.zero_offset_rad,
                        rotor_inertia_kg_m2: j.rotor_inertia_kg_m2.unwrap_or(0.0),
                    }
                })
                .collect();
            ArmCoupling::new(loaded.urdf.model, &joints)
                .map(|c| {
                    c.with_rtob_dynamics(arm.rtob_dynamics)
                        .with_dob_inertia_following_posture(arm.dob_inertia_follows_posture)
                })
                .ok_or_else(|| {
                    SetupError(format!("arm `{}`: joints and URDF chain differ", arm.name))
                })
        })
        .collect()
}

/// The simulated drives of a `bus.kind = "sim"` configuration, one per axis.
pub fn sim_drives(cfg: &Config) -> Result<Vec<Box<dyn SimDrive + Send>>, SetupError> {
    if cfg.bus.kind != BusKind::Sim {
        return Ok(Vec::new());
    }
    simulated_axes(cfg)?
        .into_iter()
        .zip(&cfg.axes)
        .map(|(d, a)| {
            d.build()
                .map_err(|e| SetupError(format!("axis `{}` simulation: {e}", a.name)))
        })
        .collect()
}

/// The simulated buses of a `bus.kind = "sim"` configuration: its drives, each on its
/// axis's bus, with every `[[arm]]`'s joints coupled through the arm's dynamics.
pub fn sim_bus(cfg: &Config, mode: SimBusMode) -> Result<SimBus, SetupError> {
    let mut drives = sim_drives(cfg)?;
    let arms = simulated_arms(cfg, &mut drives)?;
    let drive_bus: Vec<usize> = cfg.axes.iter().map(|a| a.bus).collect();
    Ok(match mode {
        SimBusMode::Paced => SimBus::paced(cfg.daemon.period_ns(), drives),
        mode => SimBus::new(mode, drives),
    }
    .on_buses(cfg.bus.interfaces.len(), &drive_bus)
    .with_arms(arms))
}

/// Every `[[arm]]` simulated over `drives` (one per axis, in the configuration's order):
/// the URDF's chain with each joint's true motor, gearbox and friction from its axis's
/// simulated drive (`[axis.sim]`); the drives' plants are coupled to it.
pub fn simulated_arms(
    cfg: &Config,
    drives: &mut [Box<dyn SimDrive + Send>],
) -> Result<Vec<SimArm>, SetupError> {
    let mut arms = Vec::with_capacity(cfg.arms.len());
    for (arm, coupling) in cfg.arms.iter().zip(arm_couplings(cfg)?) {
        let mut motors = [ArmMotor {
            motor: crate::model::MotorParams::paper_default(),
            friction: crate::model::FrictionParams::NONE,
            ratio: 1.0,
            efficiency: 1.0,
            zero_offset_rad: 0.0,
        }; MAX_ARM_JOINTS];
        let mut members = Vec::with_capacity(arm.joints.len());
        for (k, j) in coupling.joint_axes().iter().enumerate() {
            let plant = drives
                .get(j.axis)
                .and_then(|d| d.sim_plant())
                .ok_or_else(|| {
                    SetupError(format!(
                        "arm `{}`: axis {} has no simulated joint",
                        arm.name, j.axis
                    ))
                })?;
            let joint = plant.config().joint;
            motors[k] = ArmMotor {
                motor: joint.motor,
                friction: joint.friction,
                ratio: joint.gearbox.ratio,
                efficiency: joint.gearbox.efficiency,
                zero_offset_rad: j.zero_offset_rad,
            };
            members.push(j.axis);
        }
        let plant = ArmPlant::new(
            ArmPlantConfig {
                model: coupling.model,
                motors,
                max_substep_s: ARM_SUBSTEP_S,
                friction_smoothing_rad_s: ARM_FRICTION_SMOOTHING_RAD_S,
            },
            &[0.0; MAX_ARM_JOINTS],
        );
        arms.push(
            SimArm::attach(plant, &members, drives)
                .map_err(|e| SetupError(format!("arm `{}` simulation: {e}", arm.name)))?,
        );
    }
    Ok(arms)
}

/// Every axis's simulated drive, whatever the bus kind: what `vcan-sim` puts on a
/// SocketCAN interface for a hardware configuration.
pub fn simulated_axes(cfg: &Config) -> Result<Vec<SimDriveConfig>, SetupError> {
    cfg.axes
        .iter()
        .map(|a| {
            a.sim_drive_config()
                .map_err(|e| SetupError(format!("axis `{}`: {e}", a.name)))
        })
        .collect()
}
