//! The benchmarks' PNG plots, drawn with the project's own plotter (`rtobd::plot`):
//!
//! - `latency OUT.png TITLE LABEL=FILE...`: the share of wake-ups later than x (log10,
//!   a complementary CDF: the tail is what matters for a real-time loop) against the
//!   latency in us, one curve per histogram file (bench/latency.sh's `wake LO HI N`
//!   lines);
//! - `axes OUT.png CSV`: ns per axis per cycle against the number of axes, one curve per
//!   column of bench/cycle.rs's `--csv` output.
//!
//! Run: `cargo bench --bench plot -- latency|axes ...` (bench/run.sh does).

use rtobd::plot::{write_png_against, Panel, Series};
use std::path::Path;

/// A histogram bucket: (lower edge us, upper edge us, count).
type Bucket = (f64, f64, f64);

/// The `wake` buckets of a histogram file.
fn wake_buckets(path: &str) -> Vec<Bucket> {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{path}: {e}"));
    let mut b: Vec<Bucket> = text
        .lines()
        .filter_map(|l| {
            let f: Vec<&str> = l.split_whitespace().collect();
            (f.len() == 4 && f[0] == "wake").then(|| {
                let n = |i: usize| f[i].parse::<f64>().unwrap_or(0.0);
                (n(1), n(2), n(3))
            })
        })
        .collect();
    b.sort_by(|x, y| x.0.total_cmp(&y.0));
    b
}

/// log10 of the share of samples above each x (floored at 1e-6).
fn ccdf(buckets: &[Bucket], x_us: &[f64]) -> Vec<f64> {
    let total: f64 = buckets.iter().map(|b| b.2).sum::<f64>().max(1.0);
    x_us.iter()
        .map(|&x| {
            let above: f64 = buckets.iter().filter(|b| b.0 >= x).map(|b| b.2).sum();
            (above / total).max(1e-6).log10()
        })
        .collect()
}

fn latency(out: &str, title: &str, curves: &[String]) {
    let loaded: Vec<(String, Vec<Bucket>)> = curves
        .iter()
        .map(|c| {
            let (label, file) = c.split_once('=').expect("LABEL=FILE");
            (label.to_string(), wake_buckets(file))
        })
        .collect();
    // Up to the largest p99.9 of the curves, at least 50 us.
    let x_max = loaded
        .iter()
        .map(|(_, b)| {
            let total: f64 = b.iter().map(|x| x.2).sum();
            let mut seen = 0.0;
            b.iter()
                .find(|x| {
                    seen += x.2;
                    seen >= 0.999 * total
                })
                .map_or(50.0, |x| x.1)
        })
        .fold(50.0, f64::max);
    let x_us: Vec<f64> = (0..=x_max.ceil() as usize).map(|x| x as f64).collect();
    let values: Vec<Vec<f64>> = loaded.iter().map(|(_, b)| ccdf(b, &x_us)).collect();
    let series = loaded
        .iter()
        .zip(&values)
        .map(|((label, _), v)| Series { label, values: v })
        .collect();
    let panel = Panel {
        title: title.to_string(),
        y_label: "log10 share of wake-ups later",
        series,
    };
    write_png_against(
        Path::new(out),
        &x_us,
        "wake-up latency (us)",
        (0.0, x_us[x_us.len() - 1]),
        &[panel],
    )
    .unwrap_or_else(|e| panic!("{out}: {e}"));
}

fn axes(out: &str, csv: &str) {
    let text = std::fs::read_to_string(csv).unwrap_or_else(|e| panic!("{csv}: {e}"));
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().expect("header").split(',').collect();
    let rows: Vec<Vec<f64>> = lines
        .map(|l| {
            l.split(',')
                .map(|v| v.parse().unwrap_or(f64::NAN))
                .collect()
        })
        .collect();
    let x: Vec<f64> = rows.iter().map(|r| r[0]).collect();
    let columns: Vec<Vec<f64>> = (1..header.len())
        .map(|c| rows.iter().map(|r| r[c]).collect())
        .collect();
    // Columns with a missing value (bilateral at 1 axis) take their next row's value.
    let columns: Vec<Vec<f64>> = columns
        .into_iter()
        .map(|mut v| {
            for i in (0..v.len().saturating_sub(1)).rev() {
                if v[i].is_nan() {
                    v[i] = v[i + 1];
                }
            }
            v
        })
        .collect();
    let panels: Vec<Panel> = [
        ("the daemon's per-axis work", &[1usize, 2, 3][..]),
        ("the simulated drives (not the daemon)", &[4][..]),
    ]
    .iter()
    .map(|(title, cols)| Panel {
        title: format!("compute per axis per cycle: {title}"),
        y_label: "ns per axis per cycle",
        series: cols
            .iter()
            .map(|&c| Series {
                label: header[c],
                values: &columns[c - 1],
            })
            .collect(),
    })
    .collect();
    write_png_against(Path::new(out), &x, "axes", (x[0], x[x.len() - 1]), &panels)
        .unwrap_or_else(|e| panic!("{out}: {e}"));
}

fn main() {
    let args: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| a != "--bench")
        .collect();
    match args.first().map(String::as_str) {
        Some("latency") if args.len() >= 4 => latency(&args[1], &args[2], &args[3..]),
        Some("axes") if args.len() == 3 => axes(&args[1], &args[2]),
        _ => {
            eprintln!("usage: plot latency OUT.png TITLE LABEL=FILE... | plot axes OUT.png CSV");
            std::process::exit(2);
        }
    }
}
