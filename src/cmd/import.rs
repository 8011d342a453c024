//! `orchard import`: a flight manifest from folders of recordings and the
//! orchard map (FORMATS.md section 5.2; the library is `orchard_route::import`).

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use orchard_route::georef::GeorefConfig;
use orchard_route::import::{ImportOptions, import};

use super::util::write_atomic;

/// Arguments of `orchard import`.
#[derive(clap::Args)]
pub struct ImportArgs {
    /// The orchard map (FORMATS.md section 6).
    #[arg(long)]
    orchard: PathBuf,
    /// Folder of the inspection recordings (videos with their .SRT). Without
    /// --baseline, recordings named *baseline* / *clear* in it are those runs.
    #[arg(long)]
    inspection: PathBuf,
    /// Folder of the baseline recordings.
    #[arg(long)]
    baseline: Option<PathBuf>,
    /// Folder of the clear-run recordings.
    #[arg(long)]
    clear: Option<PathBuf>,
    /// The flight manifest to write.
    #[arg(long)]
    out: PathBuf,
}

/// Runs `orchard import`: exit 0 when every recording was placed, 3 when the
/// manifest was written but some recordings could not be placed (listed on
/// stderr), 1 on errors.
pub fn run(a: ImportArgs) -> anyhow::Result<ExitCode> {
    let opts = ImportOptions {
        orchard: a.orchard,
        inspection: a.inspection,
        baseline: a.baseline,
        clear: a.clear,
        out: a.out.clone(),
        georef: GeorefConfig::default(),
    };
    let imported = import(&opts)?;
    for w in &imported.warnings {
        eprintln!("warning: {w}");
    }
    for u in &imported.unplaced {
        eprintln!("not placed: {}: {}", u.path.display(), u.reason);
    }
    let text = imported.to_toml()?;
    write_atomic(&a.out, text.as_bytes())
        .with_context(|| format!("writing {}", a.out.display()))?;
    eprintln!(
        "{}: {} row(s) from {}",
        a.out.display(),
        imported.manifest.rows.len(),
        opts.inspection.display()
    );
    Ok(if imported.unplaced.is_empty() {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(3)
    })
}
