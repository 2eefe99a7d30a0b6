//! `rtobd`: the real-time daemon (no command) and its tools. Argument parsing only; the
//! work is the library's (`rtobd::daemon`, `rtobd::calib`, `rtobd::experiment`).

mod calibrate;
mod experiment;
mod sim;

use clap::{CommandFactory, Parser, Subcommand};
use std::path::PathBuf;

/// Sensorless joint-torque estimation and bilateral control of teleoperated surgical
/// robot joints, over CAN.
///
/// Without a command: the daemon. It loads the configuration (--config FILE, or the first
/// of ./config/rtobd.toml, $HOME/.config/rtobd/rtobd.toml, /etc/rtobd/rtobd.toml), brings
/// the drives up, runs the real-time loop until SIGINT/SIGTERM (or --duration) and stops
/// safely: damping, then the drives disabled. `config/sim.toml` runs built-in simulated
/// drives (no hardware). Control it with rtobctl.
#[derive(Debug, Parser)]
#[command(name = "rtobd", version)]
struct Cli {
    #[command(subcommand)]
    command: Option<Cmd>,
    /// Configuration file (the daemon's, and calibrate's).
    #[arg(long, value_name = "FILE", global = true)]
    config: Option<PathBuf>,
    /// Stop (safely) after this many seconds.
    #[arg(long, value_name = "S", value_parser = positive_seconds, allow_negative_numbers = true)]
    duration: Option<f64>,
    /// Write a line of estimates twice a second.
    #[arg(long)]
    print: bool,
    /// At the stop, write the loop's wake-up latency and compute-time histograms to FILE
    /// (text: one `wake|compute LOWER_US UPPER_US COUNT` line per non-empty bucket), as
    /// `cyclictest -h` does; bench/latency.sh reads it.
    #[arg(long, value_name = "FILE")]
    latency_histogram: Option<PathBuf>,
}

#[derive(Debug, Subcommand)]
enum Cmd {
    /// Validate FILE and print the derived numbers (loop period, cut-offs in Hz and
    /// rad/s, g*T, bus load) and warnings; exit 1 with one message naming the key if it
    /// is invalid.
    CheckConfig {
        #[arg(value_name = "FILE")]
        file: PathBuf,
    },
    /// Reproduce the source paper's Figs. 3-8 in lockstep simulation: PNG plots and a
    /// Markdown error table (estimates against simulated truth) in DIR, every run as CSV
    /// in DIR/data (units in the column names).
    Experiment {
        /// Output directory.
        #[arg(long, value_name = "DIR", default_value = "docs/experiments")]
        out: PathBuf,
        /// Seconds of simulated time per case.
        #[arg(long, value_name = "S", default_value_t = 4.0, value_parser = positive_seconds)]
        duration: f64,
    },
    /// Run the built-in simulated master/slave pair under bilateral control, paced to the
    /// wall clock (or as fast as possible with --lockstep), printing the estimates ten
    /// times per simulated second.
    Sim {
        /// Seconds of simulated time.
        #[arg(long, value_name = "S", default_value_t = 10.0, value_parser = positive_seconds)]
        duration: f64,
        /// Loop rate, Hz (100..=20000).
        #[arg(long, value_name = "HZ", default_value_t = 1000.0)]
        rate: f64,
        /// As fast as it computes, not paced to the wall clock.
        #[arg(long)]
        lockstep: bool,
    },
    /// Identify friction, gravity and/or inertia of one axis, verify them with the RTOB in
    /// free motion, and write DIR/NAME.toml with the raw samples as CSV.
    ///
    /// Runs over the configured bus through the daemon's own real-time cycle (SocketCAN
    /// hardware, or vcan + vcan-sim; `[bus] kind = "sim"`: the built-in simulation in
    /// lockstep) and refuses while a daemon serves the configured control socket. Prints
    /// the plan and asks for `yes` unless --yes; Ctrl-C stops the axis (damped stop, then
    /// the drives are disabled).
    Calibrate(calibrate::CalibrateArgs),
    /// Print a shell completion script (bash, zsh, fish, elvish, powershell).
    Completions {
        #[arg(value_name = "SHELL")]
        shell: clap_complete::Shell,
    },
    /// Print the man page (roff) of rtobd.
    Man,
}

fn positive_seconds(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(x) if x.is_finite() && x > 0.0 => Ok(x),
        _ => Err(format!("`{s}` is not a positive number of seconds")),
    }
}

fn init_logging() {
    // journald adds its own timestamps and does not render colours.
    let journal = std::env::var_os("JOURNAL_STREAM").is_some();
    let level = match std::env::var("RTOBD_LOG").as_deref() {
        Ok("debug") => tracing::Level::DEBUG,
        Ok("warn") => tracing::Level::WARN,
        Ok("error") => tracing::Level::ERROR,
        _ => tracing::Level::INFO,
    };
    let b = tracing_subscriber::fmt()
        .with_max_level(level)
        .with_writer(std::io::stderr)
        .with_target(false);
    if journal {
        b.without_time().with_ansi(false).init();
    } else {
        b.init();
    }
}

fn main() -> anyhow::Result<()> {
    let cli = Cli::parse();
    match cli.command {
        None => {
            init_logging();
            rtobd::daemon::run::run(rtobd::daemon::run::RunOptions {
                config: cli.config,
                duration_s: cli.duration,
                print: cli.print,
                latency_histogram: cli.latency_histogram,
            })
        }
        Some(Cmd::CheckConfig { file }) => match rtobd::config::Config::load(&file) {
            Ok(cfg) => {
                // The daemon's own checks of this host, so that what passes here starts.
                match rtobd::daemon::run::host_checks(&cfg) {
                    Ok(warnings) => warnings
                        .iter()
                        .for_each(|w| eprintln!("{}: warning: {w}", file.display())),
                    Err(e) => {
                        eprintln!("{}: {e:#}", file.display());
                        std::process::exit(1);
                    }
                }
                print!("{}", rtobd::config::report(&cfg));
                Ok(())
            }
            Err(e) => {
                eprintln!("{e}");
                std::process::exit(1);
            }
        },
        Some(Cmd::Calibrate(args)) => calibrate::run(args, cli.config),
        Some(Cmd::Experiment { out, duration }) => experiment::run(&out, duration),
        Some(Cmd::Sim {
            duration,
            rate,
            lockstep,
        }) => sim::run(duration, rate, lockstep),
        Some(Cmd::Completions { shell }) => {
            clap_complete::generate(shell, &mut Cli::command(), "rtobd", &mut std::io::stdout());
            Ok(())
        }
        Some(Cmd::Man) => {
            clap_mangen::Man::new(Cli::command()).render(&mut std::io::stdout())?;
            Ok(())
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_command_line_is_consistent() {
        Cli::command().debug_assert();
    }

    #[test]
    fn bad_values_are_refused_with_the_option_named() {
        let e = Cli::try_parse_from(["rtobd", "--duration", "-1"]).unwrap_err();
        assert!(e.to_string().contains("--duration"), "{e}");
        let e = Cli::try_parse_from(["rtobd", "calibrate", "all"]).unwrap_err();
        assert!(e.to_string().contains("--axis"), "{e}");
        let e = Cli::try_parse_from(["rtobd", "calibrate", "all", "--axis", "m", "--speeds", "20"])
            .unwrap_err();
        assert!(e.to_string().contains("2 values required"), "{e}");
        let c = Cli::try_parse_from([
            "rtobd",
            "calibrate",
            "gravity",
            "--axis",
            "m",
            "--sweep-speed-rad-s",
            "24",
        ])
        .unwrap();
        assert!(matches!(c.command, Some(Cmd::Calibrate(_))));
    }
}
