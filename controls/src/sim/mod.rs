//! Simulations of the study's experiments (chapters 3-4).
