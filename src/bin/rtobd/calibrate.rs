//! `rtobd calibrate`: friction, gravity and inertia identification of one axis, then a
//! free-motion verification, written to a calibration file the daemon loads.
//!
//! The tool owns the bus for the duration (the daemon must be stopped): it brings the
//! drives up and runs the daemon's real-time cycle (codecs, watchdogs, safety latch) in
//! this thread, commanding one axis in identify mode while the others hold. The bus is
//! the configured one: SocketCAN (hardware, or vcan with `vcan-sim`) or the built-in
//! simulation, which runs in lockstep and without its configured disturbance and hand
//! (a calibration is taken with nothing touching the joint).

use anyhow::{bail, Context};
use crossbeam_channel::bounded;
use indicatif::{ProgressBar, ProgressStyle};
use rtobd::bus::{BusSet, SimBusMode};
use rtobd::calib::file::{
    commit, csv_text, write_atomic, CalibrationFile, FrictionSection, GravitySection,
    InertiaSection, VerifySection, DOB_UNITS,
};
use rtobd::calib::{
    describe_plan, run_friction, run_gravity, run_inertia, verify, CalibAxis, CalibError,
    CycleCalibAxis, FrictionPlan, FrictionResult, GravityPlan, GravityResult, Guard, InertiaPlan,
    InertiaResult, VerifyPlan, VerifyResult,
};
use rtobd::config::{AxisSettings, BusKind, Config};
use rtobd::daemon::lifecycle::{bring_up, take_down, with_configured_bus, OnBus};
use rtobd::daemon::setup::{cycle_parts, CycleParts};
use rtobd::ident::FrictionFitOptions;
use rtobd::model::{FrictionParams, GravityModel};
use rtobd::observer::RtobModel;
use rtobd::plot::{write_png_against, Panel, Series};
use rtobd::rt::sched::make_current_thread_realtime;
use rtobd::rt::{CommandRequest, Event};
use rtobd::sim::Environment;
use std::io::{BufRead, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::Arc;
use std::time::Duration;

use rtobd::daemon::telemetry::{start_telemetry, StatusSnapshot, TelemetryCounters};

/// Set by SIGINT / SIGTERM: the procedures stop the axis at the next cycle.
static ABORT: AtomicBool = AtomicBool::new(false);

/// Ctrl-C and SIGTERM abort the run (a damped stop, then the drives are disabled).
fn abort_on_signals() -> anyhow::Result<()> {
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        // SAFETY: the action only stores to an atomic, which is async-signal-safe.
        unsafe { signal_hook::low_level::register(sig, || ABORT.store(true, Ordering::SeqCst)) }?;
    }
    Ok(())
}

/// `rtobd calibrate` arguments.
#[derive(Debug, clap::Args)]
pub struct CalibrateArgs {
    /// What to identify.
    #[arg(value_enum)]
    what: What,
    /// The axis (its `name` in the configuration).
    #[arg(long, value_name = "NAME")]
    axis: String,
    /// Start without asking.
    #[arg(long)]
    yes: bool,
    /// Output directory of NAME.toml and the raw samples.
    #[arg(long, value_name = "DIR", default_value = "calibration")]
    out: PathBuf,
    /// Also write PNG plots of the raw samples.
    #[arg(long)]
    plot: bool,
    /// Friction run speeds, motor rad/s, comma separated (at least two).
    #[arg(long, value_name = "W1,W2,..", value_delimiter = ',', num_args = 2.., value_parser = positive)]
    speeds: Option<Vec<f64>>,
    /// Friction runs: settling time before measuring at each speed, s.
    #[arg(long, value_name = "S", value_parser = positive)]
    settle_s: Option<f64>,
    /// Friction runs: measuring time at each speed, s.
    #[arg(long, value_name = "S", value_parser = positive)]
    measure_s: Option<f64>,
    /// Gravity sweep speed, motor rad/s.
    #[arg(long, value_name = "W", value_parser = positive)]
    sweep_speed_rad_s: Option<f64>,
    /// Fit a Stribeck rise at this velocity, motor rad/s (slow speeds are added).
    #[arg(long, value_name = "W", value_parser = positive)]
    stribeck_velocity_rad_s: Option<f64>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum What {
    Friction,
    Gravity,
    Inertia,
    All,
}

fn positive(s: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(x) if x.is_finite() && x > 0.0 => Ok(x),
        _ => Err(format!("`{s}` is not a positive number")),
    }
}

/// What to run and how, from the command line.
struct Options {
    what: (bool, bool, bool),
    axis: String,
    out: PathBuf,
    yes: bool,
    plot: bool,
    speeds_rad_s: Option<Vec<f64>>,
    settle_s: Option<f64>,
    measure_s: Option<f64>,
    sweep_speed_rad_s: Option<f64>,
    stribeck_velocity_rad_s: Option<f64>,
}

impl From<CalibrateArgs> for Options {
    fn from(a: CalibrateArgs) -> Self {
        Self {
            what: match a.what {
                What::Friction => (true, false, false),
                What::Gravity => (false, true, false),
                What::Inertia => (false, false, true),
                What::All => (true, true, true),
            },
            axis: a.axis,
            out: a.out,
            yes: a.yes,
            plot: a.plot,
            speeds_rad_s: a.speeds,
            settle_s: a.settle_s,
            measure_s: a.measure_s,
            sweep_speed_rad_s: a.sweep_speed_rad_s,
            stribeck_velocity_rad_s: a.stribeck_velocity_rad_s,
        }
    }
}

/// The plans of one run, from the axis's limits and the flags.
struct Plans {
    gravity: GravityPlan,
    friction: FrictionPlan,
    inertia: InertiaPlan,
}

fn plans(ax: &AxisSettings, o: &Options) -> Plans {
    let limits = ax.soft_limits();
    let rated = ax.rated_torque_motor_nm();
    let ratio = ax.gearbox.ratio;
    let mid = 0.5 * (limits.position_min_rad + limits.position_max_rad);
    let mut gravity = GravityPlan::default_for(&limits, ratio, rated);
    if let Some(w) = o.sweep_speed_rad_s {
        gravity.speed_rad_s = w;
    }
    let mut friction = FrictionPlan::default_at(mid, rated);
    friction.fit = FrictionFitOptions {
        fit_bias: false,
        stribeck_velocity_rad_s: o.stribeck_velocity_rad_s,
    };
    if let Some(ws) = o.stribeck_velocity_rad_s {
        // The Stribeck term needs speeds below 2*w_s and above: add slow ones.
        let mut v = vec![0.5 * ws, ws, 1.5 * ws];
        v.extend(&friction.speeds_rad_s);
        friction.speeds_rad_s = v;
    }
    if let Some(v) = &o.speeds_rad_s {
        friction.speeds_rad_s = v.clone();
    }
    if let Some(s) = o.settle_s {
        friction.settle_s = s;
    }
    if let Some(s) = o.measure_s {
        friction.measure_s = s;
    }
    friction.start_rad = mid - 0.5 * friction.max_travel_rad();
    let inertia = InertiaPlan::default_for(&limits, &ax.nominal, ax.identified.gravity.as_ref());
    Plans {
        gravity,
        friction,
        inertia,
    }
}

pub fn run(args: CalibrateArgs, config: Option<PathBuf>) -> anyhow::Result<()> {
    let opts = Options::from(args);
    let (mut cfg, cfg_path) = Config::lookup(config.as_deref())?;
    for w in &cfg.warnings {
        eprintln!("config: {w}");
    }
    let index = cfg
        .axes
        .iter()
        .position(|a| a.name == opts.axis)
        .with_context(|| {
            let names: Vec<&str> = cfg.axes.iter().map(|a| a.name.as_str()).collect();
            format!(
                "no axis named `{}` in {} (axes: {})",
                opts.axis,
                cfg_path.display(),
                names.join(", ")
            )
        })?;
    // The daemon's own locks: while it (or another calibration) owns the bus, nothing here
    // touches it; held until calibration ends.
    let _instance = rtobd::daemon::run::take_instance_lock(&cfg).map_err(|e| {
        anyhow::anyhow!(
            "rtobd is running and owns the bus ({e:#}); stop it first (`systemctl stop \
             rtobd`), calibrate, then start it again"
        )
    })?;
    if cfg.bus.kind == BusKind::Sim {
        for a in &mut cfg.axes {
            a.sim.environment = Environment::default();
        }
        println!(
            "NOTE: {} uses the built-in simulated bus: calibrating its simulated axis in \
             lockstep (as fast as it computes), with no disturbance or hand acting on it.",
            cfg_path.display()
        );
    }
    let ax = cfg.axes[index].clone();
    let plans = plans(&ax, &opts);
    let limits = ax.soft_limits();
    let (do_f, do_g, do_i) = opts.what;
    print!(
        "{}",
        describe_plan(
            &ax.name,
            ax.gearbox.ratio,
            do_f.then_some(&plans.friction),
            do_g.then_some(&plans.gravity),
            do_i.then_some(&plans.inertia),
            &limits
        )
    );
    if cfg.axes.len() > 1 {
        println!(
            "The other axes are enabled and hold where they are (gravity compensation and \
             damping)."
        );
    }
    println!("Ctrl-C stops every axis (damped stop, then the drives are disabled).");
    if !opts.yes && !confirm()? {
        bail!("not confirmed; nothing moved");
    }
    abort_on_signals()?;
    std::fs::create_dir_all(&opts.out)
        .with_context(|| format!("creating {}", opts.out.display()))?;
    let parts = cycle_parts(&cfg)?;
    let method = match cfg.bus.kind {
        BusKind::Sim => "built-in simulation (lockstep, [axis.sim], free motion)".to_string(),
        BusKind::Socketcan => format!(
            "SocketCAN {}",
            cfg.bus
                .interfaces
                .iter()
                .map(|b| b.interface.as_str())
                .collect::<Vec<_>>()
                .join(", ")
        ),
    };
    // The simulated bus runs in lockstep: as fast as it computes.
    let job = CalibJob {
        cfg: &cfg,
        parts,
        index,
        opts: &opts,
        plans: &plans,
        method: &method,
    };
    let outcome = with_configured_bus(&cfg, SimBusMode::Lockstep, job)?;
    let path = opts.out.join(format!("{}.toml", ax.name));
    let file = outcome.as_ref().map(|(f, _)| f.clone()).map_err(|e| *e);
    let written = commit(&path, &file)?;
    match outcome {
        Ok((_, table)) => {
            println!("{table}");
            println!("wrote {}", path.display());
            println!(
                "load it with `calibration-file = \"{}\"` in [axis.identified] of axis `{}`",
                std::fs::canonicalize(&path)
                    .unwrap_or(path.clone())
                    .display(),
                ax.name
            );
            Ok(())
        }
        Err(e) => {
            debug_assert!(!written);
            bail!(
                "calibration failed, {} left unchanged (reason in {}.failed.txt): {e}",
                path.display(),
                path.display()
            )
        }
    }
}

/// Axis `index`'s calibration on the configured bus.
struct CalibJob<'a> {
    cfg: &'a Config,
    parts: CycleParts,
    index: usize,
    opts: &'a Options,
    plans: &'a Plans,
    method: &'a str,
}

impl OnBus for CalibJob<'_> {
    type Output = Outcome;
    fn run<B: BusSet + Send + 'static>(self, bus: B) -> anyhow::Result<Outcome> {
        on_bus(
            bus,
            self.cfg,
            self.parts,
            self.index,
            self.opts,
            self.plans,
            self.method,
        )
    }
}

/// Bring the drives up, run the procedures on axis `index`, stop and take the drives down.
fn on_bus<B: BusSet>(
    mut bus: B,
    cfg: &Config,
    parts: CycleParts,
    index: usize,
    opts: &Options,
    plans: &Plans,
    method: &str,
) -> anyhow::Result<Outcome> {
    bring_up(&mut bus, &parts, cfg.bus.sdo_timeout_ns())?;
    if cfg.bus.kind == BusKind::Socketcan {
        let report = make_current_thread_realtime(
            cfg.daemon.realtime_priority.clamp(1, 99) as u8,
            &cfg.daemon.cpu_affinity,
        );
        for r in &report.refusals {
            eprintln!("warning: {r}; the loop runs without real-time guarantees");
        }
    }
    let (cmd_tx, cmd_rx) = bounded::<CommandRequest>(16);
    let (ev_tx, ev_rx) = bounded::<Event>(256);
    // Estimates and status go to shared memory as in the daemon, so `rtob-log` can
    // record a calibration run (published from their own thread, never blocking here).
    let (status_tx, _status_rx) = bounded::<StatusSnapshot>(16);
    let counters = std::sync::Arc::new(TelemetryCounters::default());
    let (telemetry, publisher) = start_telemetry(cfg, status_tx, counters)?;
    let cycle = parts.build_cycle(bus, telemetry, cmd_rx, ev_tx);
    let ax = &cfg.axes[index];
    let mut axis = CycleCalibAxis::new(
        cycle,
        cmd_tx,
        ev_rx,
        index,
        parts.axes[index],
        ax.gearbox.ratio,
    );
    let ui = ProgressUi::spawn();
    let outcome = match axis.start() {
        Ok(()) => calibrate(&mut axis, ax, opts, plans, method, &ui.state),
        Err(e) => Err(e),
    };
    axis.shut_down();
    ui.finish();
    let stats = axis.cycle_mut().stats().clone();
    println!(
        "loop: {} cycles, {} overruns ({} periods skipped), {} cycles without feedback; \
         wake-up latency p50 {} us, p99 {} us, max {} us",
        stats.cycles,
        stats.overruns,
        stats.skipped_periods,
        stats.missed_feedback,
        stats.wakeup_latency.percentile_ns(0.5) / 1000,
        stats.wakeup_latency.percentile_ns(0.99) / 1000,
        stats.wakeup_latency.max_ns() / 1000
    );
    take_down(&mut axis.cycle_mut().bus, &parts);
    // Dropping the cycle closes the telemetry channels, which ends the publisher.
    drop(axis);
    let _ = publisher.join();
    Ok(outcome)
}

fn confirm() -> anyhow::Result<bool> {
    print!("Type `yes` to start: ");
    std::io::stdout().flush()?;
    let mut line = String::new();
    std::io::stdin().lock().read_line(&mut line)?;
    Ok(line.trim() == "yes")
}

/// Progress shared with the UI thread: the loop thread only stores two atomics.
#[derive(Default)]
struct ProgressState {
    /// 1 + index into [`STAGES`]; 0 = none yet.
    stage: AtomicUsize,
    /// Fraction done, f64 bits.
    fraction: AtomicU64,
    done: AtomicBool,
}

const STAGES: [&str; 4] = [
    "gravity sweep",
    "friction runs",
    "inertia steps",
    "verification",
];

/// Draws indicatif bars from its own thread, so terminal writes never delay the loop.
struct ProgressUi {
    state: Arc<ProgressState>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl ProgressUi {
    fn spawn() -> Self {
        let state = Arc::new(ProgressState::default());
        let s = state.clone();
        let thread = std::thread::spawn(move || {
            let style = ProgressStyle::with_template(
                "{prefix:>14} [{bar:40}] {percent:>3}% {elapsed_precise}",
            )
            .expect("valid template")
            .progress_chars("=> ");
            let mut shown = 0usize;
            let mut bar: Option<ProgressBar> = None;
            loop {
                let stage = s.stage.load(Ordering::Acquire);
                if stage != shown {
                    if let Some(b) = bar.take() {
                        b.finish();
                    }
                    shown = stage;
                    let b = ProgressBar::new(1000).with_style(style.clone());
                    b.set_prefix(STAGES[stage - 1]);
                    bar = Some(b);
                }
                if let Some(b) = &bar {
                    let f = f64::from_bits(s.fraction.load(Ordering::Acquire));
                    b.set_position((1000.0 * f.clamp(0.0, 1.0)) as u64);
                }
                if s.done.load(Ordering::Acquire) {
                    if let Some(b) = bar.take() {
                        b.finish();
                    }
                    break;
                }
                std::thread::sleep(Duration::from_millis(100));
            }
        });
        Self {
            state,
            thread: Some(thread),
        }
    }

    fn finish(mut self) {
        self.state.done.store(true, Ordering::Release);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

type Outcome = Result<(CalibrationFile, String), CalibError>;

fn calibrate(
    axis: &mut dyn CalibAxis,
    ax: &AxisSettings,
    opts: &Options,
    plans: &Plans,
    method: &str,
    progress: &ProgressState,
) -> Outcome {
    let (do_f, do_g, do_i) = opts.what;
    let out = opts.out.as_path();
    let (gplan, fplan) = (&plans.gravity, &plans.friction);
    let plot = opts.plot;
    let limits = ax.soft_limits();
    let mut file = CalibrationFile {
        date: today_utc(),
        axis: ax.name.clone(),
        method: format!(
            "{method}: gravity by up/down sweep, friction by constant-speed runs fitted \
             jointly with gravity, inertia by torque steps, verified in free motion"
        ),
        units: DOB_UNITS.into(),
        raw_data_csv: Vec::new(),
        friction: None,
        gravity: None,
        inertia: None,
        verify: None,
    };
    // Configured values use the identified K_t; the DOB's units use K_tn.
    let to_dob = ax.nominal.torque_constant_nm_per_a / ax.identified.torque_constant_nm_per_a;
    let mut gravity: Option<GravityModel> = ax.identified.gravity.map(|mut g| {
        g.amplitude_motor_nm *= to_dob;
        g
    });
    let mut friction: Option<FrictionParams> = ax.identified.friction.map(|mut f| {
        f.coulomb_nm *= to_dob;
        f.static_nm *= to_dob;
        f.viscous_nm_s_per_rad *= to_dob;
        f
    });
    let mut table = format!(
        "{:<28} {:>14} {:>12} {:>12}\n",
        "parameter", "value", "std error", "residual"
    );
    let run = |stage: usize| {
        move |g: &mut dyn FnMut(&mut Guard<'_>) -> Result<(), CalibError>| {
            progress.fraction.store(0f64.to_bits(), Ordering::Release);
            progress.stage.store(stage + 1, Ordering::Release);
            let mut p = |f: f64| progress.fraction.store(f.to_bits(), Ordering::Release);
            let mut guard = Guard {
                limits,
                abort: Some(&ABORT),
                progress: Some(&mut p),
            };
            let r = g(&mut guard);
            if r.is_ok() {
                progress.fraction.store(1f64.to_bits(), Ordering::Release);
            }
            r
        }
    };
    let sim = axis;
    if do_g {
        let mut res: Option<GravityResult> = None;
        run(0)(&mut |g| {
            res = Some(run_gravity(sim, gplan, g)?);
            Ok(())
        })?;
        let res = res.expect("set on success");
        gravity = Some(res.model);
        let s = GravitySection::from_result(&res);
        table += &row(
            "gravity K, N*m (motor)",
            s.amplitude_motor_nm,
            s.amplitude_std_nm,
            s.residual_rms_nm,
        );
        table += &row(
            "gravity offset, rad",
            s.offset_rad,
            s.offset_std_rad,
            f64::NAN,
        );
        file.gravity = Some(s);
        let csv = format!("{}-gravity.csv", ax.name);
        let text = csv_text(
            &[
                "theta_load_rad",
                "dob_up_nm",
                "dob_down_nm",
                "dob_mean_nm",
                "fit_nm",
            ],
            res.samples.iter().map(|x| {
                vec![
                    x.theta_load_rad,
                    x.dob_up_nm,
                    x.dob_down_nm,
                    x.mean_nm(),
                    res.fit.torque_nm(x.theta_load_rad),
                ]
            }),
        );
        write_csv(out, &csv, &text)?;
        file.raw_data_csv.push(csv);
        if plot {
            plot_gravity(&out.join(format!("{}-gravity.png", ax.name)), &res);
        }
    }
    if do_f {
        let mut res: Option<FrictionResult> = None;
        run(1)(&mut |g| {
            res = Some(run_friction(sim, fplan, g)?);
            Ok(())
        })?;
        let res = res.expect("set on success");
        friction = Some(res.fit.params);
        if !do_g {
            gravity = Some(GravityModel {
                amplitude_motor_nm: res.gravity.amplitude_nm,
                ratio: ax.gearbox.ratio,
                offset_rad: res.gravity.offset_rad,
            });
        }
        let s = FrictionSection::from_result(&res);
        table += &row(
            "Coulomb F_c, N*m",
            s.coulomb_nm,
            s.coulomb_std_nm,
            s.residual_rms_nm,
        );
        if s.stribeck_velocity_rad_s > 0.0 {
            table += &row(
                &format!("static F_s (w_s {} rad/s), N*m", s.stribeck_velocity_rad_s),
                s.static_nm,
                s.static_std_nm,
                f64::NAN,
            );
        }
        table += &row(
            "viscous B_v, N*m*s/rad",
            s.viscous_nm_s_per_rad,
            s.viscous_std_nm_s_per_rad,
            f64::NAN,
        );
        table += &row(
            "(joint) gravity K, N*m",
            res.gravity.amplitude_nm,
            res.gravity.amplitude_std_nm,
            f64::NAN,
        );
        file.friction = Some(s);
        let csv = format!("{}-friction.csv", ax.name);
        let text = csv_text(
            &["speed_ref_rad_s", "omega_rad_s", "dob_nm", "theta_load_rad"],
            res.samples
                .iter()
                .map(|x| vec![x.speed_ref_rad_s, x.omega_rad_s, x.dob_nm, x.theta_load_rad]),
        );
        write_csv(out, &csv, &text)?;
        file.raw_data_csv.push(csv);
        if plot {
            plot_friction(&out.join(format!("{}-friction.png", ax.name)), &res);
        }
    }
    let mut inertia = ax.identified.inertia_kg_m2 * to_dob;
    if do_i {
        let iplan = InertiaPlan::default_for(&limits, &ax.nominal, gravity.as_ref());
        let f = friction.unwrap_or(FrictionParams::NONE);
        let mut res: Option<InertiaResult> = None;
        run(2)(&mut |g| {
            res = Some(run_inertia(sim, &iplan, &f, gravity.as_ref(), g)?);
            Ok(())
        })?;
        let res = res.expect("set on success");
        inertia = res.inertia_kg_m2;
        let s = InertiaSection::from_result(&res);
        table += &row(
            "inertia J, kg*m^2",
            s.inertia_kg_m2,
            s.inertia_std_kg_m2,
            f64::NAN,
        );
        table += &format!(
            "{:<28} {:>14.2}\n",
            "J vs nominal J_n, %", s.deviation_from_nominal_percent
        );
        file.inertia = Some(s);
        let csv = format!("{}-inertia.csv", ax.name);
        let text = csv_text(
            &["direction", "t_s", "omega_rad_s"],
            res.samples
                .iter()
                .map(|x| vec![x.direction, x.t_s, x.omega_rad_s]),
        );
        write_csv(out, &csv, &text)?;
        file.raw_data_csv.push(csv);
    }
    if let (Some(f), Some(g)) = (friction, gravity) {
        let model = RtobModel {
            torque_constant_nm_per_a: ax.nominal.torque_constant_nm_per_a,
            inertia_kg_m2: inertia,
            friction: Some(f),
            friction_sign_smoothing_rad_s: ax.observer.friction_sign_smoothing_rad_s,
            gravity: Some(g),
        };
        let limits_mid = 0.5 * (limits.position_min_rad + limits.position_max_rad);
        let mut vplan = VerifyPlan::default_at(limits_mid, ax.rated_torque_motor_nm());
        vplan.start_rad = limits_mid - 0.5 * vplan.travel_rad();
        let mut res: Option<VerifyResult> = None;
        run(3)(&mut |g| {
            res = Some(verify(sim, model, &vplan, g)?);
            Ok(())
        })?;
        let v = res.expect("set on success");
        table += &format!(
            "verification (free motion, RTOB): RMS {:.3e} N*m ({:.2} % of rated), peak {:.3e} N*m ({:.2} %), limit {:.3e} N*m: {}\n",
            v.rms_nm, v.rms_percent_of_rated, v.peak_nm, v.peak_percent_of_rated, v.limit_nm,
            if v.passed { "PASS" } else { "FAIL" }
        );
        file.verify = Some(VerifySection::from_result(&v));
        if !v.passed {
            return Err(CalibError::ResidualTooHigh {
                what: "verification (free-motion RTOB RMS)",
                rms_nm: v.rms_nm,
                limit_nm: v.limit_nm,
            });
        }
    }
    Ok((file, table))
}

fn row(name: &str, value: f64, std: f64, residual: f64) -> String {
    let cell = |x: f64| {
        if x.is_nan() {
            "-".to_string()
        } else {
            format!("{x:.4e}")
        }
    };
    format!(
        "{name:<28} {:>14} {:>12} {:>12}\n",
        cell(value),
        cell(std),
        cell(residual)
    )
}

fn write_csv(dir: &Path, name: &str, text: &str) -> Result<(), CalibError> {
    // A CSV that cannot be written must not fail silently, but it is not a fit failure:
    // report it and continue (the TOML write below would fail on the same directory).
    if let Err(e) = write_atomic(&dir.join(name), text.as_bytes()) {
        eprintln!("warning: cannot write {}: {e}", dir.join(name).display());
    }
    Ok(())
}

fn plot_gravity(path: &Path, res: &GravityResult) {
    let th: Vec<f64> = res.samples.iter().map(|s| s.theta_load_rad).collect();
    let mean: Vec<f64> = res.samples.iter().map(|s| s.mean_nm()).collect();
    let up: Vec<f64> = res.samples.iter().map(|s| s.dob_up_nm).collect();
    let down: Vec<f64> = res.samples.iter().map(|s| s.dob_down_nm).collect();
    let fit: Vec<f64> = th.iter().map(|&t| res.fit.torque_nm(t)).collect();
    let window = (
        th.first().copied().unwrap_or(0.0),
        th.last().copied().unwrap_or(0.0),
    );
    let panels = [Panel {
        title: "gravity sweep: DOB vs link angle".into(),
        y_label: "N*m",
        series: vec![
            Series {
                label: "DOB up",
                values: &up,
            },
            Series {
                label: "DOB down",
                values: &down,
            },
            Series {
                label: "mean",
                values: &mean,
            },
            Series {
                label: "fit",
                values: &fit,
            },
        ],
    }];
    report_plot(
        path,
        write_png_against(path, &th, "theta_L (rad, link)", window, &panels),
    );
}

fn plot_friction(path: &Path, res: &FrictionResult) {
    // DOB minus the fitted gravity against velocity, sorted by velocity (a line plot).
    let mut pts: Vec<(f64, f64, f64)> = res
        .samples
        .iter()
        .map(|s| {
            let g = res.gravity.torque_nm(s.theta_load_rad);
            (
                s.omega_rad_s,
                s.dob_nm - g,
                res.fit.params.torque_nm(s.omega_rad_s, 0.0),
            )
        })
        .collect();
    pts.sort_by(|a, b| a.0.total_cmp(&b.0));
    let w: Vec<f64> = pts.iter().map(|p| p.0).collect();
    let dob: Vec<f64> = pts.iter().map(|p| p.1).collect();
    let fit: Vec<f64> = pts.iter().map(|p| p.2).collect();
    let window = (
        w.first().copied().unwrap_or(0.0),
        w.last().copied().unwrap_or(0.0),
    );
    let panels = [Panel {
        title: "friction: DOB minus fitted gravity vs motor velocity".into(),
        y_label: "N*m",
        series: vec![
            Series {
                label: "DOB - gravity fit",
                values: &dob,
            },
            Series {
                label: "fitted friction",
                values: &fit,
            },
        ],
    }];
    report_plot(
        path,
        write_png_against(path, &w, "omega (rad/s, motor)", window, &panels),
    );
}

fn report_plot(path: &Path, r: anyhow::Result<()>) {
    match r {
        Ok(()) => println!("plot {}", path.display()),
        Err(e) => eprintln!("warning: plot {} failed: {e}", path.display()),
    }
}

/// Today's UTC date, YYYY-MM-DD.
fn today_utc() -> String {
    jiff::Timestamp::now().strftime("%Y-%m-%d").to_string()
}
