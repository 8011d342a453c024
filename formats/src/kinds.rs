//! The shared vocabulary of the formats: palettes, emitter kinds, flight
//! direction, spray polarity, emitter status and fault zone, and the unit constant.

use serde::{Deserialize, Serialize};

/// Feet in one metre.
pub const FT_PER_M: f64 = 1.0 / 0.3048;

/// The thermal palette of the video: grey (`white-hot`, `black-hot`) or one
/// of the colour palettes `orchard` can invert (`ironred`, `rainbow`,
/// `turbo`; `orchard_camera::palette` holds their ramps). Colour frames are
/// inverted to a grey scale on which hotter is brighter.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Palette {
    /// Hotter is brighter.
    WhiteHot,
    /// Hotter is darker.
    BlackHot,
    /// Iron / Ironred (DJI "Ironred", FLIR "Iron"): black, purple, red,
    /// orange, yellow, white.
    #[serde(rename = "ironred")]
    IronRed,
    /// Blue-to-red hue sweep.
    Rainbow,
    /// Google's Turbo colormap.
    Turbo,
}

impl Palette {
    /// Whether hotter reads brighter once the frames are grey (white-hot, and
    /// every colour palette after inversion).
    pub fn hot_is_bright(self) -> bool {
        self != Palette::BlackHot
    }

    /// Whether the frames are in a colour palette.
    pub fn is_colour(self) -> bool {
        matches!(self, Palette::IronRed | Palette::Rainbow | Palette::Turbo)
    }
}

/// The emitter type of a row.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum EmitterKind {
    /// Hadar 7110 mist manifolds (triangle manifolds, upper and lower emitters), every 6 ft.
    #[serde(rename = "hadar-7110")]
    Hadar7110,
    /// One Spinner per tree.
    #[serde(rename = "spinner")]
    Spinner,
}

/// Which way the row position runs as the video plays.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Direction {
    /// Row position grows as the video plays.
    #[default]
    Forward,
    /// Row position shrinks as the video plays.
    Reverse,
}

/// What a spray does to the canopy temperature.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SprayPolarity {
    /// The spray leaves the canopy colder than before (water colder than air: a hot day).
    Cooling,
    /// The spray leaves the canopy warmer than before (water warmer than air: a cold day).
    Warming,
}

impl SprayPolarity {
    /// The name used in the JSON files (`"cooling"` or `"warming"`).
    pub fn as_str(self) -> &'static str {
        match self {
            SprayPolarity::Cooling => "cooling",
            SprayPolarity::Warming => "warming",
        }
    }
}

/// The status of one emitter.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Status {
    /// Working.
    Ok,
    /// Under about a quarter of the baseline spray effect remains in the zone.
    Plug,
    /// About a quarter to three quarters of the baseline effect remains.
    PartialPlug,
    /// A broken emitter's concentrated jet.
    Gusher,
    /// The evidence at this emitter cannot tell ok from a fault (the report's
    /// `reason` says why): neither a fault call nor an all-clear.
    Inconclusive,
}

impl Status {
    /// Every status, in report order.
    pub const ALL: [Status; 5] = [
        Status::Ok,
        Status::Plug,
        Status::PartialPlug,
        Status::Gusher,
        Status::Inconclusive,
    ];

    /// The fault statuses (a call that something is wrong).
    pub const FAULTS: [Status; 3] = [Status::Plug, Status::PartialPlug, Status::Gusher];

    /// Whether this status is a fault call (plug, partial plug or gusher).
    pub fn is_fault(self) -> bool {
        matches!(self, Status::Plug | Status::PartialPlug | Status::Gusher)
    }

    /// The name used in the JSON and CSV files (`"partial_plug"`, ...).
    pub fn as_str(self) -> &'static str {
        match self {
            Status::Ok => "ok",
            Status::Plug => "plug",
            Status::PartialPlug => "partial_plug",
            Status::Gusher => "gusher",
            Status::Inconclusive => "inconclusive",
        }
    }
}

/// Where on a manifold (or tree) a fault sits.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Zone {
    /// The upper emitter(s) of a Hadar 7110 manifold.
    Upper,
    /// The lower emitter of a Hadar 7110 manifold.
    Lower,
    /// The whole manifold, or a Spinner emitter.
    Whole,
}

impl Zone {
    /// The name used in the JSON and CSV files.
    pub fn as_str(self) -> &'static str {
        match self {
            Zone::Upper => "upper",
            Zone::Lower => "lower",
            Zone::Whole => "whole",
        }
    }
}
