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

    // ---- chapters 3-4 (lqr, sim) ----
    /// Writing an output file failed.
    #[error(transparent)]
    Io(#[from] std::io::Error),
}
