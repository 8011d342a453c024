//! End-to-end tests: shi (under construction).
