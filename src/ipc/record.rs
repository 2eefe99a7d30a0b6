//! Recording of received samples: CSV and MCAP writers, CSV reading and plotting, and
//! drop accounting. Used by `rtob-log`; I/O, never on the real-time path.

use super::{
    fault, ArmEstimate, AxisEstimate, EstimateSample, Mode, StatusSample, MAX_ARMS, MAX_AXES,
    TIP_FORCE_VALID, TIP_TORQUE_VALID,
};
use serde::Serialize;
use serde_json::json;
use std::fmt::Write as _;
use std::io::{self, Seek, Write};
use std::path::{Path, PathBuf};

/// Per-axis CSV column suffixes, in [`AxisEstimate`] field order (units in the names).
pub const AXIS_COLUMNS: [&str; 8] = [
    "position_rad",
    "velocity_rad_s",
    "current_cmd_a",
    "dob_nm",
    "rtob_nm",
    "gravity_nm",
    "friction_nm",
    "torque_cmd_nm",
];

fn axis_values(a: &AxisEstimate) -> [f64; 8] {
    [
        a.position_rad,
        a.velocity_rad_s,
        a.current_cmd_a,
        a.dob_nm,
        a.rtob_nm,
        a.gravity_nm,
        a.friction_nm,
        a.torque_cmd_nm,
    ]
}

/// Per-arm CSV column suffixes, in [`arm_values`] order: the tip wrench in the base
/// frame, then in the tool frame, then the [`ArmEstimate::valid`] bits.
pub const ARM_COLUMNS: [&str; 13] = [
    "tip_force_x_n",
    "tip_force_y_n",
    "tip_force_z_n",
    "tip_torque_x_nm",
    "tip_torque_y_nm",
    "tip_torque_z_nm",
    "tip_force_tool_x_n",
    "tip_force_tool_y_n",
    "tip_force_tool_z_n",
    "tip_torque_tool_x_nm",
    "tip_torque_tool_y_nm",
    "tip_torque_tool_z_nm",
    "tip_valid",
];

fn arm_values(a: &ArmEstimate) -> [f64; ARM_COLUMNS.len()] {
    let [fx, fy, fz] = a.force_base_n;
    let [mx, my, mz] = a.torque_base_nm;
    let [tfx, tfy, tfz] = a.force_tool_n;
    let [tmx, tmy, tmz] = a.torque_tool_nm;
    let valid = f64::from(a.valid);
    [fx, fy, fz, mx, my, mz, tfx, tfy, tfz, tmx, tmy, tmz, valid]
}

/// The CSV header for `axes` axes and `arms` arms (clamped to [`MAX_AXES`] and
/// [`MAX_ARMS`]), without line end: `t_s,monotonic_ns,cycle,mode,fault_flags`, then
/// `axis0_position_rad,...,axis0_torque_cmd_nm,axis1_...` ([`AXIS_COLUMNS`]), then
/// `arm0_tip_force_x_n,...,arm0_tip_valid,arm1_...` ([`ARM_COLUMNS`]).
///
/// `t_s` is seconds since the first recorded sample, `monotonic_ns` the daemon's
/// CLOCK_MONOTONIC stamp, `mode` the [`Mode`] wire value, `fault_flags` the [`fault`] bits.
pub fn csv_header(axes: usize, arms: usize) -> String {
    let mut h = String::from("t_s,monotonic_ns,cycle,mode,fault_flags");
    for k in 0..axes.min(MAX_AXES) {
        for c in AXIS_COLUMNS {
            let _ = write!(h, ",axis{k}_{c}");
        }
    }
    for k in 0..arms.min(MAX_ARMS) {
        for c in ARM_COLUMNS {
            let _ = write!(h, ",arm{k}_{c}");
        }
    }
    h
}

/// Writes estimate samples as CSV rows, one per sample, after a [`csv_header`] line.
pub struct CsvRecorder<W: Write> {
    out: W,
    axes: usize,
    arms: usize,
    t0_ns: Option<u64>,
    line: String,
}

impl<W: Write> CsvRecorder<W> {
    /// Writes the header for `axes` axes and `arms` arms.
    pub fn new(mut out: W, axes: usize, arms: usize) -> io::Result<Self> {
        let (axes, arms) = (axes.min(MAX_AXES), arms.min(MAX_ARMS));
        writeln!(out, "{}", csv_header(axes, arms))?;
        Ok(Self {
            out,
            axes,
            arms,
            t0_ns: None,
            line: String::with_capacity(
                64 + (axes * AXIS_COLUMNS.len() + arms * ARM_COLUMNS.len()) * 24,
            ),
        })
    }

    /// Appends one row. Floats are written in shortest round-trip form (`NaN`, `inf`
    /// for non-finite values, which Python's `float()` and numpy read).
    pub fn write(&mut self, s: &EstimateSample) -> io::Result<()> {
        let t0 = *self.t0_ns.get_or_insert(s.monotonic_ns);
        let t_s = s.monotonic_ns.wrapping_sub(t0) as i64 as f64 * 1e-9;
        self.line.clear();
        let _ = write!(
            self.line,
            "{t_s:.9},{},{},{},{}",
            s.monotonic_ns, s.cycle, s.mode, s.fault_flags
        );
        for a in &s.axes[..self.axes] {
            for v in axis_values(a) {
                let _ = write!(self.line, ",{v}");
            }
        }
        for a in &s.arms[..self.arms] {
            for v in arm_values(a) {
                let _ = write!(self.line, ",{v}");
            }
        }
        self.line.push('\n');
        self.out.write_all(self.line.as_bytes())
    }

    /// Flushes and returns the underlying writer.
    pub fn finish(mut self) -> io::Result<W> {
        self.out.flush()?;
        Ok(self.out)
    }

    /// Flushes the underlying writer.
    pub fn flush(&mut self) -> io::Result<()> {
        self.out.flush()
    }
}

/// MCAP topic of the estimates.
pub const ESTIMATE_TOPIC: &str = "/rtobd/estimate";
/// MCAP topic of the status.
pub const STATUS_TOPIC: &str = "/rtobd/status";

/// JSON Schema of one axis in the estimate messages: every [`AXIS_COLUMNS`] entry a
/// number (non-finite floats are written as `null`).
fn axis_schema() -> serde_json::Value {
    let props: serde_json::Map<String, serde_json::Value> = AXIS_COLUMNS
        .iter()
        .map(|c| (c.to_string(), json!({"type": "number"})))
        .collect();
    json!({"type": "object", "properties": props})
}

/// JSON Schema of one arm in the estimate messages: its tip wrench ([`ArmJson`]).
fn arm_schema() -> serde_json::Value {
    let vector =
        json!({"type": "array", "items": {"type": "number"}, "minItems": 3, "maxItems": 3});
    json!({"type": "object", "properties": {
        "force_base_n": vector,
        "torque_base_nm": vector,
        "force_tool_n": vector,
        "torque_tool_nm": vector,
        "force_valid": {"type": "boolean"},
        "torque_valid": {"type": "boolean"},
    }})
}

/// JSON Schema of the estimate messages (non-finite floats are `null`).
pub fn estimate_json_schema() -> String {
    json!({
        "title": "rtobd.EstimateSample",
        "type": "object",
        "properties": {
            "layout_version": {"type": "integer"},
            "cycle": {"type": "integer"},
            "monotonic_ns": {"type": "integer"},
            "mode": {"type": "integer"},
            "mode_name": {"type": "string"},
            "fault_flags": {"type": "integer"},
            "faults": {"type": "array", "items": {"type": "string"}},
            "axes": {"type": "array", "items": axis_schema()},
            "arms": {"type": "array", "items": arm_schema()},
        }
    })
    .to_string()
}

/// JSON Schema of the status messages.
pub fn status_json_schema() -> String {
    let integer = json!({"type": "integer"});
    let mut props = serde_json::Map::new();
    for key in [
        "layout_version",
        "mode",
        "fault_flags",
        "cycles",
        "overruns",
        "missed_frames",
        "monotonic_ns",
        "wakeup_latency_p50_ns",
        "wakeup_latency_p90_ns",
        "wakeup_latency_p99_ns",
        "wakeup_latency_max_ns",
        "compute_p50_ns",
        "compute_p99_ns",
        "compute_max_ns",
        "dropped_events",
        "last_fault_cycle",
        "estimates_not_queued",
        "statuses_not_queued",
        "publish_failures",
        "notify_failures",
        "reader_misses",
        "estimate_readers",
    ] {
        props.insert(key.into(), integer.clone());
    }
    props.insert("mode_name".into(), json!({"type": "string"}));
    props.insert(
        "faults".into(),
        json!({"type": "array", "items": {"type": "string"}}),
    );
    props.insert("bus_load_pct".into(), json!({"type": "number"}));
    // The faulted-axis mask is 64 bits wide, beyond a JSON reader's exact integers (2^53):
    // the messages list the axes instead.
    props.insert(
        "faulted_axes".into(),
        json!({"type": "array", "items": {"type": "integer"}}),
    );
    props.insert("clutch_engaged".into(), json!({"type": "boolean"}));
    props.insert(
        "handed_off_pairs".into(),
        json!({"type": "array", "items": {"type": "integer"}}),
    );
    json!({"title": "rtobd.StatusSample", "type": "object", "properties": props}).to_string()
}

/// The message form of one axis ([`AXIS_COLUMNS`] order).
#[derive(Serialize)]
struct AxisJson {
    position_rad: f64,
    velocity_rad_s: f64,
    current_cmd_a: f64,
    dob_nm: f64,
    rtob_nm: f64,
    gravity_nm: f64,
    friction_nm: f64,
    torque_cmd_nm: f64,
}

impl From<&AxisEstimate> for AxisJson {
    fn from(a: &AxisEstimate) -> Self {
        Self {
            position_rad: a.position_rad,
            velocity_rad_s: a.velocity_rad_s,
            current_cmd_a: a.current_cmd_a,
            dob_nm: a.dob_nm,
            rtob_nm: a.rtob_nm,
            gravity_nm: a.gravity_nm,
            friction_nm: a.friction_nm,
            torque_cmd_nm: a.torque_cmd_nm,
        }
    }
}

/// The message form of one arm's tip wrench.
#[derive(Serialize)]
struct ArmJson {
    force_base_n: [f64; 3],
    torque_base_nm: [f64; 3],
    force_tool_n: [f64; 3],
    torque_tool_nm: [f64; 3],
    force_valid: bool,
    torque_valid: bool,
}

impl From<&ArmEstimate> for ArmJson {
    fn from(a: &ArmEstimate) -> Self {
        Self {
            force_base_n: a.force_base_n,
            torque_base_nm: a.torque_base_nm,
            force_tool_n: a.force_tool_n,
            torque_tool_nm: a.torque_tool_nm,
            force_valid: a.valid & TIP_FORCE_VALID != 0,
            torque_valid: a.valid & TIP_TORQUE_VALID != 0,
        }
    }
}

/// The message form of an estimate sample (only the valid axes and arms).
#[derive(Serialize)]
struct EstimateJson {
    layout_version: u32,
    cycle: u64,
    monotonic_ns: u64,
    mode: u32,
    mode_name: &'static str,
    fault_flags: u32,
    faults: Vec<&'static str>,
    axes: Vec<AxisJson>,
    arms: Vec<ArmJson>,
}

/// The message form of a status sample.
#[derive(Serialize)]
struct StatusJson {
    layout_version: u32,
    mode: u32,
    mode_name: &'static str,
    fault_flags: u32,
    faults: Vec<&'static str>,
    faulted_axes: Vec<u32>,
    clutch_engaged: bool,
    handed_off_pairs: Vec<u32>,
    cycles: u64,
    overruns: u64,
    missed_frames: u64,
    monotonic_ns: u64,
    wakeup_latency_p50_ns: u32,
    wakeup_latency_p90_ns: u32,
    wakeup_latency_p99_ns: u32,
    wakeup_latency_max_ns: u32,
    compute_p50_ns: u32,
    compute_p99_ns: u32,
    compute_max_ns: u32,
    bus_load_pct: f32,
    dropped_events: u64,
    last_fault_cycle: u64,
    estimates_not_queued: u64,
    statuses_not_queued: u64,
    publish_failures: u64,
    notify_failures: u64,
    reader_misses: u64,
    estimate_readers: u32,
}

fn mode_name(mode: u32) -> &'static str {
    Mode::from_u32(mode).map_or("unknown", Mode::name)
}

/// The JSON form of an estimate (only the `axis_count` valid axes), written to `out`.
pub fn estimate_json(out: &mut Vec<u8>, s: &EstimateSample) {
    let m = EstimateJson {
        layout_version: s.layout_version,
        cycle: s.cycle,
        monotonic_ns: s.monotonic_ns,
        mode: s.mode,
        mode_name: mode_name(s.mode),
        fault_flags: s.fault_flags,
        faults: fault::names(s.fault_flags).collect(),
        axes: s.active_axes().iter().map(AxisJson::from).collect(),
        arms: s.active_arms().iter().map(ArmJson::from).collect(),
    };
    serde_json::to_writer(out, &m).expect("plain numbers and strings always serialise");
}

/// The JSON form of a status sample, written to `out`.
pub fn status_json(out: &mut Vec<u8>, s: &StatusSample) {
    let m = StatusJson {
        layout_version: s.layout_version,
        mode: s.mode,
        mode_name: mode_name(s.mode),
        fault_flags: s.fault_flags,
        faults: fault::names(s.fault_flags).collect(),
        faulted_axes: (0..u64::BITS)
            .filter(|k| s.faulted_axis_mask >> k & 1 != 0)
            .collect(),
        clutch_engaged: s.clutch_engaged != 0,
        handed_off_pairs: s.handed_off().collect(),
        cycles: s.cycles,
        overruns: s.overruns,
        missed_frames: s.missed_frames,
        monotonic_ns: s.monotonic_ns,
        wakeup_latency_p50_ns: s.wakeup_latency_p50_ns,
        wakeup_latency_p90_ns: s.wakeup_latency_p90_ns,
        wakeup_latency_p99_ns: s.wakeup_latency_p99_ns,
        wakeup_latency_max_ns: s.wakeup_latency_max_ns,
        compute_p50_ns: s.compute_p50_ns,
        compute_p99_ns: s.compute_p99_ns,
        compute_max_ns: s.compute_max_ns,
        bus_load_pct: s.bus_load_pct,
        dropped_events: s.dropped_events,
        last_fault_cycle: s.last_fault_cycle,
        estimates_not_queued: s.estimates_not_queued,
        statuses_not_queued: s.statuses_not_queued,
        publish_failures: s.publish_failures,
        notify_failures: s.notify_failures,
        reader_misses: s.reader_misses,
        estimate_readers: s.estimate_readers,
    };
    serde_json::to_writer(out, &m).expect("plain numbers and strings always serialise");
}

/// Writes estimates and status to MCAP with the `mcap` crate: one `jsonschema` schema and
/// one `json` channel per topic ([`ESTIMATE_TOPIC`], [`STATUS_TOPIC`]), uncompressed
/// chunks with message and chunk indexes, CRCs and statistics. [`flush`](Self::flush)
/// closes the current chunk, so a killed writer loses at most what came after the last
/// flush.
pub struct McapRecorder<W: Write + Seek> {
    writer: mcap::Writer<W>,
    estimate_channel: u16,
    status_channel: u16,
    estimate_seq: u32,
    status_seq: u32,
    json: Vec<u8>,
}

fn mcap_error(e: mcap::McapError) -> io::Error {
    io::Error::other(e)
}

impl<W: Write + Seek> McapRecorder<W> {
    /// Writes the MCAP header, schemas and channels.
    pub fn new(out: W) -> io::Result<Self> {
        let library = concat!("rtobd rtob-log ", env!("CARGO_PKG_VERSION"));
        let mut writer = mcap::WriteOptions::new()
            .compression(None)
            .profile("")
            .library(library)
            .create(out)
            .map_err(mcap_error)?;
        let es = writer
            .add_schema(
                "rtobd.EstimateSample",
                "jsonschema",
                estimate_json_schema().as_bytes(),
            )
            .map_err(mcap_error)?;
        let ss = writer
            .add_schema(
                "rtobd.StatusSample",
                "jsonschema",
                status_json_schema().as_bytes(),
            )
            .map_err(mcap_error)?;
        let none = std::collections::BTreeMap::new();
        let estimate_channel = writer
            .add_channel(es, ESTIMATE_TOPIC, "json", &none)
            .map_err(mcap_error)?;
        let status_channel = writer
            .add_channel(ss, STATUS_TOPIC, "json", &none)
            .map_err(mcap_error)?;
        Ok(Self {
            writer,
            estimate_channel,
            status_channel,
            estimate_seq: 0,
            status_seq: 0,
            json: Vec::with_capacity(4096),
        })
    }

    fn write(&mut self, channel_id: u16, sequence: u32, time_ns: u64) -> io::Result<()> {
        let header = mcap::records::MessageHeader {
            channel_id,
            sequence,
            log_time: time_ns,
            publish_time: time_ns,
        };
        self.writer
            .write_to_known_channel(&header, &self.json)
            .map_err(mcap_error)
    }

    /// Records an estimate with log and publish time `time_ns` (ns since the epoch).
    pub fn estimate(&mut self, s: &EstimateSample, time_ns: u64) -> io::Result<()> {
        self.json.clear();
        estimate_json(&mut self.json, s);
        let seq = self.estimate_seq;
        self.estimate_seq = seq.wrapping_add(1);
        self.write(self.estimate_channel, seq, time_ns)
    }

    /// Records a status sample with log and publish time `time_ns` (ns since the epoch).
    pub fn status(&mut self, s: &StatusSample, time_ns: u64) -> io::Result<()> {
        self.json.clear();
        status_json(&mut self.json, s);
        let seq = self.status_seq;
        self.status_seq = seq.wrapping_add(1);
        self.write(self.status_channel, seq, time_ns)
    }

    /// Closes the current chunk and flushes the underlying writer.
    pub fn flush(&mut self) -> io::Result<()> {
        self.writer.flush().map_err(mcap_error)
    }

    /// Writes the summary and footer; returns the underlying writer.
    pub fn finish(mut self) -> io::Result<W> {
        self.writer.finish().map_err(mcap_error)?;
        Ok(self.writer.into_inner())
    }
}

/// Counts gaps in the cycle counter of received estimates.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct CycleTracker {
    last: Option<u64>,
    /// Cycles missing between consecutive received samples.
    pub drops: u64,
    /// Times the counter went backwards or repeated (daemon restart): counting restarts.
    pub restarts: u64,
}

impl CycleTracker {
    /// Accounts for a received `cycle`; returns the number of cycles missing before it.
    pub fn observe(&mut self, cycle: u64) -> u64 {
        let gap = match self.last {
            Some(last) if cycle > last => cycle - last - 1,
            Some(_) => {
                self.restarts += 1;
                0
            }
            None => 0,
        };
        self.last = Some(cycle);
        self.drops += gap;
        gap
    }
}

/// A CSV file read into columns of numbers.
#[derive(Debug, Clone, PartialEq)]
pub struct Table {
    /// Column names, from the header.
    pub names: Vec<String>,
    /// Column values (`NaN` where a cell is not a number).
    pub columns: Vec<Vec<f64>>,
}

impl Table {
    /// Parses CSV text with a header row.
    pub fn parse(text: &str) -> Result<Table, String> {
        let mut lines = text.lines();
        let header = lines.next().ok_or("empty file")?;
        let names: Vec<String> = header.split(',').map(|s| s.trim().to_string()).collect();
        let mut columns = vec![Vec::new(); names.len()];
        for (k, line) in lines.enumerate() {
            if line.trim().is_empty() {
                continue;
            }
            let cells: Vec<&str> = line.split(',').collect();
            if cells.len() != names.len() {
                return Err(format!(
                    "line {}: {} cells, header has {}",
                    k + 2,
                    cells.len(),
                    names.len()
                ));
            }
            for (col, cell) in columns.iter_mut().zip(cells) {
                col.push(cell.trim().parse().unwrap_or(f64::NAN));
            }
        }
        Ok(Table { names, columns })
    }

    /// The values of column `name`.
    pub fn column(&self, name: &str) -> Option<&[f64]> {
        let k = self.names.iter().position(|n| n == name)?;
        Some(&self.columns[k])
    }

    /// Number of data rows.
    pub fn rows(&self) -> usize {
        self.columns.first().map_or(0, Vec::len)
    }

    /// Axes present (`axis{k}_position_rad` columns), ascending.
    pub fn axes(&self) -> Vec<usize> {
        (0..MAX_AXES)
            .filter(|k| self.column(&format!("axis{k}_position_rad")).is_some())
            .collect()
    }

    /// Arms present (`arm{k}_tip_force_x_n` columns), ascending.
    pub fn arms(&self) -> Vec<usize> {
        (0..MAX_ARMS)
            .filter(|k| self.column(&format!("arm{k}_{}", ARM_COLUMNS[0])).is_some())
            .collect()
    }
}

/// Renders a CSV recording (as written by [`CsvRecorder`]) into PNGs in `out_dir`: one
/// `axis{k}.png` per axis (position, velocity, current, torques), `rtob.png` with every
/// axis's RTOB estimate, and one `arm{k}_tip.png` per arm (the tip force and torque in
/// the base frame). Returns the files written.
pub fn plot_csv(csv: &Path, out_dir: &Path) -> anyhow::Result<Vec<PathBuf>> {
    use crate::plot::{write_png, Panel, Series};
    use anyhow::Context;

    let text =
        std::fs::read_to_string(csv).with_context(|| format!("reading {}", csv.display()))?;
    let table = Table::parse(&text)
        .map_err(anyhow::Error::msg)
        .with_context(|| format!("parsing {}", csv.display()))?;
    let t = table
        .column("t_s")
        .with_context(|| format!("{} has no t_s column", csv.display()))?;
    anyhow::ensure!(
        table.rows() >= 2,
        "{} has fewer than two rows",
        csv.display()
    );
    let window = (t[0], t[t.len() - 1]);
    std::fs::create_dir_all(out_dir).with_context(|| format!("creating {}", out_dir.display()))?;
    let mut written = Vec::new();
    let axes = table.axes();
    let col = |k: usize, c: &str| -> anyhow::Result<&[f64]> {
        table
            .column(&format!("axis{k}_{c}"))
            .with_context(|| format!("missing column axis{k}_{c}"))
    };
    for &k in &axes {
        let panels = vec![
            Panel {
                title: format!("axis {k}: position"),
                y_label: "rad",
                series: vec![Series {
                    label: "position",
                    values: col(k, "position_rad")?,
                }],
            },
            Panel {
                title: format!("axis {k}: velocity"),
                y_label: "rad/s",
                series: vec![Series {
                    label: "velocity",
                    values: col(k, "velocity_rad_s")?,
                }],
            },
            Panel {
                title: format!("axis {k}: current command"),
                y_label: "A",
                series: vec![Series {
                    label: "current cmd",
                    values: col(k, "current_cmd_a")?,
                }],
            },
            Panel {
                title: format!("axis {k}: torques (motor side)"),
                y_label: "N*m",
                series: vec![
                    Series {
                        label: "RTOB",
                        values: col(k, "rtob_nm")?,
                    },
                    Series {
                        label: "DOB",
                        values: col(k, "dob_nm")?,
                    },
                    Series {
                        label: "gravity",
                        values: col(k, "gravity_nm")?,
                    },
                    Series {
                        label: "friction",
                        values: col(k, "friction_nm")?,
                    },
                    Series {
                        label: "torque cmd",
                        values: col(k, "torque_cmd_nm")?,
                    },
                ],
            },
        ];
        let path = out_dir.join(format!("axis{k}.png"));
        write_png(&path, t, window, &panels)?;
        written.push(path);
    }
    if !axes.is_empty() {
        let labels: Vec<String> = axes.iter().map(|k| format!("axis {k}")).collect();
        let mut series = Vec::new();
        for (&k, label) in axes.iter().zip(&labels) {
            series.push(Series {
                label,
                values: col(k, "rtob_nm")?,
            });
        }
        let path = out_dir.join("rtob.png");
        write_png(
            &path,
            t,
            window,
            &[Panel {
                title: "reaction torque estimates".to_string(),
                y_label: "N*m",
                series,
            }],
        )?;
        written.push(path);
    }
    for k in table.arms() {
        let arm_col = |c: &str| -> anyhow::Result<&[f64]> {
            table
                .column(&format!("arm{k}_{c}"))
                .with_context(|| format!("missing column arm{k}_{c}"))
        };
        let xyz = |prefix: &str, unit: &str| -> anyhow::Result<Vec<Series<'_>>> {
            ["x", "y", "z"]
                .into_iter()
                .map(|c| {
                    Ok(Series {
                        label: c,
                        values: arm_col(&format!("{prefix}_{c}_{unit}"))?,
                    })
                })
                .collect()
        };
        let panels = [
            Panel {
                title: format!("arm {k}: tip force (base frame)"),
                y_label: "N",
                series: xyz("tip_force", "n")?,
            },
            Panel {
                title: format!("arm {k}: tip torque (base frame; 6+ joints)"),
                y_label: "N*m",
                series: xyz("tip_torque", "nm")?,
            },
        ];
        let path = out_dir.join(format!("arm{k}_tip.png"));
        write_png(&path, t, window, &panels)?;
        written.push(path);
    }
    Ok(written)
}
