//! The crate's error type.

/// Everything that can go wrong in `orchard-pipeline`.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    // ---- video, stitching, registration ----

    // ---- classification, reports, inspect ----

    /// Reading or writing a file failed.
    #[error(transparent)]
    Io(#[from] std::io::Error),
}
