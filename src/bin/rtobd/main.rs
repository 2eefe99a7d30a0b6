//! `rtobd`: the real-time daemon (default command) and its tools: `check-config`,
//! `experiment` (the paper's figures from lockstep simulation), `sim` (a bus-less demo).

mod calibrate;
mod control_server;
mod daemon;
mod experiment;
mod notify;
mod sim;

const USAGE: &str = "\
usage: rtobd [--config FILE] [--duration S] [--print]
       rtobd check-config FILE
       rtobd <command> [options]

The daemon (no command): loads the configuration (FILE, or the first of
./config/rtobd.toml, $HOME/.config/rtobd/rtobd.toml, /etc/rtobd/rtobd.toml), brings the
drives up, runs the real-time loop until SIGINT/SIGTERM (or --duration S seconds) and
stops safely: damping, then the drives disabled. --print writes a line of estimates
twice a second. `config/sim.toml` runs built-in simulated drives (no hardware).
Control it with rtobctl.

commands:
  check-config FILE
      Validate FILE and print the derived numbers (loop period, cut-offs in Hz and
      rad/s, g*T, bus load) and warnings; exit 1 with one message naming the field if
      it is invalid.
  experiment [--out DIR] [--duration S]
      Reproduce the source paper's Figs. 3-8 in lockstep simulation: PNG plots and a
      Markdown error table (estimates against simulated truth) in DIR (default
      docs/experiments), and every run as CSV in DIR/data (1 kHz rows, units in
      the column names). --duration: seconds of simulated time per case (default 4).
  sim [--duration S] [--rate HZ] [--lockstep]
      Run the built-in simulated master/slave pair under bilateral control, paced to
      the wall clock (or as fast as possible with --lockstep), printing the estimates
      ten times per simulated second. Defaults: 10 s at 1000 Hz.
  calibrate <friction|gravity|inertia|all> --axis NAME [--config FILE] [--yes]
            [--out DIR] [--plot]
      Identify friction, gravity and/or inertia of one axis, verify them with the
      RTOB in free motion, and write DIR/NAME.toml (default DIR: calibration) with the
      raw samples as CSV (--plot: PNGs). Prints the plan and asks for `yes` unless
      --yes; Ctrl-C stops the axis. For now it runs the built-in simulation of the
      configured axis ([bus] kind = sim); hardware calibration through the running
      daemon is not yet implemented.
  help
      This text.
";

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
    let args: Vec<String> = std::env::args().skip(1).collect();
    match args.first().map(String::as_str) {
        None | Some("--config") | Some("--duration") | Some("--print") => {
            check_flags(&args, &["--config", "--duration"], &["--print"])?;
            init_logging();
            let config = args
                .iter()
                .position(|a| a == "--config")
                .and_then(|i| args.get(i + 1))
                .map(std::path::PathBuf::from);
            let duration_s = match args.iter().any(|a| a == "--duration") {
                true => Some(flag::<f64>(&args, "--duration", 0.0)?).filter(|d| *d > 0.0),
                false => None,
            };
            daemon::run(daemon::RunOptions {
                config,
                duration_s,
                print: args.iter().any(|a| a == "--print"),
            })
        }
        Some("check-config") => {
            let path = args
                .get(1)
                .ok_or_else(|| anyhow::anyhow!("check-config needs a FILE"))?;
            match rtobd::config::Config::load(path) {
                Ok(cfg) => {
                    print!("{}", rtobd::config::report(&cfg));
                    Ok(())
                }
                Err(e) => {
                    eprintln!("{e}");
                    std::process::exit(1);
                }
            }
        }
        Some("calibrate") => calibrate::run(&args[1..]),
        Some("experiment") => experiment::run(&args[1..]),
        Some("sim") => sim::run(&args[1..]),
        Some("help") | Some("--help") | Some("-h") => {
            print!("{USAGE}");
            Ok(())
        }
        Some(other) => anyhow::bail!("unknown command `{other}`\n\n{USAGE}"),
    }
}

/// Value of `--name VALUE` in `args`, parsed; `default` when absent.
pub fn flag<T: std::str::FromStr>(args: &[String], name: &str, default: T) -> anyhow::Result<T> {
    match args.iter().position(|a| a == name) {
        None => Ok(default),
        Some(i) => {
            let v = args
                .get(i + 1)
                .ok_or_else(|| anyhow::anyhow!("{name} needs a value"))?;
            v.parse()
                .map_err(|_| anyhow::anyhow!("{name}: `{v}` is not a valid value"))
        }
    }
}

/// Reject flags this command does not know.
pub fn check_flags(
    args: &[String],
    known_with_value: &[&str],
    known_switches: &[&str],
) -> anyhow::Result<()> {
    let mut i = 0;
    while i < args.len() {
        let a = args[i].as_str();
        if known_with_value.contains(&a) {
            i += 2;
        } else if known_switches.contains(&a) {
            i += 1;
        } else {
            anyhow::bail!("unknown option `{a}`; see `rtobd help`");
        }
    }
    Ok(())
}
