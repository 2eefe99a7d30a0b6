//! `rtobd experiment`: run the paper's matrix, write plots and the error table.

use rtobd::experiment::{
    arm_markdown_table, arm_suite, markdown_table, paper_suite, run_arm_case, run_pair, ArmKind,
    ArmMetrics, ArmModelChoice, ArmScenario, ArmTrace, Case, DisturbanceKind, PairMetrics,
    PairTrace,
};
use rtobd::filter::{check_cutoff, CutoffVerdict};
use rtobd::model::JointParams;
use rtobd::plot::{write_png, Panel, Series};
use std::collections::HashMap;
use std::path::Path;

/// Start-up transient excluded from the statistics, s.
const SETTLE_S: f64 = 0.5;

pub fn run(out: &Path, duration: f64) -> anyhow::Result<()> {
    anyhow::ensure!(
        duration > SETTLE_S + 0.5,
        "--duration must exceed {} s",
        SETTLE_S + 0.5
    );
    let data = out.join("data");
    std::fs::create_dir_all(&data)?;
    let mut rows = Vec::new();
    let mut traces: HashMap<String, PairTrace> = HashMap::new();
    for case in paper_suite(duration) {
        let t0 = std::time::Instant::now();
        let scenario = case.scenario();
        let o = &scenario.observer;
        if let CutoffVerdict::AboveNyquist {
            cutoff_hz,
            nyquist_hz,
            effective_hz,
        } = check_cutoff(o.dob_cutoff_rad_s, o.period_s)?
        {
            println!(
                "  note: {}: DOB/RTOB cut-off {cutoff_hz:.0} Hz is above Nyquist {nyquist_hz:.0} Hz; effective bandwidth {effective_hz:.0} Hz",
                case.name()
            );
        }
        let trace = run_pair(&scenario);
        let m = PairMetrics::of(&trace, SETTLE_S);
        println!(
            "{:48} RTOB err RMS master {:.3} / slave {:.3} mN*m  ({:.2?})",
            case.name(),
            1e3 * m.master.rtob_rms_nm,
            1e3 * m.slave.rtob_rms_nm,
            t0.elapsed()
        );
        write_csv(&data.join(format!("{}.csv", case.name())), &trace)?;
        rows.push((case, m));
        traces.insert(case.name(), trace);
    }
    let joint = JointParams::paper_default();
    let table = markdown_table(&rows, joint.rated_torque_motor_nm(), joint.gearbox.ratio);
    std::fs::write(out.join("table.md"), &table)?;
    let plots = write_plots(out, &traces, duration)?;
    println!(
        "wrote {} and {} plots to {}",
        out.join("table.md").display(),
        plots,
        out.display()
    );
    run_arms(out, &data, duration)
}

/// The arm suite: pairs of the shipped 3-DOF and 7-DOF arms through the daemon's cycle.
fn run_arms(out: &Path, data: &Path, duration: f64) -> anyhow::Result<()> {
    let mut rows = Vec::new();
    for case in arm_suite(duration) {
        let t0 = std::time::Instant::now();
        let trace = run_arm_case(&case)?;
        let m = ArmMetrics::of(&trace, SETTLE_S);
        let worst = m
            .rtob_error_rms_pct_rated
            .iter()
            .copied()
            .fold(0.0, f64::max);
        match &trace.fault {
            Some((t, why)) => println!(
                "{:48} fault after {t:.3} s: {why}  ({:.2?})",
                case.name(),
                t0.elapsed()
            ),
            None => println!(
                "{:48} RTOB err RMS worst joint {worst:.2} % rated, tip force err {:.3} N  ({:.2?})",
                case.name(),
                m.tip_force_error_rms_n,
                t0.elapsed()
            ),
        }
        write_arm_csv(&data.join(format!("{}.csv", case.name())), &trace)?;
        rows.push((case, trace, m));
    }
    std::fs::write(out.join("arm_table.md"), arm_markdown_table(&rows))?;
    let mut plots = 0;
    for arm in [ArmKind::Master3Dof, ArmKind::Slave7Dof] {
        let find = |model| {
            rows.iter().find(|(c, _, _)| {
                c.arm == arm && c.scenario == ArmScenario::Contact && c.model == model
            })
        };
        let (Some((_, coupled, _)), Some((_, per_joint, _))) = (
            find(ArmModelChoice::Coupled),
            find(ArmModelChoice::PerJointCosine),
        ) else {
            continue;
        };
        let norm = |f: &[[f64; 3]]| -> Vec<f64> {
            f.iter()
                .map(|v| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt())
                .collect()
        };
        let (truth, est) = (norm(&coupled.tip_force_true_n), norm(&coupled.tip_force_n));
        let est_per_joint = norm(&per_joint.tip_force_n);
        let mut series = vec![
            rtobd::plot::Series {
                label: "true contact force",
                values: &truth,
            },
            rtobd::plot::Series {
                label: "estimate, coupled model",
                values: &est,
            },
        ];
        if per_joint.fault.is_none() {
            series.push(rtobd::plot::Series {
                label: "estimate, per-joint model",
                values: &est_per_joint,
            });
        }
        write_png(
            &out.join(format!("arm_{}_tip_force.png", arm.name())),
            &coupled.t_s,
            (SETTLE_S, duration),
            &[Panel {
                title: format!(
                    "{} slave tip force |F| against a wall, 1 kHz, bilateral",
                    arm.name()
                ),
                y_label: "force (N)",
                series,
            }],
        )?;
        plots += 1;
    }
    println!(
        "wrote {} and {plots} arm plots",
        out.join("arm_table.md").display()
    );
    Ok(())
}

/// Every cycle of an arm run: per axis the RTOB and its target (N*m), the slave's tip
/// force estimate and the true contact force (N, base frame).
fn write_arm_csv(path: &Path, t: &ArmTrace) -> anyhow::Result<()> {
    use std::io::Write;
    let mut f = std::io::BufWriter::new(std::fs::File::create(path)?);
    let mut header = String::from("t_s");
    for name in &t.axis_names {
        header.push_str(&format!(",{name}_rtob_nm,{name}_rtob_true_nm,{name}_q_rad"));
    }
    for c in ["x", "y", "z"] {
        header.push_str(&format!(",tip_force_{c}_n,tip_force_true_{c}_n"));
    }
    writeln!(f, "{header}")?;
    for i in 0..t.t_s.len() {
        write!(f, "{:.4}", t.t_s[i])?;
        for a in 0..t.axis_names.len() {
            write!(
                f,
                ",{:.6e},{:.6e},{:.6e}",
                t.rtob_nm[a][i], t.rtob_true_nm[a][i], t.q_rad[a][i]
            )?;
        }
        for c in 0..3 {
            write!(
                f,
                ",{:.6e},{:.6e}",
                t.tip_force_n[i][c], t.tip_force_true_n[i][c]
            )?;
        }
        writeln!(f)?;
    }
    f.flush()?;
    Ok(())
}

/// Every cycle of a run, downsampled to at most 1 kHz, with units in the column names.
fn write_csv(path: &Path, t: &PairTrace) -> anyhow::Result<()> {
    use std::io::Write;
    let mut f = std::io::BufWriter::new(std::fs::File::create(path)?);
    let mut header = String::from("t_s");
    for side in ["master", "slave"] {
        for col in [
            "theta_rad",
            "current_a",
            "dob_nm",
            "dob_true_nm",
            "rtob_nm",
            "rtob_true_nm",
        ] {
            header.push_str(&format!(",{side}_{col}"));
        }
    }
    writeln!(f, "{header},position_error_rad,force_sum_true_nm")?;
    let step = ((1e-3 / t.period_s).round() as usize).max(1);
    for i in (0..t.t_s.len()).step_by(step) {
        write!(f, "{:.4}", t.t_s[i])?;
        for a in [&t.master, &t.slave] {
            write!(
                f,
                ",{:.6e},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e}",
                a.theta_rad[i],
                a.current_a[i],
                a.dob_nm[i],
                a.dob_true_nm[i],
                a.rtob_nm[i],
                a.rtob_target_nm[i]
            )?;
        }
        writeln!(
            f,
            ",{:.6e},{:.6e}",
            t.position_error_rad[i], t.force_sum_true_nm[i]
        )?;
    }
    f.flush()?;
    Ok(())
}

fn write_plots(
    out: &Path,
    traces: &HashMap<String, PairTrace>,
    duration: f64,
) -> anyhow::Result<usize> {
    let window = (1.0, duration.min(3.0));
    let get = |c: Case| {
        traces
            .get(&c.name())
            .ok_or_else(|| anyhow::anyhow!("missing case {}", c.name()))
    };
    let mut n = 0;
    for rate in [1000.0, 10000.0] {
        let khz = rate / 1000.0;
        for d in [
            DisturbanceKind::Periodic,
            DisturbanceKind::Supporting,
            DisturbanceKind::Opposing,
        ] {
            let lo = get(Case::new(rate, 30.0, Some(d), duration))?;
            let hi = get(Case::new(rate, 1000.0, Some(d), duration))?;
            let nofc = get(Case {
                friction_compensation: false,
                ..Case::new(rate, 30.0, Some(d), duration)
            })?;
            // Figs. 3/5: reaction torque, 30 Hz vs 1000 Hz, friction compensated.
            let panels: Vec<Panel> = [
                ("master", &lo.master, &hi.master),
                ("slave", &lo.slave, &hi.slave),
            ]
            .into_iter()
            .map(|(side, a, b)| Panel {
                title: format!(
                    "RTOB {side}, {} disturbance, {khz} kHz, friction compensated",
                    d.name()
                ),
                y_label: "reaction torque (N*m)",
                series: vec![
                    Series {
                        label: "true external",
                        values: &a.rtob_target_nm,
                    },
                    Series {
                        label: "RTOB g = 30 Hz",
                        values: &a.rtob_nm,
                    },
                    Series {
                        label: "RTOB g = 1000 Hz",
                        values: &b.rtob_nm,
                    },
                ],
            })
            .collect();
            write_png(
                &out.join(format!("rtob_cutoff_{}_{khz}khz.png", d.name())),
                &lo.t_s,
                window,
                &panels,
            )?;
            // Figs. 4/6/8: DOB output against the disturbance it must see, 1000 Hz.
            let panels: Vec<Panel> = [("master", &hi.master), ("slave", &hi.slave)]
                .into_iter()
                .map(|(side, a)| Panel {
                    title: format!(
                        "DOB {side}, {} disturbance, g = 1000 Hz, {khz} kHz",
                        d.name()
                    ),
                    y_label: "disturbance torque (N*m)",
                    series: vec![
                        Series {
                            label: "true disturbance (eq. 33)",
                            values: &a.dob_true_nm,
                        },
                        Series {
                            label: "DOB",
                            values: &a.dob_nm,
                        },
                    ],
                })
                .collect();
            write_png(
                &out.join(format!("dob_{}_{khz}khz.png", d.name())),
                &hi.t_s,
                window,
                &panels,
            )?;
            // Fig. 7: RTOB with and without friction compensation, 30 Hz.
            let panels = vec![Panel {
                title: format!("RTOB slave, {} disturbance, g = 30 Hz, {khz} kHz", d.name()),
                y_label: "reaction torque (N*m)",
                series: vec![
                    Series {
                        label: "true external",
                        values: &lo.slave.rtob_target_nm,
                    },
                    Series {
                        label: "with friction compensation",
                        values: &lo.slave.rtob_nm,
                    },
                    Series {
                        label: "without friction compensation",
                        values: &nofc.slave.rtob_nm,
                    },
                ],
            }];
            write_png(
                &out.join(format!("rtob_friction_{}_{khz}khz.png", d.name())),
                &lo.t_s,
                window,
                &panels,
            )?;
            n += 3;
        }
        // Positions under bilateral control, free motion and contact.
        let free = get(Case::new(
            rate,
            1000.0,
            Some(DisturbanceKind::Periodic),
            duration,
        ))?;
        let contact = get(Case::new(rate, 1000.0, None, duration))?;
        let gravity = get(Case {
            gravity_compensation: false,
            ..Case::new(rate, 30.0, None, duration)
        })?;
        let panels = vec![
            Panel {
                title: format!("positions, free motion, periodic disturbance, {khz} kHz"),
                y_label: "motor angle (rad)",
                series: vec![
                    Series {
                        label: "master",
                        values: &free.master.theta_rad,
                    },
                    Series {
                        label: "slave",
                        values: &free.slave.theta_rad,
                    },
                ],
            },
            Panel {
                title: format!("positions, slave touches a wall, {khz} kHz"),
                y_label: "motor angle (rad)",
                series: vec![
                    Series {
                        label: "master",
                        values: &contact.master.theta_rad,
                    },
                    Series {
                        label: "slave",
                        values: &contact.slave.theta_rad,
                    },
                ],
            },
            Panel {
                title: format!("action/reaction in contact, {khz} kHz"),
                y_label: "reaction torque (N*m)",
                series: vec![
                    Series {
                        label: "master RTOB",
                        values: &contact.master.rtob_nm,
                    },
                    Series {
                        label: "slave RTOB",
                        values: &contact.slave.rtob_nm,
                    },
                ],
            },
        ];
        write_png(
            &out.join(format!("bilateral_{khz}khz.png")),
            &free.t_s,
            (0.5, duration),
            &panels,
        )?;
        let panels = vec![Panel {
            title: format!("RTOB with gravity left in = gravity sensor, slave, {khz} kHz"),
            y_label: "torque (N*m)",
            series: vec![
                Series {
                    label: "true gravity + external",
                    values: &gravity.slave.rtob_target_nm,
                },
                Series {
                    label: "RTOB",
                    values: &gravity.slave.rtob_nm,
                },
            ],
        }];
        write_png(
            &out.join(format!("gravity_estimate_{khz}khz.png")),
            &gravity.t_s,
            (0.5, duration),
            &panels,
        )?;
        n += 2;
    }
    Ok(n)
}
