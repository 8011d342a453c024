//! The crate's error type.

/// Everything that can go wrong in `orchard-route`.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A configuration value is out of its valid range.
    #[error("invalid config: {field}: {reason}")]
    InvalidConfig {
        /// The offending field, as written in the config file.
        field: String,
        /// Why it is invalid.
        reason: String,
    },
    /// An input file (ORCHARD.toml, a CSV, a mission file read back) could not be
    /// parsed; the message names the field or line.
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
    /// A spray file for `inline detect` has no sample at all (only a header).
    #[error("the {input} spray has no samples (only a header): nothing to compare")]
    NoSamples {
        /// `"baseline"` or `"inspection"`.
        input: &'static str,
    },
    /// A geodesic computation got a degenerate input (e.g. a row whose two ends coincide).
    #[error("geodesy: {0}")]
    Geodesy(String),
    /// Writing an XML document (KML, WPML) failed.
    #[error("writing {file}: {message}")]
    Xml {
        /// The document (e.g. `wpmz/template.kml`).
        file: String,
        /// The writer's message.
        message: String,
    },
    /// Writing the KMZ (zip) archive failed.
    #[error("writing the KMZ: {0}")]
    Zip(String),
    /// Serialising the draft flight manifest failed.
    #[error("serialising the draft manifest: {0}")]
    Manifest(String),
    /// Drawing the map failed.
    #[error("drawing the map: {0}")]
    Plot(String),
    /// Reading or writing a file failed.
    #[error(transparent)]
    Io(#[from] std::io::Error),
}
