//! The daemon's telemetry: the sink in the real-time thread, which only copies into
//! preallocated storage and uses `try_send`, and the shared-memory publisher thread.
//! Every sample that does not reach a reader is counted where that happens
//! ([`TelemetryCounters`]).

use crate::bus::MAX_BUSES;
use crate::ipc::{
    ArmEstimate, AxisEstimate, EstimatePublisher, EstimateSample, IpcDir, StatusPublisher,
    StatusSample, MAX_ARMS, MAX_AXES, TIP_FORCE_VALID, TIP_TORQUE_VALID,
};
use crate::model::arm::TipWrench;
use crate::rt::{AxisOutput, BusCounters, ControlState, FaultLatch, LoopStats, Mode, Telemetry};
use crossbeam_channel::{Receiver, Sender};
use std::sync::atomic::{AtomicU64, Ordering::Relaxed};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// Where telemetry samples get lost, each counted by the thread where it happens: the
/// real-time thread (publisher queue full), the publisher thread (iceoryx2). Read by the
/// control server (`rtobctl stats`), the daemon's log and the status sample. Relaxed
/// atomics: wait-free on every side.
#[derive(Debug, Default)]
pub struct TelemetryCounters {
    estimates_not_queued: AtomicU64,
    statuses_not_queued: AtomicU64,
    estimates_published: AtomicU64,
    publish_failures: AtomicU64,
    notify_failures: AtomicU64,
    reader_misses: AtomicU64,
    estimate_readers: AtomicU64,
    dead_readers_removed: AtomicU64,
}

/// A reading of [`TelemetryCounters`]: totals since the daemon started.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct TelemetryDrops {
    /// Estimate samples the real-time thread could not queue for the publisher thread.
    pub estimates_not_queued: u64,
    /// Status samples the real-time thread could not queue for the publisher thread.
    pub statuses_not_queued: u64,
    /// Estimate samples handed to iceoryx2.
    pub estimates_published: u64,
    /// Samples of either topic lost inside iceoryx2 (loan or send failed).
    pub publish_failures: u64,
    /// Wake-ups that failed (the samples were delivered).
    pub notify_failures: u64,
    /// Estimate samples a connected reader's full buffer refused, summed over readers.
    pub reader_misses: u64,
    /// Estimate readers connected at the latest sample.
    pub estimate_readers: u64,
    /// iceoryx2 nodes whose process died without closing its ports, cleaned up by the
    /// daemon: its own killed readers, and any other dead node on the machine (iceoryx2's
    /// cleanup scans them all).
    pub dead_readers_removed: u64,
}

impl TelemetryDrops {
    /// Samples the daemon lost before any reader could get them.
    pub fn lost_before_readers(&self) -> u64 {
        self.estimates_not_queued + self.statuses_not_queued + self.publish_failures
    }

    /// Every loss and failure together: non-zero means some reader lacks samples.
    pub fn total(&self) -> u64 {
        self.lost_before_readers() + self.notify_failures + self.reader_misses
    }
}

impl TelemetryCounters {
    /// Wait-free reading of all counters.
    pub fn read(&self) -> TelemetryDrops {
        TelemetryDrops {
            estimates_not_queued: self.estimates_not_queued.load(Relaxed),
            statuses_not_queued: self.statuses_not_queued.load(Relaxed),
            estimates_published: self.estimates_published.load(Relaxed),
            publish_failures: self.publish_failures.load(Relaxed),
            notify_failures: self.notify_failures.load(Relaxed),
            reader_misses: self.reader_misses.load(Relaxed),
            estimate_readers: self.estimate_readers.load(Relaxed),
            dead_readers_removed: self.dead_readers_removed.load(Relaxed),
        }
    }

    /// The publisher thread's counters (it is their only writer).
    fn store_published(&self, est: &EstimatePublisher, st: &StatusPublisher) {
        let (e, s) = (est.stats(), st.stats());
        self.estimates_published.store(e.published, Relaxed);
        self.publish_failures.store(e.lost() + s.lost(), Relaxed);
        self.notify_failures
            .store(e.notify_failures + s.notify_failures, Relaxed);
        self.reader_misses.store(e.reader_misses, Relaxed);
        self.estimate_readers.store(u64::from(e.readers), Relaxed);
    }
}

/// Turns increases of the drop counters into log lines, at most one per `interval`, so a
/// persistent loss cannot flood the journal.
#[derive(Debug)]
pub struct DropLog {
    interval: Duration,
    last_logged: Option<Instant>,
    logged: TelemetryDrops,
}

impl DropLog {
    pub fn new(interval: Duration) -> Self {
        Self {
            interval,
            last_logged: None,
            logged: TelemetryDrops::default(),
        }
    }

    /// A log line if `now_drops` has losses not yet reported and the interval has passed
    /// since the previous line.
    pub fn poll(&mut self, now_drops: TelemetryDrops, now: Instant) -> Option<String> {
        if now_drops.total() == self.logged.total()
            || self
                .last_logged
                .is_some_and(|t| now.duration_since(t) < self.interval)
        {
            return None;
        }
        let d = |a: u64, b: u64| a - b.min(a);
        let o = self.logged;
        let line = format!(
            "telemetry losses since the last report: {} estimates and {} status samples \
             not queued (publisher thread behind), {} lost in iceoryx2, {} wake-ups failed, \
             {} samples missed by full reader buffers ({} readers connected)",
            d(now_drops.estimates_not_queued, o.estimates_not_queued),
            d(now_drops.statuses_not_queued, o.statuses_not_queued),
            d(now_drops.publish_failures, o.publish_failures),
            d(now_drops.notify_failures, o.notify_failures),
            d(now_drops.reader_misses, o.reader_misses),
            now_drops.estimate_readers,
        );
        self.logged = now_drops;
        self.last_logged = Some(now);
        Some(line)
    }
}

/// A copy of the loop's state, sent to the main thread at the status rate.
#[derive(Debug, Clone, Copy)]
pub struct StatusSnapshot {
    pub cycle: u64,
    pub time_ns: u64,
    pub mode: Mode,
    pub fault_flags: u32,
    pub faulted_axes: u64,
    pub control: ControlState,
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
    pub arm_count: usize,
    pub arms: [TipWrench; MAX_ARMS],
    pub dropped_status: u64,
    /// Each bus's counters (the first `bus_count`).
    pub bus_count: usize,
    pub buses: [BusCounters; MAX_BUSES],
}

impl StatusSnapshot {
    /// Before the first cycle: idle, no faults, every counter zero.
    pub fn idle(axis_count: usize, arm_count: usize) -> Self {
        Self {
            cycle: 0,
            time_ns: 0,
            mode: Mode::Idle,
            fault_flags: 0,
            faulted_axes: 0,
            control: ControlState::default(),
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
            arm_count: arm_count.min(MAX_ARMS),
            arms: [TipWrench::default(); MAX_ARMS],
            dropped_status: 0,
            bus_count: 0,
            buses: [BusCounters::default(); MAX_BUSES],
        }
    }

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
    counters: Arc<TelemetryCounters>,
    sample: EstimateSample,
    snapshot: StatusSnapshot,
    last_fault_cycle: u64,
    bus_load_pct: f32,
}

impl DaemonTelemetry {
    pub fn new(
        tx: Sender<StatusSnapshot>,
        estimates: Sender<EstimateSample>,
        statuses: Sender<StatusSample>,
        counters: Arc<TelemetryCounters>,
        axis_count: usize,
        arm_count: usize,
        bus_load_pct: f32,
    ) -> Self {
        Self {
            tx,
            estimates,
            statuses,
            counters,
            sample: EstimateSample {
                axis_count: axis_count.min(MAX_AXES) as u32,
                arm_count: arm_count.min(MAX_ARMS) as u32,
                ..EstimateSample::default()
            },
            last_fault_cycle: crate::ipc::NO_FAULT_CYCLE,
            bus_load_pct,
            snapshot: StatusSnapshot::idle(axis_count, arm_count),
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
        arms: &[TipWrench],
    ) {
        let s = &mut self.snapshot;
        s.cycle = cycle;
        s.time_ns = time_ns;
        s.mode = mode;
        s.fault_flags = fault_flags;
        let n = s.axis_count.min(axes.len());
        s.axes[..n].copy_from_slice(&axes[..n]);
        let n = s.arm_count.min(arms.len());
        s.arms[..n].copy_from_slice(&arms[..n]);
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
        for (slot, w) in e.arms.iter_mut().zip(arms) {
            *slot = ArmEstimate {
                force_base_n: w.force_base_n,
                torque_base_nm: w.torque_base_nm,
                force_tool_n: w.force_tool_n,
                torque_tool_nm: w.torque_tool_nm,
                valid: if w.force_valid { TIP_FORCE_VALID } else { 0 }
                    | if w.torque_valid { TIP_TORQUE_VALID } else { 0 },
                reserved: 0,
            };
        }
        if self.estimates.try_send(self.sample).is_err() {
            self.counters.estimates_not_queued.fetch_add(1, Relaxed);
        }
    }

    /// Real-time safe: percentiles are one pass over fixed histograms; `try_send`.
    fn on_status(
        &mut self,
        mode: Mode,
        control: ControlState,
        latch: &FaultLatch,
        stats: &LoopStats,
    ) {
        let s = &mut self.snapshot;
        s.mode = mode;
        s.control = control;
        s.fault_flags = latch.flags();
        s.faulted_axes = latch.axis_mask();
        s.overruns = stats.overruns;
        s.skipped_periods = stats.skipped_periods;
        s.missed_feedback = stats.missed_feedback;
        s.dropped_events = stats.dropped_events;
        s.send_failures = stats.send_failures;
        s.receive_failures = stats.receive_failures;
        s.saturated_commands = stats.saturated_commands;
        s.bus_count = stats.bus_count;
        s.buses = stats.buses;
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
            clutch_engaged: u32::from(control.clutch_engaged),
            handed_off_pairs: control.handed_off_pairs,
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
            dropped_events: stats.dropped_events,
            last_fault_cycle: if latch.is_faulted() {
                latch.first_cycle().unwrap_or(self.last_fault_cycle)
            } else {
                self.last_fault_cycle
            },
            ..StatusSample::default()
        };
        if self.statuses.try_send(st).is_err() {
            self.counters.statuses_not_queued.fetch_add(1, Relaxed);
        }
        if self.tx.try_send(*s).is_err() {
            self.snapshot.dropped_status += 1;
        }
    }
}

/// The shared-memory publisher thread: creates the iceoryx2 ports on itself (they are
/// not `Send`), reports readiness, then publishes whatever the real-time thread sends
/// until both channels close. It fills each status sample's telemetry counters, updates
/// `counters` after every sample and, once a second, removes readers that died.
pub fn spawn_publisher(
    ipc_dir: IpcDir,
    estimate_service: String,
    status_service: String,
    estimates: Receiver<EstimateSample>,
    statuses: Receiver<StatusSample>,
    counters: Arc<TelemetryCounters>,
) -> anyhow::Result<std::thread::JoinHandle<()>> {
    let (ready_tx, ready_rx) = crossbeam_channel::bounded::<Result<(), String>>(1);
    let h = std::thread::Builder::new()
        .name("rtobd-ipc".into())
        .spawn(move || {
            let est = EstimatePublisher::new(&ipc_dir, &estimate_service);
            let st = StatusPublisher::new(&ipc_dir, &status_service);
            let (mut est, mut st) = match (est, st) {
                (Ok(a), Ok(b)) => (a, b),
                (Err(e), _) | (_, Err(e)) => {
                    let _ = ready_tx.send(Err(format!("{e}")));
                    return;
                }
            };
            let _ = ready_tx.send(Ok(()));
            let mut last_cleanup = Instant::now();
            // Until both channels are closed and drained: the samples queued when the
            // loop stops still go out.
            let (never_est, never_st) = (
                crossbeam_channel::never::<EstimateSample>(),
                crossbeam_channel::never::<StatusSample>(),
            );
            let (mut est_open, mut st_open) = (true, true);
            while est_open || st_open {
                crossbeam_channel::select! {
                    recv(if est_open { &estimates } else { &never_est }) -> m => match m {
                        Ok(s) => { let _ = est.publish(&s); }
                        Err(_) => est_open = false,
                    },
                    recv(if st_open { &statuses } else { &never_st }) -> m => match m {
                        Ok(mut s) => {
                            let d = counters.read();
                            s.estimates_not_queued = d.estimates_not_queued;
                            s.statuses_not_queued = d.statuses_not_queued;
                            s.publish_failures = d.publish_failures;
                            s.notify_failures = d.notify_failures;
                            s.reader_misses = d.reader_misses;
                            s.estimate_readers = d.estimate_readers.min(u64::from(u32::MAX)) as u32;
                            let _ = st.publish(&s);
                        }
                        Err(_) => st_open = false,
                    },
                }
                counters.store_published(&est, &st);
                if last_cleanup.elapsed() >= Duration::from_secs(1) {
                    last_cleanup = Instant::now();
                    let removed = est.remove_dead_readers();
                    counters.dead_readers_removed.fetch_add(removed, Relaxed);
                }
            }
        })?;
    match ready_rx.recv() {
        Ok(Ok(())) => Ok(h),
        Ok(Err(e)) => anyhow::bail!("shared-memory services: {e}"),
        Err(_) => anyhow::bail!("shared-memory publisher thread ended before it started"),
    }
}

/// Capacity of the real-time thread's queue to the publisher thread: half a second of
/// samples (at least 256), so the publisher thread may be descheduled that long before
/// a sample is lost.
pub fn estimate_queue_capacity(loop_rate_hz: u32) -> usize {
    (loop_rate_hz as usize / 2).max(256)
}

/// Where the telemetry publishes and what the real-time sink puts in every sample.
#[derive(Debug, Clone)]
pub struct TelemetrySetup {
    /// Where the services live, beside the control socket ([`IpcDir::beside_socket`]).
    pub ipc_dir: IpcDir,
    /// The command group, which may enter `ipc_dir` (readers outside it cannot).
    pub group_id: Option<u32>,
    pub estimate_service: String,
    pub status_service: String,
    /// Sizes the real-time queue ([`estimate_queue_capacity`]).
    pub loop_rate_hz: u32,
    pub axis_count: usize,
    pub arm_count: usize,
    /// The busiest bus's worst-case load, %.
    pub bus_load_pct: f32,
}

impl TelemetrySetup {
    /// The daemon's directory, services, rate, axes and bus load from `cfg`; fails if
    /// its command group does not exist.
    pub fn of(cfg: &crate::config::Config) -> anyhow::Result<Self> {
        Ok(Self {
            ipc_dir: IpcDir::beside_socket(&cfg.daemon.command_socket),
            group_id: super::run::command_group_id(cfg)?,
            estimate_service: cfg.ipc.estimate_service.clone(),
            status_service: cfg.ipc.status_service.clone(),
            loop_rate_hz: cfg.daemon.loop_rate_hz,
            axis_count: cfg.axes.len(),
            arm_count: cfg.arms.len(),
            // The busiest bus's.
            bus_load_pct: cfg
                .bus_load
                .iter()
                .map(|l| (l.utilisation * 100.0) as f32)
                .fold(0.0, f32::max),
        })
    }

    /// Starts the shared-memory publisher thread (ports created and checked now, before
    /// anything is powered) and returns the real-time side feeding it, which also sends
    /// status snapshots to `status`. Both count their losses in `counters`.
    pub fn start(
        self,
        status: Sender<StatusSnapshot>,
        counters: Arc<TelemetryCounters>,
    ) -> anyhow::Result<(DaemonTelemetry, std::thread::JoinHandle<()>)> {
        let (est_tx, est_rx) =
            crossbeam_channel::bounded(estimate_queue_capacity(self.loop_rate_hz));
        let (st_tx, st_rx) = crossbeam_channel::bounded(16);
        super::instance::prepare_ipc_dir(self.ipc_dir.path(), self.group_id)
            .map_err(|e| anyhow::anyhow!("shared-memory directory: {e}"))?;
        let publisher = spawn_publisher(
            self.ipc_dir,
            self.estimate_service,
            self.status_service,
            est_rx,
            st_rx,
            counters.clone(),
        )?;
        let telemetry = DaemonTelemetry::new(
            status,
            est_tx,
            st_tx,
            counters,
            self.axis_count,
            self.arm_count,
            self.bus_load_pct,
        );
        Ok((telemetry, publisher))
    }
}

/// The daemon's telemetry for `cfg` ([`TelemetrySetup::of`], then [`TelemetrySetup::start`]).
pub fn start_telemetry(
    cfg: &crate::config::Config,
    status: Sender<StatusSnapshot>,
    counters: Arc<TelemetryCounters>,
) -> anyhow::Result<(DaemonTelemetry, std::thread::JoinHandle<()>)> {
    TelemetrySetup::of(cfg)?.start(status, counters)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn losses_are_logged_with_their_deltas_at_most_once_per_interval() {
        let mut log = DropLog::new(Duration::from_secs(5));
        let t0 = Instant::now();
        let mut d = TelemetryDrops::default();
        assert_eq!(log.poll(d, t0), None, "nothing lost, nothing said");
        d.reader_misses = 990;
        d.estimate_readers = 3;
        let first = log.poll(d, t0).expect("the first loss is reported at once");
        assert!(
            first.contains("990 samples missed by full reader buffers (3 readers"),
            "{first}"
        );
        d.estimates_not_queued = 4;
        assert_eq!(log.poll(d, t0 + Duration::from_secs(4)), None, "within 5 s");
        d.publish_failures = 2;
        let second = log
            .poll(d, t0 + Duration::from_secs(5))
            .expect("after the interval");
        // Only what is new since the last line.
        assert!(
            second.contains("4 estimates and 0 status samples not queued"),
            "{second}"
        );
        assert!(second.contains("2 lost in iceoryx2"), "{second}");
        assert!(second.contains("0 samples missed"), "{second}");
        assert_eq!(
            log.poll(d, t0 + Duration::from_secs(60)),
            None,
            "nothing new"
        );
    }

    #[test]
    fn counters_read_back_what_each_thread_wrote() {
        let c = TelemetryCounters::default();
        c.estimates_not_queued.fetch_add(3, Relaxed);
        c.statuses_not_queued.fetch_add(1, Relaxed);
        c.reader_misses.store(7, Relaxed);
        let d = c.read();
        assert_eq!(d.lost_before_readers(), 4);
        assert_eq!(d.total(), 11);
    }
}
