//! The daemon's cycle built from `config/sim.toml` the way `rtobd` builds it, on any bus,
//! with nothing touching the joints (no disturbance, no hand): calibration conditions.

use crossbeam_channel::{bounded, Receiver, Sender};
use rtobd::bus::BusSet;
use rtobd::config::Config;
use rtobd::daemon::lifecycle::bring_up;
use rtobd::daemon::setup::cycle_parts;
use rtobd::rt::{AxisSpec, CommandRequest, Cycle, Event, NoTelemetry};
use rtobd::sim::Environment;

/// config/sim.toml in free motion.
pub fn free_motion_config() -> Config {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/config/sim.toml");
    let mut cfg = Config::load(path).unwrap();
    for a in &mut cfg.axes {
        a.sim.environment = Environment::default();
    }
    cfg
}

/// Drives brought up on `bus`, then the cycle (drives not yet enabled), its command
/// sender, event receiver and the axes' specs.
pub fn cycle_on<B: BusSet>(
    mut bus: B,
    cfg: &Config,
) -> (
    Cycle<B, NoTelemetry>,
    Sender<CommandRequest>,
    Receiver<Event>,
    Vec<AxisSpec>,
) {
    let parts = cycle_parts(cfg).unwrap();
    bring_up(&mut bus, &parts, 200_000_000).unwrap();
    let (cmd_tx, cmd_rx) = bounded::<CommandRequest>(16);
    let (ev_tx, ev_rx) = bounded::<Event>(100_000);
    let cycle = parts.build_cycle(bus, NoTelemetry, cmd_rx, ev_tx);
    (cycle, cmd_tx, ev_rx, parts.axes)
}
