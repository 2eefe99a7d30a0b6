//! Why an identification refused its data, phrased as what test to run instead.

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

impl FitParameter {
    /// What is wrong with the fitted value.
    const fn finding(self) -> &'static str {
        match self {
            Self::Coulomb => "Coulomb friction is negative beyond its noise",
            Self::Viscous => "viscous friction is negative beyond its noise",
            Self::StribeckRise => "static friction is below Coulomb friction beyond its noise",
            Self::Inertia => "inertia is not positive",
        }
    }

    /// The value's symbol (when it is not the parameter itself) and unit.
    const fn symbol_and_unit(self) -> (&'static str, &'static str) {
        match self {
            Self::Coulomb => ("", "N*m"),
            Self::Viscous => ("", "N*m*s/rad"),
            Self::StribeckRise => ("F_s - F_c = ", "N*m"),
            Self::Inertia => ("", "kg*m^2"),
        }
    }

    /// What to check.
    const fn fix(self) -> &'static str {
        match self {
            Self::Coulomb => {
                "check the torque sign convention (load torque positive when opposing \
                 positive motion) and that gravity was removed or fitted"
            }
            Self::Viscous => {
                "check the torque sign convention and that the samples are steady-state values"
            }
            Self::StribeckRise => "check w_s or fit without the Stribeck term",
            Self::Inertia => {
                "check that torque and acceleration share one sign convention and that \
                 friction and gravity were subtracted"
            }
        }
    }
}

/// Why an identification refused its data.
///
/// `Copy` and allocation-free so that callers in the control layer can store or forward it.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum IdentError {
    /// Fewer usable samples than unknowns + 1 (the residual variance needs one spare).
    #[error(
        "identification needs at least {needed} usable samples but got {got}; record more \
         samples (the friction fit ignores zero-velocity samples)"
    )]
    TooFewSamples {
        /// Minimum number of usable samples.
        needed: usize,
        /// Usable samples supplied.
        got: usize,
    },
    /// The test did not excite what the model needs (see [`MissingExcitation`]).
    #[error(transparent)]
    NotExcited(MissingExcitation),
    /// Column-scaled regressors are nearly collinear: the parameters are not determined.
    #[error(
        "the data barely excite some combination of parameters (condition number \
         {condition:.3e} exceeds {limit:.3e}); spread the test conditions wider (speeds, \
         angles or accelerations)"
    )]
    IllConditioned {
        /// Condition number found (inf when rank deficient).
        condition: f64,
        /// Largest condition number accepted.
        limit: f64,
    },
    /// Gravity sweep too short to separate the cos and sin terms.
    #[error(
        "gravity fit cannot separate the cos and sin terms: the sweep covers only \
         {span_rad:.4} rad (condition number {condition:.3e}); sweep the link over at least \
         {needed_rad:.4} rad"
    )]
    SweepTooShort {
        /// Angle range covered by the samples, rad (link side).
        span_rad: f64,
        /// Range of a uniform sweep that would meet the condition limit, rad.
        needed_rad: f64,
        /// Condition number of the cos/sin regressors.
        condition: f64,
    },
    /// A sample holds NaN or infinity.
    #[error("sample {index} contains NaN or infinity; remove invalid samples before fitting")]
    NonFinite {
        /// Position of the first bad sample in the input slice.
        index: usize,
    },
    /// A scalar argument is out of its allowed range.
    #[error("argument `{name}` must be {requirement}")]
    InvalidArgument {
        /// Argument name.
        name: &'static str,
        /// What it must satisfy.
        requirement: &'static str,
    },
    /// A fitted parameter is impossible (negative beyond its noise, or non-positive inertia).
    #[error(
        "fitted {} ({}{value:.3e} {}); {}",
        parameter.finding(),
        parameter.symbol_and_unit().0,
        parameter.symbol_and_unit().1,
        parameter.fix()
    )]
    PhysicallyImplausible {
        /// Which parameter.
        parameter: FitParameter,
        /// Its fitted value, in the parameter's SI unit.
        value: f64,
    },
    /// The SVD did not converge or the result overflowed.
    #[error(
        "the least-squares solver failed (no SVD convergence or overflow); check that the \
         samples are in SI units and of sane magnitude"
    )]
    NumericalFailure,
}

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
        assert_eq!(
            e.to_string(),
            "fitted inertia is not positive (-1.000e-5 kg*m^2); check that torque and \
             acceleration share one sign convention and that friction and gravity were \
             subtracted"
        );
        let e = IdentError::PhysicallyImplausible {
            parameter: FitParameter::StribeckRise,
            value: -2.5e-3,
        };
        assert_eq!(
            e.to_string(),
            "fitted static friction is below Coulomb friction beyond its noise (F_s - F_c = \
             -2.500e-3 N*m); check w_s or fit without the Stribeck term"
        );
    }
}
