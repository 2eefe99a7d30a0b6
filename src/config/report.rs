//! The derived numbers `rtobd check-config FILE` prints: what the file *means* at this
//! loop rate, so a reviewer sees g*T and the real (discrete) bandwidth, not just the Hz
//! that were typed.

use super::check::num;
use super::{BusKind, Config, GainsSource};
use crate::bus::{BusLoad, FrameFormat};
use crate::control::SideGains;
use crate::filter::{Discretization, FirstOrderCoeffs};
use crate::units::{nyquist_rad_s, rad_s_to_hz};
use std::fmt::Write;

/// One cut-off: Hz, rad/s, g*T and the discrete effective bandwidth `(1 - pole)/T`.
fn cutoff_line(label: &str, g_rad_s: f64, period_s: f64, method: Discretization) -> String {
    let eff =
        FirstOrderCoeffs::low_pass(g_rad_s, period_s, method).equivalent_bandwidth_rad_s(period_s);
    format!(
        "  {label:<9} {} Hz = {} rad/s, g*T = {}, effective {} Hz = {} rad/s",
        num(rad_s_to_hz(g_rad_s)),
        num(g_rad_s),
        num(g_rad_s * period_s),
        num(rad_s_to_hz(eff)),
        num(eff)
    )
}

fn side(s: &SideGains) -> String {
    format!(
        "kp {} 1/s^2, kd {} 1/s, kf {}",
        num(s.kp_per_s2),
        num(s.kd_per_s),
        num(s.kf)
    )
}

/// Human-readable summary of a validated configuration.
pub fn report(c: &Config) -> String {
    let mut out = String::new();
    let d = &c.daemon;
    let t = d.period_s();
    let _ = writeln!(
        out,
        "loop: {} Hz, period {} us, receive deadline {} us, Nyquist {} Hz",
        d.loop_rate_hz,
        num(t * 1e6),
        num(d.receive_deadline_ns() as f64 / 1e3),
        num(rad_s_to_hz(nyquist_rad_s(t)))
    );
    let kind = match c.bus.kind {
        BusKind::Sim => "sim",
        BusKind::Socketcan => "socketcan",
    };
    for (k, (bus, l)) in c.bus.interfaces.iter().zip(&c.bus_load).enumerate() {
        let fd = match (bus.fd, bus.bit_rate_switch) {
            (false, _) => String::new(),
            (true, true) => format!(
                " (CAN FD, data phase {} bit/s with bit-rate switch)",
                bus.data_phase_bitrate_bps()
            ),
            (true, false) => " (CAN FD without bit-rate switch)".to_owned(),
        };
        let axes: Vec<_> = c.axes.iter().filter(|a| a.bus == k).cloned().collect();
        let (label, count) = if c.bus.interfaces.len() > 1 {
            (
                format!("bus[{k}] {:?}", bus.name),
                format!(", {} axes", axes.len()),
            )
        } else {
            ("bus".to_owned(), String::new())
        };
        let _ = writeln!(
            out,
            "{label}: {kind} {} at {} bit/s{fd}{count}, load {} % ({} of {} worst-case bits per cycle{}; warn above {} %)",
            bus.interface,
            bus.bitrate_bps,
            num(l.utilisation * 100.0),
            l.bits_per_cycle,
            num(l.capacity_bits_per_cycle),
            l.fd_description(),
            num(bus.bus_load_warn_fraction * 100.0)
        );
        // The load's two shares: classic frames and CAN FD frames.
        let (fd_frames, classic): (Vec<_>, Vec<_>) = super::cycle_frames(&axes)
            .into_iter()
            .partition(|(f, _)| matches!(f, FrameFormat::FdStandard { .. }));
        let share = |frames: &[(FrameFormat, u8)]| {
            BusLoad::of(
                frames,
                f64::from(bus.bitrate_bps),
                f64::from(bus.data_phase_bitrate_bps()),
                d.period_s(),
            )
            .map_or_else(
                |_| "?".to_owned(),
                |l| format!("{} %", num(l.utilisation * 100.0)),
            )
        };
        let _ = writeln!(
            out,
            "{label} load by format: {} classic frames {}, {} CAN FD frames {}",
            classic.len(),
            share(&classic),
            fd_frames.len(),
            share(&fd_frames)
        );
    }
    for (i, a) in c.axes.iter().enumerate() {
        let o = &a.observer;
        let on = if c.bus.interfaces.len() > 1 {
            format!(" on bus {:?}", c.bus.interfaces[a.bus].name)
        } else {
            String::new()
        };
        let _ = writeln!(
            out,
            "axis[{i}] {:?}: {} node {}{on}, r = {}, rated {} N*m at the motor, J_n {} kg*m^2, K_tn {} N*m/A ({:?})",
            a.name,
            super::axis::protocol_name(a.protocol),
            a.node_id,
            num(a.gearbox.ratio),
            num(a.rated_torque_motor_nm()),
            a.nominal.inertia_kg_m2,
            a.nominal.torque_constant_nm_per_a,
            o.discretization
        );
        let id = &a.identified;
        let _ = writeln!(
            out,
            "  RTOB model: J {:.4e} kg*m^2, K_t {} N*m/A, friction {}, gravity {}",
            id.inertia_kg_m2,
            num(id.torque_constant_nm_per_a),
            id.friction.map_or("none".into(), |f| format!(
                "F_c {:.4e} N*m, F_s {:.4e} N*m, w_s {} rad/s, B_v {:.4e} N*m*s/rad",
                f.coulomb_nm,
                f.static_nm,
                num(f.stribeck_velocity_rad_s),
                f.viscous_nm_s_per_rad
            )),
            id.gravity.map_or("none".into(), |g| format!(
                "K {:.4e} N*m (motor), offset {} rad",
                g.amplitude_motor_nm,
                num(g.offset_rad)
            ))
        );
        if let Some(c) = &id.calibration {
            let _ = writeln!(
                out,
                "  calibration: {} ({}; {})",
                c.path.display(),
                c.date,
                c.parts.join(", ")
            );
        }
        for (label, g) in [
            ("velocity", o.velocity_cutoff_rad_s),
            ("dob", o.dob_cutoff_rad_s),
            ("rtob", o.rtob_cutoff_rad_s),
        ] {
            let _ = writeln!(out, "{}", cutoff_line(label, g, t, o.discretization));
        }
    }
    for (i, p) in c.pairs.iter().enumerate() {
        let g = p.bilateral_gains();
        let source = match p.gains_source {
            GainsSource::PaperTable1 => "paper-table1",
            GainsSource::FourChannel => "four-channel",
            GainsSource::Explicit => "explicit",
        };
        let _ = writeln!(
            out,
            "pair[{i}] {:?}: master {:?}, slave {:?}, gains {source}, position scale {}, force scale {}\n  master {}\n  slave  {}",
            p.name,
            c.axes[p.master].name,
            c.axes[p.slave].name,
            num(g.position_scale),
            num(g.force_scale),
            side(&g.master),
            side(&g.slave)
        );
    }
    for (i, a) in c.arms.iter().enumerate() {
        arm_lines(&mut out, c, i, a);
    }
    if let Some(p) = c.clutch.pedal {
        let _ = writeln!(
            out,
            "clutch pedal: frame {:#05x}, byte {} bit {} = {} while pressed, silent after {} ms",
            p.can_id,
            p.byte,
            p.bit,
            u8::from(p.pressed_when_set),
            num(p.timeout_ns as f64 / 1e6)
        );
    }
    let _ = writeln!(out, "warnings: {}", c.warnings.len());
    for w in &c.warnings {
        let _ = writeln!(out, "  - {w}");
    }
    out
}

/// An arm: its URDF, and per joint the axis, the URDF limits and, at the axes' zero
/// (q = the offsets), the gravity torque and the arm inertia the joint sees, link side and
/// reflected to the motor.
fn arm_lines(out: &mut String, c: &Config, index: usize, arm: &super::ArmSettings) {
    let g = arm.gravity_base_m_s2;
    let Some(loaded) = &arm.loaded else {
        let _ = writeln!(
            out,
            "arm[{index}] {:?}: {} (not read: only a configuration loaded from a file reads its URDF)",
            arm.name,
            arm.urdf.display()
        );
        return;
    };
    let u = &loaded.urdf;
    let _ = writeln!(
        out,
        "arm[{index}] {:?}: {} (robot {:?}, {} -> {}), {} joints, moving mass {} kg, gravity [{}, {}, {}] m/s^2",
        arm.name,
        loaded.path.display(),
        u.robot_name,
        u.base_link,
        u.tip_link,
        u.model.joint_count(),
        num(u.model.moving_mass_kg()),
        num(g[0]),
        num(g[1]),
        num(g[2])
    );
    let mut q = [0.0; crate::model::arm::MAX_ARM_JOINTS];
    for (qi, j) in q.iter_mut().zip(&arm.joints) {
        *qi = j.zero_offset_rad;
    }
    let gravity = u.model.gravity_torques_nm(&q);
    let mass = u.model.mass_matrix_kg_m2(&q);
    for (i, (j, limit)) in arm.joints.iter().zip(&u.limits).enumerate() {
        let axis = &c.axes[j.axis];
        let r_over_eta = axis.gearbox.load_to_motor_torque();
        let r = axis.gearbox.ratio;
        let _ = writeln!(
            out,
            "  {:?} -> axis {:?}: q = {} * theta + {} rad; URDF limits [{}, {}] rad, {} N*m; at the offsets g {} N*m (motor {} N*m), M_ii {:.4e} kg*m^2 (motor {:.4e})",
            j.urdf_joint,
            axis.name,
            num(r),
            num(j.zero_offset_rad),
            num(limit.lower_rad),
            num(limit.upper_rad),
            num(limit.effort_nm),
            num(gravity[i]),
            num(r_over_eta * gravity[i]),
            mass[i][i],
            r * r / axis.gearbox.efficiency * mass[i][i]
        );
    }
}
