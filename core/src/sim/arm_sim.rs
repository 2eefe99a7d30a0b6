//! A simulated arm behind simulated drives: one [`ArmPlant`] integrates the chain, and the
//! drives of its joints keep running their own protocol state machines over *coupled*
//! plants ([`Plant::couple`](super::Plant::couple)) whose state the arm sets.
//!
//! The host of the drives (the in-process simulated bus, vcan-sim) calls [`SimArm::sync`]
//! before any drive sees a new time: the arm integrates up to that time with the currents
//! the drives make flow, the brakes they hold and the environment torques at their joints,
//! then writes each joint's angle, speed, acceleration, gravity and friction into its
//! drive's plant. Between two syncs a drive's current is constant (commands arrive as
//! frames, and the host syncs before delivering each); a drive-internal event between
//! two syncs (a watchdog trip) reaches the arm at the next sync.

use super::drive::SimDrive;
use super::{ArmJointTruth, ArmPlant, CoupledJointState};
use crate::model::arm::MAX_ARM_JOINTS;

/// RK4 substep of simulated arms, s. The stiffest part of an arm's equation is kinetic
/// friction near zero speed (slope `F_s/smoothing` against the joint's inertia at the
/// motor): with [`ARM_FRICTION_SMOOTHING_RAD_S`], the paper's motor (F_s = 11 mN*m) and
/// the smallest joint inertia of the shipped arms (2.05e-5 kg*m^2 at the motor) its time
/// constant is 3.7e-4 s, so 250 us keeps RK4 inside its stability region (h/tau = 0.68).
/// The step bounds vcan-sim's cost, which must stay well below real time even in the
/// emulated VM (10-50x slower than this host).
pub const ARM_SUBSTEP_S: f64 = 2.5e-4;

/// `tanh` width of the kinetic friction sign in simulated arms, rad/s at the motor
/// (0.0025 rad/s at the link behind an 80:1 gearbox).
pub const ARM_FRICTION_SMOOTHING_RAD_S: f64 = 0.2;

/// Why drives cannot form an arm.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum SimArmError {
    #[error("the arm has {joints} joints but {drives} drives were given")]
    JointCount { joints: usize, drives: usize },
    #[error("drive {0} does not exist")]
    NoDrive(usize),
    #[error("drive {0} has no plant to couple")]
    NoPlant(usize),
    #[error("drive {0} is already a joint of an arm")]
    AlreadyCoupled(usize),
}

/// An arm over drives `members` (chain order).
#[derive(Debug, Clone)]
pub struct SimArm {
    plant: ArmPlant,
    members: [usize; MAX_ARM_JOINTS],
    synced_us: Option<u64>,
}

impl SimArm {
    /// The arm starts at the member plants' initial angles (the ArmPlant's own initial
    /// state is replaced). Couples the members' plants.
    pub fn attach<D: SimDrive + ?Sized>(
        plant: ArmPlant,
        members: &[usize],
        drives: &mut [Box<D>],
    ) -> Result<Self, SimArmError> {
        let n = plant.config().model.joint_count();
        if members.len() != n {
            return Err(SimArmError::JointCount {
                joints: n,
                drives: members.len(),
            });
        }
        let mut theta0 = [0.0; MAX_ARM_JOINTS];
        for (k, &d) in members.iter().enumerate() {
            let p = drives
                .get(d)
                .ok_or(SimArmError::NoDrive(d))?
                .sim_plant()
                .ok_or(SimArmError::NoPlant(d))?;
            if p.is_coupled() {
                return Err(SimArmError::AlreadyCoupled(d));
            }
            theta0[k] = p.config().initial_theta_rad;
        }
        for &d in members {
            if let Some(p) = drives[d].sim_plant_mut() {
                p.couple();
            }
        }
        let mut all = [0; MAX_ARM_JOINTS];
        all[..n].copy_from_slice(members);
        let arm = Self {
            plant: ArmPlant::new(*plant.config(), &theta0),
            members: all,
            synced_us: None,
        };
        let truth = arm
            .plant
            .truth(&[0.0; MAX_ARM_JOINTS], &[0.0; MAX_ARM_JOINTS]);
        arm.write_states(drives, &truth);
        Ok(arm)
    }

    pub fn plant(&self) -> &ArmPlant {
        &self.plant
    }

    /// Put a wall in the tool tip's way, or take it away (from the next sync on).
    pub fn set_tip_wall(&mut self, wall: Option<super::TipWall>) {
        self.plant.set_tip_wall(wall);
    }

    fn members(&self) -> &[usize] {
        &self.members[..self.plant.config().model.joint_count()]
    }

    /// Bring the arm to `now_us` (bus time) and set the member plants. Earlier or equal
    /// times do nothing. Real-time safe.
    pub fn sync<D: SimDrive + ?Sized>(&mut self, now_us: u64, drives: &mut [Box<D>]) {
        let Some(last_us) = self.synced_us.replace(now_us) else {
            return;
        };
        if now_us <= last_us {
            self.synced_us = Some(last_us);
            return;
        }
        let mut current = [0.0; MAX_ARM_JOINTS];
        let mut external = [0.0; MAX_ARM_JOINTS];
        for (k, &d) in self.members.iter().enumerate().take(self.members().len()) {
            current[k] = drives[d].motor_current_a();
            if let Some(p) = drives[d].sim_plant() {
                external[k] = p.environment_nm();
                self.plant.set_locked(k, p.brake_engaged());
            }
        }
        let truth = self
            .plant
            .advance(&current, &external, (now_us - last_us) as f64 * 1e-6);
        self.write_states(drives, &truth);
    }

    fn write_states<D: SimDrive + ?Sized>(
        &self,
        drives: &mut [Box<D>],
        truth: &[ArmJointTruth; MAX_ARM_JOINTS],
    ) {
        for (k, &d) in self.members().iter().enumerate() {
            if let Some(p) = drives[d].sim_plant_mut() {
                let t = &truth[k];
                p.set_coupled_state(CoupledJointState {
                    theta_rad: t.theta_rad,
                    omega_rad_s: t.omega_rad_s,
                    accel_rad_s2: t.accel_rad_s2,
                    gravity_nm: t.gravity_nm,
                    friction_nm: t.friction_nm,
                    tip_contact_nm: t.tip_contact_nm,
                });
            }
        }
    }
}
