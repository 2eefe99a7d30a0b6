//! The paper's experiment matrix (Figs. 3-8) as scenarios.
//!
//! The paper gives the motor (Tables I-II) but not the link, the disturbance sizes or the
//! operator motion; the values below are stated choices: a 1.5 kg link at 0.12 m behind
//! 1/80, disturbances of 0.02 N*m (6 % of rated) at the motor, a hand that moves the
//! master link +-0.3 rad at 0.5 Hz. True parameters differ from nominal by +10 % inertia
//! and -5 % torque constant (eqs. 28-29); the RTOB knows the true values, as in the
//! paper's "substituting the accurate values for the parameters".

use super::{AxisSetup, PairScenario};
use crate::control::BilateralGains;
use crate::filter::Discretization;
use crate::model::{JointParams, NominalParams, ParameterVariation};
use crate::observer::ObserverConfig;
use crate::sim::{Disturbance, Environment, Hand, Wall};
use crate::units::hz_to_rad_s;

/// The paper's three disturbance kinds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DisturbanceKind {
    Periodic,
    Supporting,
    Opposing,
}

impl DisturbanceKind {
    pub fn name(&self) -> &'static str {
        match self {
            Self::Periodic => "periodic",
            Self::Supporting => "supporting",
            Self::Opposing => "opposing",
        }
    }

    fn disturbance(&self, phase_rad: f64) -> Disturbance {
        const A: f64 = 0.02;
        match self {
            Self::Periodic => Disturbance::Periodic {
                amplitude_nm: A,
                frequency_hz: 3.0,
                phase_rad,
            },
            Self::Supporting => Disturbance::Supporting {
                magnitude_nm: A,
                sign_smoothing_rad_s: 0.5,
            },
            Self::Opposing => Disturbance::Opposing {
                magnitude_nm: A,
                sign_smoothing_rad_s: 0.5,
            },
        }
    }
}

/// One run of the matrix.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Case {
    /// Control (sampling) rate, Hz.
    pub rate_hz: f64,
    /// DOB and RTOB cut-off, Hz (the paper's g_dis, in Hz as the paper states).
    pub cutoff_hz: f64,
    /// RTOB removes identified friction.
    pub friction_compensation: bool,
    /// `None`: the slave touches a wall instead of being disturbed.
    pub disturbance: Option<DisturbanceKind>,
    /// RTOB removes identified gravity; false makes the RTOB the paper's gravity sensor.
    pub gravity_compensation: bool,
    /// Pseudo-differentiation cut-off, Hz.
    pub velocity_cutoff_hz: f64,
    /// Quantise the encoder (false: ideal angle sensor, to isolate quantisation noise).
    pub quantise_encoder: bool,
    /// RTOB knows the true K_t and J (eqs. 35-37's parameter-variation terms); false
    /// runs it on the nominal K_tn and J_n, to show what those terms are worth.
    pub variation_compensation: bool,
    pub duration_s: f64,
}

impl Case {
    /// The paper's default case at `rate_hz` and cut-off `cutoff_hz`: friction and
    /// gravity compensated, velocity cut-off [`VELOCITY_CUTOFF_HZ`], quantised encoder.
    pub fn new(
        rate_hz: f64,
        cutoff_hz: f64,
        disturbance: Option<DisturbanceKind>,
        duration_s: f64,
    ) -> Self {
        Self {
            rate_hz,
            cutoff_hz,
            friction_compensation: true,
            disturbance,
            gravity_compensation: true,
            velocity_cutoff_hz: VELOCITY_CUTOFF_HZ,
            quantise_encoder: true,
            variation_compensation: true,
            duration_s,
        }
    }

    /// File-name friendly identifier, e.g. `periodic_1khz_g30hz_fc`.
    pub fn name(&self) -> String {
        let mut n = format!(
            "{}_{}khz_g{}hz_{}",
            self.disturbance.map_or("contact", |d| d.name()),
            self.rate_hz / 1000.0,
            self.cutoff_hz,
            if self.friction_compensation {
                "fc"
            } else {
                "nofc"
            }
        );
        if !self.gravity_compensation {
            n.push_str("_gravity-in");
        }
        if self.velocity_cutoff_hz != VELOCITY_CUTOFF_HZ {
            n.push_str(&format!("_v{}hz", self.velocity_cutoff_hz));
        }
        if !self.quantise_encoder {
            n.push_str("_ideal-encoder");
        }
        if !self.variation_compensation {
            n.push_str("_nominal-params");
        }
        n
    }

    /// The closed-loop scenario of this case.
    pub fn scenario(&self) -> PairScenario {
        let joint =
            JointParams::paper_default().with_variation(ParameterVariation::paper_default());
        let nominal = NominalParams::paper_default();
        let hand = Hand {
            start_s: 0.0,
            amplitude_rad: 0.3,
            frequency_hz: 0.5,
            offset_rad: 0.0,
            stiffness_nm_per_rad: 20.0,
            damping_nm_s_per_rad: 0.5,
        };
        let (dist_m, dist_s, wall) = match self.disturbance {
            Some(d) => (d.disturbance(0.0), d.disturbance(1.0), None),
            None => (
                Disturbance::None,
                Disturbance::None,
                Some(Wall {
                    angle_rad: 0.15,
                    stiffness_nm_per_rad: 50.0,
                    damping_nm_s_per_rad: 0.5,
                }),
            ),
        };
        let mut master = AxisSetup::exact(
            joint,
            nominal,
            Environment {
                disturbance: dist_m,
                wall: None,
                hand: Some(hand),
            },
        );
        let mut slave = AxisSetup::exact(
            joint,
            nominal,
            Environment {
                disturbance: dist_s,
                wall,
                hand: None,
            },
        );
        slave.plant.seed = 2;
        for side in [&mut master, &mut slave] {
            if !self.friction_compensation {
                side.rtob_model.friction = None;
            }
            if !self.gravity_compensation {
                side.rtob_model.gravity = None;
            }
            side.plant.quantise_encoder = self.quantise_encoder;
            if !self.variation_compensation {
                side.rtob_model.torque_constant_nm_per_a = nominal.torque_constant_nm_per_a;
                side.rtob_model.inertia_kg_m2 = nominal.inertia_kg_m2;
            }
        }
        let cutoff = hz_to_rad_s(self.cutoff_hz);
        PairScenario {
            observer: ObserverConfig {
                period_s: 1.0 / self.rate_hz,
                velocity_cutoff_rad_s: hz_to_rad_s(self.velocity_cutoff_hz),
                dob_cutoff_rad_s: cutoff,
                rtob_cutoff_rad_s: cutoff,
                discretization: Discretization::ZeroOrderHold,
            },
            master,
            slave,
            gains: BilateralGains::paper_table1(nominal.inertia_kg_m2),
            duration_s: self.duration_s,
        }
    }
}

/// Pseudo-differentiation cut-off used in all cases, Hz.
pub const VELOCITY_CUTOFF_HZ: f64 = 1000.0;

/// The full matrix: every disturbance at 30 and 1000 Hz cut-off, at 1 and 10 kHz, with
/// friction compensation; 30 Hz without friction compensation; contact with a wall;
/// gravity left in the RTOB; at 10 kHz / 1000 Hz the same with a 300 Hz velocity filter
/// and with an ideal encoder, to show what limits that case; and the RTOB on nominal
/// instead of true K_t and J.
pub fn paper_suite(duration_s: f64) -> Vec<Case> {
    let mut cases = Vec::new();
    for rate_hz in [1000.0, 10000.0] {
        for d in [
            DisturbanceKind::Periodic,
            DisturbanceKind::Supporting,
            DisturbanceKind::Opposing,
        ] {
            for cutoff_hz in [30.0, 1000.0] {
                cases.push(Case::new(rate_hz, cutoff_hz, Some(d), duration_s));
            }
            cases.push(Case {
                friction_compensation: false,
                ..Case::new(rate_hz, 30.0, Some(d), duration_s)
            });
        }
        for cutoff_hz in [30.0, 1000.0] {
            cases.push(Case::new(rate_hz, cutoff_hz, None, duration_s));
        }
        cases.push(Case {
            gravity_compensation: false,
            ..Case::new(rate_hz, 30.0, None, duration_s)
        });
    }
    let periodic = Some(DisturbanceKind::Periodic);
    cases.push(Case {
        velocity_cutoff_hz: 300.0,
        ..Case::new(10000.0, 1000.0, periodic, duration_s)
    });
    cases.push(Case {
        quantise_encoder: false,
        ..Case::new(10000.0, 1000.0, periodic, duration_s)
    });
    cases.push(Case {
        quantise_encoder: false,
        ..Case::new(1000.0, 1000.0, periodic, duration_s)
    });
    for rate_hz in [1000.0, 10000.0] {
        cases.push(Case {
            variation_compensation: false,
            ..Case::new(rate_hz, 30.0, periodic, duration_s)
        });
    }
    cases
}
