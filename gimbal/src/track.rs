//! Tree tracking.
