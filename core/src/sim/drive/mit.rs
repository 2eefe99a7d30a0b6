//! [`SimMitDrive`]: an MIT-mode motor (CubeMars AK, or Damiao DM) in front of a
//! [`Plant`]. Every 8-byte frame to its CAN id is answered with one reply on the reply
//! ("master") id: CubeMars 6 bytes `[id, p, v, t]`, Damiao 8 bytes `[id | status << 4,
//! p, v, t, T_mos, T_rotor]`, quantised with the motor's [`MitLimits`].
//!
//! In motor mode the motor's own loop evaluates, every `control_period_us`,
//! `t = kp*(p_des - p) + kd*(v_des - v) + t_ff` (output side, limited to the torque range),
//! and drives the plant with `current = t * r / K_t` (`r` = output rad per motor rad).
//! Special frames: FC enter motor mode (the command resets to zero: no stale torque), FD
//! exit, FE set zero (the reported position becomes 0), FB clear error (Damiao).
//!
//! Command timeout: in motor mode, no command for more than `command_timeout_us` exits
//! motor mode (torque 0, `watchdog_tripped`); a Damiao then reports status 0xD
//! ("communication lost") until FB. Either flavour needs FC again to apply torque.
//!
//! Frame format: a Damiao motor answers in the format of the command (classic, or CAN FD
//! with the command's BRS flag); a CubeMars motor (CAN 2.0 only) ignores FD frames.
//!
//! Power-on is the first call; the plant's clock starts at that bus time.

#[cfg(test)]
mod tests;

use super::{DriveTruth, FrameQueue, SimDrive, SimDriveConfigError};
use crate::drive::mit::MitFrame::{Command, Special};
use crate::drive::mit::MitState;
use crate::drive::mit::{MitCommandValues, MitFlavor, MitFrame, MitLimits, MitReply, MitSpecial};
use crate::drive::CanFrame;
use crate::model::NominalParams;
use crate::sim::{Environment, Plant, PlantConfig, Truth};

/// Damiao status nibble "communication lost" (command timeout).
pub const DAMIAO_COMM_LOST: u8 = 0xD;

/// How a [`SimMitDrive`] is built. Start from [`Self::new`] and change what differs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimMitConfig {
    pub flavor: MitFlavor,
    /// Command CAN id, 1..=127.
    pub motor_id: u8,
    /// CAN id of the replies ("master id"), 0..=0x7FF.
    pub reply_id: u16,
    /// Ranges of the wire fields, output side.
    pub limits: MitLimits,
    /// Largest output torque magnitude the motor applies, N*m (within the t range).
    pub torque_limit_nm: f64,
    /// Output rad per plant (motor) rad: 1 for direct drive, 1/9 for an AK80-9's gearbox.
    pub output_rad_per_motor_rad: f64,
    pub plant: PlantConfig,
    pub environment: Environment,
    pub nominal: NominalParams,
    /// Motor-mode command timeout, us; 0 = none.
    pub command_timeout_us: u64,
    /// Period of the motor's impedance loop, us (one plant call each).
    pub control_period_us: u64,
    /// Damiao reply bytes 6 / 7: MOS and rotor temperature, degC.
    pub temperatures_c: [u8; 2],
}

impl SimMitConfig {
    /// Direct drive, no extra torque limit, 50 ms timeout, 10 kHz loop, 30 / 35 degC,
    /// nominal = true motor parameters.
    pub fn new(
        flavor: MitFlavor,
        motor_id: u8,
        reply_id: u16,
        limits: MitLimits,
        plant: PlantConfig,
    ) -> Self {
        let m = plant.joint.motor;
        Self {
            flavor,
            motor_id,
            reply_id,
            limits,
            torque_limit_nm: limits.t_min.abs().max(limits.t_max.abs()),
            output_rad_per_motor_rad: 1.0,
            plant,
            environment: Environment::default(),
            nominal: NominalParams {
                inertia_kg_m2: m.inertia_kg_m2,
                torque_constant_nm_per_a: m.torque_constant_nm_per_a,
            },
            command_timeout_us: 50_000,
            control_period_us: 100,
            temperatures_c: [30, 35],
        }
    }
}

const ZERO_COMMAND: MitCommandValues = MitCommandValues {
    p_rad: 0.0,
    v_rad_s: 0.0,
    kp: 0.0,
    kd: 0.0,
    t_nm: 0.0,
};

/// A simulated MIT-mode motor. See the module documentation.
#[derive(Debug, Clone)]
pub struct SimMitDrive {
    cfg: SimMitConfig,
    plant: Plant,
    truth: Truth,
    booted: bool,
    now_us: u64,
    motor_mode: bool,
    command: MitCommandValues,
    last_command_us: u64,
    /// Output-side angle that reads as 0, rad.
    zero_rad: f64,
    /// Latched fault status nibble (Damiao meaning; CubeMars just stops).
    fault: Option<u8>,
    timed_out: bool,
    /// Output-side torque of the last loop evaluation, N*m.
    applied_output_nm: f64,
}

impl SimMitDrive {
    /// Validate `cfg` and build the motor (powered off until the first call).
    pub fn new(cfg: SimMitConfig) -> Result<Self, SimDriveConfigError> {
        if !(1..=127).contains(&cfg.motor_id) {
            return Err(SimDriveConfigError::MotorIdOutOfRange(cfg.motor_id));
        }
        if cfg.reply_id > 0x7FF {
            return Err(SimDriveConfigError::ReplyIdOutOfRange(cfg.reply_id));
        }
        cfg.limits.check().map_err(SimDriveConfigError::MitLimits)?;
        if !(cfg.torque_limit_nm.is_finite() && cfg.torque_limit_nm > 0.0) {
            return Err(SimDriveConfigError::BadTorqueLimit);
        }
        let r = cfg.output_rad_per_motor_rad;
        if !(r.is_finite() && r > 0.0) {
            return Err(SimDriveConfigError::BadGearRatio);
        }
        let (kt, kt_drive) = (
            cfg.plant.joint.motor.torque_constant_nm_per_a,
            cfg.nominal.torque_constant_nm_per_a,
        );
        if !(kt.is_finite() && kt > 0.0 && kt_drive.is_finite() && kt_drive > 0.0) {
            return Err(SimDriveConfigError::BadTorqueConstant);
        }
        if cfg.control_period_us == 0 {
            return Err(SimDriveConfigError::ZeroStep);
        }
        let mut plant = Plant::new(cfg.plant);
        let truth = plant.advance(0.0, 0.0, &cfg.environment, &cfg.nominal);
        Ok(Self {
            cfg,
            plant,
            truth,
            booted: false,
            now_us: 0,
            motor_mode: false,
            command: ZERO_COMMAND,
            last_command_us: 0,
            zero_rad: 0.0,
            fault: None,
            timed_out: false,
            applied_output_nm: 0.0,
        })
    }

    /// `true` in motor mode (torque follows the commands).
    pub fn motor_mode(&self) -> bool {
        self.motor_mode
    }

    /// Reported position (output side, after set zero), rad.
    pub fn position_rad(&self) -> f64 {
        self.plant.encoder_rad() * self.cfg.output_rad_per_motor_rad - self.zero_rad
    }

    /// Output-side torque the motor applies now, N*m.
    pub fn applied_output_nm(&self) -> f64 {
        self.applied_output_nm
    }

    /// Damiao status nibble: 0 disabled, 1 enabled, else the latched fault.
    pub fn status(&self) -> u8 {
        match (self.fault, self.motor_mode) {
            (Some(s), _) => s,
            (None, true) => 1,
            (None, false) => 0,
        }
    }

    /// Latch a fault (a Damiao status nibble, e.g. 0xA over-current; 0 / 1 are not
    /// faults and are ignored): motor mode ends, torque 0, FB clears it.
    pub fn inject_fault(&mut self, status: u8) {
        let s = status & 0x0F;
        if s > 1 {
            self.fault = Some(s);
            self.leave_motor_mode();
        }
    }

    /// The plant.
    pub fn plant(&self) -> &Plant {
        &self.plant
    }

    /// Change the environment, from the current time on.
    pub fn set_environment(&mut self, env: Environment) {
        self.cfg.environment = env;
    }

    fn leave_motor_mode(&mut self) {
        self.motor_mode = false;
        self.command = ZERO_COMMAND;
        self.applied_output_nm = 0.0;
    }

    fn velocity_rad_s(&self) -> f64 {
        self.truth.omega_rad_s * self.cfg.output_rad_per_motor_rad
    }

    /// The impedance law at the current state, limited; 0 outside motor mode.
    fn law_output_nm(&self) -> f64 {
        if !self.motor_mode {
            return 0.0;
        }
        let c = &self.command;
        let t = c.kp * (c.p_rad - self.position_rad())
            + c.kd * (c.v_rad_s - self.velocity_rad_s())
            + c.t_nm;
        let l = &self.cfg.limits;
        let lo = l.t_min.max(-self.cfg.torque_limit_nm);
        let hi = l.t_max.min(self.cfg.torque_limit_nm);
        if t.is_nan() {
            0.0
        } else {
            t.max(lo).min(hi)
        }
    }

    fn step_to(&mut self, now_us: u64) {
        if !self.booted {
            self.booted = true;
            self.now_us = now_us;
            self.last_command_us = now_us;
        }
        let timeout = self.cfg.command_timeout_us;
        while self.now_us < now_us {
            let mut target = now_us.min(self.now_us.saturating_add(self.cfg.control_period_us));
            let deadline = self
                .last_command_us
                .saturating_add(timeout)
                .saturating_add(1);
            if self.motor_mode && timeout > 0 && deadline > self.now_us && deadline < target {
                target = deadline;
            }
            self.applied_output_nm = self.law_output_nm();
            let motor_nm = self.applied_output_nm * self.cfg.output_rad_per_motor_rad;
            // Torque to current with the K_t the motor's firmware believes (nominal).
            let current_a = motor_nm / self.cfg.nominal.torque_constant_nm_per_a;
            self.truth = self.plant.advance(
                current_a,
                (target - self.now_us) as f64 * 1e-6,
                &self.cfg.environment,
                &self.cfg.nominal,
            );
            self.now_us = target;
            if self.motor_mode
                && timeout > 0
                && target.saturating_sub(self.last_command_us) > timeout
            {
                self.timed_out = true;
                if self.cfg.flavor == MitFlavor::Damiao {
                    self.fault = Some(DAMIAO_COMM_LOST);
                }
                self.leave_motor_mode();
            }
        }
    }

    fn on_frame(&mut self, frame: &MitFrame) {
        let damiao = self.cfg.flavor == MitFlavor::Damiao;
        match *frame {
            Special(MitSpecial::EnterMotorMode) if self.fault.is_none() => {
                self.motor_mode = true;
                self.timed_out = false;
                self.command = ZERO_COMMAND;
                self.last_command_us = self.now_us;
            }
            Special(MitSpecial::ExitMotorMode) => self.leave_motor_mode(),
            Special(MitSpecial::SetZero) => {
                self.zero_rad = self.plant.encoder_rad() * self.cfg.output_rad_per_motor_rad;
            }
            Special(MitSpecial::ClearError) if damiao => {
                self.fault = None;
                self.timed_out = false;
            }
            Command(c) if self.motor_mode => {
                self.command = c.values(&self.cfg.limits);
                self.last_command_us = self.now_us;
                self.applied_output_nm = self.law_output_nm();
            }
            _ => {}
        }
    }

    fn reply(&self) -> Option<CanFrame> {
        let r = self.cfg.output_rad_per_motor_rad;
        let kt = self.cfg.nominal.torque_constant_nm_per_a;
        let state = MitState {
            position_rad: self.position_rad(),
            velocity_rad_s: self.velocity_rad_s(),
            // Measured: the current that flowed, as output torque.
            torque_nm: kt * self.truth.current_a / r,
        };
        let (id_byte, extra) = match self.cfg.flavor {
            MitFlavor::CubeMars => (self.cfg.motor_id, None),
            MitFlavor::Damiao => (
                (self.cfg.motor_id & 0x0F) | (self.status() << 4),
                Some(self.cfg.temperatures_c),
            ),
        };
        MitReply::saturating(&self.cfg.limits, id_byte, &state, extra)
            .ok()?
            .to_frame(u32::from(self.cfg.reply_id))
            .ok()
    }
}

impl SimDrive for SimMitDrive {
    fn sim_plant(&self) -> Option<&Plant> {
        Some(&self.plant)
    }

    fn sim_plant_mut(&mut self) -> Option<&mut Plant> {
        Some(&mut self.plant)
    }

    fn motor_current_a(&self) -> f64 {
        self.law_output_nm() * self.cfg.output_rad_per_motor_rad
            / self.cfg.nominal.torque_constant_nm_per_a
    }

    /// Damiao reports the fault in its status nibble (over-current 0x2310 maps to 0x8
    /// "over-current"); a CubeMars motor has no fault report, so it just stops.
    fn inject_fault(&mut self, error_code: u16, _out: &mut FrameQueue) {
        let nibble = if error_code >> 12 == 0x2 { 0x8 } else { 0xE };
        SimMitDrive::inject_fault(self, nibble);
    }

    /// Frames to the motor id of 8 bytes are obeyed and answered in the command's format
    /// (a Damiao motor configured for CAN FD answers an FD frame with an FD frame, with
    /// the command's BRS flag); others are ignored, FD frames to a CubeMars motor too
    /// (CAN 2.0 only).
    fn receive(&mut self, now_us: u64, frame: &CanFrame, out: &mut FrameQueue) {
        self.step_to(now_us);
        if frame.id() != u32::from(self.cfg.motor_id) {
            return;
        }
        if frame.is_fd() && self.cfg.flavor == MitFlavor::CubeMars {
            return;
        }
        let Ok(f) = MitFrame::from_frame(frame) else {
            return;
        };
        self.on_frame(&f);
        if let Some(reply) = self.reply() {
            out.push(reply.short_as(frame.kind()));
        }
    }

    fn advance(&mut self, now_us: u64, _out: &mut FrameQueue) {
        self.step_to(now_us);
    }

    fn truth(&self) -> DriveTruth {
        DriveTruth {
            plant: self.truth,
            // Motor side, like the plant.
            applied_torque_nm: self.applied_output_nm * self.cfg.output_rad_per_motor_rad,
            enabled: self.motor_mode,
            fault: self.fault.is_some(),
            watchdog_tripped: self.timed_out,
        }
    }
}
