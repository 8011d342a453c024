//! The crate's error type.

/// Everything that can go wrong in `orchard-gimbal`.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    // ---- gimbal simulation, control, tuning, tracking ----
    /// A configuration value is out of its valid range.
    #[error("invalid config: {field}: {reason}")]
    InvalidConfig {
        /// The offending field, as written in the config file.
        field: String,
        /// Why it is invalid.
        reason: String,
    },

    // ---- route planner and in-line alarms ----
    /// Reading or writing a file failed.
    #[error(transparent)]
    Io(#[from] std::io::Error),
}
