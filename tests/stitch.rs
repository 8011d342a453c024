//! End-to-end tests: stitch (under construction).
