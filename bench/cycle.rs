//! One cycle's pure work per axis, on the daemon's own code: [`Controller::step`] (the
//! per-axis step of every axis: velocity estimate, DOB, RTOB, the mode's law, current
//! limit) for 2 axes in bilateral mode (one pair) and for 8 and 16 (the limit) axes in hold. No
//! I/O. Run: `cargo bench --bench cycle`.
//!
//! Reports the distribution of per-axis time over batches (median, p90, p99, max), so a
//! noisy VM's outliers are visible instead of averaged away.

use rtobd::control::BilateralGains;
use rtobd::model::JointParams;
use rtobd::rt::{exact_axis_spec, AxisOutput, Controller, Mode, PairSpec, StopSpec};
use rtobd::testing::observer;
use std::hint::black_box;
use std::time::Instant;

fn controller(axes: usize) -> Controller {
    let mut spec = exact_axis_spec(&JointParams::paper_default(), observer(1e-3));
    spec.friction_feedforward.enabled = true;
    let specs = vec![spec; axes];
    let pairs = if axes == 2 {
        vec![PairSpec {
            master: 0,
            slave: 1,
            gains: BilateralGains::paper_table1(spec.nominal.inertia_kg_m2),
            align_rate_rad_s: 1.0,
            hand_off: None,
        }]
    } else {
        Vec::new()
    };
    let stop = StopSpec {
        damping_nm_s_per_rad: 1e-4,
        stop_cycles: 100,
    };
    let mut c = Controller::new(&specs, &pairs, stop, 0);
    c.set_mode(if axes == 2 {
        Mode::Bilateral
    } else {
        Mode::Hold
    });
    c
}

fn main() {
    const BATCH: usize = 1000;
    const BATCHES: usize = 1000;
    for axes in [2usize, 8, rtobd::wire::MAX_AXES] {
        let mut c = controller(axes);
        let mut theta = vec![None; axes];
        let mut out = vec![AxisOutput::default(); axes];
        let mut per_axis_ns = Vec::with_capacity(BATCHES);
        let mut k = 0u64;
        for _ in 0..BATCHES {
            let t0 = Instant::now();
            for _ in 0..BATCH {
                let t = k as f64 * 1e-3;
                k += 1;
                for (i, th) in theta.iter_mut().enumerate() {
                    *th = Some(black_box(10.0 * (t * 3.0).sin() - 0.01 * i as f64));
                }
                c.step(&theta, &mut out);
                black_box(&out);
            }
            per_axis_ns.push(t0.elapsed().as_nanos() as f64 / (BATCH * axes) as f64);
        }
        per_axis_ns.sort_by(f64::total_cmp);
        let q = |p: f64| per_axis_ns[((per_axis_ns.len() - 1) as f64 * p) as usize];
        println!(
            "Controller::step per axis, {axes} axes ({}), {} cycles: median {:.1} ns  p90 {:.1} ns  p99 {:.1} ns  max {:.1} ns  (batch means of {BATCH} cycles)",
            if axes == 2 { "one bilateral pair" } else { "hold" },
            BATCH * BATCHES,
            q(0.5),
            q(0.9),
            q(0.99),
            q(1.0)
        );
    }
}
