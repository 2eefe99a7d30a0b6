//! `rtobctl top`: a live terminal view of the running daemon, for a person at the
//! teleoperation PC or over SSH. It reads the same shared-memory topics as any logger
//! (estimates every cycle, status at 10 Hz), so watching never touches the control socket
//! or the loop; axis names come once from `rtobctl status`.
//!
//! [`LiveView`] is the state (latest samples, a decimated RTOB history per axis, drops by
//! cycle counter) and [`draw`] renders it with ratatui; both are tested on ratatui's
//! in-memory backend. [`run`] owns the terminal and the refresh loop.

use crate::ipc::record::CycleTracker;
use crate::ipc::{
    fault, ArmEstimate, EstimateSample, EstimateSubscriber, Mode, StatusSample, StatusSubscriber,
    TIP_FORCE_VALID, TIP_TORQUE_VALID,
};
use crate::wire::MAX_AXES;
use ratatui::layout::{Constraint, Layout, Rect};
use ratatui::style::{Color, Modifier, Style};
use ratatui::text::Line;
use ratatui::widgets::{Block, Borders, Paragraph, Row, Sparkline, Table};
use ratatui::Frame;
use std::collections::VecDeque;
use std::time::{Duration, Instant};

/// Points of RTOB history kept per axis (one per [`HISTORY_EVERY`] samples).
pub const HISTORY_POINTS: usize = 240;
/// Samples per history point: 20 at 1 kHz is a point every 20 ms, so the sparkline shows
/// the last ~5 s.
pub const HISTORY_EVERY: u64 = 20;

/// What the view shows, updated from every received sample.
#[derive(Debug, Clone)]
pub struct LiveView {
    /// Axis names (index order); missing names show as `axisK`.
    pub names: Vec<String>,
    pub latest: Option<EstimateSample>,
    pub status: Option<StatusSample>,
    /// RTOB history per axis, N*m, oldest first.
    pub rtob_history_nm: Vec<VecDeque<f64>>,
    /// Drops and restarts by the estimates' cycle counter.
    pub tracker: CycleTracker,
    pub received: u64,
    /// Estimate samples per second over the last rate window.
    pub rate_hz: f64,
    /// The first axis shown (the view scrolls when the terminal is too short for all).
    pub first_axis: usize,
    window: (Option<Instant>, u64),
}

impl LiveView {
    pub fn new(names: Vec<String>) -> Self {
        Self {
            names,
            latest: None,
            status: None,
            rtob_history_nm: vec![VecDeque::with_capacity(HISTORY_POINTS); MAX_AXES],
            tracker: CycleTracker::default(),
            received: 0,
            rate_hz: 0.0,
            first_axis: 0,
            window: (None, 0),
        }
    }

    /// Moves the first axis shown by `delta`, within the axes present.
    pub fn scroll(&mut self, delta: isize) {
        let axes = self.latest.map_or(0, |e| e.active_axes().len());
        self.first_axis = self
            .first_axis
            .saturating_add_signed(delta)
            .min(axes.saturating_sub(1));
    }

    /// Takes one estimate sample.
    pub fn estimate(&mut self, s: &EstimateSample) {
        self.tracker.observe(s.cycle);
        self.received += 1;
        if s.cycle.is_multiple_of(HISTORY_EVERY) {
            for (h, a) in self.rtob_history_nm.iter_mut().zip(s.active_axes()) {
                if h.len() == HISTORY_POINTS {
                    h.pop_front();
                }
                h.push_back(a.rtob_nm);
            }
        }
        self.latest = Some(*s);
    }

    /// Takes one status sample.
    pub fn status(&mut self, s: &StatusSample) {
        self.status = Some(*s);
    }

    /// Updates the sample rate once a second.
    pub fn tick(&mut self, now: Instant) {
        match self.window.0 {
            None => self.window = (Some(now), self.received),
            Some(t) if now.duration_since(t) >= Duration::from_secs(1) => {
                let dt = now.duration_since(t).as_secs_f64();
                self.rate_hz = (self.received - self.window.1) as f64 / dt;
                self.window = (Some(now), self.received);
            }
            Some(_) => {}
        }
    }

    fn name(&self, k: usize) -> String {
        self.names
            .get(k)
            .cloned()
            .unwrap_or_else(|| format!("axis{k}"))
    }
}

fn faults_text(flags: u32) -> String {
    if flags == 0 {
        "none".into()
    } else {
        fault::descriptions(flags).collect::<Vec<_>>().join(", ")
    }
}

fn us(ns: u32) -> String {
    format!("{:.0}", f64::from(ns) / 1000.0)
}

/// The header: mode, faults, loop timing, bus, readers and every loss counter.
fn header_lines(v: &LiveView) -> Vec<Line<'static>> {
    let Some(e) = &v.latest else {
        return vec![Line::from(
            "waiting for the daemon's estimates (is rtobd running, with these service names?)",
        )];
    };
    let mode = Mode::from_u32(e.mode).map_or("unknown", Mode::name);
    let faults = faults_text(e.fault_flags);
    let fault_style = if e.fault_flags == 0 {
        Style::default().fg(Color::Green)
    } else {
        Style::default().fg(Color::Red).add_modifier(Modifier::BOLD)
    };
    let mut lines = vec![Line::from(vec![
        format!("mode {mode}  |  cycle {}  |  faults ", e.cycle).into(),
        ratatui::text::Span::styled(faults, fault_style),
    ])];
    if let Some(s) = &v.status {
        let control_style = if s.clutch_engaged != 0 || s.handed_off_pairs != 0 {
            Style::default()
                .fg(Color::Yellow)
                .add_modifier(Modifier::BOLD)
        } else {
            Style::default()
        };
        lines[0].push_span(ratatui::text::Span::raw("  |  "));
        lines[0].push_span(ratatui::text::Span::styled(s.control_text(), control_style));
        lines.push(Line::from(format!(
            "wake-up us p50 {} p90 {} p99 {} max {}  |  compute us p50 {} p99 {} max {}  |  overruns {}  |  missed frames {}",
            us(s.wakeup_latency_p50_ns),
            us(s.wakeup_latency_p90_ns),
            us(s.wakeup_latency_p99_ns),
            us(s.wakeup_latency_max_ns),
            us(s.compute_p50_ns),
            us(s.compute_p99_ns),
            us(s.compute_max_ns),
            s.overruns,
            s.missed_frames,
        )));
        lines.push(Line::from(format!(
            "bus load {:.1} %  |  readers {}  |  lost by the daemon {}  |  reader misses {}  |  this view: {:.0} samples/s, drops {}",
            s.bus_load_pct,
            s.estimate_readers,
            s.lost_before_readers(),
            s.reader_misses,
            v.rate_hz,
            v.tracker.drops,
        )));
    } else {
        lines.push(Line::from(format!(
            "no status sample yet  |  this view: {:.0} samples/s, drops {}",
            v.rate_hz, v.tracker.drops
        )));
    }
    lines
}

/// Scales a history to the sparkline's integer bars (the lowest value is bar 0).
fn bars(h: &VecDeque<f64>) -> (Vec<u64>, f64, f64) {
    let lo = h.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = h.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if !lo.is_finite() || !hi.is_finite() {
        return (Vec::new(), 0.0, 0.0);
    }
    let span = (hi - lo).max(1e-9);
    let data = h
        .iter()
        .map(|x| (((x - lo) / span) * 100.0).round() as u64 + 1)
        .collect();
    (data, lo, hi)
}

/// Renders the whole view into `area` of `frame`.
pub fn draw(frame: &mut Frame, v: &LiveView) {
    let axes = v.latest.map_or(0, |e| e.active_axes().len());
    let arms = v.latest.map_or(0, |e| e.active_arms().len());
    let arm_height = if arms == 0 { 0 } else { arms as u16 + 3 };
    // The axes from `first_axis` that fit: the table's rows and at least one sparkline
    // (3 rows) below it; a console's 30-60 axes scroll.
    let first = v.first_axis.min(axes.saturating_sub(1));
    let room = frame
        .area()
        .height
        .saturating_sub(5 + arm_height + 1 + 3 + 3)
        .max(1) as usize;
    let shown = (axes - first.min(axes)).min(room);
    let [head, table, arm_table, sparks, help] = Layout::vertical([
        Constraint::Length(5),
        Constraint::Length(shown as u16 + 3),
        Constraint::Length(arm_height),
        Constraint::Min(0),
        Constraint::Length(1),
    ])
    .areas(frame.area());
    frame.render_widget(
        Paragraph::new(header_lines(v))
            .block(Block::default().borders(Borders::ALL).title(" rtobd top ")),
        head,
    );
    if let Some(e) = &v.latest {
        let window = first..first + shown;
        let rows = e.active_axes()[window.clone()]
            .iter()
            .zip(window.clone())
            .map(|(a, k)| {
                Row::new(vec![
                    v.name(k),
                    format!("{:+.4}", a.position_rad),
                    format!("{:+.3}", a.velocity_rad_s),
                    format!("{:+.5}", a.dob_nm),
                    format!("{:+.5}", a.rtob_nm),
                    format!("{:+.5}", a.torque_cmd_nm),
                    format!("{:+.3}", a.current_cmd_a),
                ])
            });
        let widths = [
            Constraint::Length(12),
            Constraint::Length(13),
            Constraint::Length(15),
            Constraint::Length(12),
            Constraint::Length(12),
            Constraint::Length(12),
            Constraint::Length(10),
        ];
        let title = if shown == axes {
            " axes ".to_string()
        } else {
            format!(
                " axes {}-{} of {axes} (Up/Down, PgUp/PgDn to scroll) ",
                window.start + 1,
                window.end
            )
        };
        frame.render_widget(
            Table::new(rows, widths)
                .header(
                    Row::new(vec![
                        "axis",
                        "position rad",
                        "velocity rad/s",
                        "DOB N*m",
                        "RTOB N*m",
                        "command N*m",
                        "current A",
                    ])
                    .style(Style::default().add_modifier(Modifier::BOLD)),
                )
                .block(Block::default().borders(Borders::ALL).title(title)),
            table,
        );
        if arms > 0 {
            draw_arms(frame, e.active_arms(), arm_table);
        }
        draw_sparklines(frame, v, window, sparks);
    }
    frame.render_widget(
        Paragraph::new("q, Esc or Ctrl-C: quit  |  Up/Down, PgUp/PgDn, Home: scroll the axes"),
        help,
    );
}

/// Each arm's tip wrench (base frame): what the surgeon's hand should feel.
fn draw_arms(frame: &mut Frame, arms: &[ArmEstimate], area: Rect) {
    let xyz = |v: [f64; 3]| format!("{:+.3} {:+.3} {:+.3}", v[0], v[1], v[2]);
    let rows = arms.iter().enumerate().map(|(k, a)| {
        let force = if a.valid & TIP_FORCE_VALID != 0 {
            let norm = a.force_base_n.iter().map(|f| f * f).sum::<f64>().sqrt();
            vec![xyz(a.force_base_n), format!("{norm:.3}")]
        } else {
            vec!["not recoverable here".to_string(), "-".to_string()]
        };
        let torque = if a.valid & TIP_TORQUE_VALID != 0 {
            xyz(a.torque_base_nm)
        } else {
            "-".to_string()
        };
        Row::new([vec![format!("arm{k}")], force, vec![torque]].concat())
    });
    let widths = [
        Constraint::Length(6),
        Constraint::Length(24),
        Constraint::Length(8),
        Constraint::Length(24),
    ];
    frame.render_widget(
        Table::new(rows, widths)
            .header(
                Row::new(vec![
                    "arm",
                    "tip force x y z N",
                    "|F| N",
                    "tip torque x y z N*m",
                ])
                .style(Style::default().add_modifier(Modifier::BOLD)),
            )
            .block(
                Block::default()
                    .borders(Borders::ALL)
                    .title(" instrument tips (base frame) "),
            ),
        area,
    );
}

/// The RTOB history of the axes in `window`, as many as fit (3 rows each at least).
fn draw_sparklines(frame: &mut Frame, v: &LiveView, window: std::ops::Range<usize>, area: Rect) {
    let fit = window.len().min(usize::from(area.height / 3));
    if fit == 0 {
        return;
    }
    let each = area.height / fit as u16;
    let rows = Layout::vertical(vec![Constraint::Length(each); fit]).split(area);
    for (k, rect) in window.zip(rows.iter()) {
        let (data, lo, hi) = bars(&v.rtob_history_nm[k]);
        let title = format!(
            " {} RTOB, last {:.0} s: {lo:+.5} .. {hi:+.5} N*m ",
            v.name(k),
            { (HISTORY_POINTS as u64 * HISTORY_EVERY) as f64 / 1000.0 }
        );
        frame.render_widget(
            Sparkline::default()
                .block(Block::default().borders(Borders::ALL).title(title))
                .data(&data)
                .style(Style::default().fg(Color::Cyan)),
            *rect,
        );
    }
}

/// Runs the view until q, Esc or Ctrl-C: reads both topics, redraws every `refresh`, and
/// takes axis names from `names` whenever they arrive (the daemon may answer late).
pub fn run(
    ipc_dir: &crate::ipc::IpcDir,
    estimate_service: &str,
    status_service: &str,
    names: crossbeam_channel::Receiver<Vec<String>>,
    refresh: Duration,
) -> anyhow::Result<()> {
    use ratatui::crossterm::event::{self, Event, KeyCode, KeyModifiers};
    let mut estimates = EstimateSubscriber::new(ipc_dir, estimate_service)?;
    let mut status = StatusSubscriber::new(ipc_dir, status_service)?;
    let mut view = LiveView::new(Vec::new());
    let mut terminal = ratatui::init();
    let result = (|| -> anyhow::Result<()> {
        let mut next_draw = Instant::now();
        loop {
            // Drain often (the estimate buffer holds 512 samples), draw at `refresh`.
            estimates.wait(Duration::from_millis(20));
            while let Some(s) = estimates.receive() {
                view.estimate(&s);
            }
            while let Some(s) = status.receive() {
                view.status(&s);
            }
            if let Ok(n) = names.try_recv() {
                view.names = n;
            }
            let now = Instant::now();
            view.tick(now);
            if now >= next_draw {
                terminal.draw(|f| draw(f, &view))?;
                next_draw = now + refresh;
            }
            while event::poll(Duration::ZERO)? {
                if let Event::Key(k) = event::read()? {
                    let ctrl_c =
                        k.code == KeyCode::Char('c') && k.modifiers.contains(KeyModifiers::CONTROL);
                    if ctrl_c || matches!(k.code, KeyCode::Char('q') | KeyCode::Esc) {
                        return Ok(());
                    }
                    match k.code {
                        KeyCode::Up => view.scroll(-1),
                        KeyCode::Down => view.scroll(1),
                        KeyCode::PageUp => view.scroll(-10),
                        KeyCode::PageDown => view.scroll(10),
                        KeyCode::Home => view.first_axis = 0,
                        _ => {}
                    }
                }
            }
        }
    })();
    ratatui::restore();
    result
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ipc::AxisEstimate;
    use ratatui::backend::TestBackend;
    use ratatui::Terminal;

    fn screen(v: &LiveView, w: u16, h: u16) -> String {
        let mut t = Terminal::new(TestBackend::new(w, h)).unwrap();
        t.draw(|f| draw(f, v)).unwrap();
        let b = t.backend().buffer().clone();
        (0..h)
            .map(|y| (0..w).map(|x| b[(x, y)].symbol()).collect::<String>())
            .collect::<Vec<_>>()
            .join("\n")
    }

    fn sample(cycle: u64) -> EstimateSample {
        let mut s = EstimateSample {
            axis_count: 2,
            cycle,
            mode: Mode::Bilateral.as_u32(),
            ..EstimateSample::default()
        };
        s.axes[0] = AxisEstimate {
            position_rad: 1.25,
            rtob_nm: 0.0123,
            ..AxisEstimate::default()
        };
        s.axes[1] = AxisEstimate {
            position_rad: -0.5,
            rtob_nm: -0.002,
            ..AxisEstimate::default()
        };
        s
    }

    #[test]
    fn shows_axes_mode_faults_counters_and_history() {
        let mut v = LiveView::new(vec!["master".into(), "slave".into()]);
        assert!(screen(&v, 150, 30).contains("waiting for the daemon's estimates"));
        for c in 100..=200 {
            if c != 150 {
                v.estimate(&sample(c));
            }
        }
        v.status(&StatusSample {
            clutch_engaged: 1,
            overruns: 3,
            wakeup_latency_p99_ns: 15_400,
            reader_misses: 7,
            estimate_readers: 2,
            bus_load_pct: 70.5,
            ..StatusSample::default()
        });
        let text = screen(&v, 150, 30);
        for needle in [
            "mode bilateral",
            "clutch ENGAGED | hand-off none",
            "cycle 200",
            "faults none",
            "overruns 3",
            "p99 15",
            "bus load 70.5 %",
            "readers 2",
            "reader misses 7",
            "drops 1",
            "master",
            "+1.2500",
            "+0.01230",
            "slave",
            "-0.5000",
            "master RTOB",
            "q, Esc or Ctrl-C: quit",
        ] {
            assert!(text.contains(needle), "`{needle}` not on screen:\n{text}");
        }
        // One history point per HISTORY_EVERY cycles: cycles 100, 120, ..., 200.
        assert_eq!(v.rtob_history_nm[0].len(), 6);
        let mut faulted = sample(201);
        faulted.fault_flags = fault::ESTOP;
        v.estimate(&faulted);
        assert!(screen(&v, 150, 30).contains("faults emergency stop"));
        assert!(!screen(&v, 150, 30).contains("instrument tips"));
    }

    #[test]
    fn a_whole_console_scrolls_through_its_axes() {
        let names: Vec<String> = (0..MAX_AXES).map(|k| format!("j{k}")).collect();
        let mut v = LiveView::new(names);
        let mut s = sample(1);
        s.axis_count = MAX_AXES as u32;
        for (k, a) in s.axes.iter_mut().enumerate() {
            a.position_rad = k as f64;
        }
        v.estimate(&s);
        // 40 rows: header 5, table borders and header 3, a sparkline 3, help 1: 28 axes.
        let text = screen(&v, 150, 40);
        assert!(text.contains("axes 1-28 of 64"), "{text}");
        assert!(text.contains("j0 ") && text.contains("j27 ") && !text.contains("j28 "));
        v.scroll(30);
        let text = screen(&v, 150, 40);
        assert!(text.contains("axes 31-58 of 64"), "{text}");
        assert!(text.contains("+30.0000") && !text.contains("+29.0000"));
        v.scroll(100);
        assert_eq!(v.first_axis, MAX_AXES - 1, "at most the last axis first");
        assert!(screen(&v, 150, 40).contains("axes 64-64 of 64"));
        v.scroll(-1000);
        assert_eq!(v.first_axis, 0);
        // Tall enough for all: no scrolling.
        let tall = screen(&v, 150, 200);
        assert!(!tall.contains("of 64") && tall.contains("j63 "), "{tall}");
    }

    #[test]
    fn shows_each_arms_tip_force_and_what_is_not_recoverable() {
        let mut v = LiveView::new(vec!["master".into(), "slave".into()]);
        let mut s = sample(7);
        s.arm_count = 2;
        s.arms[0] = ArmEstimate {
            force_base_n: [3.0, 0.0, -4.0],
            valid: TIP_FORCE_VALID,
            ..ArmEstimate::default()
        };
        v.estimate(&s);
        let text = screen(&v, 150, 30);
        for needle in [
            "instrument tips (base frame)",
            "arm0",
            "+3.000 +0.000 -4.000",
            "5.000",
            "arm1",
            "not recoverable here",
        ] {
            assert!(text.contains(needle), "`{needle}` not on screen:\n{text}");
        }
    }

    #[test]
    fn history_is_bounded_and_bars_span_the_range() {
        let mut v = LiveView::new(Vec::new());
        for c in 0..(HISTORY_POINTS as u64 + 10) * HISTORY_EVERY {
            let mut s = sample(c);
            s.axes[0].rtob_nm = c as f64;
            v.estimate(&s);
        }
        assert_eq!(v.rtob_history_nm[0].len(), HISTORY_POINTS);
        let (data, lo, hi) = bars(&v.rtob_history_nm[0]);
        assert_eq!((data[0], *data.last().unwrap()), (1, 101));
        assert_eq!(lo, (10 * HISTORY_EVERY) as f64);
        assert_eq!(hi, ((HISTORY_POINTS as u64 + 9) * HISTORY_EVERY) as f64);
        assert!(screen(&v, 100, 20).contains("axis0"));
    }
}
