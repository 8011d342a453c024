//! `no_std`, allocation-free, `f32` SHI waveform generator and dual-loop controller
//! step, fit for an Arduino-class MCU (48 MHz Cortex-M0+). (Under construction.)
#![no_std]
