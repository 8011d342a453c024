//! End-to-end tests: route (under construction).
