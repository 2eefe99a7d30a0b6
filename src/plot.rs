//! PNG line plots (I/O: writes files; not used by the real-time path).
//!
//! Text needs a TrueType font: DejaVu Sans from Debian's `fonts-dejavu-core` (the setup
//! script installs it). Without it, plots are drawn without labels rather than failing.

use plotters::prelude::*;
use std::path::Path;
use std::sync::OnceLock;

/// Candidate font files, first found wins.
const FONT_PATHS: &[&str] = &[
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
];

fn fonts_available() -> bool {
    static LOADED: OnceLock<bool> = OnceLock::new();
    *LOADED.get_or_init(|| {
        FONT_PATHS.iter().any(|p| {
            std::fs::read(p).ok().is_some_and(|bytes| {
                let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
                plotters::style::register_font("sans-serif", FontStyle::Normal, bytes).is_ok()
            })
        })
    })
}

/// One curve: label and values (same length as the time axis).
pub struct Series<'a> {
    pub label: &'a str,
    pub values: &'a [f64],
}

/// One panel: title, y-axis label and curves.
pub struct Panel<'a> {
    pub title: String,
    pub y_label: &'a str,
    pub series: Vec<Series<'a>>,
}

const COLORS: [RGBColor; 5] = [
    BLACK,
    RGBColor(220, 50, 32),
    RGBColor(0, 90, 181),
    RGBColor(0, 150, 60),
    RGBColor(150, 0, 150),
];

/// Draw panels stacked vertically against time `t_s`, restricted to `[t0, t1]`.
pub fn write_png(
    path: &Path,
    t_s: &[f64],
    window: (f64, f64),
    panels: &[Panel<'_>],
) -> anyhow::Result<()> {
    write_png_against(path, t_s, "t (s)", window, panels)
}

/// Draw panels stacked vertically against `x` (labelled `x_label`, with its unit),
/// restricted to `[x0, x1]`; `x` must be sorted.
pub fn write_png_against(
    path: &Path,
    t_s: &[f64],
    x_label: &str,
    window: (f64, f64),
    panels: &[Panel<'_>],
) -> anyhow::Result<()> {
    let text = fonts_available();
    let height = 360 * panels.len() as u32;
    let root = BitMapBackend::new(path, (1000, height)).into_drawing_area();
    root.fill(&WHITE)?;
    let areas = root.split_evenly((panels.len(), 1));
    let range: Vec<usize> = (0..t_s.len())
        .filter(|&i| t_s[i] >= window.0 && t_s[i] <= window.1)
        .collect();
    for (area, panel) in areas.iter().zip(panels) {
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for s in &panel.series {
            for &i in &range {
                lo = lo.min(s.values[i]);
                hi = hi.max(s.values[i]);
            }
        }
        if !(lo.is_finite() && hi.is_finite()) {
            continue;
        }
        let pad = ((hi - lo) * 0.08).max(1e-9);
        let mut builder = ChartBuilder::on(area);
        builder
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(80);
        if text {
            builder.caption(&panel.title, ("sans-serif", 20));
        }
        let mut chart = builder.build_cartesian_2d(window.0..window.1, (lo - pad)..(hi + pad))?;
        if text {
            chart
                .configure_mesh()
                .x_desc(x_label)
                .y_desc(panel.y_label)
                .draw()?;
        } else {
            chart
                .configure_mesh()
                .disable_x_mesh()
                .disable_y_mesh()
                .draw()?;
        }
        for (k, s) in panel.series.iter().enumerate() {
            let color = COLORS[k % COLORS.len()];
            let pts = range.iter().map(|&i| (t_s[i], s.values[i]));
            let drawn = chart.draw_series(LineSeries::new(
                pts,
                color.stroke_width(if k == 0 { 2 } else { 1 }),
            ))?;
            if text {
                drawn
                    .label(s.label)
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color));
            }
        }
        if text {
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .position(SeriesLabelPosition::UpperRight)
                .draw()?;
        }
    }
    root.present()?;
    Ok(())
}
