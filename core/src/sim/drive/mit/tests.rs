//! The host's `MitDrive` and the MIT codec against the simulated motor.

use super::*;
use crate::drive::mit::{MitCommand, MitDrive};
use crate::drive::protocol::{DriveProtocol, PowerRequest};
use crate::model::{FrictionParams, JointParams, LinkParams};
use crate::sim::Rng;

const AK: MitLimits = MitLimits::AK80_9;
const DM: MitLimits = MitLimits::DM_J4310;

fn plant() -> PlantConfig {
    let mut j = JointParams::paper_default();
    j.link = LinkParams::massless();
    j.friction = FrictionParams::NONE;
    let mut p = PlantConfig::new(j);
    p.quantise_encoder = false;
    p
}

fn cubemars() -> SimMitConfig {
    SimMitConfig::new(MitFlavor::CubeMars, 1, 0x000, AK, plant())
}

fn damiao() -> SimMitConfig {
    SimMitConfig::new(MitFlavor::Damiao, 2, 0x012, DM, plant())
}

fn special(s: MitSpecial, id: u32) -> CanFrame {
    s.to_frame(id).unwrap()
}

fn cmd(lim: &MitLimits, p: f64, v: f64, kp: f64, kd: f64, t: f64) -> MitCommand {
    let values = MitCommandValues {
        p_rad: p,
        v_rad_s: v,
        kp,
        kd,
        t_nm: t,
    };
    MitCommand::new(lim, &values).unwrap()
}

struct Rig {
    sim: SimMitDrive,
    host: MitDrive,
    now_us: u64,
    statuses: Vec<u16>,
}

impl Rig {
    fn new(cfg: SimMitConfig) -> Self {
        let host = MitDrive::new(cfg.flavor, cfg.motor_id, cfg.reply_id, cfg.limits, 10.0);
        let mut sim = SimMitDrive::new(cfg).unwrap();
        sim.advance(0, &mut FrameQueue::default());
        Self {
            sim,
            host: host.unwrap(),
            now_us: 0,
            statuses: Vec::new(),
        }
    }

    fn send(&mut self, f: CanFrame) -> Vec<CanFrame> {
        let mut q = FrameQueue::default();
        self.sim.receive(self.now_us, &f, &mut q);
        q.as_slice().to_vec()
    }

    /// One 1 kHz cycle of the host: command, reply, consume.
    fn cycle(&mut self, torque_nm: f64) {
        self.now_us += 1000;
        let c = self.host.command_frames(torque_nm).unwrap();
        for f in c.as_slice() {
            for reply in self.send(*f) {
                self.host.consume(&reply).unwrap();
                self.statuses.push(self.host.feedback().raw_status);
            }
        }
    }

    fn idle(&mut self, dt_us: u64) {
        self.now_us += dt_us;
        self.sim.advance(self.now_us, &mut FrameQueue::default());
    }
}

#[test]
fn cubemars_enter_command_reply_exact_bytes() {
    let mut r = Rig::new(cubemars());
    // At rest at 0: p (12.5 * 65535 / 25 = 32767.5 -> 0x7FFF), v 0x7FF, t 0x7FF:
    // [id 01 | 7F FF | 7F | F7 (v low nibble F, t high 7) | FF] on reply id 0x000.
    let at_rest = CanFrame::new(0x000, &[0x01, 0x7F, 0xFF, 0x7F, 0xF7, 0xFF]).unwrap();
    // Not in motor mode: commands are answered but not obeyed.
    let c3 = cmd(&AK, 0.0, 0.0, 0.0, 0.0, 3.0).to_frame(1).unwrap();
    assert_eq!(r.send(c3), vec![at_rest]);
    assert_eq!(r.sim.truth().applied_torque_nm, 0.0);
    // Enter motor mode (FF..FC): answered, still no torque (the command was reset).
    assert_eq!(
        r.send(special(MitSpecial::EnterMotorMode, 1)),
        vec![at_rest]
    );
    assert!(r.sim.motor_mode() && r.sim.truth().enabled);
    assert_eq!(r.sim.applied_output_nm(), 0.0);
    // A 3 N*m command acts at once: t code 2388 -> 2388 * 36 / 4095 - 18 N*m.
    assert_eq!(r.send(c3), vec![at_rest]);
    let t3 = 2388.0 * 36.0 / 4095.0 - 18.0;
    assert!((r.sim.applied_output_nm() - t3).abs() < 1e-12);
    // Frames for other ids or of other lengths are ignored silently.
    assert!(r.send(CanFrame::new(2, c3.data()).unwrap()).is_empty());
    assert!(r.send(CanFrame::new(1, &[0xFF; 7]).unwrap()).is_empty());
}

/// AK80-9: output = motor / 9. Constant output torque t: output angle 0.5*(t*r^2/J)*t^2,
/// the command acting from the frame that carries it.
#[test]
fn host_closed_loop_constant_torque_follows_physics() {
    let mut cfg = cubemars();
    cfg.output_rad_per_motor_rad = 1.0 / 9.0;
    let mut r = Rig::new(cfg);
    r.host.set_power(PowerRequest::Enable);
    r.cycle(0.5); // enter motor mode
    assert!(r.sim.motor_mode());
    r.cycle(0.5); // first torque command, at t0
    let t_q = cmd(&AK, 0.0, 0.0, 0.0, 0.0, 0.5).values(&AK).t_nm;
    let ratio: f64 = 1.0 / 9.0;
    let alpha = t_q * ratio * ratio / plant().joint.effective_inertia_kg_m2();
    for j in 1..=50u32 {
        r.cycle(0.5);
        let t = f64::from(j) * 1e-3;
        let fb = r.host.feedback();
        let expect = 0.5 * alpha * t * t;
        assert!(
            (fb.position_rad - expect).abs() <= 1.5 * 25.0 / 65535.0,
            "j={j}: {} vs {expect}",
            fb.position_rad
        );
        assert!((fb.velocity_rad_s - alpha * t).abs() <= 1.5 * 100.0 / 4095.0);
        assert!((fb.torque_nm - t_q).abs() <= 36.0 / 4095.0);
    }
    assert!((r.sim.truth().applied_torque_nm - t_q * ratio).abs() < 1e-12);

    // Exit motor mode: torque 0 at once, the frictionless joint coasts.
    r.host.set_power(PowerRequest::Disable);
    r.cycle(0.0);
    assert!(!r.sim.motor_mode());
    assert_eq!(r.sim.truth().applied_torque_nm, 0.0);
    let w = r.sim.truth().plant.omega_rad_s;
    r.idle(10_000);
    r.send(cmd(&AK, 0.0, 0.0, 0.0, 0.0, 2.0).to_frame(1).unwrap());
    r.idle(10_000);
    assert!((r.sim.truth().plant.omega_rad_s - w).abs() < 1e-9 * w.abs());
}

#[test]
fn command_timeout_removes_torque_exactly_and_needs_reenter() {
    let mut r = Rig::new(cubemars());
    r.host.set_power(PowerRequest::Enable);
    r.cycle(0.05);
    r.cycle(0.05);
    let started_us = r.now_us;
    r.cycle(0.05);
    let last_cmd_us = r.now_us;
    let t_q = cmd(&AK, 0.0, 0.0, 0.0, 0.0, 0.05).values(&AK).t_nm;
    for _ in 0..60 {
        r.idle(1000);
    }
    let t = r.sim.truth();
    assert!(t.watchdog_tripped && !t.enabled && !t.fault);
    assert_eq!(t.applied_torque_nm, 0.0);
    // Torque acted until 1 us past the 50 ms timeout.
    let on_s = (last_cmd_us + 50_001 - started_us) as f64 * 1e-6;
    let expect = t_q / plant().joint.effective_inertia_kg_m2() * on_s;
    assert!((t.plant.omega_rad_s - expect).abs() < 1e-9 * expect);
    // A command alone does not restart; enter does.
    r.cycle(0.05);
    assert_eq!(r.sim.applied_output_nm(), 0.0);
    r.send(special(MitSpecial::EnterMotorMode, 1));
    assert!(r.sim.motor_mode() && !r.sim.truth().watchdog_tripped);
    // ...with no stale torque until the next command.
    r.idle(1000);
    assert_eq!(r.sim.applied_output_nm(), 0.0);
}

#[test]
fn set_zero_shifts_the_reported_position() {
    let mut r = Rig::new(cubemars());
    r.host.set_power(PowerRequest::Enable);
    for _ in 0..20 {
        r.cycle(0.05);
    }
    let theta = r.sim.truth().plant.theta_rad;
    assert!(r.host.feedback().position_rad > 0.05);
    // FF..FE: the position reads 0 now (code 0x7FFF); the joint did not move.
    let reply = r.send(special(MitSpecial::SetZero, 1));
    assert_eq!(reply[0].data()[1..3], [0x7F, 0xFF]);
    r.host.consume(&reply[0]).unwrap();
    assert!(r.host.feedback().position_rad.abs() <= 25.0 / 65535.0);
    assert_eq!(r.sim.truth().plant.theta_rad, theta);
    assert_eq!(r.sim.position_rad(), 0.0);
}

#[test]
fn impedance_law_and_torque_limit() {
    let mut cfg = cubemars();
    cfg.torque_limit_nm = 1.0;
    let mut r = Rig::new(cfg);
    r.send(special(MitSpecial::EnterMotorMode, 1));
    // kp 20 * 0.5 rad = 10 N*m, limited to 1 N*m.
    r.send(cmd(&AK, 0.5, 0.0, 20.0, 0.0, 0.0).to_frame(1).unwrap());
    assert_eq!(r.sim.applied_output_nm(), 1.0);
    let c = cmd(&AK, 0.1, 0.0, 2.0, 0.5, 0.1);
    r.send(c.to_frame(1).unwrap());
    let v = c.values(&AK);
    // At rest at 0: kp*p_des + kd*v_des + t_ff, with the dequantised values.
    let expect = v.kp * v.p_rad + v.kd * v.v_rad_s + v.t_nm;
    assert!((r.sim.applied_output_nm() - expect).abs() < 1e-12);
    assert!(expect > 0.2 && expect < 0.4);
}

#[test]
fn damiao_status_timeout_clear_and_reenter() {
    let mut r = Rig::new(damiao());
    // Disabled at rest: id byte 0x02 (id 2, status 0), temperatures 30 / 35 degC.
    let off = r.send(cmd(&DM, 0.0, 0.0, 0.0, 0.0, 1.0).to_frame(2).unwrap());
    assert_eq!(off[0].id(), 0x012);
    assert_eq!(off[0].data(), &[0x02, 0x7F, 0xFF, 0x7F, 0xF7, 0xFF, 30, 35]);
    let on = r.send(special(MitSpecial::EnterMotorMode, 2));
    assert_eq!(on[0].data(), &[0x12, 0x7F, 0xFF, 0x7F, 0xF7, 0xFF, 30, 35]);
    r.host.set_power(PowerRequest::Enable);
    for _ in 0..5 {
        r.cycle(0.2);
    }
    assert!(r.sim.applied_output_nm() > 0.19);
    // The host falls silent for 60 ms: status 0xD, torque 0.
    r.idle(60_000);
    assert_eq!(r.sim.status(), DAMIAO_COMM_LOST);
    assert!(r.sim.truth().fault && r.sim.truth().watchdog_tripped);
    assert_eq!(r.sim.applied_output_nm(), 0.0);
    // The host comes back: it sees 0xD, clears (FB), sees 0, enters (FC), commands.
    r.statuses.clear();
    for _ in 0..5 {
        r.cycle(0.2);
    }
    assert_eq!(&r.statuses[..4], &[0xD, 0x0, 0x1, 0x1]);
    assert!(r.sim.motor_mode() && !r.sim.truth().watchdog_tripped);
    assert!(r.sim.applied_output_nm() > 0.19);
    // Injected over-current: status 0xA in the id byte (0xA2), no torque.
    r.sim.inject_fault(0xA);
    let f = r.send(cmd(&DM, 0.0, 0.0, 0.0, 0.0, 1.0).to_frame(2).unwrap());
    assert_eq!(f[0].data()[0], 0xA2);
    assert_eq!(r.sim.truth().applied_torque_nm, 0.0);
    // Enter is refused while the fault is latched.
    r.send(special(MitSpecial::EnterMotorMode, 2));
    assert!(!r.sim.motor_mode());
}

#[test]
fn random_frames_never_panic_or_corrupt() {
    let mut cfg = cubemars();
    cfg.torque_limit_nm = 5.0;
    let mut r = Rig::new(cfg);
    let mut rng = Rng::new(42);
    for i in 0..20_000u32 {
        let x = rng.next_u64();
        let id = if x & 3 == 0 {
            (x >> 8) as u32 & 0x7FF
        } else {
            1
        };
        let len = if x & 0x30 == 0 {
            ((x >> 16) % 9) as usize
        } else {
            8
        };
        let mut d = rng.next_u64().to_le_bytes();
        if x & 0x700 == 0 {
            d = [
                0xFF,
                0xFF,
                0xFF,
                0xFF,
                0xFF,
                0xFF,
                0xFF,
                0xFB + ((x >> 12) % 4) as u8,
            ];
        }
        r.now_us += (x >> 40) % 3000;
        let replies = r.send(CanFrame::new(id, &d[..len]).unwrap());
        assert!(replies.len() <= 1);
        if id == 1 && len == 8 {
            assert_eq!(replies.len(), 1, "frame {i}");
            assert_eq!((replies[0].id(), replies[0].len()), (0x000, 6));
        }
        let t = r.sim.truth();
        assert!(t.plant.theta_rad.is_finite() && t.applied_torque_nm.is_finite());
        assert!(t.applied_torque_nm.abs() <= 5.0);
        if !r.sim.motor_mode() {
            assert_eq!(t.applied_torque_nm, 0.0);
        }
    }
    // Still a working motor: set zero reads 0, exit stops torque.
    let z = r.send(special(MitSpecial::SetZero, 1));
    assert_eq!(z[0].data()[..3], [0x01, 0x7F, 0xFF]);
    r.send(special(MitSpecial::ExitMotorMode, 1));
    assert_eq!(r.sim.truth().applied_torque_nm, 0.0);
}

#[test]
fn config_validation() {
    let mut c = cubemars();
    c.motor_id = 0;
    assert_eq!(
        SimMitDrive::new(c).unwrap_err(),
        SimDriveConfigError::MotorIdOutOfRange(0)
    );
    let mut c = cubemars();
    c.reply_id = 0x800;
    assert_eq!(
        SimMitDrive::new(c).unwrap_err(),
        SimDriveConfigError::ReplyIdOutOfRange(0x800)
    );
    let mut c = cubemars();
    c.output_rad_per_motor_rad = 0.0;
    assert_eq!(
        SimMitDrive::new(c).unwrap_err(),
        SimDriveConfigError::BadGearRatio
    );
    let mut c = cubemars();
    c.torque_limit_nm = f64::INFINITY;
    assert_eq!(
        SimMitDrive::new(c).unwrap_err(),
        SimDriveConfigError::BadTorqueLimit
    );
    let mut c = cubemars();
    c.control_period_us = 0;
    assert_eq!(
        SimMitDrive::new(c).unwrap_err(),
        SimDriveConfigError::ZeroStep
    );
    let mut c = cubemars();
    c.limits.t_max = c.limits.t_min;
    assert!(matches!(
        SimMitDrive::new(c),
        Err(SimDriveConfigError::MitLimits(_))
    ));
}

#[test]
fn damiao_answers_fd_with_fd_and_cubemars_ignores_fd() {
    use crate::drive::FrameKind;
    let mut r = Rig::new(damiao());
    // At rest, disabled (status 0), motor 2: [02 | 7F FF | 7F | F7 | FF | 30 35 degC],
    // the DM-J4310 mid codes p 0x7FFF, v 0x7FF, t 0x7FF.
    let classic = CanFrame::new(0x012, &[0x02, 0x7F, 0xFF, 0x7F, 0xF7, 0xFF, 30, 35]).unwrap();
    let exit = special(MitSpecial::ExitMotorMode, 2);
    assert_eq!(r.send(exit), vec![classic]);
    let fd = exit.with_kind(FrameKind::Fd { brs: true }).unwrap();
    let reply = r.send(fd);
    assert_eq!(reply.len(), 1);
    assert_eq!(reply[0].to_string(), "012##1027FFF7FF7FF1E23");
    assert_eq!(reply[0].with_kind(FrameKind::Classic), Ok(classic));
    let nobrs = exit.with_kind(FrameKind::Fd { brs: false }).unwrap();
    assert_eq!(r.send(nobrs)[0].kind(), FrameKind::Fd { brs: false });
    // The host axis over FD with BRS against it: enable, then torque, all replies FD.
    let mut r = Rig::new(damiao());
    r.host = r.host.with_frame_kind(FrameKind::Fd { brs: true });
    r.host.set_power(PowerRequest::Enable);
    for _ in 0..3 {
        r.cycle(1.0);
    }
    assert_eq!(r.statuses, [1, 1, 1]);
    assert!(r.sim.motor_mode());
    // CubeMars: FD frames are not for it.
    let mut c = Rig::new(cubemars());
    let enter = special(MitSpecial::EnterMotorMode, 1)
        .with_kind(FrameKind::Fd { brs: true })
        .unwrap();
    assert!(c.send(enter).is_empty());
    assert!(!c.sim.motor_mode());
}
