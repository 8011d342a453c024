//! Seeded synthetic drone thermal flights over apple rows, each with its ground
//! truth, and the interchange formats (`../shared/reference/FORMATS.md`).

pub mod error;
pub use error::Error;
pub mod formats;
