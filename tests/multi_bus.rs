//! One cycle serving several buses, on the in-process simulation in lockstep: the
//! shipped sim.toml's master and slave put on two buses (with the same node id) must
//! run exactly as on one bus, and a fault on one bus stops both.

use crossbeam_channel::{bounded, Receiver};
use rtobd::bus::{BusSet, SimBus};
use rtobd::config::Config;
use rtobd::daemon::lifecycle::bring_up;
use rtobd::daemon::setup::{cycle_parts, sim_bus};
use rtobd::rt::{fault, Command, Cycle, Event, Mode, NoTelemetry};
use rtobd::sim::SimBusMode;

const SIM_TOML: &str = include_str!("../config/sim.toml");
const ONE_BUS: &str = "[bus]\nkind = \"sim\"\n";

/// config/sim.toml in lockstep, on one bus, or on two with master and slave both node 1.
fn config(two_buses: bool) -> Config {
    let text = if two_buses {
        two_bus_text()
    } else {
        SIM_TOML.replace("sim-mode = \"paced\"", "sim-mode = \"lockstep\"")
    };
    Config::from_toml_str(&text).unwrap_or_else(|e| panic!("{e}"))
}

/// config/sim.toml's text in lockstep on two buses: master on "left", slave on "right",
/// both node 1.
fn two_bus_text() -> String {
    let mut text = SIM_TOML.replace("sim-mode = \"paced\"", "sim-mode = \"lockstep\"");
    assert_eq!(text.matches(ONE_BUS).count(), 1);
    let one = |t: &str, from: &str, to: &str| {
        assert_eq!(t.matches(from).count(), 1, "{from}");
        t.replacen(from, to, 1)
    };
    text = one(
        &text,
        ONE_BUS,
        "[[bus]]\nname = \"left\"\ninterface = \"can0\"\nkind = \"sim\"\n",
    );
    text = one(
            &text,
            "\n[[axis]]\nname = \"master\"\n",
            "\n[[bus]]\nname = \"right\"\ninterface = \"can1\"\nkind = \"sim\"\nsim-mode = \"lockstep\"\n\n[[axis]]\nname = \"master\"\nbus = \"left\"\n",
        );
    text = one(
        &text,
        "name = \"slave\"\n",
        "name = \"slave\"\nbus = \"right\"\n",
    );
    text = one(&text, "node-id = 2\n", "node-id = 1\n");
    text
}

fn start(
    cfg: &Config,
) -> (
    Cycle<SimBus, NoTelemetry>,
    crossbeam_channel::Sender<rtobd::rt::CommandRequest>,
    Receiver<Event>,
) {
    let parts = cycle_parts(cfg).unwrap();
    let mut bus = sim_bus(cfg, SimBusMode::Lockstep).unwrap();
    bring_up(&mut bus, &parts, cfg.bus.sdo_timeout_ns()).unwrap();
    let (commands, command_rx) = bounded(16);
    let (events, event_rx) = bounded(100_000);
    let mut cycle = parts.build_cycle(bus, NoTelemetry, command_rx, events);
    cycle.enable_drives();
    (cycle, commands, event_rx)
}

/// Every cycle's (position, DOB, RTOB, torque) of both axes over `cycles` in bilateral
/// mode, and the bus counters at the end.
fn bilateral_run(cfg: &Config, cycles: usize) -> (Vec<[f64; 8]>, Cycle<SimBus, NoTelemetry>) {
    let (mut cycle, commands, _events) = start(cfg);
    commands
        .send(Command::SetMode(Mode::Bilateral).into())
        .unwrap();
    let mut trace = Vec::with_capacity(cycles);
    for _ in 0..cycles {
        cycle.run_once();
        let o = cycle.outputs();
        let row = |i: usize| {
            [
                o[i].estimate.theta_rad,
                o[i].estimate.dob_nm,
                o[i].estimate.rtob_nm,
                o[i].torque_nm,
            ]
        };
        let (m, s) = (row(0), row(1));
        trace.push([m[0], m[1], m[2], m[3], s[0], s[1], s[2], s[3]]);
    }
    assert_eq!(
        cycle.latch().flags(),
        0,
        "{}",
        rtobd::rt::describe_faults(cycle.latch().flags())
    );
    (trace, cycle)
}

#[test]
fn a_pair_across_two_buses_runs_exactly_as_on_one_bus() {
    let cycles = 3000;
    let (one, one_cycle) = bilateral_run(&config(false), cycles);
    let (two, two_cycle) = bilateral_run(&config(true), cycles);
    assert_eq!(two_cycle.bus.bus_count(), 2);
    // The hand moved the master, and the slave followed it over the other bus.
    let travel = one.iter().map(|r| r[0]).fold(0.0f64, |m, x| m.max(x.abs()));
    assert!(travel > 1.0, "the master moved {travel} rad");
    let last = two[cycles - 1];
    assert!(
        (last[0] - last[4]).abs() < 0.05 * travel,
        "slave follows: {last:?}"
    );
    // Bit for bit: the routing of each node-1 frame to its own bus's drive is exact.
    for (k, (a, b)) in one.iter().zip(&two).enumerate() {
        assert_eq!(a, b, "cycle {k}");
    }
    // Counters: one bus carried everything; on two, each its own axis's share.
    let (s1, s2) = (one_cycle.stats(), two_cycle.stats());
    assert_eq!((s1.bus_count, s2.bus_count), (1, 2));
    let per_bus =
        |s: &rtobd::rt::LoopStats, k: usize| (s.buses[k].frames_sent, s.buses[k].frames_received);
    let (left, right) = (per_bus(s2, 0), per_bus(s2, 1));
    assert_eq!(left, right, "symmetric axes, symmetric traffic");
    // SYNC and heartbeat go to each bus: two buses send one SYNC more per cycle.
    assert_eq!(
        left.1 + right.1,
        per_bus(s1, 0).1,
        "every reply counted once"
    );
    assert!(left.0 + right.0 > per_bus(s1, 0).0);
    assert_eq!(s2.buses[0].send_failures + s2.buses[1].send_failures, 0);
}

#[test]
fn bus_off_on_one_bus_stops_the_axes_of_every_bus_and_asks_to_restart_that_bus() {
    let cfg = config(true);
    let (mut cycle, commands, events) = start(&cfg);
    commands.send(Command::SetMode(Mode::Hold).into()).unwrap();
    for _ in 0..500 {
        cycle.run_once();
    }
    assert!(cycle.all_enabled());
    let off = rtobd::bus::decode_error_frame(0x2000_0040, &[0; 8]).unwrap();
    cycle.bus.inject_error(1, off);
    for _ in 0..600 {
        cycle.run_once();
    }
    assert!(cycle.latch().flags() & fault::BUS_OFF != 0);
    assert_eq!(cycle.mode(), Mode::FaultStop);
    // Both drives disabled, the one on the healthy bus too.
    for i in 0..2 {
        assert!(
            !cycle.bus.truth(i).unwrap().enabled,
            "drive {i} still enabled"
        );
    }
    let s = cycle.stats();
    assert_eq!(
        (s.buses[0].bus_off_events, s.buses[1].bus_off_events),
        (0, 1)
    );
    assert!(s.buses[1].bus_off && !s.buses[0].bus_off);
    let asked: Vec<u8> = events
        .try_iter()
        .filter_map(|e| match e {
            Event::BusOffRecoveryRequested { bus, .. } => Some(bus),
            _ => None,
        })
        .collect();
    assert_eq!(asked, [1], "bus 1, once so far");
    // Restarted, the fault clears and both come back.
    cycle.bus.recover(1);
    cycle.run_once();
    commands.send(Command::ClearFault.into()).unwrap();
    for _ in 0..500 {
        cycle.run_once();
    }
    assert_eq!(cycle.latch().flags(), 0);
    assert!(cycle.all_enabled());
}

/// config/console.toml (28 axes, 14 pairs, 4 buses, CiA 402 and Damiao mixed) in
/// lockstep: every drive enables, and in bilateral mode every slave follows its master,
/// pairs whose two sides are on different buses (and protocols) included.
#[test]
fn the_whole_console_runs_and_every_slave_follows_its_master() {
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/config/console.toml"))
        .unwrap()
        .replace("sim-mode = \"paced\"", "sim-mode = \"lockstep\"");
    let cfg = Config::from_toml_str(&text).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(
        (cfg.axes.len(), cfg.pairs.len(), cfg.bus.interfaces.len()),
        (28, 14, 4)
    );
    let (mut cycle, commands, _events) = start(&cfg);
    commands
        .send(Command::SetMode(Mode::Bilateral).into())
        .unwrap();
    let hz = f64::from(cfg.daemon.loop_rate_hz);
    let mut travel = vec![0.0f64; cfg.axes.len()];
    let mut worst_error = vec![0.0f64; cfg.pairs.len()];
    for k in 0..(3.0 * hz) as usize {
        cycle.run_once();
        let o = cycle.outputs();
        for (i, t) in travel.iter_mut().enumerate() {
            *t = t.max(o[i].estimate.theta_rad.abs());
        }
        // After the first second (alignment and the hand's start).
        if k as f64 >= hz {
            for (p, e) in cfg.pairs.iter().zip(&mut worst_error) {
                *e = e.max((o[p.master].estimate.theta_rad - o[p.slave].estimate.theta_rad).abs());
            }
        }
    }
    assert_eq!(
        cycle.latch().flags(),
        0,
        "{}",
        rtobd::rt::describe_faults(cycle.latch().flags())
    );
    assert!(cycle.all_enabled());
    for (p, e) in cfg.pairs.iter().zip(&worst_error) {
        let moved = travel[p.master];
        assert!(
            moved > 0.1,
            "pair {}: the master moved only {moved} rad",
            p.name
        );
        // Measured: at most 0.0023 rad of 0.32 (0.7 %); CiA 402 and MIT sides alike.
        assert!(
            *e < 0.02 * moved,
            "pair {}: slave off by {e} rad of {moved}",
            p.name
        );
    }
    let s = cycle.stats();
    for k in 0..4 {
        let b = &s.buses[k];
        assert!(
            b.frames_received > 0 && b.send_failures == 0 && b.error_frames == 0,
            "bus {k}: {b:?}"
        );
    }
    // The Damiao buses carry their 8 motors' commands and nothing else (no SYNC, no host
    // heartbeat: those go only to the bus with CiA 402 axes), one frame each per cycle.
    for k in 1..4 {
        assert_eq!(s.buses[k].frames_sent, 8 * s.cycles, "bus {k}");
    }
    assert!(
        s.buses[0].frames_sent >= 5 * s.cycles,
        "SYNC and 4 RPDOs per cycle on bus 0: {:?}",
        s.buses[0]
    );
}

/// The clutch pedal is read on its own bus only: its id on another bus (another node
/// there) neither engages nor releases the clutch.
#[test]
fn the_clutch_pedal_is_read_on_its_bus_only() {
    // config(true), plus the pedal on "right".
    let mut cfg_text = two_bus_text();
    cfg_text.push_str(
        "\n[clutch]\npedal = { bus = \"right\", can-id = 0x18A, byte = 0, bit = 2, pressed-when = 1, timeout-ms = 100.0 }\n",
    );
    let cfg = Config::from_toml_str(&cfg_text).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(cfg.clutch.pedal_bus, 1);
    let (mut cycle, commands, _events) = start(&cfg);
    commands
        .send(Command::SetMode(Mode::Bilateral).into())
        .unwrap();
    let pedal = |pressed: bool| {
        rtobd::drive::CanFrame::new(0x18A, &[if pressed { 0x04 } else { 0 }]).unwrap()
    };
    // Released on its bus every 10 ms (its timeout is 100 ms).
    let run = |cycle: &mut Cycle<SimBus, NoTelemetry>,
               n: usize,
               wrong_bus_pressed: bool,
               pressed: bool| {
        for k in 0..n {
            if k % 10 == 0 {
                cycle.bus.inject_frame(1, pedal(pressed));
            }
            if wrong_bus_pressed {
                cycle.bus.inject_frame(0, pedal(true));
            }
            cycle.run_once();
        }
    };
    run(&mut cycle, 500, false, false);
    assert!(!cycle.clutch(), "released on its bus");
    run(&mut cycle, 300, true, false);
    assert!(
        !cycle.clutch(),
        "the same id pressed on the other bus is not the pedal"
    );
    run(&mut cycle, 50, false, true);
    assert!(cycle.clutch(), "pressed on its bus engages the clutch");
    assert_eq!(cycle.latch().flags(), 0);
}
