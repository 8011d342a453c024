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
    /// The config file is not valid TOML or a value has the wrong type.
    #[error("config: {message}")]
    ConfigParse {
        /// The parser's message.
        message: String,
    },
    /// The config has a key that the gimbal config does not know.
    #[error("config: unknown field `{path}`")]
    UnknownField {
        /// Dotted path of the key, e.g. `motor.pitch.torque_limt_nm`.
        path: String,
    },
    /// A tuner could not produce gains.
    #[error("tuning {method}: {reason}")]
    Tuning {
        /// The tuning method.
        method: &'static str,
        /// What went wrong.
        reason: String,
    },
    /// A per-frame canopy measurement file could not be read.
    #[error("canopy frames, {location}: {message}")]
    Frames {
        /// Line (CSV), `json` or `file`.
        location: String,
        /// What is wrong.
        message: String,
    },
    /// Drawing a gimbal plot failed.
    #[error("plotting {file}: {message}")]
    GimbalPlot {
        /// The plot file.
        file: String,
        /// The backend's message.
        message: String,
    },

    /// Reading or writing a file failed.
    #[error(transparent)]
    Io(#[from] std::io::Error),
}
