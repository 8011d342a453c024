//! End-to-end tests: gimbal (under construction).
