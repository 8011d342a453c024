//! End-to-end tests: dataset (under construction).
