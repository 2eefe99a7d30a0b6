//! Why an identification refused its data, phrased as what test to run instead.

use std::fmt;

/// The kind of excitation a data set lacks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum MissingExcitation {
    /// Friction: all velocities have one sign.
    #[error(
        "friction fit needs velocities of both signs (in one direction a torque offset \
                 looks exactly like Coulomb friction); run the constant-velocity test in both \
                 directions"
    )]
    VelocitySigns,
    /// Friction: all velocities have the same magnitude.
    #[error(
        "all velocities have the same magnitude, so Coulomb and viscous friction cannot \
                 be separated; run the constant-velocity test at two or more speeds"
    )]
    DistinctSpeeds,
    /// Stribeck friction: no sample slower than `2*w_s`.
    #[error(
        "Stribeck fit needs samples slower than 2*w_s, where the Stribeck term is \
                 visible; add slow constant-velocity tests or choose a larger w_s"
    )]
    StribeckLowSpeed,
    /// Stribeck friction: no sample faster than `2*w_s`.
    #[error(
        "Stribeck fit needs samples faster than 2*w_s to pin down Coulomb friction; add \
                 fast constant-velocity tests or choose a smaller w_s"
    )]
    StribeckHighSpeed,
    /// Inertia: accelerations zero, or inertia not above the torque noise.
    #[error(
        "accelerations are zero or too small to show inertia above the torque noise; \
                 use an acceleration test with larger accelerations"
    )]
    Acceleration,
    /// Inertia with bias: all accelerations equal.
    #[error(
        "all accelerations are equal, so inertia and a torque bias cannot be separated; \
                 use at least two different accelerations or fit without bias"
    )]
    DistinctAccelerations,
    /// Inertia from a ramp: all time stamps equal.
    #[error(
        "all samples share one time stamp; record the constant-torque run over a time \
                 interval"
    )]
    TimeSpan,
    /// Inertia from a ramp: velocity slope not above the velocity noise.
    #[error(
        "velocity does not change measurably during the constant-torque run; apply more \
                 torque or record for longer"
    )]
    VelocityChange,
}

/// A fitted parameter that came out physically impossible.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FitParameter {
    /// Coulomb friction F_c, N*m.
    Coulomb,
    /// Viscous coefficient B_v, N*m*s/rad.
    Viscous,
    /// Stribeck rise F_s - F_c, N*m.
    StribeckRise,
    /// Inertia J, kg*m^2.
    Inertia,
}

/// Why an identification refused its data.
///
/// `Copy` and allocation-free so that callers in the control layer can store or forward it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum IdentError {
    /// Fewer usable samples than unknowns + 1 (the residual variance needs one spare).
    TooFewSamples {
        /// Minimum number of usable samples.
        needed: usize,
        /// Usable samples supplied.
        got: usize,
    },
    /// The test did not excite what the model needs (see [`MissingExcitation`]).
    NotExcited(MissingExcitation),
    /// Column-scaled regressors are nearly collinear: the parameters are not determined.
    IllConditioned {
        /// Condition number found (inf when rank deficient).
        condition: f64,
        /// Largest condition number accepted.
        limit: f64,
    },
    /// Gravity sweep too short to separate the cos and sin terms.
    SweepTooShort {
        /// Angle range covered by the samples, rad (link side).
        span_rad: f64,
        /// Range of a uniform sweep that would meet the condition limit, rad.
        needed_rad: f64,
        /// Condition number of the cos/sin regressors.
        condition: f64,
    },
    /// A sample holds NaN or infinity.
    NonFinite {
        /// Position of the first bad sample in the input slice.
        index: usize,
    },
    /// A scalar argument is out of its allowed range.
    InvalidArgument {
        /// Argument name.
        name: &'static str,
        /// What it must satisfy.
        requirement: &'static str,
    },
    /// A fitted parameter is impossible (negative beyond its noise, or non-positive inertia).
    PhysicallyImplausible {
        /// Which parameter.
        parameter: FitParameter,
        /// Its fitted value, in the parameter's SI unit.
        value: f64,
    },
    /// The SVD did not converge or the result overflowed.
    NumericalFailure,
}

impl fmt::Display for IdentError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::TooFewSamples { needed, got } => write!(
                f,
                "identification needs at least {needed} usable samples but got {got}; record \
                 more samples (the friction fit ignores zero-velocity samples)"
            ),
            Self::NotExcited(missing) => write!(f, "{missing}"),
            Self::IllConditioned { condition, limit } => write!(
                f,
                "the data barely excite some combination of parameters (condition number \
                 {condition:.3e} exceeds {limit:.3e}); spread the test conditions wider \
                 (speeds, angles or accelerations)"
            ),
            Self::SweepTooShort {
                span_rad,
                needed_rad,
                condition,
            } => write!(
                f,
                "gravity fit cannot separate the cos and sin terms: the sweep covers only \
                 {span_rad:.4} rad (condition number {condition:.3e}); sweep the link over at \
                 least {needed_rad:.4} rad"
            ),
            Self::NonFinite { index } => write!(
                f,
                "sample {index} contains NaN or infinity; remove invalid samples before fitting"
            ),
            Self::InvalidArgument { name, requirement } => {
                write!(f, "argument `{name}` must be {requirement}")
            }
            Self::PhysicallyImplausible { parameter, value } => match parameter {
                FitParameter::Coulomb => write!(
                    f,
                    "fitted Coulomb friction is negative ({value:.3e} N*m) beyond its noise; \
                     check the torque sign convention (load torque positive when opposing \
                     positive motion) and that gravity was removed or fitted"
                ),
                FitParameter::Viscous => write!(
                    f,
                    "fitted viscous friction is negative ({value:.3e} N*m*s/rad) beyond its \
                     noise; check the torque sign convention and that the samples are \
                     steady-state values"
                ),
                FitParameter::StribeckRise => write!(
                    f,
                    "fitted static friction is below Coulomb friction (F_s - F_c = {value:.3e} \
                     N*m) beyond its noise; check w_s or fit without the Stribeck term"
                ),
                FitParameter::Inertia => write!(
                    f,
                    "fitted inertia is not positive ({value:.3e} kg*m^2); check that torque and \
                     acceleration share one sign convention and that friction and gravity were \
                     subtracted"
                ),
            },
            Self::NumericalFailure => f.write_str(
                "the least-squares solver failed (no SVD convergence or overflow); check that \
                 the samples are in SI units and of sane magnitude",
            ),
        }
    }
}

impl std::error::Error for IdentError {}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn messages_say_what_to_do() {
        let e = IdentError::NotExcited(MissingExcitation::VelocitySigns);
        assert!(e.to_string().contains("both directions"));
        let e = IdentError::NotExcited(MissingExcitation::DistinctSpeeds);
        assert!(e.to_string().contains("two or more speeds"));
        let e = IdentError::SweepTooShort {
            span_rad: 0.05,
            needed_rad: 0.345,
            condition: 69.0,
        };
        let s = e.to_string();
        assert!(s.contains("0.0500 rad") && s.contains("0.3450 rad"), "{s}");
        let e = IdentError::TooFewSamples { needed: 3, got: 2 };
        assert!(e.to_string().contains("at least 3"));
        let e = IdentError::NonFinite { index: 4 };
        assert!(e.to_string().contains("sample 4"));
        let e = IdentError::PhysicallyImplausible {
            parameter: FitParameter::Inertia,
            value: -1e-5,
        };
        assert!(e.to_string().contains("kg*m^2"));
    }
}
