//! Validated settings -> the library's types, so the daemon never re-derives a number.

use super::axis::AxisSettings;
use super::{BusKind, Config};
use crate::bus::SocketCanConfig;
use crate::control::{FrictionFeedforward, GravityHold};
use crate::drive::cia402::{NodeId, NodeIdBuildError};
use crate::drive::mit::MitFlavor;
use crate::drive::ProtocolKind;
use crate::drive::{AxisConfig, AxisScaling};
use crate::model::{
    FrictionParams, GravityModel, JointParams, LinkParams, MotorParams, NominalParams,
    ParameterVariation,
};
use crate::observer::{ObserverConfig, RtobModel};
use crate::sim::drive::{SimCia402Config, SimDriveConfig, SimMitConfig};
use crate::sim::{Environment, PlantConfig};
use std::f64::consts::TAU;

impl AxisSettings {
    /// The calibration procedures' soft limits: this axis's travel and torque limits.
    pub fn soft_limits(&self) -> crate::calib::SoftLimits {
        crate::calib::SoftLimits {
            position_min_rad: self.limits.position_min_rad,
            position_max_rad: self.limits.position_max_rad,
            torque_limit_nm: self.limits.torque_limit_nm,
        }
    }

    /// Cut-offs (rad/s), period and discretisation for [`crate::observer::JointEstimator`].
    pub fn observer_config(&self) -> ObserverConfig {
        ObserverConfig {
            period_s: self.period_s,
            velocity_cutoff_rad_s: self.observer.velocity_cutoff_rad_s,
            dob_cutoff_rad_s: self.observer.dob_cutoff_rad_s,
            rtob_cutoff_rad_s: self.observer.rtob_cutoff_rad_s,
            discretization: self.observer.discretization,
        }
    }

    /// What the DOB and the acceleration controller believe.
    pub fn nominal(&self) -> NominalParams {
        self.nominal
    }

    /// What the RTOB knows: the identified values.
    pub fn rtob_model(&self) -> RtobModel {
        RtobModel {
            torque_constant_nm_per_a: self.identified.torque_constant_nm_per_a,
            inertia_kg_m2: self.identified.inertia_kg_m2,
            friction: self.identified.friction,
            friction_sign_smoothing_rad_s: self.observer.friction_sign_smoothing_rad_s,
            gravity: self.identified.gravity,
        }
    }

    /// Friction feedforward from the identified friction (off without a model).
    pub fn friction_feedforward(&self) -> FrictionFeedforward {
        FrictionFeedforward {
            enabled: self.observer.friction_feedforward,
            model: self.identified.friction.unwrap_or(FrictionParams::NONE),
            sign_smoothing_rad_s: self.observer.friction_sign_smoothing_rad_s,
        }
    }

    /// "Stop anywhere" hold: the hold damping and the identified gravity (none: 0).
    pub fn gravity_hold(&self) -> GravityHold {
        GravityHold {
            damping_nm_s_per_rad: self.observer.hold_damping_nm_s_per_rad,
            gravity: self.identified.gravity.unwrap_or(GravityModel {
                amplitude_motor_nm: 0.0,
                ratio: self.gearbox.ratio,
                offset_rad: 0.0,
            }),
        }
    }

    /// The drive codec's configuration. Torques are motor side; the CiA 402 rated torque
    /// (0x6076) is the motor's, `r * rated-torque-output-nm`.
    pub fn drive_config(&self) -> AxisConfig {
        AxisConfig {
            protocol: self.protocol,
            node_id: self.node_id,
            mit_reply_id: self.mit_reply_id,
            pdo_mapping: self.pdo_mapping,
            scaling: AxisScaling {
                increments_per_rad: f64::from(self.increments_per_rev) / TAU,
                rated_torque_mnm: self.rated_torque_motor_mnm(),
                mit_limits: self.mit_limits,
            },
            torque_limit_nm: self.limits.torque_limit_nm,
            frame_kind: self.frame_kind,
        }
    }

    /// The simulated joint's true parameters: the nominal motor moved by the configured
    /// variation (eqs. 28-29), this axis's gearbox, and `[axis.sim]`'s link and friction.
    /// The motor's resistance is not simulated (the drive is current-controlled): 0.
    pub fn joint_params(&self) -> JointParams {
        let s = &self.sim;
        let kt = self.nominal.torque_constant_nm_per_a;
        let base = JointParams {
            motor: MotorParams {
                inertia_kg_m2: self.nominal.inertia_kg_m2,
                torque_constant_nm_per_a: kt,
                back_emf_v_s_per_rad: kt,
                resistance_ohm: 0.0,
                damping_nm_s_per_rad: s.motor_damping_nm_s_per_rad,
            },
            gearbox: self.gearbox,
            link: LinkParams {
                mass_shaft_kg: s.link_shaft_mass_kg,
                mass_load_kg: s.link_load_mass_kg,
                com_distance_m: s.link_com_distance_m,
                inertia_zz_kg_m2: s.link_inertia_zz_kg_m2,
                angle_offset_rad: s.link_offset_rad,
                gravity_m_s2: s.gravity_m_s2,
            },
            friction: s.friction,
            encoder_pulses_per_rev: self.increments_per_rev,
            rated_torque_output_nm: self.rated_torque_output_nm,
        };
        base.with_variation(ParameterVariation {
            delta_inertia_kg_m2: s.inertia_variation_percent / 100.0 * self.nominal.inertia_kg_m2,
            delta_torque_constant_nm_per_a: s.torque_constant_variation_percent / 100.0 * kt,
        })
    }

    /// How the simulator integrates this joint.
    pub fn plant_config(&self) -> PlantConfig {
        let s = &self.sim;
        PlantConfig {
            current_lag_s: s.current_lag_s,
            max_substep_s: s.substep_s,
            current_noise_std_a: s.current_noise_std_a,
            quantise_encoder: s.quantise_encoder,
            initial_theta_rad: s.initial_theta_rad,
            seed: s.seed,
            ..PlantConfig::new(self.joint_params())
        }
    }

    /// Disturbance, wall and hand acting on the simulated joint.
    pub fn environment(&self) -> Environment {
        self.sim.environment
    }

    /// The simulated drive of this axis: its protocol, ids and scaling as the host's
    /// codec uses them, the joint of [`Self::plant_config`] and `[axis.sim]`'s drive keys.
    /// What the in-process sim bus and `vcan-sim` both build.
    pub fn sim_drive_config(&self) -> Result<SimDriveConfig, NodeIdBuildError> {
        let d = &self.sim.drive;
        Ok(match self.protocol {
            ProtocolKind::Cia402Cst => {
                let node = NodeId::new(self.node_id)?;
                let mut c = SimCia402Config::new(node, self.plant_config());
                c.environment = self.environment();
                c.nominal = self.nominal();
                c.increments_per_rad = self.drive_config().scaling.increments_per_rad;
                c.rated_torque_mnm = self.rated_torque_motor_mnm();
                c.watchdog_timeout_us = Some(d.sync_watchdog_us);
                c.producer_heartbeat_ms = d.producer_heartbeat_ms;
                c.holding_brake = d.holding_brake;
                c.boot_time_us = d.boot_time_us;
                SimDriveConfig::Cia402(c)
            }
            ProtocolKind::MitCubeMars | ProtocolKind::MitDamiao => {
                let flavor = if self.protocol == ProtocolKind::MitDamiao {
                    MitFlavor::Damiao
                } else {
                    MitFlavor::CubeMars
                };
                let mut c = SimMitConfig::new(
                    flavor,
                    self.node_id,
                    self.mit_reply_id,
                    self.mit_limits,
                    self.plant_config(),
                );
                c.environment = self.environment();
                c.nominal = self.nominal();
                c.command_timeout_us = d.command_timeout_us;
                SimDriveConfig::Mit(c)
            }
        })
    }
}

impl Config {
    /// How to open each SocketCAN interface (in bus order), with a receive filter of
    /// every id its axes' drives answer on and, on its bus, the clutch pedal's; empty for
    /// simulated buses.
    pub fn socketcan_configs(&self) -> Vec<SocketCanConfig> {
        if self.bus.kind != BusKind::Socketcan {
            return Vec::new();
        }
        self.bus
            .interfaces
            .iter()
            .enumerate()
            .map(|(k, b)| {
                let pedal = self.clutch.pedal.filter(|_| self.clutch.pedal_bus == k);
                let mut receive_ids: Vec<u32> = self
                    .axes
                    .iter()
                    .filter(|a| a.bus == k)
                    .flat_map(super::bus_load::rx_ids)
                    .chain(pedal.map(|p| p.can_id))
                    .map(u32::from)
                    .collect();
                receive_ids.sort_unstable();
                receive_ids.dedup();
                SocketCanConfig {
                    interface: b.interface.clone(),
                    fd: b.fd,
                    receive_ids,
                    kernel_timestamps: false,
                }
            })
            .collect()
    }
}
