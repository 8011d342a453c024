//! Auto-tuners.
