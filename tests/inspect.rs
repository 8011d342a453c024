//! End-to-end tests: inspect (under construction).
