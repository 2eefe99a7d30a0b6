//! rtobd's bus layer and cycle against `vcan-sim` over a real SocketCAN interface.
//! Needs `vcan0` (`modprobe vcan; ip link add dev vcan0 type vcan; ip link set vcan0 up`)
//! and a built `vcan-sim` next to the test binary's directory (`cargo build -p vcan-sim`).
//! Timing in a software-emulated VM is meaningless: these check behaviour only.
#![cfg(feature = "vcan")]

use rtobd::bus::{sdo_transfer, BusEvent, BusSendError, CanBus, SocketCanBus, SocketCanConfig};
use rtobd::drive::cia402::sdo::SdoRequest;
use rtobd::drive::cia402::startup::CstPdoMapping;
use rtobd::drive::cia402::state::PowerState;
use rtobd::drive::cia402::NodeId;
use rtobd::drive::{AxisStatus, CanFrame, DriveClock, FrameKind};
use rtobd::model::{JointParams, ParameterVariation};
use rtobd::rt::{AxisLimits, Command, Mode, NoTelemetry};
use rtobd::testing::{ChildProcess, Rig, RigBuilder};
use std::io::BufRead;
use std::process::{Child, Command as Process, Stdio};
use std::time::Duration;

const IFACE: &str = "vcan0";

fn vcan_sim() -> std::path::PathBuf {
    if let Ok(p) = std::env::var("RTOBD_VCAN_SIM") {
        return p.into();
    }
    let exe = std::env::current_exe().unwrap();
    let dir = exe.parent().unwrap().parent().unwrap();
    let p = dir.join("vcan-sim");
    assert!(
        p.exists(),
        "{} missing: run `cargo build -p vcan-sim` first",
        p.display()
    );
    p
}

/// vcan-sim as a child process, killed when dropped.
struct Sim(Child, String, rtobd::testing::TestIpcDir);

impl Sim {
    /// vcan-sim with the simulator keys `keys`, simulating the axes of the rtobd
    /// configuration `robot` on vcan0.
    fn start(keys: &str, robot: &std::path::Path) -> Self {
        Self::start_on(keys, robot, Some(IFACE))
    }

    /// As [`Self::start`], on `interface`, or (None) on the robot's own interfaces (a
    /// robot with several buses).
    fn start_on(keys: &str, robot: &std::path::Path, interface: Option<&str>) -> Self {
        // A fresh truth service per simulator: a killed one leaves its last samples in
        // shared memory, which the next test must not read.
        let truth = truth_service();
        let truth_dir = rtobd::testing::TestIpcDir::new();
        let mut cmd = Process::new(vcan_sim());
        if let Some(i) = interface {
            cmd.args(["--interface", i]);
        }
        cmd.arg("--robot")
            .arg(robot)
            .stdout(Stdio::null())
            .stderr(Stdio::piped());
        let path = std::env::temp_dir().join(format!("vcan-sim-{}.toml", std::process::id()));
        std::fs::write(
            &path,
            format!(
                "truth-service = \"{truth}\"\ntruth-dir = \"{}\"\n{keys}",
                truth_dir.path().display()
            ),
        )
        .unwrap();
        cmd.arg("--config").arg(path);
        let mut child = cmd.spawn().expect("start vcan-sim");
        // Ready once it has opened the socket and says so on stderr.
        let mut lines = std::io::BufReader::new(child.stderr.take().unwrap()).lines();
        let first = lines.next().expect("vcan-sim said nothing").unwrap();
        assert!(
            first.starts_with("vcan-sim: "),
            "vcan-sim did not start: {first}"
        );
        std::thread::spawn(move || lines.map_while(Result::ok).for_each(|l| eprintln!("{l}")));
        Sim(child, truth, truth_dir)
    }
}

impl Drop for Sim {
    /// SIGTERM first, so vcan-sim releases its shared memory; SIGKILL after 3 s.
    fn drop(&mut self) {
        // SAFETY: signalling our own child.
        unsafe { libc::kill(self.0.id() as i32, libc::SIGTERM) };
        let end = std::time::Instant::now() + Duration::from_secs(3);
        while std::time::Instant::now() < end {
            if let Ok(Some(_)) = self.0.try_wait() {
                return;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// Whether the suite runs in the software-emulated VM (scripts/vcan-run.sh says so).
fn in_vm() -> bool {
    std::env::var("RTOBD_VCAN_MODE").as_deref() == Ok("vm")
}

/// The cycle period of the host side, us: 1 kHz natively; 500 Hz in the emulated VM,
/// whose CPU cannot run vcan-sim and a 1 kHz loop side by side (docs/vcan.md). What the
/// suite checks is function over a real SocketCAN interface, not timing. (500 Hz, not
/// less: the calibration's velocity control of identify mode is stable at 500 Hz and
/// 1 kHz, and at 250 Hz it is not; measured in lockstep, docs/vcan.md.)
fn period_us() -> u64 {
    if in_vm() {
        2000
    } else {
        1000
    }
}

/// vcan-sim's clock for the suite: one SYNC period of physics per SYNC received, so a
/// descheduled simulator or host changes nothing the host's estimators see; a 1 ms
/// timer tick (heartbeats, watchdogs once the master is silent). Drives have a
/// holding brake (the default): a joint does not fall while its drive is disabled.
/// The simulator runs at SCHED_FIFO 90 on CPU 1 and the host's loop on CPU 0, as a
/// drive has a processor of its own: in the emulated VM that took the cycles without
/// feedback at 500 Hz from 10 % to 0.6 % (docs/vcan.md). Time free-runs only after 2 s
/// without SYNC (default 0.5 s): a loaded VM can deschedule the host's loop for longer
/// than half a second, and the drives must not read that as a dead master.
const SIM_CLOCK: &str = "clock = \"sync-locked\"\nfree-run-after-ms = 2000\nstep-us = 1000\n\
                         realtime-priority = 90\ncpu-affinity = [1]\n";

/// Wait (bounded) until node `node` reports Fault on its own; its statusword then.
/// How fast the drive-side watchdog fires is tested without a VM in `src/sim/drive`;
/// here only that it does, over a real socket.
fn wait_for_drive_fault(bus: &mut SocketCanBus, node: u8) -> u16 {
    let end = std::time::Instant::now() + Duration::from_secs(10);
    loop {
        let sw = statusword(bus, node);
        if PowerState::from_statusword(sw).ok() == Some(PowerState::Fault)
            || std::time::Instant::now() > end
        {
            return sw;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// The robot every vcan test simulates: the shipped simulation configuration's two
/// CiA 402 axes (nodes 1 and 2, the paper's joint with +10 % J and -5 % K_t, its
/// friction and gravity) on vcan0, without its disturbances and hand, so that
/// calibration and the checks below see the joint alone.
fn vcan_robot_toml() -> String {
    let shipped =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/config/sim.toml")).unwrap();
    let lines: Vec<&str> = shipped
        .lines()
        .filter(|l| !l.starts_with("disturbance = ") && !l.starts_with("hand = "))
        .collect();
    assert_eq!(
        shipped.lines().count() - lines.len(),
        3,
        "config/sim.toml's two disturbances and one hand"
    );
    let robot = lines.join("\n") + "\n";
    let (kind, mode) = ("kind = \"sim\"\n", "sim-mode = \"paced\"\n");
    assert!(
        robot.matches(kind).count() == 1 && robot.matches(mode).count() == 1,
        "config/sim.toml's [bus]"
    );
    // A simulated drive in an emulated VM can take far longer than a real one to answer
    // an SDO.
    let robot = robot.replace(mode, "").replace(
        kind,
        "kind = \"socketcan\"\ninterface = \"vcan0\"\nsdo-timeout-ms = 2000\ndrive-clock = \"sync-locked\"\n",
    );
    if let Err(e) = rtobd::config::Config::from_toml_str(&robot) {
        panic!("the vcan robot: {e}");
    }
    robot
}

/// [`vcan_robot_toml`] written to a file for vcan-sim.
fn vcan_robot() -> std::path::PathBuf {
    let path = std::env::temp_dir().join(format!("vcan-robot-{}.toml", std::process::id()));
    std::fs::write(&path, vcan_robot_toml()).unwrap();
    path
}

fn truth_service() -> String {
    static N: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);
    let n = N.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    format!("vcan-sim-test-{}-{n}/truth", std::process::id())
}

fn bus() -> SocketCanBus {
    open_bus(false)
}

/// vcan0 with a classic (`fd = false`) or CAN FD socket, receiving every id.
fn open_bus(fd: bool) -> SocketCanBus {
    SocketCanBus::open(&SocketCanConfig {
        interface: IFACE.into(),
        fd,
        receive_ids: Vec::new(),
        kernel_timestamps: false,
    })
    .expect("open vcan0")
}

/// Both simulated drives report Switch On Disabled (power stage off, no fault).
fn assert_both_switched_off() {
    let mut b = bus();
    for node in [1, 2] {
        let sw = statusword(&mut b, node);
        assert_eq!(
            PowerState::from_statusword(sw).ok(),
            Some(PowerState::SwitchOnDisabled),
            "node {node}: {sw:#06x}"
        );
    }
}

fn statusword(bus: &mut SocketCanBus, node: u8) -> u16 {
    let req = SdoRequest::upload(0x6041, 0);
    let data = sdo_transfer(bus, NodeId::new(node).unwrap(), &req, 2_000_000_000)
        .expect("statusword")
        .expect("data");
    data.as_u16().expect("u16 statusword")
}

/// The test rig on vcan0 for `nodes`, standard PDO mapping: see [`vcan_rig_mapped`].
fn vcan_rig(nodes: &[u8]) -> Rig<SocketCanBus, NoTelemetry> {
    vcan_rig_mapped(nodes, CstPdoMapping::Standard)
}

/// The test rig on vcan0 for `nodes` exchanging the PDOs of `mapping`: started up over
/// SDO (generous SDO timeout: a simulated drive in the emulated VM answers late), then
/// the cycle, drives not yet enabled. Counts one period per SYNC (vcan-sim's clock is
/// locked to it); limits and timeouts generous: these tests check function, not timing.
fn vcan_rig_mapped(nodes: &[u8], mapping: CstPdoMapping) -> Rig<SocketCanBus, NoTelemetry> {
    let mut b = vcan_rig_settings(RigBuilder::cia402(nodes));
    b.pdo_mapping = mapping;
    b.build(bus(), NoTelemetry)
}

/// The vcan suite's loop timing, watchdogs and limits on a rig builder.
fn vcan_rig_settings(mut b: RigBuilder) -> RigBuilder {
    b.period_us = period_us();
    b.receive_fraction = 0.9;
    b.drive_clock = DriveClock::SyncLocked;
    b.drive_watchdog_ms = 2000;
    b.drive_heartbeat_timeout_ms = 1000;
    b.sdo_timeout_ns = 2_000_000_000;
    b.overrun_storm = u32::MAX;
    b.limits = AxisLimits {
        current_limit_a: 5.0,
        torque_limit_nm: 1.2,
        position_min_rad: -1e4,
        position_max_rad: 1e4,
        velocity_max_rad_s: 1e4,
        max_position_jump_rad: 100.0,
        feedback_missing_cycles: 100,
    };
    b
}

/// Every one of the first `axes` axes reports Operation Enabled (`over` names the link in
/// the message).
fn assert_enabled(c: &rtobd::rt::Cycle<SocketCanBus, NoTelemetry>, axes: usize, over: &str) {
    for i in 0..axes {
        let fb = c.feedback(i).unwrap();
        assert_eq!(
            fb.status,
            AxisStatus::Enabled,
            "axis {i} enabled over {over}: {fb:?}, {}",
            rtobd::rt::describe_faults(c.latch().flags())
        );
    }
}

/// The safe shutdown of nodes 1 and 2, each then read back over SDO: Switch On Disabled.
fn shut_down_to_switch_on_disabled(mut c: rtobd::rt::Cycle<SocketCanBus, NoTelemetry>) {
    c.safe_shutdown(1000);
    let mut b = c.bus;
    for node in [1, 2] {
        let sw = statusword(&mut b, node);
        assert_eq!(
            PowerState::from_statusword(sw).ok(),
            Some(PowerState::SwitchOnDisabled),
            "node {node} statusword {sw:#06x}"
        );
    }
}

#[test]
fn cia402_start_up_enable_exchange_and_shutdown_over_vcan() {
    let _sim = Sim::start(SIM_CLOCK, &vcan_robot());
    let Rig {
        cycle: mut c,
        commands,
        ..
    } = vcan_rig(&[1, 2]);
    c.enable_drives();
    for _ in 0..500 {
        c.run_once();
    }
    assert_enabled(&c, 2, "vcan");
    assert!(
        !c.latch().is_faulted(),
        "{}",
        rtobd::rt::describe_faults(c.latch().flags())
    );
    commands.send(Command::SetMode(Mode::Hold).into()).unwrap();
    for _ in 0..1000 {
        c.run_once();
    }
    assert_eq!(c.mode(), Mode::Hold);
    let fresh = c.stats().cycles * 2 - c.stats().missed_feedback;
    assert!(
        fresh > c.stats().cycles,
        "most cycles got feedback: {fresh} of {}",
        2 * c.stats().cycles
    );
    assert!(c
        .outputs()
        .iter()
        .all(|o| o.estimate.dob_nm.is_finite() && o.torque_nm.is_finite()));
    shut_down_to_switch_on_disabled(c);
}

/// The compact mapping over vcan: the start-up plan disables TPDO2 (0x1801:1 bit 31) and
/// maps TPDO1; vcan-sim's drives take it from those SDO writes and answer each SYNC with
/// TPDO1 alone; the host enables, holds and shuts down on it, its velocity estimated
/// from the positions.
#[test]
fn cia402_compact_pdo_mapping_start_up_enable_exchange_over_vcan() {
    let _sim = Sim::start(SIM_CLOCK, &vcan_robot());
    let Rig {
        cycle: mut c,
        commands,
        ..
    } = vcan_rig_mapped(&[1, 2], CstPdoMapping::Compact);
    for node in [1u8, 2] {
        // What the drive stored: 0x80000280 + node (disabled), and TPDO1's 3 entries.
        let mut read = |index: u16, sub: u8| {
            let req = SdoRequest::upload(index, sub);
            sdo_transfer(&mut c.bus, NodeId::new(node).unwrap(), &req, 2_000_000_000)
                .expect("SDO upload")
                .expect("data")
                .to_u32_lossless()
        };
        assert_eq!(
            read(0x1801, 1),
            0x8000_0280 | u32::from(node),
            "node {node}"
        );
        assert_eq!(read(0x1800, 1), 0x180 | u32::from(node), "node {node}");
        assert_eq!(
            [1, 2, 3].map(|sub| read(0x1A00, sub)),
            [0x6041_0010, 0x6077_0010, 0x6064_0020]
        );
    }
    c.enable_drives();
    for _ in 0..300 {
        c.run_once();
        if (0..2).all(|i| c.feedback(i).unwrap().status == AxisStatus::Enabled) {
            break;
        }
    }
    assert_enabled(&c, 2, "vcan");
    commands.send(Command::SetMode(Mode::Hold).into()).unwrap();
    // Every frame on the bus meanwhile, from a second socket.
    let mut sniffer = bus();
    let mut pdos = std::collections::BTreeMap::<(u32, u8), u32>::new();
    let cycles_before = c.stats().cycles;
    let missed_before = c.stats().missed_feedback;
    for _ in 0..200 {
        c.run_once();
        while let Ok(Some(ev)) = sniffer.receive(0) {
            if let BusEvent::Frame(rx) = ev {
                if (0x181..0x300).contains(&rx.frame.id()) {
                    *pdos.entry((rx.frame.id(), rx.frame.len())).or_default() += 1;
                }
            }
        }
    }
    assert_eq!(c.mode(), Mode::Hold);
    assert!(
        !c.latch().is_faulted(),
        "{}",
        rtobd::rt::describe_faults(c.latch().flags())
    );
    // TPDO1 of nodes 1 and 2 (8 bytes each), the host's RPDO1s (4 bytes), no TPDO2.
    let ids: Vec<(u32, u8)> = pdos.keys().copied().collect();
    assert_eq!(
        ids,
        [(0x181, 8), (0x182, 8), (0x201, 4), (0x202, 4)],
        "{pdos:?}"
    );
    let cycles = c.stats().cycles - cycles_before;
    let fresh = cycles * 2 - (c.stats().missed_feedback - missed_before);
    assert!(
        fresh > cycles,
        "most cycles got feedback: {fresh} of {}",
        2 * cycles
    );
    assert!(c
        .outputs()
        .iter()
        .all(|o| o.estimate.omega_rad_s.is_finite()
            && o.estimate.dob_nm.is_finite()
            && o.torque_nm.is_finite()));
    shut_down_to_switch_on_disabled(c);
}

/// [`vcan_robot_toml`] with its two axes as Damiao motors 1 and 2 (reply ids 0x11, 0x12,
/// DM-J4310 ranges, as [`RigBuilder::mit_damiao`]) on a CAN FD bus, 1 Mbit/s nominal and
/// 5 Mbit/s data with bit-rate switch (OpenArm's), and a motor command timeout of 1 s (the
/// emulated VM can deschedule the host's loop for longer than the default 50 ms).
fn vcan_damiao_fd_robot() -> std::path::PathBuf {
    let robot = vcan_robot_toml();
    let cia = "protocol = \"cia402\"\n";
    assert_eq!(robot.matches(cia).count(), 2, "two CiA 402 axes");
    let mut out = String::new();
    for (i, part) in robot.split(cia).enumerate() {
        if i > 0 {
            out += &format!(
                "protocol = \"mit-damiao\"\nmit-reply-id = {:#x}\n",
                0x10 + i
            );
        }
        out += part;
    }
    let out = out
        .replace(
            "kind = \"socketcan\"\n",
            "kind = \"socketcan\"\nfd = true\ndata-bitrate = 5_000_000\nbit-rate-switch = true\n",
        )
        .replace("[axis.sim]\n", "[axis.sim]\ncommand-timeout-ms = 1000\n");
    let cfg = rtobd::config::Config::from_toml_str(&out)
        .unwrap_or_else(|e| panic!("the Damiao FD vcan robot: {e}"));
    assert!(cfg
        .axes
        .iter()
        .all(|a| a.frame_kind == FrameKind::Fd { brs: true }));
    let path = std::env::temp_dir().join(format!("vcan-damiao-fd-{}.toml", std::process::id()));
    std::fs::write(&path, out).unwrap();
    path
}

/// Two Damiao MIT axes over CAN FD with bit-rate switch: the rig's FD socket sends each
/// command as an FD frame with BRS (8 bytes), vcan-sim's motors answer in FD, and the
/// host enables, holds and disables them; a second FD socket sees every frame of the
/// exchange in FD with BRS, none classic; a classic socket refuses an FD frame.
#[test]
fn mit_damiao_axes_over_can_fd_with_brs() {
    // The motors' time follows the wall clock (no SYNC in MIT mode), so vcan-sim must keep
    // up with real time in the emulated VM: RK4 substeps of 200 us (default 10 us; one per
    // 100 us step of the motors' own loop) instead of falling behind and answering late.
    let keys = "clock = \"wall\"\nstep-us = 1000\nsubstep-us = 200.0\nrealtime-priority = 90\n\
                cpu-affinity = [1]\n";
    let _sim = Sim::start(keys, &vcan_damiao_fd_robot());
    let mut sniffer = open_bus(true);
    let mut b = vcan_rig_settings(RigBuilder::mit_damiao(&[1, 2]));
    b.frame_kind = FrameKind::Fd { brs: true };
    b.drive_clock = DriveClock::Wall;
    let Rig {
        cycle: mut c,
        commands,
        ..
    } = b.build(open_bus(true), NoTelemetry);
    // (id, length, FD, BRS) -> count, of the motors' commands (1, 2) and replies (0x11,
    // 0x12)
    let mut seen = std::collections::BTreeMap::<(u32, u8, bool, bool), u32>::new();
    let mut record = |sniffer: &mut SocketCanBus| {
        while let Ok(Some(ev)) = sniffer.receive(0) {
            if let BusEvent::Frame(rx) = ev {
                let f = rx.frame;
                if [0x001, 0x002, 0x011, 0x012].contains(&f.id()) {
                    *seen
                        .entry((f.id(), f.len(), f.is_fd(), f.kind().brs()))
                        .or_default() += 1;
                }
            }
        }
    };
    c.enable_drives();
    for _ in 0..300 {
        c.run_once();
        record(&mut sniffer);
        if (0..2).all(|i| c.feedback(i).unwrap().status == AxisStatus::Enabled) {
            break;
        }
    }
    assert_enabled(&c, 2, "CAN FD");
    for i in 0..2 {
        // Damiao status nibble 1: enabled, reported in the FD replies.
        assert_eq!(c.feedback(i).unwrap().raw_status, 1);
    }
    commands.send(Command::SetMode(Mode::Hold).into()).unwrap();
    let cycles_before = c.stats().cycles;
    let missed_before = c.stats().missed_feedback;
    for _ in 0..200 {
        c.run_once();
        record(&mut sniffer);
    }
    assert_eq!(c.mode(), Mode::Hold);
    assert!(
        !c.latch().is_faulted(),
        "{}",
        rtobd::rt::describe_faults(c.latch().flags())
    );
    let cycles = c.stats().cycles - cycles_before;
    let fresh = cycles * 2 - (c.stats().missed_feedback - missed_before);
    assert!(
        fresh > cycles,
        "most cycles got feedback: {fresh} of {}",
        2 * cycles
    );
    assert!(c
        .outputs()
        .iter()
        .all(|o| o.estimate.dob_nm.is_finite() && o.torque_nm.is_finite()));
    // Every command and reply on the bus: 8 bytes, CAN FD with BRS.
    let keys: Vec<(u32, u8, bool, bool)> = seen.keys().copied().collect();
    assert_eq!(
        keys,
        [
            (0x001, 8, true, true),
            (0x002, 8, true, true),
            (0x011, 8, true, true),
            (0x012, 8, true, true)
        ],
        "(id, length, FD, BRS): {seen:?}"
    );
    let host = c.bus.stats();
    assert_eq!(host.fd_send_refused, 0);
    assert!(host.fd_frames_sent >= 2 * cycles, "{host:?}");
    assert!(host.fd_frames_received >= fresh, "{host:?}");
    assert!(sniffer.stats().fd_frames_received > 0);
    c.safe_shutdown(1000);
    for i in 0..2 {
        let fb = c.feedback(i).unwrap();
        assert_eq!(
            (fb.status, fb.raw_status),
            (AxisStatus::Disabled, 0),
            "motor {i} disabled"
        );
    }
    // An FD frame on a classic socket is refused and counted.
    let mut classic = bus();
    let fd = CanFrame::new_fd(0x7F0, &[0; 8], true).unwrap();
    assert_eq!(classic.send(&[fd]), (0, Err(BusSendError::FdNotEnabled)));
    assert_eq!(classic.stats().fd_send_refused, 1);
    // An FD frame whose sender says it is error-passive (ESI) is counted as such.
    let raw = <socketcan::CanFdSocket as socketcan::Socket>::open(IFACE).expect("raw FD socket");
    let esi = socketcan::CanFdFrame::with_flags(
        socketcan::StandardId::new(0x7F1).unwrap(),
        &[1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12],
        socketcan::id::FdFlags::BRS | socketcan::id::FdFlags::ESI,
    )
    .unwrap();
    let mut listener = open_bus(true);
    socketcan::Socket::write_frame(&raw, &esi).expect("write an ESI frame");
    let deadline = rtobd::bus::monotonic_now_ns() + 2_000_000_000;
    let got = loop {
        match listener.receive(deadline) {
            Ok(Some(BusEvent::Frame(rx))) if rx.frame.id() == 0x7F1 => break rx.frame,
            Ok(Some(_)) => continue,
            other => panic!("no ESI frame: {other:?}"),
        }
    };
    assert_eq!(got.to_string(), "7F1##10102030405060708090A0B0C");
    assert_eq!(listener.stats().fd_esi_frames, 1);
}

#[test]
fn drive_watchdog_removes_torque_when_the_host_stops() {
    let _sim = Sim::start(SIM_CLOCK, &vcan_robot());
    let Rig {
        cycle: mut c,
        commands,
        ..
    } = vcan_rig(&[1]);
    c.enable_drives();
    commands.send(Command::SetMode(Mode::Hold).into()).unwrap();
    for _ in 0..500 {
        c.run_once();
    }
    assert_eq!(c.feedback(0).unwrap().status, AxisStatus::Enabled);
    // The host "dies": no more SYNC, RPDO or heartbeat.
    let mut b = c.bus;
    let sw = wait_for_drive_fault(&mut b, 1);
    assert_eq!(
        PowerState::from_statusword(sw).ok(),
        Some(PowerState::Fault),
        "statusword {sw:#06x}"
    );
    let emcy = SdoRequest::upload(0x603F, 0);
    let code = sdo_transfer(&mut b, NodeId::new(1).unwrap(), &emcy, 2_000_000_000)
        .unwrap()
        .unwrap()
        .as_u16()
        .unwrap();
    assert_eq!(code, 0x8100, "communication error code");
}

/// rtobd and vcan-sim as separate processes over vcan0.
mod daemon_over_vcan {
    use super::*;
    use std::time::Instant;

    /// The shipped simulation config, but on vcan0 against vcan-sim, with VM-tolerant
    /// limits and per-test socket and service names; `identified_extra` is appended to
    /// the master's `[axis.identified]`. Returns (directory, config path, socket).
    fn daemon_config(
        tag: &str,
        identified_extra: &str,
    ) -> (std::path::PathBuf, std::path::PathBuf, String) {
        let dir = std::env::temp_dir().join(format!("rtobd-vcan-{tag}-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let socket = dir.join("control.sock").display().to_string();
        let base = vcan_robot_toml();
        let p = format!("rtobd-vcan-{tag}-{}", std::process::id());
        let gravity = "gravity = { amplitude-motor-nm = 0.024516625, offset-rad = 0.0 }\n";
        let rate_hz = 1_000_000 / period_us();
        // The believable motor speed of the default jump limit (0.5 rad per 1 ms cycle),
        // per cycle of this rate.
        let jump_rad = 0.5 * 1000.0 / rate_hz as f64;
        let cfg = base
            .replace(
                "loop-rate-hz = 1000",
                &format!(
                    "loop-rate-hz = {rate_hz}\nreceive-deadline-fraction = 0.9\ncpu-affinity = [0]"
                ),
            )
            .replace(
                "command-socket = \"/dev/shm/rtobd-sim/control.sock\"",
                &format!("command-socket = \"{socket}\""),
            )
            .replace("mode-at-start = \"bilateral\"", "mode-at-start = \"hold\"")
            .replacen(gravity, &format!("{gravity}{identified_extra}"), 1)
            + &format!(
                "\n[safety]\nfeedback-missing-cycles = 100\noverrun-storm-cycles = 1000000\nheartbeat-timeout-ms = 2000\nhost-heartbeat-ms = 50\ndrive-watchdog-ms = 1000\nmax-position-jump-rad = {jump_rad}\n\
                 [ipc]\nestimate-service = \"{p}/estimate\"\nstatus-service = \"{p}/status\"\n"
            );
        let path = dir.join("vcan.toml");
        std::fs::write(&path, cfg).unwrap();
        (dir, path, socket)
    }

    /// rtobd as a process on vcan0 (the binary of `RTOBD_BIN`, else this build's).
    struct Rtobd(ChildProcess);

    /// The rtobd binary: `RTOBD_BIN`, else this build's.
    fn rtobd_bin() -> String {
        std::env::var("RTOBD_BIN").unwrap_or_else(|_| env!("CARGO_BIN_EXE_rtobd").to_string())
    }

    /// vcan-sim's clock for a simulation that costs more than real time in the emulated VM:
    /// [`SIM_CLOCK`] with simulated time frozen for up to 60 s without SYNC (not 2 s).
    /// Free-running, while the daemon starts up (30 s and more in the VM) time follows the
    /// host's clock, and each of vcan-sim's loops integrates the time its previous one
    /// took: at more than real-time cost that never catches up (one ever longer
    /// integration at SCHED_FIFO 90, which froze the VM with the 7-DOF arm). SYNC-locked,
    /// the simulation costs latency only.
    fn frozen_sim_clock() -> String {
        let (free_run, frozen) = ("free-run-after-ms = 2000\n", "free-run-after-ms = 60000\n");
        assert_eq!(SIM_CLOCK.matches(free_run).count(), 1, "{SIM_CLOCK}");
        SIM_CLOCK.replace(free_run, frozen)
    }

    impl Rtobd {
        /// The daemon on configuration `path`, answering on `socket`.
        fn spawn(path: &std::path::Path, socket: String) -> Self {
            let mut cmd = Process::new(rtobd_bin());
            cmd.arg("--config").arg(path);
            Rtobd(ChildProcess::spawn(cmd, socket))
        }

        /// vcan-sim simulating the daemon's own configuration, then the daemon on it.
        fn start(tag: &str) -> (Sim, Self) {
            let (_, path, socket) = daemon_config(tag, "");
            let sim = Sim::start(SIM_CLOCK, &path);
            let mut r = Self::spawn(&path, socket);
            // Start-up (bring-up SDOs, enabling) takes 30 s and more in the emulated VM
            // under load; a long bound costs time only when the test fails anyway.
            r.wait_for("mode idle -> hold", Duration::from_secs(120));
            (sim, r)
        }

        fn wait_for(&mut self, needle: &str, timeout: Duration) {
            self.0.wait_for(needle, timeout);
        }

        /// rtobctl `request`, which must succeed; what it printed.
        fn ctl(&self, request: &str) -> String {
            let rtobctl = std::env::var("RTOBCTL_BIN")
                .unwrap_or_else(|_| env!("CARGO_BIN_EXE_rtobctl").to_string());
            let (ok, text) = self.0.ctl(std::path::Path::new(&rtobctl), request);
            assert!(ok, "rtobctl {request}: {text}");
            text
        }
    }

    #[test]
    fn daemon_commands_and_sigterm_disables_the_drives() {
        let (_sim, mut d) = Rtobd::start("term");
        let status = d.ctl("status");
        assert!(
            status.contains("mode: hold") && status.contains("faults: none"),
            "{status}"
        );
        d.ctl("mode idle");
        d.wait_for("mode hold -> idle", Duration::from_secs(5));
        // SAFETY: signalling our own child.
        unsafe { libc::kill(d.0.child.id() as i32, libc::SIGTERM) };
        d.wait_for("stopped: drives disabled", Duration::from_secs(20));
        assert!(d.0.child.wait().unwrap().success());
        assert_both_switched_off();
    }

    /// vcan-sim's ground truth, read from shared memory, against rtobd's estimates read
    /// the same way: the daemon's angle follows the simulated plant's.
    #[test]
    fn truth_crosses_processes_and_matches_the_daemons_estimate() {
        use rtobd::ipc::truth::TruthSubscriber;
        use rtobd::ipc::EstimateSubscriber;
        let (sim, mut d) = Rtobd::start("truth");
        d.wait_for("mode idle -> hold", Duration::from_secs(5));
        let mut truth = TruthSubscriber::new(&sim.2, &sim.1).expect("truth service");
        let p = format!("rtobd-vcan-truth-{}", std::process::id());
        let ipc = rtobd::ipc::IpcDir::beside_socket(d.0.socket.as_ref());
        let mut est =
            EstimateSubscriber::new(&ipc, &format!("{p}/estimate")).expect("estimate service");
        // Readers connect lazily: wait (bounded) for a truth sample with both drives
        // enabled and an estimate sample.
        let end = Instant::now() + Duration::from_secs(10);
        let (mut t, mut e, mut seen) = (None::<rtobd::ipc::truth::TruthSample>, None, 0u32);
        while (t.is_none_or(|t| t.drives[..2].iter().any(|d| d.flags & 1 == 0)) || e.is_none())
            && Instant::now() < end
        {
            truth.wait(Duration::from_millis(100));
            if let Some(s) = truth.receive_latest() {
                seen += 1;
                t = Some(s);
            }
            e = est.receive_latest().or(e);
        }
        let status = d.ctl("status");
        let log = { d.0.drain() };
        let t = t.unwrap_or_else(|| panic!("no truth sample within 10 s\n{status}\n{log}"));
        let e = e.unwrap_or_else(|| panic!("no estimate sample within 10 s\n{status}\n{log}"));
        assert_eq!(t.drive_count, 2);
        assert_eq!((t.drives[0].node_id, t.drives[1].node_id), (1, 2));
        for i in 0..2 {
            assert!(
                t.drives[i].flags & 1 == 1,
                "drive {i} enabled per truth (flags {:#x}, {seen} samples)\n{status}\n{log}",
                t.drives[i].flags
            );
            // Holding: both sides see (nearly) the same angle; the two samples are up to
            // a few ms apart, and a software VM adds more.
            let (a, b) = (t.drives[i].theta_rad, e.axes[i].position_rad);
            assert!(
                (a - b).abs() < 0.2,
                "axis {i}: truth {a} rad, estimate {b} rad"
            );
        }
    }

    /// A shipped arm (`config/{stem}.toml`, its URDF, one CiA 402 drive per joint) over
    /// vcan0: vcan-sim simulates the coupled arm behind its drives, the daemon holds it
    /// with the arm's g(q). `ratios` are the joints' gear ratios r (link = r * motor
    /// angle), in chain order; there are as many joints as ratios. After 1 s of simulated
    /// time for hold to take over from the brakes, every joint's link moves less than
    /// `max_link_motion_rad` (ground truth from vcan-sim) over the next 1.5 s of simulated
    /// time, and no fault latches.
    fn arm_holds_over_vcan(stem: &str, ratios: &[f64], max_link_motion_rad: f64) {
        use rtobd::ipc::truth::{TruthSubscriber, MAX_TRUTH_DRIVES};
        let n = ratios.len();
        assert!(
            (1..=MAX_TRUTH_DRIVES).contains(&n),
            "{stem}: {n} joints, the truth sample carries up to {MAX_TRUTH_DRIVES}"
        );
        let tag = format!("rtobd-vcan-{stem}-{}", std::process::id());
        let dir = std::env::temp_dir().join(&tag);
        std::fs::create_dir_all(&dir).unwrap();
        let socket = dir.join("control.sock").display().to_string();
        let root = env!("CARGO_MANIFEST_DIR");
        let shipped = std::fs::read_to_string(format!("{root}/config/{stem}.toml")).unwrap();
        let edits = [
            (
                "kind = \"sim\"\nsim-mode = \"paced\"\n".to_owned(),
                "kind = \"socketcan\"\ninterface = \"vcan0\"\nsdo-timeout-ms = 2000\n\
                 drive-clock = \"sync-locked\"\n"
                    .to_owned(),
            ),
            (
                format!("urdf = \"urdf/{stem}.urdf\""),
                format!("urdf = \"{root}/config/urdf/{stem}.urdf\""),
            ),
            (
                format!("command-socket = \"/dev/shm/rtobd-{stem}/control.sock\""),
                format!(
                    "command-socket = \"{socket}\"\nreceive-deadline-fraction = 0.9\n\
                     cpu-affinity = [0]"
                ),
            ),
        ];
        let mut cfg = shipped;
        for (from, to) in &edits {
            assert_eq!(cfg.matches(from.as_str()).count(), 1, "{stem}: {from}");
            cfg = cfg.replace(from.as_str(), to);
        }
        cfg += &format!(
            "\n[safety]\nfeedback-missing-cycles = 100\noverrun-storm-cycles = 1000000\n\
             heartbeat-timeout-ms = 2000\nhost-heartbeat-ms = 50\ndrive-watchdog-ms = 1000\n\
             [ipc]\nestimate-service = \"{tag}/estimate\"\nstatus-service = \"{tag}/status\"\n"
        );
        let path = dir.join("arm.toml");
        std::fs::write(&path, cfg).unwrap();
        // The ratios the test scales by are the configuration's, one axis per joint.
        let loaded = rtobd::config::Config::load(&path).unwrap_or_else(|e| panic!("{stem}: {e}"));
        assert_eq!(loaded.axes.len(), n, "{stem}: axes");
        for (a, &r) in loaded.axes.iter().zip(ratios) {
            assert!(
                (a.gearbox.ratio / r - 1.0).abs() < 1e-9,
                "{stem}: axis {} has gear ratio {}, not {r}",
                a.name,
                a.gearbox.ratio
            );
        }
        // In the emulated VM a simulated arm costs about as much as real time or more
        // (measured there: 0.75-0.9 s of CPU per simulated second for the 3-DOF arm, 2.2 s
        // for the 7-DOF one): simulated time frozen without SYNC.
        let sim = Sim::start(&frozen_sim_clock(), &path);
        let t_start = Instant::now();
        let mut d = Rtobd::spawn(&path, socket);
        // Well within the 60 s: the daemon's first SYNC comes before its hold.
        d.wait_for("mode idle -> hold", Duration::from_secs(55));
        eprintln!(
            "{stem} over vcan: hold after {:.1} s",
            t_start.elapsed().as_secs_f64()
        );
        let mut truth = TruthSubscriber::new(&sim.2, &sim.1).expect("truth service");
        // The first sample with every drive enabled at `t_s` of simulated time or later.
        // Bounded in host time; generous: the VM simulates the arm slower than real time.
        let mut read_at = |t_s: f64| {
            let end = Instant::now() + Duration::from_secs(120);
            loop {
                truth.wait(Duration::from_millis(100));
                if let Some(t) = truth.receive_latest() {
                    assert_eq!(t.drive_count as usize, n, "{stem}: drives in the truth");
                    if t.drives[..n].iter().all(|d| d.flags & 1 == 1) && t.drives[0].t_s >= t_s {
                        return t;
                    }
                }
                assert!(
                    Instant::now() < end,
                    "{stem}: no truth with all {n} drives enabled at {t_s} s simulated"
                );
            }
        };
        // Let hold take over from the brakes (1 s of simulated time), then watch 1.5 s.
        let enabled = read_at(0.0);
        let start = read_at(enabled.drives[0].t_s + 1.0);
        let end = read_at(start.drives[0].t_s + 1.5);
        let host_s = t_start.elapsed().as_secs_f64();
        let status = d.ctl("status");
        assert!(
            status.contains("mode: hold") && status.contains("faults: none"),
            "{stem}: {status}"
        );
        let (t0, t1) = (start.drives[0].t_s, end.drives[0].t_s);
        assert!(
            t1 - t0 > 1.0,
            "{stem}: simulated time advanced {} s",
            t1 - t0
        );
        let moved_link_rad: Vec<f64> = ratios
            .iter()
            .enumerate()
            .map(|(i, r)| (end.drives[i].theta_rad - start.drives[i].theta_rad).abs() * r)
            .collect();
        // Whether the daemon saw its feedback in time: cycles, overruns, missed feedback.
        let stats = d.ctl("stats");
        let stats: Vec<&str> = stats
            .lines()
            .filter(|l| {
                ["cycles:", "overruns:", "missed feedback:", "compute time"]
                    .iter()
                    .any(|k| l.starts_with(k))
            })
            .collect();
        eprintln!(
            "{stem} over vcan: {:.2} s simulated (at {host_s:.1} s of host time since the \
             daemon's start), joints moved {moved_link_rad:?} rad (link); daemon: {}",
            t1 - t0,
            stats.join(", ")
        );
        for (i, &moved) in moved_link_rad.iter().enumerate() {
            assert!(
                moved < max_link_motion_rad,
                "{stem}: joint {i} moved {moved} rad in {:.2} s of simulated time\n{status}",
                t1 - t0
            );
        }
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// The shipped 3-DOF master arm (500 Hz, 80:1 gearboxes): every joint stays within
    /// 2 mrad.
    #[test]
    fn the_3dof_arm_holds_over_vcan() {
        arm_holds_over_vcan("master-3dof", &[1.0 / 80.0; 3], 2e-3);
    }

    /// The shipped 7-DOF slave arm (250 Hz; 160:1 at the shoulder, 100:1 at the elbow,
    /// 50:1 at the wrist): every joint stays within 2 mrad.
    #[test]
    fn the_7dof_arm_holds_over_vcan() {
        let ratios = [
            1.0 / 160.0,
            1.0 / 160.0,
            1.0 / 100.0,
            1.0 / 100.0,
            1.0 / 50.0,
            1.0 / 50.0,
            1.0 / 50.0,
        ];
        arm_holds_over_vcan("slave-7dof", &ratios, 2e-3);
    }

    /// The number right after `label` in `line` (`rtobctl stats` text).
    fn number_after(line: &str, label: &str) -> u64 {
        line.split(label)
            .nth(1)
            .and_then(|r| r.split([' ', ',']).next())
            .and_then(|v| v.parse().ok())
            .unwrap_or_else(|| panic!("no number after {label:?} in {line}"))
    }

    /// The whole console (config/console.toml: 28 axes, 14 pairs, CiA 402 with compact
    /// PDOs on vcan0, Damiao motors over CAN FD with BRS on vcan1-vcan3) over four vcan
    /// interfaces, one vcan-sim process simulating all four buses: the daemon brings up the
    /// CiA 402 drives on their bus, enables all 28 drives (bilateral mode starts only when
    /// every one reports enabled), runs bilateral control on every bus without a fault,
    /// counts each bus's frames, and SIGTERM disables every drive.
    #[test]
    fn the_whole_console_over_four_vcan_interfaces() {
        let tag = format!("rtobd-vcan-console-{}", std::process::id());
        let dir = std::env::temp_dir().join(&tag);
        std::fs::create_dir_all(&dir).unwrap();
        let socket = dir.join("control.sock").display().to_string();
        let shipped =
            std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/config/console.toml"))
                .unwrap();
        let rate_hz = 1_000_000 / period_us();
        let jump_rad = 0.5 * 1000.0 / rate_hz as f64;
        let mut cfg = shipped
            .replace(
                "kind = \"sim\"\nsim-mode = \"paced\"\n",
                "kind = \"socketcan\"\nsdo-timeout-ms = 2000\ndrive-clock = \"sync-locked\"\n",
            )
            .replace(
                "command-socket = \"/dev/shm/rtobd-console/control.sock\"",
                &format!(
                    "command-socket = \"{socket}\"\nreceive-deadline-fraction = 0.9\ncpu-affinity = [0]"
                ),
            )
            .replace("loop-rate-hz = 1000", &format!("loop-rate-hz = {rate_hz}"));
        for k in 0..4 {
            let (from, to) = (
                format!("interface = \"can{k}\""),
                format!("interface = \"vcan{k}\""),
            );
            assert_eq!(cfg.matches(&from).count(), 1, "{from}");
            cfg = cfg.replace(&from, &to);
        }
        // A Damiao motor stops on its own after 50 ms without a command (default); the
        // emulated VM can deschedule the daemon for longer.
        cfg = cfg
            .split("[[axis]]")
            .map(|a| {
                if a.contains("protocol = \"mit-damiao\"") {
                    a.replace("[axis.sim]\n", "[axis.sim]\ncommand-timeout-ms = 1000\n")
                } else {
                    a.to_owned()
                }
            })
            .collect::<Vec<_>>()
            .join("[[axis]]");
        cfg += &format!(
            "\n[safety]\nfeedback-missing-cycles = 100\noverrun-storm-cycles = 1000000\n\
             heartbeat-timeout-ms = 2000\nhost-heartbeat-ms = 50\ndrive-watchdog-ms = 1000\n\
             max-position-jump-rad = {jump_rad}\n\
             [ipc]\nestimate-service = \"{tag}/estimate\"\nstatus-service = \"{tag}/status\"\n"
        );
        let path = dir.join("console.toml");
        std::fs::write(&path, &cfg).unwrap();
        let loaded = rtobd::config::Config::load(&path).unwrap_or_else(|e| panic!("console: {e}"));
        assert_eq!((loaded.axes.len(), loaded.bus.interfaces.len()), (28, 4));
        // Simulated time frozen without SYNC (as for the arms): in the emulated VM the 28
        // joints cost more than real time. 500 us substeps there (the joints' smallest
        // time constant is 1.3 ms; RK4 is stable up to 2.8 of them).
        let mut keys = frozen_sim_clock();
        if in_vm() {
            keys += "substep-us = 500.0\n";
        }
        let _sim = Sim::start_on(&keys, &path, None);
        let t_start = Instant::now();
        let mut d = Rtobd::spawn(&path, socket);
        d.wait_for("mode idle -> bilateral", Duration::from_secs(120));
        // The loop's cycles from `rtobctl stats` (bounded wait for its first status: the
        // mode changes as soon as every drive is enabled, which can precede it).
        let cycles = |d: &Rtobd| -> u64 {
            let end = Instant::now() + Duration::from_secs(60);
            loop {
                let stats = d.ctl("stats");
                if let Some(c) = stats
                    .lines()
                    .find_map(|l| l.strip_prefix("cycles: "))
                    .and_then(|v| v.trim().parse().ok())
                {
                    return c;
                }
                assert!(Instant::now() < end, "no cycles in {stats}");
                std::thread::sleep(Duration::from_millis(200));
            }
        };
        let c0 = cycles(&d);
        // Two seconds of the loop's cycles, bounded in host time (the VM is slow).
        let end = Instant::now() + Duration::from_secs(120);
        while cycles(&d) < c0 + 2 * rate_hz && Instant::now() < end {
            std::thread::sleep(Duration::from_millis(200));
        }
        let status = d.ctl("status");
        let stats = d.ctl("stats");
        assert!(
            status.contains("mode: bilateral") && status.contains("faults: none"),
            "{status}\n{stats}"
        );
        assert!(cycles(&d) >= c0 + 2 * rate_hz, "the loop stalled\n{stats}");
        for name in ["base", "left", "right", "wrists"] {
            let line = stats
                .lines()
                .find(|l| l.starts_with(&format!("bus {name}:")))
                .unwrap_or_else(|| panic!("no counters of bus {name}\n{stats}"));
            let received = number_after(line, "received ");
            assert!(received > 2 * rate_hz, "{line}");
            assert!(
                line.contains("send failures 0,") && line.contains("error frames 0,"),
                "{line}"
            );
            // The socket's own counters: the Damiao buses carry CAN FD frames, the
            // CiA 402 bus none.
            let socket = stats
                .lines()
                .find(|l| l.starts_with(&format!("bus {name} socket:")))
                .unwrap_or_else(|| panic!("no socket counters of bus {name}\n{stats}"));
            let fd_sent = number_after(socket, "CAN FD frames sent ");
            assert_eq!(fd_sent > 0, name != "base", "{socket}");
            assert!(socket.contains("FD sends refused 0,"), "{socket}");
        }
        eprintln!(
            "console over vcan: bilateral on 4 buses after {:.1} s of host time; {}",
            t_start.elapsed().as_secs_f64(),
            stats
                .lines()
                .filter(|l| l.starts_with("cycles")
                    || l.starts_with("overruns")
                    || l.starts_with("missed feedback")
                    || l.starts_with("compute time"))
                .collect::<Vec<_>>()
                .join(", ")
        );
        // SAFETY: signalling our own child.
        unsafe { libc::kill(d.0.child.id() as i32, libc::SIGTERM) };
        d.wait_for("stopped: drives disabled", Duration::from_secs(60));
        assert!(d.0.child.wait().unwrap().success());
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn kill_9_of_the_daemon_makes_the_drives_drop_torque() {
        let (_sim, mut d) = Rtobd::start("kill");
        d.wait_for("mode idle -> hold", Duration::from_secs(5));
        // SAFETY: signalling our own child.
        unsafe { libc::kill(d.0.child.id() as i32, libc::SIGKILL) };
        let _ = d.0.child.wait();
        // The drives' SYNC/RPDO watchdog must remove torque on its own.
        let mut b = bus();
        for node in [1, 2] {
            let sw = wait_for_drive_fault(&mut b, node);
            assert_eq!(
                PowerState::from_statusword(sw).ok(),
                Some(PowerState::Fault),
                "node {node}: {sw:#06x}"
            );
            let code = sdo_transfer(
                &mut b,
                NodeId::new(node).unwrap(),
                &SdoRequest::upload(0x6077, 0),
                2_000_000_000,
            )
            .unwrap()
            .unwrap()
            .as_i16()
            .unwrap();
            assert_eq!(code, 0, "node {node}: torque actual after the watchdog");
        }
    }

    /// `rtobd calibrate all` against vcan-sim's simulated joint (paper motor, +10 % J,
    /// -5 % K_t, quantised encoder) over vcan0, then `check-config` loads the result.
    /// Truth is vcan-sim's joint in the DOB's units (times K_tn/K_t). The bounds are the
    /// lockstep test's (tests/calibrate_cycle.rs: Coulomb 2 %, viscous 3 %, gravity 1 %,
    /// inertia 2 %): with vcan-sim's clock locked to SYNC the samples are the plant's at
    /// each SYNC, however late the emulated VM delivers them.
    #[test]
    fn calibrate_all_over_vcan_and_the_daemon_loads_the_result() {
        use rtobd::calib::file::CalibrationFile;
        let (dir, path, _) = daemon_config("calib", "calibration-file = \"cal/master.toml\"\n");
        let _sim = Sim::start(SIM_CLOCK, &path);
        let rtobd = rtobd_bin();
        let t0 = Instant::now();
        let out = Process::new(&rtobd)
            .args(["calibrate", "all", "--axis", "master", "--yes", "--config"])
            .arg(&path)
            .arg("--out")
            .arg(dir.join("cal"))
            .args(["--sweep-speed-rad-s", "24"])
            .output()
            .unwrap();
        let stdout = String::from_utf8_lossy(&out.stdout);
        let stderr = String::from_utf8_lossy(&out.stderr);
        eprintln!("calibrate took {:?}\n{stdout}\n{stderr}", t0.elapsed());
        assert!(
            out.status.success(),
            "calibrate failed:\n{stdout}\n{stderr}"
        );
        assert!(
            stdout.contains("verification") && stdout.contains("PASS"),
            "{stdout}"
        );
        let file = CalibrationFile::from_toml_str(
            &std::fs::read_to_string(dir.join("cal/master.toml")).unwrap(),
        )
        .unwrap();
        // The simulated joint, from the configuration vcan-sim simulated, and
        // independently the paper's: the shipped file is the paper's scenario.
        let j = rtobd::config::Config::load(&path).unwrap().axes[0].joint_params();
        let paper =
            JointParams::paper_default().with_variation(ParameterVariation::paper_default());
        assert_eq!(
            (j.motor.inertia_kg_m2, j.friction, j.gravity_model()),
            (
                paper.motor.inertia_kg_m2,
                paper.friction,
                paper.gravity_model()
            )
        );
        let scale = 0.24 / j.motor.torque_constant_nm_per_a;
        let rel = |a: f64, b: f64| (a / b - 1.0).abs();
        let f = file.friction.as_ref().unwrap();
        let g = file.gravity.as_ref().unwrap();
        let i = file.inertia.as_ref().unwrap();
        for (what, got, want, tol) in [
            ("Coulomb", f.coulomb_nm, j.friction.coulomb_nm * scale, 0.02),
            (
                "viscous",
                f.viscous_nm_s_per_rad,
                j.friction.viscous_nm_s_per_rad * scale,
                0.03,
            ),
            (
                "gravity",
                g.amplitude_motor_nm,
                j.gravity_model().amplitude_motor_nm * scale,
                0.01,
            ),
            (
                "inertia",
                i.inertia_kg_m2,
                j.effective_inertia_kg_m2() * scale,
                0.02,
            ),
        ] {
            eprintln!(
                "{what}: {got:.6e} vs truth {want:.6e} ({:+.3} %)",
                (got / want - 1.0) * 100.0
            );
            assert!(rel(got, want) < tol, "{what}: {got} vs {want}");
        }
        assert!(file.verify.as_ref().unwrap().passed);
        for name in [
            "master-gravity.csv",
            "master-friction.csv",
            "master-inertia.csv",
        ] {
            assert!(dir.join("cal").join(name).is_file(), "{name}");
        }
        // The drives were left disabled.
        assert_both_switched_off();
        // The configuration now carries the calibrated model.
        let check = Process::new(&rtobd)
            .arg("check-config")
            .arg(&path)
            .output()
            .unwrap();
        let report = String::from_utf8_lossy(&check.stdout);
        assert!(check.status.success(), "{report}");
        assert!(
            report.contains("calibration: ") && report.contains("friction, gravity, inertia"),
            "{report}"
        );
        std::fs::remove_dir_all(dir).unwrap();
    }
}

/// A standard CANopen master, python-canopen's `BaseNode402` with the shipped EDS and no
/// rtobd code (tests/canopen/basenode402_master.py), takes two simulated drives from
/// NMT pre-operational to Operation Enabled in CST, one the way BaseNode402 does by
/// default (default PDO mapping: controlword in RPDO1, statusword in the event-driven
/// TPDO1) and one through SDO alone; applies a torque and sees the position move; reads
/// an unknown object and gets abort 0x06020000. vcan-sim runs on the host's clock, as a
/// real drive would, with its supervision unconfigured (nothing watches SYNC, RPDOs or
/// a heartbeat unless the master asks). Python: `RTOBD_CANOPEN_PYTHON` (scripts/test.sh
/// makes a venv with python-canopen), else `python3`.
#[test]
fn python_canopen_master_drives_a_simulated_drive_to_operation_enabled_in_cst() {
    let root = env!("CARGO_MANIFEST_DIR");
    let _sim = Sim::start("step-us = 1000\n", &vcan_robot());
    let python = std::env::var("RTOBD_CANOPEN_PYTHON").unwrap_or_else(|_| "python3".into());
    let out = Process::new(&python)
        .arg(format!("{root}/tests/canopen/basenode402_master.py"))
        .args([
            IFACE,
            &format!("{root}/vcan-sim/rtobd-sim-cia402.eds"),
            "1",
            "2",
        ])
        .output()
        .unwrap_or_else(|e| panic!("cannot run {python}: {e}"));
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    eprintln!("{stdout}");
    assert!(
        !stderr.contains("No module named 'canopen'"),
        "{python} has no python-canopen: `pip install canopen==2.3.0`, or set \
         RTOBD_CANOPEN_PYTHON to a Python that has it (scripts/test.sh makes one)"
    );
    assert!(
        out.status.success() && stdout.contains("all checks passed"),
        "python-canopen master failed:\n{stdout}\n{stderr}"
    );
    for line in [
        "ok   node 1 via PDO (default mapping): Operation Enabled",
        "ok   node 2 via SDO only: Operation Enabled",
        "ok   node 1: unknown object aborts with 0x06020000",
        "ok   node 2: unknown object aborts with 0x06020000",
    ] {
        assert!(stdout.contains(line), "missing `{line}`:\n{stdout}");
    }
}
