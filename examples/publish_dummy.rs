//! Test publisher: stands in for rtobd on the shared-memory interface.
//!
//! Publishes a counting `EstimateSample` at `--rate` Hz (default 1000) and a
//! `StatusSample` at 10 Hz for `--duration` seconds (default 5) or `--samples N` estimate
//! samples, on the default services or `--service NAME` (`NAME/event`; status on
//! `NAME/status`, `NAME/status/event`), in the shared-memory directory of the control
//! socket `--socket PATH` (default rtobd's; the directory is made as the daemon makes it,
//! for members of `--group NAME` as the daemon's `command-group`, else private). `--wait-readers N` waits (up to 60 s) until N
//! estimate readers are registered before the first sample, so a test that starts its
//! readers first can expect every sample, however slowly the readers start.
//! Axis k carries `position_rad = cycle + k/8`, `rtob_nm = 0.1*(k+1)*sin(2*pi*0.5*t)`;
//! with `--arms N`, arm k's tip force (base frame) is `(k+1) * [1, -0.5, sin(2*pi*0.5*t)]`
//! N, valid, and its torque zero (not recoverable, as on a 3-joint arm).
//!
//! ```text
//! cargo run --release --example publish_dummy -- --duration 10 --axes 2
//! ```

use rtobd::ipc::{
    ArmEstimate, AxisEstimate, EstimatePublisher, EstimateSample, IpcDir, Mode, StatusPublisher,
    StatusSample, ESTIMATE_SERVICE, MAX_ARMS, MAX_AXES, STATUS_SERVICE, TIP_FORCE_VALID,
};
use std::time::{Duration, Instant};

fn monotonic_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: valid pointer; CLOCK_MONOTONIC always exists on Linux.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

fn main() -> anyhow::Result<()> {
    let mut duration_s = 5.0f64;
    let mut rate_hz = 1000.0f64;
    let mut axes = 2usize;
    let mut arms = 0usize;
    let mut service: Option<String> = None;
    let mut samples: Option<u64> = None;
    let mut wait_readers = 0usize;
    let mut socket = std::path::PathBuf::from(rtobd::config::DEFAULT_COMMAND_SOCKET);
    let mut group: Option<String> = None;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        let mut v = || {
            args.next()
                .ok_or_else(|| anyhow::anyhow!("{a} needs a value"))
        };
        match a.as_str() {
            "--duration" => duration_s = v()?.parse()?,
            "--rate" => rate_hz = v()?.parse()?,
            "--axes" => axes = v()?.parse::<usize>()?.clamp(1, MAX_AXES),
            "--arms" => arms = v()?.parse::<usize>()?.min(MAX_ARMS),
            "--service" => service = Some(v()?),
            "--samples" => samples = Some(v()?.parse()?),
            "--wait-readers" => wait_readers = v()?.parse()?,
            "--socket" => socket = v()?.into(),
            "--group" => group = Some(v()?),
            _ => anyhow::bail!(
                "usage: publish_dummy [--duration S | --samples N] [--rate HZ] [--axes N] \
                 [--arms N] [--service NAME] [--wait-readers N] [--socket PATH] [--group NAME]"
            ),
        }
    }
    let names: [String; 2] = match &service {
        Some(s) => [s.clone(), format!("{s}/status")],
        None => [ESTIMATE_SERVICE.to_string(), STATUS_SERVICE.to_string()],
    };
    let dir = IpcDir::beside_socket(&socket);
    let group_id = match &group {
        Some(g) => Some(
            rtobd::daemon::server::group_id(g)
                .ok_or_else(|| anyhow::anyhow!("--group {g}: no such group"))?,
        ),
        None => None,
    };
    rtobd::daemon::instance::prepare_ipc_dir(dir.path(), group_id)?;
    let mut estimates = EstimatePublisher::new(&dir, &names[0])?;
    let mut status = StatusPublisher::new(&dir, &names[1])?;

    let waiting_since = Instant::now();
    while estimates.readers() < wait_readers {
        if waiting_since.elapsed() > Duration::from_secs(60) {
            anyhow::bail!(
                "publish_dummy: {} of {wait_readers} readers on {} after 60 s",
                estimates.readers(),
                names[0]
            );
        }
        std::thread::sleep(Duration::from_millis(10));
    }

    let period = Duration::from_secs_f64(1.0 / rate_hz);
    let status_every = ((rate_hz / 10.0).round() as u64).max(1);
    let start = Instant::now();
    let t0_ns = monotonic_ns();
    let mut next = start;
    let mut cycle = 0u64;
    let length = samples.map_or(format!("{duration_s} s"), |n| format!("{n} samples"));
    eprintln!(
        "publish_dummy: {} at {rate_hz} Hz, {axes} axes, {length}, {} readers",
        names[0],
        estimates.readers()
    );
    let more = |cycle: u64| match samples {
        Some(n) => cycle < n,
        None => start.elapsed().as_secs_f64() < duration_s,
    };
    while more(cycle) {
        let now_ns = monotonic_ns();
        let t = (now_ns - t0_ns) as f64 * 1e-9;
        let mut s = EstimateSample {
            axis_count: axes as u32,
            arm_count: arms as u32,
            cycle,
            monotonic_ns: now_ns,
            mode: Mode::Bilateral.as_u32(),
            ..EstimateSample::default()
        };
        for (k, a) in s.axes[..axes].iter_mut().enumerate() {
            let rtob = 0.1 * (k + 1) as f64 * (std::f64::consts::TAU * 0.5 * t).sin();
            *a = AxisEstimate {
                position_rad: cycle as f64 + k as f64 / 8.0,
                velocity_rad_s: rate_hz,
                current_cmd_a: 0.01 * k as f64,
                dob_nm: rtob + 0.02,
                rtob_nm: rtob,
                gravity_nm: 0.015,
                friction_nm: 0.005,
                torque_cmd_nm: -rtob,
            };
        }
        let wave = (std::f64::consts::TAU * 0.5 * t).sin();
        for (k, a) in s.arms[..arms].iter_mut().enumerate() {
            let scale = (k + 1) as f64;
            *a = ArmEstimate {
                force_base_n: [scale, -0.5 * scale, scale * wave],
                force_tool_n: [scale, -0.5 * scale, scale * wave],
                valid: TIP_FORCE_VALID,
                ..ArmEstimate::default()
            };
        }
        let _ = estimates.publish(&s);
        if cycle.is_multiple_of(status_every) {
            let st = StatusSample {
                mode: Mode::Bilateral.as_u32(),
                cycles: cycle + 1,
                monotonic_ns: now_ns,
                publish_failures: estimates.stats().lost(),
                reader_misses: estimates.stats().reader_misses,
                estimate_readers: estimates.stats().readers,
                bus_load_pct: 12.5,
                ..StatusSample::default()
            };
            let _ = status.publish(&st);
        }
        cycle += 1;
        // Missed periods are skipped, as the daemon does: after a stall the next sample
        // comes one period later, never a burst that would overflow the readers' buffers
        // (the counter counts samples, so readers still see consecutive cycles).
        next += period;
        let now = Instant::now();
        if next > now {
            std::thread::sleep(next - now);
        } else {
            next = now;
        }
    }
    let st = estimates.stats();
    eprintln!(
        "publish_dummy: {} samples published, {} deliveries, {} lost, {} reader misses",
        st.published,
        st.deliveries,
        st.lost(),
        st.reader_misses
    );
    Ok(())
}
