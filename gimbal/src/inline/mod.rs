//! In-line flow-sensor (micro-hydro turbine) signal model and alarm detector.
