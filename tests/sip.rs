//! End-to-end tests: sip (under construction).
