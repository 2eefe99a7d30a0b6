//! The daemon's lifecycle around its buses, written once for every user (the daemon,
//! `rtobd calibrate`, the tests): open the configured buses, bring the drives up
//! (configure), hand the buses to the job (activate, run, deactivate), take the drives
//! down (shut down). Nothing here runs on the real-time thread.

use super::setup::{sim_bus, CycleParts};
use crate::bus::{BusSet, SimBusMode, SocketCanBus};
use crate::config::{BusKind, Config};
use crate::rt::bringup::{bring_up_cia402, take_down_cia402};

/// Work to do on the configured buses, whatever their type.
pub trait OnBus {
    type Output;
    /// Run with the opened buses (the drives not yet brought up).
    fn run<B: BusSet + Send + 'static>(self, bus: B) -> anyhow::Result<Self::Output>;
}

/// Open the buses `cfg` names (the in-process simulated drives in `sim_mode`, or the
/// SocketCAN interfaces) and run `job` on them.
pub fn with_configured_bus<J: OnBus>(
    cfg: &Config,
    sim_mode: SimBusMode,
    job: J,
) -> anyhow::Result<J::Output> {
    match cfg.bus.kind {
        BusKind::Sim => job.run(sim_bus(cfg, sim_mode)?),
        BusKind::Socketcan => {
            let buses = cfg
                .socketcan_configs()
                .iter()
                .map(|sc| {
                    SocketCanBus::open(sc)
                        .map_err(|e| anyhow::anyhow!("CAN interface {}: {e}", sc.interface))
                })
                .collect::<anyhow::Result<Vec<_>>>()?;
            job.run(buses)
        }
    }
}

/// Configure every CiA 402 drive over SDO (mode, PDOs, heartbeats, watchdogs) before
/// anything is powered: a refusal stops here and nothing moves.
pub fn bring_up<B: BusSet>(
    bus: &mut B,
    parts: &CycleParts,
    sdo_timeout_ns: u64,
) -> anyhow::Result<()> {
    for (k, s) in &parts.cia402_startup {
        let mut result = Ok(());
        bus.with_bus(*k, &mut |b| result = bring_up_cia402(b, s, sdo_timeout_ns));
        result.map_err(|e| {
            anyhow::anyhow!(
                "drive bring-up failed (node {} on bus {k}): {e}",
                s.node.get()
            )
        })?;
    }
    Ok(())
}

/// After the safe stop: put every CiA 402 drive back to pre-operational with its
/// supervision off, best effort (the drives are disabled already; their own watchdogs
/// remove torque should this not reach them).
pub fn take_down<B: BusSet>(bus: &mut B, parts: &CycleParts) {
    for (k, s) in &parts.cia402_startup {
        bus.with_bus(*k, &mut |b| {
            let _ = take_down_cia402(b, s);
        });
    }
}
