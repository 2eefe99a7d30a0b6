//! `rtobd sim`: the built-in simulated master/slave pair, printing live estimates.

use rtobd::experiment::{Case, DisturbanceKind, PairLoop};
use std::time::{Duration, Instant};

pub fn run(duration: f64, rate: f64, lockstep: bool) -> anyhow::Result<()> {
    anyhow::ensure!(
        (100.0..=20000.0).contains(&rate),
        "--rate must be within 100..=20000 Hz, got {rate}"
    );
    anyhow::ensure!(
        duration > 0.0 && duration.is_finite(),
        "--duration must be a positive number of seconds"
    );
    let scenario = Case::new(rate, 30.0, Some(DisturbanceKind::Periodic), duration).scenario();
    let mut pair = PairLoop::new(&scenario);
    let period = Duration::from_secs_f64(1.0 / rate);
    let cycles = (duration * rate).round() as u64;
    let print_every = (rate / 10.0).round().max(1.0) as u64;
    println!("built-in simulation: master/slave pair, Table I gains, {rate} Hz, DOB/RTOB 30 Hz, periodic disturbance");
    println!(
        "{:>7} {:>10} {:>10} {:>11} {:>11} {:>11} {:>11} {:>9}",
        "t_s", "th_m_rad", "th_s_rad", "rtob_m_nm", "true_m_nm", "rtob_s_nm", "true_s_nm", "i_s_a"
    );
    let start = Instant::now();
    let mut late = 0u64;
    for k in 0..cycles {
        let x = pair.step();
        if k % print_every == 0 {
            println!(
                "{:7.2} {:10.4} {:10.4} {:11.5} {:11.5} {:11.5} {:11.5} {:9.4}",
                x.master.truth.t_s,
                x.master.estimate.theta_rad,
                x.slave.estimate.theta_rad,
                x.master.estimate.rtob_nm,
                x.master.truth.external_nm,
                x.slave.estimate.rtob_nm,
                x.slave.truth.external_nm,
                x.slave.command.current_a,
            );
        }
        if !lockstep {
            let deadline = start + period * (k as u32 + 1);
            match deadline.checked_duration_since(Instant::now()) {
                Some(wait) => std::thread::sleep(wait),
                None => late += 1,
            }
        }
    }
    println!(
        "done: {cycles} cycles in {:.2?}; {late} cycles finished after their deadline",
        start.elapsed()
    );
    Ok(())
}
