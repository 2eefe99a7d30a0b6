//! rtob-log: records rtobd's shared-memory estimates and status to CSV and MCAP, shows a
//! live rate/drop line, and plots CSV recordings. Run `rtob-log --help`.

use anyhow::{Context, Result};
use rtobd::ipc::foxglove::FoxgloveBridge;
use rtobd::ipc::record::{plot_csv, CsvRecorder, CycleTracker, McapRecorder};
use rtobd::ipc::{
    fault, EstimateSample, EstimateSubscriber, IpcError, Mode, StatusSample, StatusSubscriber,
    ESTIMATE_SERVICE, MAX_ARMS, MAX_AXES, STATUS_SERVICE,
};
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// Record rtobd's shared-memory estimates and status to CSV and MCAP, with a live
/// rate/drop line; or plot a CSV recording.
///
/// Recording (the default; stops after --duration, after --samples, or on Ctrl-C /
/// SIGTERM). Without --csv and --mcap only the live line is shown (a monitor). The live
/// line on stderr, once a second: samples/s over the last second, samples so far, drops
/// (gaps in the cycle counter: samples the daemon published that this reader lost),
/// restarts (the cycle counter went backwards: the daemon restarted), and the latest
/// status (mode, faults, overruns).
#[derive(Debug, Default, clap::Parser)]
#[command(name = "rtob-log", version)]
struct Options {
    /// Write every estimate sample as a CSV row. Header: t_s,monotonic_ns,cycle,mode,
    /// fault_flags, then per axis k axisK_position_rad, axisK_velocity_rad_s,
    /// axisK_current_cmd_a, axisK_dob_nm, axisK_rtob_nm, axisK_gravity_nm,
    /// axisK_friction_nm, axisK_torque_cmd_nm, then per arm k (when the daemon drives
    /// [[arm]]s) armK_tip_force_{x,y,z}_n, armK_tip_torque_{x,y,z}_nm (base frame), the
    /// same in the tool frame (armK_tip_force_tool_x_n, ...) and armK_tip_valid (bit 0
    /// force, bit 1 torque). t_s counts from the first recorded sample.
    #[arg(long, value_name = "FILE")]
    csv: Option<PathBuf>,
    /// Write estimates (/rtobd/estimate) and status (/rtobd/status) as JSON messages with
    /// JSON schemas to an MCAP file (Foxglove, the `mcap` Python package). Log times are
    /// the daemon's monotonic stamps mapped to wall-clock time. Indexed, uncompressed
    /// chunks; flushed once a second, so a killed rtob-log loses at most the last second
    /// (the summary is written on a clean stop only; readers recover the chunks).
    #[arg(long, value_name = "FILE")]
    mcap: Option<PathBuf>,
    /// Serve the estimates and status live to Foxglove over WebSocket, with the topics and
    /// schemas of --mcap ("Open connection" -> Foxglove WebSocket, ws://HOST:PORT).
    /// PORT alone listens on 127.0.0.1; give 0.0.0.0:PORT for other machines. Port 0
    /// picks a free port (printed).
    #[arg(long, value_name = "[HOST:]PORT", value_parser = host_port)]
    foxglove: Option<(String, u16)>,
    /// Stop after S seconds (decimal allowed) [default: until Ctrl-C].
    #[arg(long, value_name = "S", value_parser = positive_duration)]
    duration: Option<Duration>,
    /// Stop after N estimate samples (with --duration: whichever comes first), so a
    /// recording of a known stream has a known length whatever the start-up delay.
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(1..))]
    samples: Option<u64>,
    /// Number of axes in the CSV [default: the axis count of the first sample].
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u16).range(1..=MAX_AXES as i64))]
    axes: Option<u16>,
    #[command(flatten)]
    daemon: rtobd::cli::DaemonSocket,
    /// Estimate publish-subscribe service [default: rtobd/estimate]; its event service is
    /// NAME/event.
    #[arg(long, value_name = "NAME")]
    service: Option<String>,
    /// Status service [default: rtobd/status]; its event service is NAME/event.
    #[arg(long, value_name = "NAME")]
    status_service: Option<String>,
    /// Render a CSV recording made with --csv to PNG files: axisK.png (position,
    /// velocity, current, torques) per axis and rtob.png (every axis's RTOB).
    #[arg(long, value_name = "FILE.csv", requires = "out")]
    plot: Option<PathBuf>,
    /// Directory for the PNG files of --plot (created if missing).
    #[arg(long, value_name = "DIR", requires = "plot")]
    out: Option<PathBuf>,
}

fn host_port(s: &str) -> Result<(String, u16), String> {
    let (host, port) = s.rsplit_once(':').unwrap_or(("127.0.0.1", s));
    match port.parse::<u16>() {
        Ok(p) if !host.is_empty() => Ok((host.to_string(), p)),
        _ => Err(format!(
            "`{s}` is not PORT or HOST:PORT, e.g. 8765 or 0.0.0.0:8765"
        )),
    }
}

fn positive_duration(s: &str) -> Result<Duration, String> {
    match s.parse::<f64>() {
        Ok(x) if x.is_finite() && x > 0.0 => Ok(Duration::from_secs_f64(x)),
        _ => Err(format!("`{s}` is not a positive number of seconds")),
    }
}

#[cfg(test)]
fn parse_args(args: impl IntoIterator<Item = String>) -> Result<Options> {
    let argv = std::iter::once("rtob-log".to_string()).chain(args);
    Ok(<Options as clap::Parser>::try_parse_from(argv)?)
}

static STOP: AtomicBool = AtomicBool::new(false);

/// SIGINT/SIGTERM set [`STOP`]; the recording loop sees it within its 100 ms wait.
fn install_signal_handlers() -> Result<()> {
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        // SAFETY: the action only stores to an atomic, which is async-signal-safe.
        unsafe { signal_hook::low_level::register(sig, || STOP.store(true, Ordering::Relaxed)) }?;
    }
    Ok(())
}

fn clock_ns(clock: libc::clockid_t) -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: valid pointer to a timespec; both clocks always exist on Linux.
    unsafe { libc::clock_gettime(clock, &mut ts) };
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

/// CSV output waits for the first sample when the axis count comes from the data.
enum Csv {
    Pending(File),
    Active(CsvRecorder<BufWriter<File>>),
}

struct Recorder {
    csv: Option<Csv>,
    csv_axes: Option<usize>,
    mcap: Option<McapRecorder<BufWriter<File>>>,
    foxglove: Option<FoxgloveBridge>,
    /// CLOCK_REALTIME - CLOCK_MONOTONIC, to stamp MCAP messages with wall-clock times.
    realtime_offset_ns: u64,
}

impl Recorder {
    fn log_time(&self, monotonic_ns: u64) -> u64 {
        if monotonic_ns == 0 {
            clock_ns(libc::CLOCK_REALTIME)
        } else {
            monotonic_ns.wrapping_add(self.realtime_offset_ns)
        }
    }

    fn estimate(&mut self, s: &EstimateSample) -> Result<()> {
        if let Some(Csv::Pending(_)) = self.csv {
            let Some(Csv::Pending(file)) = self.csv.take() else {
                unreachable!()
            };
            let axes = self
                .csv_axes
                .unwrap_or((s.axis_count as usize).clamp(1, MAX_AXES));
            let arms = (s.arm_count as usize).min(MAX_ARMS);
            self.csv = Some(Csv::Active(CsvRecorder::new(
                BufWriter::new(file),
                axes,
                arms,
            )?));
        }
        if let Some(Csv::Active(csv)) = &mut self.csv {
            csv.write(s).context("writing CSV")?;
        }
        let t = self.log_time(s.monotonic_ns);
        if let Some(m) = &mut self.mcap {
            m.estimate(s, t).context("writing MCAP")?;
        }
        if let Some(f) = &mut self.foxglove {
            f.estimate(s, t);
        }
        Ok(())
    }

    fn status(&mut self, s: &StatusSample) -> Result<()> {
        let t = self.log_time(s.monotonic_ns);
        if let Some(m) = &mut self.mcap {
            m.status(s, t).context("writing MCAP")?;
        }
        if let Some(f) = &mut self.foxglove {
            f.status(s, t);
        }
        Ok(())
    }

    fn flush(&mut self) -> Result<()> {
        if let Some(Csv::Active(csv)) = &mut self.csv {
            csv.flush()?;
        }
        if let Some(m) = &mut self.mcap {
            m.flush()?;
        }
        Ok(())
    }

    fn finish(self) -> Result<()> {
        match self.csv {
            Some(Csv::Active(csv)) => {
                csv.finish()?;
            }
            Some(Csv::Pending(mut file)) => {
                // No sample arrived: still leave a valid CSV with the header.
                let axes = self.csv_axes.unwrap_or(1);
                writeln!(file, "{}", rtobd::ipc::record::csv_header(axes, 0))?;
            }
            None => {}
        }
        if let Some(m) = self.mcap {
            m.finish().context("finishing MCAP")?;
        }
        Ok(())
    }
}

fn status_text(s: &Option<StatusSample>) -> String {
    match s {
        None => "status -".to_string(),
        Some(s) => {
            let mode = Mode::from_u32(s.mode).map_or("unknown", Mode::name);
            let faults: Vec<&str> = fault::names(s.fault_flags).collect();
            let faults = if faults.is_empty() {
                "-".to_string()
            } else {
                faults.join("|")
            };
            let lost_by_daemon = s.lost_before_readers();
            format!(
                "mode {mode} | faults {faults} | {} | overruns {} | bus {:.1} % | readers {} | \
                 lost by the daemon {lost_by_daemon} | reader misses {}",
                s.control_text(),
                s.overruns,
                s.bus_load_pct,
                s.estimate_readers,
                s.reader_misses
            )
        }
    }
}

fn record(o: &Options) -> Result<()> {
    let est_name = o.service.as_deref().unwrap_or(ESTIMATE_SERVICE);
    let st_name = o.status_service.as_deref().unwrap_or(STATUS_SERVICE);
    install_signal_handlers()?;

    let ipc_dir = o.daemon.ipc_dir();
    // A logger may start before the daemon: wait for its directory (saying so once),
    // within --duration; refusals (another user's daemon) fail at once.
    let give_up = o.duration.map(|d| Instant::now() + d);
    let mut said_waiting = false;
    let mut estimates = loop {
        match EstimateSubscriber::new(&ipc_dir, est_name) {
            Err(e @ IpcError::NoDaemon { .. })
                if !STOP.load(Ordering::Relaxed) && give_up.is_none_or(|t| Instant::now() < t) =>
            {
                if !said_waiting {
                    eprintln!("rtob-log: waiting for rtobd: {e}");
                    said_waiting = true;
                }
                std::thread::sleep(Duration::from_millis(100));
            }
            r => break r?,
        }
    };
    let mut status = StatusSubscriber::new(&ipc_dir, st_name)?;

    let create = |p: &PathBuf| File::create(p).with_context(|| format!("creating {}", p.display()));
    let mut rec = Recorder {
        csv: match &o.csv {
            Some(p) => Some(Csv::Pending(create(p)?)),
            None => None,
        },
        csv_axes: o.axes.map(usize::from),
        mcap: match &o.mcap {
            Some(p) => Some(McapRecorder::new(BufWriter::new(create(p)?))?),
            None => None,
        },
        foxglove: match &o.foxglove {
            Some((host, port)) => {
                let f = FoxgloveBridge::start(host, *port)?;
                eprintln!(
                    "rtob-log: Foxglove WebSocket server on ws://{host}:{}",
                    f.port()
                );
                Some(f)
            }
            None => None,
        },
        realtime_offset_ns: clock_ns(libc::CLOCK_REALTIME)
            .wrapping_sub(clock_ns(libc::CLOCK_MONOTONIC)),
    };

    let tty = unsafe { libc::isatty(2) } == 1;
    let start = Instant::now();
    let deadline = o.duration.map(|d| start + d);
    let mut tracker = CycleTracker::default();
    let (mut total, mut status_total) = (0u64, 0u64);
    let (mut window_start, mut window_count) = (Instant::now(), 0u64);
    let mut last_status: Option<StatusSample> = None;
    eprintln!(
        "rtob-log: listening on {est_name} and {st_name}{}",
        if o.duration.is_some() {
            ""
        } else {
            " (Ctrl-C to stop)"
        }
    );

    let mut warned_silent = false;
    while !STOP.load(Ordering::Relaxed) {
        let now = Instant::now();
        if deadline.is_some_and(|d| now >= d) || o.samples.is_some_and(|n| total >= n) {
            break;
        }
        if total == 0 && !warned_silent && start.elapsed() >= Duration::from_secs(2) {
            warned_silent = true;
            eprintln!(
                "rtob-log: no estimate sample on {est_name} in 2 s: is rtobd running, with \
                 ipc.estimate-service = {est_name:?}? Still listening."
            );
        }
        let slice = deadline.map_or(Duration::from_millis(100), |d| {
            (d - now).min(Duration::from_millis(100))
        });
        estimates.wait(slice);
        while o.samples.is_none_or(|n| total < n) {
            let Some(s) = estimates.receive() else { break };
            tracker.observe(s.cycle);
            rec.estimate(&s)?;
            total += 1;
            window_count += 1;
        }
        while let Some(s) = status.receive() {
            rec.status(&s)?;
            status_total += 1;
            last_status = Some(s);
        }
        let elapsed = window_start.elapsed();
        if elapsed >= Duration::from_secs(1) {
            let rate = window_count as f64 / elapsed.as_secs_f64();
            let line = format!(
                "{rate:8.1} samples/s | {total} samples | drops {} | restarts {} | {}",
                tracker.drops,
                tracker.restarts,
                status_text(&last_status)
            );
            if tty {
                eprint!("\r{line}\x1b[K");
            } else {
                eprintln!("{line}");
            }
            rec.flush()?;
            window_start = Instant::now();
            window_count = 0;
        }
    }
    if tty {
        eprintln!();
    }
    rec.finish()?;
    let secs = start.elapsed().as_secs_f64();
    eprintln!(
        "rtob-log: {total} estimate samples ({:.1}/s), {status_total} status samples, \
         drops {}, restarts {} in {secs:.1} s",
        total as f64 / secs.max(1e-9),
        tracker.drops,
        tracker.restarts
    );
    Ok(())
}

fn main() -> Result<()> {
    let o = <Options as clap::Parser>::parse();
    if let (Some(csv), Some(out)) = (&o.plot, &o.out) {
        for p in plot_csv(csv, out)? {
            println!("{}", p.display());
        }
        return Ok(());
    }
    record(&o)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn args(s: &str) -> Vec<String> {
        s.split_whitespace().map(str::to_string).collect()
    }

    #[test]
    fn parses_every_option() {
        let o = parse_args(args(
            "--csv a.csv --mcap b.mcap --duration 2.5 --samples 7 --axes 3 --service x/y \
             --status-service z",
        ))
        .unwrap();
        assert_eq!(o.csv, Some("a.csv".into()));
        assert_eq!(o.mcap, Some("b.mcap".into()));
        assert_eq!(o.duration, Some(Duration::from_millis(2500)));
        assert_eq!(o.samples, Some(7));
        assert_eq!(o.axes, Some(3u16));
        assert_eq!(o.service.as_deref(), Some("x/y"));
        assert_eq!(o.status_service.as_deref(), Some("z"));
        let o = parse_args(args("--plot r.csv --out d")).unwrap();
        assert_eq!((o.plot, o.out), (Some("r.csv".into()), Some("d".into())));
    }

    #[test]
    fn rejects_bad_arguments() {
        for bad in [
            "--duration",
            "--duration -1",
            "--duration x",
            "--samples 0",
            "--samples -3",
            "--axes 0",
            "--axes 65",
            "--plot r.csv",
            "--bogus",
        ] {
            assert!(parse_args(args(bad)).is_err(), "{bad}");
        }
    }

    #[test]
    fn help_mentions_every_option() {
        use clap::CommandFactory;
        Options::command().debug_assert();
        let help = Options::command().render_long_help().to_string();
        for opt in [
            "--csv",
            "--mcap",
            "--duration",
            "--samples",
            "--axes",
            "--service",
            "--status-service",
            "--plot",
            "--out",
            "--help",
        ] {
            assert!(help.contains(opt), "{opt}");
        }
    }
}
