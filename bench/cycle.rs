//! Compute per cycle on the daemon's own path, for 1, 2, 8, 16 and 32 axes:
//!
//! - **pure step**: [`Controller::step`], the per-axis step of every axis (velocity
//!   estimate, DOB, RTOB, the mode's law, current limit), no I/O; in hold, and in
//!   bilateral control with the axes in master/slave pairs;
//! - **full cycle**: [`Cycle::run_once`] over the in-process simulated bus in lockstep
//!   (SYNC out, the drives' feedback decoded, estimation, control, supervision, commands
//!   encoded and sent) with CiA 402 drives in hold. The simulated drives' own work
//!   (their plants and frame handling, inside the bus's `send` and `sleep_until`) is
//!   timed apart and subtracted: what is left is what the daemon does per cycle.
//!
//! Timing: the distribution over batches (median, p99 of batch means), so a noisy VM's
//! outliers stay visible; per axis per cycle. `--csv FILE` also writes the medians for
//! plots. Instruction counts, stable whatever the machine's load:
//! `valgrind --tool=callgrind --toggle-collect='*measured_*' BENCH --callgrind pure|full
//! AXES CYCLES` (bench/callgrind.sh runs them all), then the inclusive counts of
//! `measured_*` and `simulated_*` per cycle.
//!
//! Run: `cargo bench --bench cycle [-- --csv FILE]`.

use rtobd::bus::{BusEvent, BusReceiveError, BusSendError, BusSet, CanBus, SimBus, SimBusMode};
use rtobd::control::BilateralGains;
use rtobd::drive::CanFrame;
use rtobd::model::JointParams;
use rtobd::rt::{
    exact_axis_spec, AxisOutput, Command, Controller, Mode, NoTelemetry, PairSpec, StopSpec,
};
use rtobd::testing::{observer, Rig, RigBuilder};
use std::hint::black_box;
use std::time::Instant;

const AXES: [usize; 5] = [1, 2, 8, 16, 32];

fn controller(axes: usize, bilateral: bool) -> Controller {
    let mut spec = exact_axis_spec(&JointParams::paper_default(), observer(1e-3));
    spec.friction_feedforward.enabled = true;
    let specs = vec![spec; axes];
    let pairs: Vec<PairSpec> = if bilateral {
        (0..axes / 2)
            .map(|k| PairSpec {
                master: 2 * k,
                slave: 2 * k + 1,
                gains: BilateralGains::paper_table1(spec.nominal.inertia_kg_m2),
                align_rate_rad_s: 1.0,
                hand_off: None,
            })
            .collect()
    } else {
        Vec::new()
    };
    let stop = StopSpec {
        damping_nm_s_per_rad: 1e-4,
        stop_cycles: 100,
    };
    let mut c = Controller::new(&specs, &pairs, stop, 0);
    c.set_mode(if bilateral {
        Mode::Bilateral
    } else {
        Mode::Hold
    });
    c
}

/// A pure-step workload: the controller, its inputs and outputs, and the cycle count.
struct Pure {
    c: Controller,
    theta: Vec<Option<f64>>,
    out: Vec<AxisOutput>,
    k: u64,
}

impl Pure {
    fn new(axes: usize, bilateral: bool) -> Self {
        Self {
            c: controller(axes, bilateral),
            theta: vec![None; axes],
            out: vec![AxisOutput::default(); axes],
            k: 0,
        }
    }
}

#[inline(never)]
fn measured_pure(p: &mut Pure, cycles: usize) {
    for _ in 0..cycles {
        let t = p.k as f64 * 1e-3;
        p.k += 1;
        for (i, th) in p.theta.iter_mut().enumerate() {
            *th = Some(black_box(10.0 * (t * 3.0).sin() - 0.01 * i as f64));
        }
        p.c.step(&p.theta, &mut p.out);
        black_box(&p.out);
    }
}

/// The simulated bus with the drives' own work timed apart.
struct TimedSim {
    inner: SimBus,
    simulated_ns: u64,
}

#[inline(never)]
fn simulated_send(
    b: &mut SimBus,
    bus: usize,
    frames: &[CanFrame],
) -> (usize, Result<(), BusSendError>) {
    b.send(bus, frames)
}

#[inline(never)]
fn simulated_advance(b: &mut SimBus, t_ns: u64) {
    b.sleep_until(t_ns)
}

impl BusSet for TimedSim {
    fn bus_count(&self) -> usize {
        self.inner.bus_count()
    }
    fn send(&mut self, bus: usize, frames: &[CanFrame]) -> (usize, Result<(), BusSendError>) {
        let t0 = Instant::now();
        let r = simulated_send(&mut self.inner, bus, frames);
        self.simulated_ns += t0.elapsed().as_nanos() as u64;
        r
    }
    fn receive(
        &mut self,
        bus: usize,
        deadline_ns: u64,
    ) -> Result<Option<BusEvent>, BusReceiveError> {
        self.inner.receive(bus, deadline_ns)
    }
    fn now_ns(&self) -> u64 {
        self.inner.now_ns()
    }
    fn sleep_until(&mut self, t_ns: u64) {
        let t0 = Instant::now();
        simulated_advance(&mut self.inner, t_ns);
        self.simulated_ns += t0.elapsed().as_nanos() as u64;
    }
    fn with_bus(&mut self, bus: usize, job: &mut dyn FnMut(&mut dyn CanBus)) {
        self.inner.with_bus(bus, job)
    }
}

/// `axes` simulated CiA 402 drives brought up, enabled and in hold.
fn full(axes: usize) -> Rig<TimedSim, NoTelemetry> {
    let nodes: Vec<u8> = (1..=axes as u8).collect();
    let b = RigBuilder::cia402(&nodes);
    let bus = TimedSim {
        inner: SimBus::new(SimBusMode::Lockstep, b.sim_drives()),
        simulated_ns: 0,
    };
    let mut rig = b.build(bus, NoTelemetry);
    rig.cycle.enable_drives();
    rig.send(Command::SetMode(Mode::Hold));
    for _ in 0..500 {
        rig.cycle.run_once();
    }
    assert!(
        !rig.cycle.latch().is_faulted(),
        "the benchmark's drives faulted"
    );
    rig
}

#[inline(never)]
fn measured_full(rig: &mut Rig<TimedSim, NoTelemetry>, cycles: usize) {
    for _ in 0..cycles {
        rig.cycle.run_once();
    }
}

fn quantiles(mut v: Vec<f64>) -> (f64, f64) {
    v.sort_by(f64::total_cmp);
    let q = |p: f64| v[((v.len() - 1) as f64 * p).round() as usize];
    (q(0.5), q(0.99))
}

/// Median and p99 over batches of `batch` cycles, ns per axis per cycle.
fn time_pure(axes: usize, bilateral: bool) -> (f64, f64) {
    const BATCH: usize = 1000;
    let batches = (200_000 / axes).clamp(100, 1000);
    let mut p = Pure::new(axes, bilateral);
    measured_pure(&mut p, BATCH);
    let per_axis = (0..batches)
        .map(|_| {
            let t0 = Instant::now();
            measured_pure(&mut p, BATCH);
            t0.elapsed().as_nanos() as f64 / (BATCH * axes) as f64
        })
        .collect();
    quantiles(per_axis)
}

/// (daemon's median, p99, the drives' simulation median), ns per axis per cycle.
fn time_full(axes: usize) -> (f64, f64, f64) {
    const BATCH: usize = 50;
    let batches = (4000 / axes).clamp(40, 400);
    let mut rig = full(axes);
    let (mut own, mut sim) = (Vec::new(), Vec::new());
    for _ in 0..batches {
        rig.cycle.bus.simulated_ns = 0;
        let t0 = Instant::now();
        measured_full(&mut rig, BATCH);
        let total = t0.elapsed().as_nanos() as f64;
        let simulated = rig.cycle.bus.simulated_ns as f64;
        let per = (BATCH * axes) as f64;
        own.push((total - simulated) / per);
        sim.push(simulated / per);
    }
    assert!(
        !rig.cycle.latch().is_faulted(),
        "the benchmark's drives faulted"
    );
    let (m, p99) = quantiles(own);
    (m, p99, quantiles(sim).0)
}

fn callgrind(kind: &str, axes: usize, cycles: usize) {
    match kind {
        "pure" => {
            let mut p = Pure::new(axes, false);
            measured_pure(&mut p, 100);
            measured_pure(&mut p, cycles);
        }
        "full" => {
            let mut rig = full(axes);
            measured_full(&mut rig, cycles);
        }
        _ => panic!("--callgrind pure|full AXES CYCLES"),
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if let Some(i) = args.iter().position(|a| a == "--callgrind") {
        let n = |k: usize| {
            args.get(i + k)
                .and_then(|s| s.parse().ok())
                .expect("--callgrind pure|full AXES CYCLES")
        };
        callgrind(&args[i + 1], n(2), n(3));
        return;
    }
    let csv = args
        .iter()
        .position(|a| a == "--csv")
        .map(|i| args[i + 1].clone());
    println!("| axes | pure step, hold: median | p99 | pure step, bilateral pairs: median | p99 | full cycle, the daemon's part: median | p99 | the simulated drives' part: median |");
    println!("|---|---|---|---|---|---|---|---|");
    let mut rows =
        String::from("axes,pure_hold_ns,pure_bilateral_ns,full_cycle_ns,simulated_drives_ns\n");
    for axes in AXES {
        eprintln!("cycle: {axes} axes ...");
        let (h50, h99) = time_pure(axes, false);
        let bil = (axes >= 2).then(|| time_pure(axes, true));
        let (f50, f99, s50) = time_full(axes);
        let b = |v: Option<f64>| v.map_or("-".to_string(), |x| format!("{x:.1}"));
        println!(
            "| {axes} | {h50:.1} | {h99:.1} | {} | {} | {f50:.1} | {f99:.1} | {s50:.1} |",
            b(bil.map(|x| x.0)),
            b(bil.map(|x| x.1)),
        );
        rows.push_str(&format!(
            "{axes},{h50:.2},{},{f50:.2},{s50:.2}\n",
            bil.map_or(String::new(), |x| format!("{:.2}", x.0))
        ));
    }
    println!();
    println!("ns per axis per cycle; medians and p99 of batch means.");
    if let Some(path) = csv {
        std::fs::write(&path, rows).unwrap_or_else(|e| panic!("writing {path}: {e}"));
    }
}
