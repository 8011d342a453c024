//! The crate's error type.

/// Everything that can go wrong in `orchard-controls`.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    // ---- chapter 2 (lti, holds, discretisation, zeros, regions, sysid) ----
    /// A matrix has the wrong shape for the operation.
    #[error("dimension mismatch: {what}")]
    DimensionMismatch {
        /// What was expected and what was found.
        what: String,
    },
    /// A sampling period that is not a positive finite number of seconds.
    #[error("sampling period must be a positive finite number of seconds, got {period_s}")]
    InvalidPeriod {
        /// The rejected period in seconds.
        period_s: f64,
    },
    /// A duty cycle outside (0, 1].
    #[error("duty cycle p must lie in (0, 1], got {duty}")]
    InvalidDuty {
        /// The rejected duty cycle.
        duty: f64,
    },
    /// A transfer function whose numerator degree exceeds its denominator degree.
    #[error(
        "improper transfer function: numerator degree {num_degree} > denominator degree {den_degree}"
    )]
    ImproperTransferFunction {
        /// Degree of the numerator polynomial.
        num_degree: usize,
        /// Degree of the denominator polynomial.
        den_degree: usize,
    },
    /// A rational expression in `s` that could not be parsed.
    #[error("cannot parse transfer function {expr:?} at character {position}: {message}")]
    Parse {
        /// The expression as given.
        expr: String,
        /// 0-based character offset of the problem.
        position: usize,
        /// What was wrong.
        message: String,
    },
    /// A plant that must be asymptotically stable is not.
    #[error("{what} needs an asymptotically stable plant, but it has a pole at {pole}")]
    UnstablePlant {
        /// The operation that needs stability.
        what: String,
        /// The offending pole, formatted.
        pole: String,
    },
    /// A continuous-time system was needed and a discrete one given, or vice versa.
    #[error("wrong timebase: {what}")]
    WrongTimebase {
        /// What was expected.
        what: String,
    },
    /// An operation needs a square (as many inputs as outputs) system.
    #[error("{what} needs a square system, got {inputs} inputs and {outputs} outputs")]
    NonSquareSystem {
        /// The operation.
        what: String,
        /// Number of inputs.
        inputs: usize,
        /// Number of outputs.
        outputs: usize,
    },
    /// A numerical method failed (no convergence, singular matrix, degenerate system).
    #[error("numerical failure: {what}")]
    Numerical {
        /// What failed and why.
        what: String,
    },
    /// Any other invalid argument (range, grid, PRBS order, ...).
    #[error("invalid argument: {what}")]
    InvalidArgument {
        /// What was wrong.
        what: String,
    },
    /// A state-space JSON document that cannot be read (syntax, unknown field,
    /// ragged or empty matrix).
    #[error("state-space JSON: {message}")]
    StateSpaceJson {
        /// What was wrong.
        message: String,
    },
    /// Drawing a plot failed.
    #[error("plot {path}: {message}")]
    Plot {
        /// The output file.
        path: String,
        /// The backend's message.
        message: String,
    },

    // ---- chapters 3-4 (lqr, sim) ----
    /// A weighting matrix (or the system data) is unusable: not symmetric, not
    /// positive definite where it must be, or not finite.
    #[error("invalid LQR weight: {what}")]
    InvalidWeight {
        /// What was wrong.
        what: String,
    },
    /// The Riccati equation has no stabilising solution (or the solver could not find it).
    #[error("no stabilising Riccati solution: {reason}")]
    NoStabilisingSolution {
        /// Why.
        reason: String,
    },
    /// The eigenvalue routine failed.
    #[error("eigenvalue computation failed: {reason}")]
    EigenvalueFailure {
        /// Why.
        reason: String,
    },
    /// A simulation or experiment parameter is out of range.
    #[error("invalid simulation parameter: {what}")]
    InvalidSimParameter {
        /// What was wrong.
        what: String,
    },
    /// Writing an output file failed.
    #[error(transparent)]
    Io(#[from] std::io::Error),
}
