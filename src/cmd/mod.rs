//! One module per subcommand family. Each exposes clap `Args` structs and
//! `run*` functions returning `anyhow::Result<ExitCode>`.

#[cfg(feature = "vision")]
pub mod batch;
#[cfg(feature = "camera")]
pub mod camera;
#[cfg(feature = "vision")]
pub mod dataset;
#[cfg(feature = "gimbal")]
pub mod gimbal;
#[cfg(feature = "route")]
pub mod import;
#[cfg(feature = "vision")]
pub mod inspect;
#[cfg(feature = "route")]
pub mod route;
#[cfg(feature = "controls")]
pub mod segway;
#[cfg(feature = "controls")]
pub mod shi;
#[cfg(feature = "controls")]
pub mod sip;
#[cfg(feature = "vision")]
pub mod stitch;
#[cfg(feature = "controls")]
pub mod sysid;

pub mod util;
