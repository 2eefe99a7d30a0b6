//! The daemon's lifecycle around a bus, written once for every user (the daemon, `rtobd
//! calibrate`, the tests): open the configured bus, bring the drives up (configure),
//! hand the bus to the job (activate, run, deactivate), take the drives down (shut
//! down). Nothing here runs on the real-time thread.

use super::setup::{sim_bus, CycleParts};
use crate::bus::{CanBus, SimBusMode, SocketCanBus};
use crate::config::{BusKind, Config};
use crate::rt::bringup::{bring_up_cia402, take_down_cia402};

/// Work to do on the configured bus, whatever its type.
pub trait OnBus {
    type Output;
    /// Run with the opened bus (the drives not yet brought up).
    fn run<B: CanBus + Send + 'static>(self, bus: B) -> anyhow::Result<Self::Output>;
}

/// Open the bus `cfg` names (the in-process simulated drives in `sim_mode`, or the
/// SocketCAN interface) and run `job` on it.
pub fn with_configured_bus<J: OnBus>(
    cfg: &Config,
    sim_mode: SimBusMode,
    job: J,
) -> anyhow::Result<J::Output> {
    match cfg.bus.kind {
        BusKind::Sim => job.run(sim_bus(cfg, sim_mode)?),
        BusKind::Socketcan => {
            let sc = cfg
                .socketcan_config()
                .expect("a socketcan bus has its settings");
            job.run(SocketCanBus::open(&sc)?)
        }
    }
}

/// Configure every CiA 402 drive over SDO (mode, PDOs, heartbeats, watchdogs) before
/// anything is powered: a refusal stops here and nothing moves.
pub fn bring_up<B: CanBus>(
    bus: &mut B,
    parts: &CycleParts,
    sdo_timeout_ns: u64,
) -> anyhow::Result<()> {
    for s in &parts.cia402_startup {
        bring_up_cia402(bus, s, sdo_timeout_ns)
            .map_err(|e| anyhow::anyhow!("drive bring-up failed (node {}): {e}", s.node.get()))?;
    }
    Ok(())
}

/// After the safe stop: put every CiA 402 drive back to pre-operational with its
/// supervision off, best effort (the drives are disabled already; their own watchdogs
/// remove torque should this not reach them).
pub fn take_down<B: CanBus>(bus: &mut B, parts: &CycleParts) {
    for s in &parts.cia402_startup {
        let _ = take_down_cia402(bus, s);
    }
}
