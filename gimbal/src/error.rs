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

    // ---- route planner and in-line alarms ----
    /// An input file (ORCHARD.toml, a CSV) could not be parsed; the message names the field or line.
    #[error("{file}: {message}")]
    Parse {
        /// The file (or its role, e.g. `ORCHARD.toml`).
        file: String,
        /// What is wrong, naming the field or line.
        message: String,
    },
    /// The wind is above what the drone may fly in.
    #[error("wind {wind_mps} m/s is above the limit of {max_mps} m/s: do not fly")]
    WindTooStrong {
        /// Forecast wind speed (m/s).
        wind_mps: f64,
        /// Limit from `[flight] max_wind_mps` (m/s).
        max_mps: f64,
    },
    /// One leg (a row or a section) cannot be flown within one battery, even alone.
    #[error(
        "{leg} needs {needed_s:.0} s of flight, more than one battery allows ({budget_s:.0} s usable)"
    )]
    LegTooLong {
        /// Row or section id.
        leg: String,
        /// Flight time of a sortie flying only this leg (s).
        needed_s: f64,
        /// Usable endurance per battery (s).
        budget_s: f64,
    },
    /// An alarm names a row or section that the orchard does not have.
    #[error("alarm for row {row:?} section {section}: no such section in the orchard")]
    UnknownSection {
        /// Row id in the alarms file.
        row: String,
        /// Section number in the alarms file.
        section: String,
    },
    /// A mission has more waypoints than the target tool accepts.
    #[error("sortie {sortie} has {count} waypoints, more than the {max} {tool} accepts")]
    TooManyWaypoints {
        /// Sortie index.
        sortie: usize,
        /// Waypoints in the sortie.
        count: usize,
        /// The tool's limit.
        max: usize,
        /// The tool (e.g. `Litchi`).
        tool: &'static str,
    },
    /// Drawing the map failed.
    #[error("drawing the map: {0}")]
    Plot(String),
    /// Reading or writing a file failed.
    #[error(transparent)]
    Io(#[from] std::io::Error),
}
