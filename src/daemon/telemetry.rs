//! The daemon's telemetry sink: runs in the real-time thread, so it only copies into
//! preallocated storage and uses `try_send` (a full channel drops the status, counted).

use crate::ipc::{
    AxisEstimate, EstimatePublisher, EstimateSample, ServiceNames, StatusPublisher, StatusSample,
    MAX_AXES,
};
use crate::rt::{AxisOutput, FaultLatch, LoopStats, Mode, Telemetry};
use crossbeam_channel::{Receiver, Sender};

/// A copy of the loop's state, sent to the main thread at the status rate.
#[derive(Debug, Clone, Copy)]
pub struct StatusSnapshot {
    pub cycle: u64,
    pub time_ns: u64,
    pub mode: Mode,
    pub fault_flags: u32,
    pub faulted_axes: u32,
    pub overruns: u64,
    pub skipped_periods: u64,
    pub missed_feedback: u64,
    pub dropped_events: u64,
    pub send_failures: u64,
    pub receive_failures: u64,
    pub saturated_commands: u64,
    /// Wake-up latency percentiles p50, p90, p99, max, ns.
    pub wakeup_ns: [u64; 4],
    /// Compute time percentiles p50, p99, max, ns.
    pub compute_ns: [u64; 3],
    pub axis_count: usize,
    pub axes: [AxisOutput; MAX_AXES],
    pub dropped_status: u64,
}

impl StatusSnapshot {
    /// One line for `--print`.
    pub fn line(&self, names: &[String]) -> String {
        let mut s = format!(
            "t={:8.3}s {:9}",
            self.time_ns as f64 * 1e-9,
            self.mode.name()
        );
        for (i, a) in self.axes.iter().take(self.axis_count).enumerate() {
            let n = names.get(i).map_or("?", String::as_str);
            s.push_str(&format!(
                " | {n}: th={:+9.3} rad rtob={:+8.5} N*m dob={:+8.5} cmd={:+8.5}",
                a.estimate.theta_rad, a.estimate.rtob_nm, a.estimate.dob_nm, a.torque_nm
            ));
        }
        if self.fault_flags != 0 {
            s.push_str(&format!(
                " | FAULT: {}",
                crate::rt::describe_faults(self.fault_flags)
            ));
        }
        s
    }
}

/// Where the real-time thread's samples go: the main thread (status for rtobctl and
/// `--print`) and the shared-memory publisher thread. All `try_send` into preallocated
/// bounded channels: iceoryx2's `loan` allocates a little per sample, so it runs on its
/// own (non-real-time) thread, one copy away, and the cycle stays allocation-free.
pub struct DaemonTelemetry {
    tx: Sender<StatusSnapshot>,
    estimates: Sender<EstimateSample>,
    statuses: Sender<StatusSample>,
    sample: EstimateSample,
    snapshot: StatusSnapshot,
    last_fault_cycle: u64,
    /// Samples the publisher thread could not take (it fell behind).
    pub dropped_samples: u64,
    bus_load_pct: f32,
}

impl DaemonTelemetry {
    pub fn new(
        tx: Sender<StatusSnapshot>,
        estimates: Sender<EstimateSample>,
        statuses: Sender<StatusSample>,
        axis_count: usize,
        bus_load_pct: f32,
    ) -> Self {
        Self {
            tx,
            estimates,
            statuses,
            sample: EstimateSample {
                axis_count: axis_count.min(MAX_AXES) as u32,
                ..EstimateSample::default()
            },
            last_fault_cycle: crate::ipc::NO_FAULT_CYCLE,
            dropped_samples: 0,
            bus_load_pct,
            snapshot: StatusSnapshot {
                cycle: 0,
                time_ns: 0,
                mode: Mode::Idle,
                fault_flags: 0,
                faulted_axes: 0,
                overruns: 0,
                skipped_periods: 0,
                missed_feedback: 0,
                dropped_events: 0,
                send_failures: 0,
                receive_failures: 0,
                saturated_commands: 0,
                wakeup_ns: [0; 4],
                compute_ns: [0; 3],
                axis_count: axis_count.min(MAX_AXES),
                axes: [AxisOutput::default(); MAX_AXES],
                dropped_status: 0,
            },
        }
    }
}

impl Telemetry for DaemonTelemetry {
    /// Real-time safe: copies.
    fn on_cycle(
        &mut self,
        cycle: u64,
        time_ns: u64,
        mode: Mode,
        fault_flags: u32,
        axes: &[AxisOutput],
    ) {
        let s = &mut self.snapshot;
        s.cycle = cycle;
        s.time_ns = time_ns;
        s.mode = mode;
        s.fault_flags = fault_flags;
        let n = s.axis_count.min(axes.len());
        s.axes[..n].copy_from_slice(&axes[..n]);
        if fault_flags != 0 && self.last_fault_cycle == crate::ipc::NO_FAULT_CYCLE {
            self.last_fault_cycle = cycle;
        }
        let e = &mut self.sample;
        e.cycle = cycle;
        e.monotonic_ns = crate::bus::monotonic_now_ns();
        e.mode = mode as u32;
        e.fault_flags = fault_flags;
        for (slot, a) in e.axes.iter_mut().zip(axes) {
            *slot = AxisEstimate {
                position_rad: a.estimate.theta_rad,
                velocity_rad_s: a.estimate.omega_rad_s,
                current_cmd_a: a.current_a,
                dob_nm: a.estimate.dob_nm,
                rtob_nm: a.estimate.rtob_nm,
                gravity_nm: a.estimate.gravity_nm,
                friction_nm: a.estimate.friction_nm,
                torque_cmd_nm: a.torque_nm,
            };
        }
        if self.estimates.try_send(self.sample).is_err() {
            self.dropped_samples += 1;
        }
    }

    /// Real-time safe: percentiles are one pass over fixed histograms; `try_send`.
    fn on_status(&mut self, mode: Mode, latch: &FaultLatch, stats: &LoopStats) {
        let s = &mut self.snapshot;
        s.mode = mode;
        s.fault_flags = latch.flags();
        s.faulted_axes = latch.axis_mask();
        s.overruns = stats.overruns;
        s.skipped_periods = stats.skipped_periods;
        s.missed_feedback = stats.missed_feedback;
        s.dropped_events = stats.dropped_events;
        s.send_failures = stats.send_failures;
        s.receive_failures = stats.receive_failures;
        s.saturated_commands = stats.saturated_commands;
        let w = &stats.wakeup_latency;
        s.wakeup_ns = [
            w.percentile_ns(0.5),
            w.percentile_ns(0.9),
            w.percentile_ns(0.99),
            w.max_ns(),
        ];
        let c = &stats.compute;
        s.compute_ns = [c.percentile_ns(0.5), c.percentile_ns(0.99), c.max_ns()];
        let sat = |ns: u64| ns.min(u64::from(u32::MAX)) as u32;
        let st = StatusSample {
            mode: mode as u32,
            fault_flags: latch.flags(),
            faulted_axis_mask: latch.axis_mask(),
            cycles: stats.cycles,
            overruns: stats.overruns,
            missed_frames: stats.missed_feedback,
            monotonic_ns: crate::bus::monotonic_now_ns(),
            wakeup_latency_p50_ns: sat(s.wakeup_ns[0]),
            wakeup_latency_p90_ns: sat(s.wakeup_ns[1]),
            wakeup_latency_p99_ns: sat(s.wakeup_ns[2]),
            wakeup_latency_max_ns: sat(s.wakeup_ns[3]),
            compute_p50_ns: sat(s.compute_ns[0]),
            compute_p99_ns: sat(s.compute_ns[1]),
            compute_max_ns: sat(s.compute_ns[2]),
            bus_load_pct: self.bus_load_pct,
            dropped_events: stats.dropped_events + self.dropped_samples,
            last_fault_cycle: if latch.is_faulted() {
                latch.first_cycle().unwrap_or(self.last_fault_cycle)
            } else {
                self.last_fault_cycle
            },
            ..StatusSample::default()
        };
        if self.statuses.try_send(st).is_err() {
            self.dropped_samples += 1;
        }
        if self.tx.try_send(*s).is_err() {
            self.snapshot.dropped_status += 1;
        }
    }
}

/// The shared-memory publisher thread: creates the iceoryx2 ports on itself (they are
/// not `Send`), reports readiness, then publishes whatever the real-time thread sends
/// until both channels close.
pub fn spawn_publisher(
    estimate: (String, String),
    status: (String, String),
    estimates: Receiver<EstimateSample>,
    statuses: Receiver<StatusSample>,
) -> anyhow::Result<std::thread::JoinHandle<()>> {
    let (ready_tx, ready_rx) = crossbeam_channel::bounded::<Result<(), String>>(1);
    let h = std::thread::Builder::new()
        .name("rtobd-ipc".into())
        .spawn(move || {
            let est = EstimatePublisher::new(ServiceNames {
                data: &estimate.0,
                event: &estimate.1,
            });
            let st = StatusPublisher::new(ServiceNames {
                data: &status.0,
                event: &status.1,
            });
            let (mut est, mut st) = match (est, st) {
                (Ok(a), Ok(b)) => (a, b),
                (Err(e), _) | (_, Err(e)) => {
                    let _ = ready_tx.send(Err(format!("{e}")));
                    return;
                }
            };
            let _ = ready_tx.send(Ok(()));
            loop {
                crossbeam_channel::select! {
                    recv(estimates) -> m => match m {
                        Ok(s) => { let _ = est.publish(&s); }
                        Err(_) => break,
                    },
                    recv(statuses) -> m => match m {
                        Ok(s) => { let _ = st.publish(&s); }
                        Err(_) => break,
                    },
                }
            }
        })?;
    match ready_rx.recv() {
        Ok(Ok(())) => Ok(h),
        Ok(Err(e)) => anyhow::bail!("shared-memory services: {e}"),
        Err(_) => anyhow::bail!("shared-memory publisher thread ended before it started"),
    }
}

/// The daemon's telemetry for `cfg`: the shared-memory publisher thread (ports created and
/// checked now, before anything is powered) and the real-time side feeding it, which also
/// sends status snapshots to `status`.
pub fn start_telemetry(
    cfg: &crate::config::Config,
    status: Sender<StatusSnapshot>,
) -> anyhow::Result<(DaemonTelemetry, std::thread::JoinHandle<()>)> {
    let (est_tx, est_rx) = crossbeam_channel::bounded(256);
    let (st_tx, st_rx) = crossbeam_channel::bounded(16);
    let ipc = &cfg.ipc;
    let publisher = spawn_publisher(
        (ipc.estimate_service.clone(), ipc.event_service.clone()),
        (
            ipc.status_service.clone(),
            format!("{}/event", ipc.status_service),
        ),
        est_rx,
        st_rx,
    )?;
    let telemetry = DaemonTelemetry::new(
        status,
        est_tx,
        st_tx,
        cfg.axes.len(),
        (cfg.bus_load.utilisation * 100.0) as f32,
    );
    Ok((telemetry, publisher))
}
