//! Frames and bits per cycle, bus load and the highest loop rate, by protocol, mapping,
//! frame format and axes per bus, all from rtobd's own arithmetic. Run: `cargo bench
//! --bench bus_load` (under a second). Markdown on stdout, progress on stderr; a
//! disagreement between the sources below panics (non-zero exit).
//!
//! Where each number comes from:
//! - the frames of one cycle: `rtobd::config::cycle_frames` of a configuration parsed by
//!   `Config::from_toml_str` (the table `rtobd check-config` counts), split into out and
//!   in with the drive codec itself (`AnyDrive::command_frames`, the frames the cycle
//!   sends for an axis, and `feedback_frames_per_cycle`, what it waits for) and checked
//!   against that table frame by frame;
//! - bits and load: `rtobd::bus::BusLoad::of` with the bus's nominal and data-phase
//!   bitrates, as `config::bus_load` calls it, and `BusLoad::verdict` with the bus's
//!   `bus-load-warn` (the daemon refuses above 100 %, warns above the threshold);
//! - the highest allowed loop rate: the highest of `ALLOWED_LOOP_RATES_HZ` whose verdict
//!   is not a refusal, checked against `Config::from_toml_str` of the same robot on a
//!   SocketCAN bus at every allowed rate (accepted exactly when the verdict says so, with
//!   the same `BusLoad`), whose bus warnings at that rate are shown.
//!
//! The hand check is independent of all of it: frame fields counted from ISO 11898-1
//! (classic base frame; FD base frame, 2015 edition), stuff bits found by walking every
//! run-length state of a bit stream (not from a formula), and the result asserted equal to
//! `frame_bits_worst_case` / `fd_frame_bits_worst_case` for every length used. The column
//! "before stuffing" of the table is that hand count: src/bus/load.rs has no entry point
//! for a frame's length without stuff bits.

use rtobd::bus::{fd_frame_bits_worst_case, frame_bits_worst_case, BusLoad, FrameFormat};
use rtobd::config::{cycle_frames, Config, ALLOWED_LOOP_RATES_HZ};
use rtobd::drive::{AnyDrive, DriveProtocol, FrameKind, ProtocolKind};

/// The shipped simulation's robot: its first axis is every axis of the table.
const SIM_TOML: &str = include_str!("../config/sim.toml");
const MAX_AXES_PER_BUS: usize = 8;
const NOMINAL_BPS: f64 = 1e6;
const DATA_BPS: f64 = 5e6;

#[derive(Clone, Copy)]
struct Setup {
    label: &'static str,
    /// `protocol = ...` of every axis.
    protocol: &'static str,
    compact: bool,
    fd: bool,
}

const SETUPS: [Setup; 5] = [
    Setup {
        label: "CiA 402 standard",
        protocol: "cia402",
        compact: false,
        fd: false,
    },
    Setup {
        label: "CiA 402 compact",
        protocol: "cia402",
        compact: true,
        fd: false,
    },
    Setup {
        label: "MIT Damiao",
        protocol: "mit-damiao",
        compact: false,
        fd: false,
    },
    Setup {
        label: "MIT Damiao",
        protocol: "mit-damiao",
        compact: false,
        fd: true,
    },
    Setup {
        label: "MIT CubeMars",
        protocol: "mit-cubemars",
        compact: false,
        fd: false,
    },
];

impl Setup {
    fn bus_label(&self) -> &'static str {
        if self.fd {
            "FD 1/5 Mbit/s, BRS"
        } else {
            "classic 1 Mbit/s"
        }
    }

    /// The robot: `axes` copies of config/sim.toml's first axis (without its disturbance
    /// and hand) at `rate_hz`, on a lockstep simulated bus (`real = false`: every load
    /// parses, with a warning where a real bus would refuse it) or on SocketCAN `can0`
    /// (`real`: what `rtobd check-config` says of it on hardware).
    fn toml(&self, axes: usize, rate_hz: u32, real: bool) -> String {
        let head = &SIM_TOML[..SIM_TOML.find("[bus]").expect("[bus] in config/sim.toml")];
        let first = SIM_TOML.find("[[axis]]").expect("[[axis]]");
        let second = first + 1 + SIM_TOML[first + 1..].find("[[axis]]").expect("2 axes");
        let axis: String = SIM_TOML[first..second]
            .lines()
            .filter(|l| !l.starts_with("disturbance = ") && !l.starts_with("hand = "))
            .map(|l| format!("{l}\n"))
            .collect();
        let mut text = replace_once(
            head,
            "loop-rate-hz = 1000",
            &format!("loop-rate-hz = {rate_hz}"),
        );
        text = replace_once(
            &text,
            "mode-at-start = \"bilateral\"",
            "mode-at-start = \"hold\"",
        );
        text += "[bus]\n";
        text += if real {
            "kind = \"socketcan\"\ninterface = \"can0\"\n"
        } else {
            "kind = \"sim\"\nsim-mode = \"lockstep\"\n"
        };
        text += "bitrate = 1_000_000\n";
        if self.fd {
            text += "fd = true\ndata-bitrate = 5_000_000\nbit-rate-switch = true\n";
        }
        text += "\n";
        for i in 0..axes {
            let mut a = replace_once(&axis, "name = \"master\"", &format!("name = \"a{i}\""));
            let mut ids = format!("node-id = {}\n", i + 1);
            if self.compact {
                ids += "pdo-mapping = \"compact\"\n";
            }
            a = replace_once(&a, "node-id = 1\n", &ids);
            if self.protocol != "cia402" {
                a = replace_once(
                    &a,
                    "protocol = \"cia402\"",
                    &format!(
                        "protocol = \"{}\"\nmit-reply-id = {:#x}",
                        self.protocol,
                        0x11 + i
                    ),
                );
            }
            text += &a;
        }
        text
    }
}

fn replace_once(text: &str, from: &str, to: &str) -> String {
    assert_eq!(
        text.matches(from).count(),
        1,
        "{from:?} once in the template"
    );
    text.replacen(from, to, 1)
}

fn parse(text: &str) -> Config {
    Config::from_toml_str(text).unwrap_or_else(|e| panic!("{e}\n--- configuration:\n{text}"))
}

// ---- the independent hand count ---------------------------------------------------------

/// Most stuff bits, weighted, that a stream of `len` bits can need: after five equal bits
/// on the wire one of the opposite value is inserted, and it counts towards the next run.
/// Found by walking every run-length state bit by bit (no formula). `weight(k)`: the cost
/// of a stuff bit sent right after the stream's bit `k` (1-based; bit 1, SOF, starts a run).
fn max_stuff(len: u32, weight: impl Fn(u32) -> f64) -> f64 {
    const NONE: f64 = f64::NEG_INFINITY;
    // best[r]: most cost so far with a run of r equal bits (1..=4) on the wire.
    let mut best = [NONE; 5];
    best[1] = 0.0;
    for k in 2..=len {
        let mut next = [NONE; 5];
        for r in 1..=4 {
            if best[r] == NONE {
                continue;
            }
            // The other value: a new run of one.
            next[1] = next[1].max(best[r]);
            // The same value: the run grows; a fifth equal bit is followed by a stuff bit,
            // which starts a run of one.
            if r == 4 {
                next[1] = next[1].max(best[r] + weight(k));
            } else {
                next[r + 1] = next[r + 1].max(best[r]);
            }
        }
        best = next;
    }
    best.into_iter().fold(NONE, f64::max)
}

/// Most stuff bits in `len` bits, as a count.
fn max_stuff_bits(len: u32) -> u32 {
    max_stuff(len, |_| 1.0) as u32
}

/// Classic data frame, 11-bit identifier, `n` data bytes: (field, bits, stuffed).
fn classic_fields(n: u32) -> [(&'static str, u32, bool); 12] {
    [
        ("SOF", 1, true),
        ("identifier", 11, true),
        ("RTR", 1, true),
        ("IDE", 1, true),
        ("r0", 1, true),
        ("DLC", 4, true),
        ("data", 8 * n, true),
        ("CRC", 15, true),
        ("CRC delimiter", 1, false),
        ("ACK slot + delimiter", 2, false),
        ("EOF", 7, false),
        ("IFS", 3, false),
    ]
}

/// A classic frame by hand: (bits before stuffing, stuffed bits, most stuff bits).
fn classic_by_hand(n: u32) -> (u32, u32, u32) {
    let f = classic_fields(n);
    let total = f.iter().map(|x| x.1).sum::<u32>();
    let stuffed = f.iter().filter(|x| x.2).map(|x| x.1).sum::<u32>();
    (total, stuffed, max_stuff_bits(stuffed))
}

/// An FD frame's padded length: the next of 0..=8, 12, 16, 20, 24, 32, 48, 64.
fn fd_len_by_hand(n: u32) -> u32 {
    [0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64]
        .into_iter()
        .find(|&l| l >= n)
        .unwrap_or(64)
}

/// An FD base frame with bit-rate switch, by hand (ISO 11898-1:2015, 10.4.2 and 10.5),
/// `n` data bytes: (nominal bits before stuffing, data-phase bits before dynamic
/// stuffing (the FD CRC field's fixed stuff bits are always sent, so they are in),
/// most dynamic stuff bits in the arbitration phase, most in the data phase).
fn fd_by_hand(n: u32) -> (u32, u32, u32, u32) {
    let n = fd_len_by_hand(n);
    // SOF 1, identifier 11, RRS 1, IDE 1, FDF 1, res 1, BRS 1: nominal, dynamically stuffed.
    let head = 1 + 11 + 1 + 1 + 1 + 1 + 1;
    // CRC delimiter 1 (the switch back is at its sample point: all of it counted nominal),
    // ACK slot 1, ACK delimiter 1, EOF 7, IFS 3.
    let tail = 1 + 1 + 1 + 7 + 3;
    // ESI 1, DLC 4, data: data rate, dynamically stuffed.
    let body = 1 + 4 + 8 * n;
    let crc = if n <= 16 { 17 } else { 21 };
    // CRC field: stuff count (3 Gray-coded bits + parity) and CRC sequence, with a fixed
    // stuff bit before the stuff count and after every fourth bit of the field.
    let field = 4 + crc;
    let fixed = 1 + (1..field).filter(|b| b % 4 == 0).count() as u32;
    // Dynamic stuffing from SOF to the end of the data field; a stuff bit after bit 17 (BRS)
    // or later is sent at the data bitrate.
    let stuffed = head + body;
    let arbitration = max_stuff_bits(head - 1);
    let all = max_stuff_bits(stuffed);
    // Both maxima at once: the slowest frame has both (checked by the weighted walk).
    let ratio = NOMINAL_BPS / DATA_BPS;
    let slowest = max_stuff(stuffed, |k| if k < head { 1.0 } else { ratio });
    let both = f64::from(arbitration) + f64::from(all - arbitration) * ratio;
    assert!(
        (slowest - both).abs() < 1e-9,
        "FD {n} B: {slowest} vs {both}"
    );
    (
        head + tail,
        body + field + fixed,
        arbitration,
        all - arbitration,
    )
}

/// The hand count asserted against the library; its Markdown.
fn hand_check() -> String {
    let mut out = String::from(
        "### Hand check: one frame, counted from ISO 11898-1, against src/bus/load.rs\n\n\
         Classic data frame, 11-bit id: SOF 1, id 11, RTR 1, IDE 1, r0 1, DLC 4, data 8n, CRC 15 \
         (stuffed: 34 + 8n bits from SOF to the end of the CRC), CRC delimiter 1, ACK 2, EOF 7, \
         IFS 3. Stuff bits: the most a stream of that many bits needs, found by walking every \
         run-length state (one after the 5th equal bit, then after every 4th, the stuff bit \
         counting in the next run), next to floor((34 + 8n - 1) / 4).\n\n\
         | data bytes | before stuffing | stuffed span | most stuff bits (walk) | floor((33 + 8n)/4) | worst case by hand | `frame_bits_worst_case` | agree |\n\
         |---|---|---|---|---|---|---|---|\n",
    );
    for n in 0..=8u8 {
        let (bits, span, stuff) = classic_by_hand(u32::from(n));
        let formula = (34 + 8 * u32::from(n) - 1) / 4;
        let lib = frame_bits_worst_case(FrameFormat::ClassicStandard, n);
        let ok = stuff == formula && bits + stuff == lib;
        assert!(
            ok,
            "classic {n} B: hand {bits} + {stuff} (formula {formula}), library {lib}"
        );
        out += &format!(
            "| {n} | {bits} | {span} | {stuff} | {formula} | {} | {lib} | yes |\n",
            bits + stuff
        );
    }
    let (b8, _, s8) = classic_by_hand(8);
    assert_eq!((b8, b8 + s8), (111, 135), "the 8-byte classic frame");
    out += "\nCAN FD base frame with BRS (arbitration phase at 1 Mbit/s, data phase at 5 Mbit/s): \
            nominal SOF..BRS 17 + CRC delimiter..IFS 13; data phase ESI 1, DLC 4, data 8n, stuff \
            count 4, CRC 17 (n <= 16) or 21, fixed stuff bits (one before the stuff count, one \
            after every 4th bit of stuff count + CRC); dynamic stuff bits over the 22 + 8n bits \
            from SOF to the end of the data, those after the 16th bit at the data bitrate.\n\n\
            | data bytes | nominal bits before stuffing + stuff | data-phase bits before dynamic stuffing + stuff | worst case by hand (nominal, data) | `fd_frame_bits_worst_case` | us at 1/5 Mbit/s | agree |\n\
            |---|---|---|---|---|---|---|\n";
    for n in [0u8, 1, 4, 6, 8, 12, 16, 20, 32, 64] {
        let (nom, data, sa, sd) = fd_by_hand(u32::from(n));
        let lib = fd_frame_bits_worst_case(n);
        let hand = (nom + sa, data + sd);
        let ok = hand == (lib.arbitration_bits, lib.data_phase_bits)
            && frame_bits_worst_case(FrameFormat::FdStandard { brs: true }, n) == hand.0 + hand.1;
        assert!(ok, "FD {n} B: hand {hand:?}, library {lib:?}");
        let us = (f64::from(hand.0) / NOMINAL_BPS + f64::from(hand.1) / DATA_BPS) * 1e6;
        out += &format!(
            "| {n} | {nom} + {sa} | {data} + {sd} | {}, {} | {}, {} | {us:.1} | yes |\n",
            hand.0, hand.1, lib.arbitration_bits, lib.data_phase_bits
        );
    }
    out
}

/// A cycle's frames by hand: (bit times before stuffing, worst-case bit times), at the
/// nominal bitrate.
fn cycle_by_hand(frames: &[(FrameFormat, u8)]) -> (f64, f64) {
    let ratio = NOMINAL_BPS / DATA_BPS;
    frames.iter().fold((0.0, 0.0), |(u, w), &(f, n)| match f {
        FrameFormat::ClassicStandard => {
            let (bits, _, stuff) = classic_by_hand(u32::from(n));
            (u + f64::from(bits), w + f64::from(bits + stuff))
        }
        FrameFormat::FdStandard { brs } => {
            let (nom, data, sa, sd) = fd_by_hand(u32::from(n));
            let r = if brs { ratio } else { 1.0 };
            (
                u + f64::from(nom) + f64::from(data) * r,
                w + f64::from(nom + sa) + f64::from(data + sd) * r,
            )
        }
        FrameFormat::ClassicExtended => panic!("no 29-bit frames in a cycle"),
    })
}

// ---- the table --------------------------------------------------------------------------

/// One row: a setup with `axes` axes.
struct Row {
    out: usize,
    inn: usize,
    fd_frames: usize,
    load_1khz: BusLoad,
    unstuffed_bit_times: f64,
    highest: Option<u32>,
    /// What check-config warns about the bus at `highest`.
    warnings: String,
}

/// The frames the cycle sends for the axes of `cfg` (SYNC when there is a CiA 402 axis,
/// each axis's command from its codec) and the count it waits for.
fn codec_frames(cfg: &Config) -> (Vec<(FrameFormat, u8)>, usize) {
    let format = |k: FrameKind| match k {
        FrameKind::Classic => FrameFormat::ClassicStandard,
        FrameKind::Fd { brs } => FrameFormat::FdStandard { brs },
    };
    let mut out = Vec::new();
    if cfg
        .axes
        .iter()
        .any(|a| a.protocol == ProtocolKind::Cia402Cst)
    {
        let s = rtobd::drive::cia402::nmt::encode_sync();
        out.push((format(s.kind()), s.len()));
    }
    let mut feedback = 0;
    for a in &cfg.axes {
        let mut d = AnyDrive::from_config(&a.drive_config()).expect("drive codec");
        let cmd = d.command_frames(0.0).expect("command frames");
        out.extend(cmd.as_slice().iter().map(|f| (format(f.kind()), f.len())));
        feedback += usize::from(d.feedback_frames_per_cycle());
    }
    (out, feedback)
}

fn row(setup: &Setup, axes: usize) -> Row {
    let cfg = parse(&setup.toml(axes, 1000, false));
    let frames = cycle_frames(&cfg.axes);
    // Out and in: the codec's frames must be the table's, the rest what the cycle waits for.
    let (out, inn) = codec_frames(&cfg);
    let mut rest = frames.clone();
    for f in &out {
        let i = rest.iter().position(|g| g == f).unwrap_or_else(|| {
            panic!(
                "{} x{axes}: codec sends {f:?}, not in cycle_frames {frames:?}",
                setup.label
            )
        });
        rest.remove(i);
    }
    assert_eq!(
        rest.len(),
        inn,
        "{} x{axes}: cycle_frames {frames:?} minus the codec's {out:?} vs feedback frames",
        setup.label
    );
    let bus = &cfg.bus.interfaces[0];
    let load = |rate: u32| {
        BusLoad::of(
            &frames,
            f64::from(bus.bitrate_bps),
            f64::from(bus.data_phase_bitrate_bps()),
            1.0 / f64::from(rate),
        )
        .expect("bus load")
    };
    let (unstuffed, worst_by_hand) = cycle_by_hand(&frames);
    let l1 = load(1000);
    assert!(
        (worst_by_hand - l1.bit_times_per_cycle).abs() < 1e-9,
        "{} x{axes}: hand {worst_by_hand} vs library {l1:?}",
        setup.label
    );
    // The library's verdict at every allowed rate against check-config of the same robot on
    // a real bus.
    let mut highest = None;
    let mut warnings = String::new();
    for rate in ALLOWED_LOOP_RATES_HZ {
        let l = load(rate);
        let verdict = l.verdict(bus.bus_load_warn_fraction);
        let text = setup.toml(axes, rate, true);
        match (verdict, Config::from_toml_str(&text)) {
            (Ok(_), Ok(real)) => {
                assert_eq!(real.bus_load[0], l, "{} x{axes} at {rate} Hz", setup.label);
                highest = Some(rate);
                let bus_warnings: Vec<String> = real
                    .warnings
                    .iter()
                    .filter_map(|w| summarise_warning(w))
                    .collect();
                warnings = if bus_warnings.is_empty() {
                    "ok".into()
                } else {
                    bus_warnings.join("; ")
                };
            }
            (Err(_), Err(e)) if e.path == "bus.bitrate" && e.message.starts_with("bus load") => {}
            (v, r) => panic!(
                "{} x{axes} at {rate} Hz: BusLoad::verdict {v:?} but check-config {:?}",
                setup.label,
                r.map(|_| "accepted")
            ),
        }
    }
    Row {
        out: out.len(),
        inn,
        fd_frames: frames
            .iter()
            .filter(|(f, _)| matches!(f, FrameFormat::FdStandard { .. }))
            .count(),
        load_1khz: l1,
        unstuffed_bit_times: unstuffed,
        highest,
        warnings,
    }
}

/// A bus warning of check-config in a few words; None for the others (observer cut-offs,
/// jump limit: the same for every row).
fn summarise_warning(w: &str) -> Option<String> {
    if w.starts_with("bus load ") {
        let pct = w.split_whitespace().nth(2).unwrap_or("?");
        Some(format!("warns: load {pct} % above bus-load-warn"))
    } else if w.starts_with("the feedback phase") {
        if let Some(i) = w.find("between ") {
            let range: String = w[i..].split(", or").next().unwrap_or("").into();
            Some(format!(
                "warns: phases need receive-deadline-fraction {range}"
            ))
        } else {
            Some("warns: the two phases do not fit one period".into())
        }
    } else {
        None
    }
}

/// The tree's commit (`git rev-parse --short HEAD`), "?" outside a git checkout; a
/// tree with local changes says so.
fn commit() -> String {
    let git = |args: &[&str]| {
        std::process::Command::new("git")
            .args(args)
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .output()
            .ok()
            .filter(|o| o.status.success())
            .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_owned())
    };
    match git(&["rev-parse", "--short", "HEAD"]) {
        Some(c) if git(&["status", "--porcelain"]).is_some_and(|s| !s.is_empty()) => {
            format!("{c}, with local changes")
        }
        Some(c) => c,
        None => "?".into(),
    }
}

fn main() {
    let t0 = std::time::Instant::now();
    eprintln!("bus_load: hand check of the frame lengths ...");
    let hand = hand_check();
    let warn = parse(&SETUPS[0].toml(1, 1000, true)).bus.interfaces[0].bus_load_warn_fraction;
    let rates: Vec<String> = ALLOWED_LOOP_RATES_HZ
        .iter()
        .map(|r| r.to_string())
        .collect();
    println!("## Bus load per cycle: rtobd's own arithmetic\n");
    println!(
        "Command: `cargo bench --bench bus_load` ({}, commit `{}`). Frames from \
         `rtobd::config::cycle_frames` of each robot, split into out (host) and in (drives) by \
         the drive codecs; bits and load from `rtobd::bus::BusLoad::of` (worst case: every \
         possible stuff bit); highest allowed rate: the highest of {} Hz that `rtobd \
         check-config` accepts on a SocketCAN bus (refused above 100 % worst case; warned \
         above bus-load-warn, default {} %, and when the SYNC+TPDO or the command phase does \
         not fit its share of the period at receive-deadline-fraction 0.6). Not counted \
         (not periodic at the cycle rate): heartbeats (host every 50 ms, each drive every \
         heartbeat-timeout/3), EMCY, SDO, retransmissions, error frames.\n",
        jiff::Timestamp::now().strftime("%Y-%m-%d %H:%M UTC"),
        commit(),
        rates.join(", "),
        warn * 100.0
    );
    println!(
        "| protocol, mapping | bus | axes | frames per cycle out + in | bits per cycle before \
         stuffing (hand) / worst case | worst case us per cycle | load at 1 kHz | highest \
         allowed rate | check-config at that rate | physical max rate, worst case (100 %) | \
         physical max rate, no stuff bits |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|");
    for setup in &SETUPS {
        eprintln!("bus_load: {} on {} ...", setup.label, setup.bus_label());
        let mapping = if setup.protocol == "cia402" {
            setup.label.to_owned()
        } else {
            format!("{} (8 B command, {} B reply)", setup.label, {
                if setup.protocol == "mit-cubemars" {
                    6
                } else {
                    8
                }
            })
        };
        for axes in 1..=MAX_AXES_PER_BUS {
            let r = row(setup, axes);
            let l = &r.load_1khz;
            let us = l.bit_times_per_cycle / NOMINAL_BPS * 1e6;
            let bits = if r.fd_frames > 0 {
                format!(
                    "{:.1} / {:.1} nominal bit times ({} bits, {} of them at 5 Mbit/s)",
                    r.unstuffed_bit_times,
                    l.bit_times_per_cycle,
                    l.bits_per_cycle,
                    l.data_phase_bits_per_cycle
                )
            } else {
                format!("{:.0} / {}", r.unstuffed_bit_times, l.bits_per_cycle)
            };
            let fd = if r.fd_frames > 0 {
                format!(" ({} FD)", r.fd_frames)
            } else {
                String::new()
            };
            println!(
                "| {mapping} | {} | {axes} | {} + {} = {}{fd} | {bits} | {us:.1} | {:.1} % | {} | {} | {:.0} Hz | {:.0} Hz |",
                setup.bus_label(),
                r.out,
                r.inn,
                r.out + r.inn,
                l.utilisation * 100.0,
                r.highest.map_or("none".into(), |h| format!("{h} Hz")),
                if r.highest.is_some() { r.warnings.as_str() } else { "refused at every rate" },
                NOMINAL_BPS / l.bit_times_per_cycle,
                NOMINAL_BPS / r.unstuffed_bit_times,
            );
        }
    }
    println!(
        "\nEvery row: the codec's frames equal `cycle_frames`' (format and length), the worst \
         case by hand equals `BusLoad::bit_times_per_cycle`, and `check-config` accepted a \
         rate exactly when `BusLoad::verdict` did, with the same load.\n"
    );
    println!("{hand}");
    eprintln!("bus_load: done in {:.2} s", t0.elapsed().as_secs_f64());
}
