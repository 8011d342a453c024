//! `orchard route plan` and `orchard inline simulate|detect|eval`.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;
use clap::Subcommand;
use orchard_route::inline::{self, csvio};
use orchard_route::{
    self as route, Orchard, OrchardConfig, PlanMode, SectionRef, export, map, wpml,
};

use super::util::{progress_bar, same_file, write_atomic};

/// Writes `text` to stdout. A closed stdout (`orchard route plan ... | head -1`) is
/// not an error: the reader has what it wanted, so the rest is dropped quietly.
fn emit(text: &str) -> anyhow::Result<()> {
    let mut out = std::io::stdout().lock();
    match out.write_all(text.as_bytes()).and_then(|()| out.flush()) {
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        r => r.context("writing to stdout"),
    }
}

/// One JSON object on stdout (the `--json` contract), through [`emit`].
fn emit_json<T: serde::Serialize>(value: &T) -> anyhow::Result<()> {
    emit(&(serde_json::to_string_pretty(value).context("serialising JSON output")? + "\n"))
}

/// Arguments of `orchard route`.
#[derive(clap::Args)]
pub struct RouteArgs {
    #[command(subcommand)]
    command: RouteCommand,
}

#[derive(Subcommand)]
enum RouteCommand {
    /// Plan the sorties for ORCHARD.toml: full coverage, or only the sections
    /// flagged in an alarms file. Writes sortie-N.{plan,waypoints,litchi.csv,kml},
    /// sortie-N.kmz (DJI WPML for DJI Pilot 2), a draft thermal manifest
    /// sortie-N.manifest.toml, route.geojson, summary.json, map.svg and map.png
    /// into DIR.
    Plan {
        /// The orchard description (FORMATS.md section 6).
        orchard: PathBuf,
        /// Output folder.
        #[arg(long)]
        out: PathBuf,
        /// alarms.csv from `orchard inline detect`: visit only the sections whose
        /// status is not `ok` (low_flow, high_flow, no_signal).
        #[arg(long)]
        alarms: Option<PathBuf>,
        /// Wind speed (m/s); default: `[flight] wind_mps` (0).
        #[arg(long)]
        wind_mps: Option<f64>,
        /// Print summary.json on stdout.
        #[arg(long)]
        json: bool,
    },
}

/// Arguments of `orchard inline`.
#[derive(clap::Args)]
pub struct InlineArgs {
    #[command(subcommand)]
    command: InlineCommand,
}

#[derive(Subcommand)]
enum InlineCommand {
    /// Simulate a healthy calibration spray and a later inspection spray with
    /// faults; writes DIR/healthy.csv, DIR/flow.csv and DIR/truth.csv.
    Simulate {
        /// Take rows and section counts from this ORCHARD.toml ...
        #[arg(long, conflicts_with_all = ["rows", "sections"])]
        orchard: Option<PathBuf>,
        /// ... or simulate this many rows (A, B, ...) ...
        #[arg(long, default_value_t = 8)]
        rows: usize,
        /// ... of this many sections each.
        #[arg(long, default_value_t = 13)]
        sections: u32,
        /// Random seed (installation and both sprays).
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Probability that a section has one plugged emitter.
        #[arg(long, default_value_t = 0.08)]
        plug_prob: f64,
        /// Probability that a section has a gusher.
        #[arg(long, default_value_t = 0.04)]
        gusher_prob: f64,
        /// Probability that a section's transmitter is dead.
        #[arg(long, default_value_t = 0.01)]
        dead_prob: f64,
        /// Use the harsher sensor setting (more noise, dropouts, drift and ageing).
        #[arg(long)]
        harsh: bool,
        /// Output folder.
        #[arg(long)]
        out: PathBuf,
    },
    /// Detect low/high flow per section against a healthy spray; writes alarms.csv.
    Detect {
        /// The inspection spray: time_s,row,section,voltage_v.
        flow: PathBuf,
        /// The healthy calibration spray, same columns.
        #[arg(long)]
        baseline: PathBuf,
        /// Output alarms.csv.
        #[arg(long)]
        out: PathBuf,
        /// Alarm threshold on the log flow ratio (default ln(9/8)/2).
        #[arg(long)]
        threshold: Option<f64>,
        /// Print the counts per status as JSON.
        #[arg(long)]
        json: bool,
    },
    /// Score an alarms.csv against a simulation's truth.csv.
    Eval {
        /// alarms.csv from `orchard inline detect`.
        alarms: PathBuf,
        /// truth.csv from `orchard inline simulate`.
        #[arg(long)]
        truth: PathBuf,
        /// Print the scores as JSON.
        #[arg(long)]
        json: bool,
    },
}

fn read(path: &Path) -> anyhow::Result<String> {
    std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))
}

fn load_orchard(path: &Path) -> anyhow::Result<Orchard> {
    let text = read(path)?;
    let cfg = OrchardConfig::from_toml(&text, &path.display().to_string())?;
    let dir = path.parent().unwrap_or(Path::new("."));
    Ok(Orchard::new(cfg, dir)?)
}

/// Writes a plotters drawing atomically: draw to a temporary file of the same
/// extension, then rename.
fn draw_atomic(plan: &route::Plan, orchard: &Orchard, path: &Path) -> anyhow::Result<()> {
    let dir = path.parent().unwrap_or(Path::new("."));
    let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("png");
    let tmp = dir.join(format!(".map.tmp{}.{ext}", std::process::id()));
    map::draw_map(plan, orchard, &tmp)?;
    std::fs::rename(&tmp, path).with_context(|| format!("renaming to {}", path.display()))?;
    Ok(())
}

/// Removes sortie files left by an earlier plan with more sorties.
fn remove_stale(out: &Path, sorties: usize) -> anyhow::Result<()> {
    let Ok(entries) = std::fs::read_dir(out) else {
        return Ok(());
    };
    for e in entries.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        let Some(rest) = name.strip_prefix("sortie-") else {
            continue;
        };
        let Some((num, ext)) = rest.split_once('.') else {
            continue;
        };
        let known = [
            "plan",
            "waypoints",
            "litchi.csv",
            "kml",
            "kmz",
            "manifest.toml",
        ]
        .contains(&ext);
        if known && num.parse::<usize>().is_ok_and(|n| n > sorties) {
            std::fs::remove_file(e.path())
                .with_context(|| format!("removing stale {}", e.path().display()))?;
        }
    }
    Ok(())
}

/// Runs `orchard route`.
pub fn run_route(args: RouteArgs) -> anyhow::Result<ExitCode> {
    let RouteCommand::Plan {
        orchard,
        out,
        alarms,
        wind_mps,
        json,
    } = args.command;
    let o = load_orchard(&orchard)?;
    let wind = wind_mps.unwrap_or(o.config.flight.wind_mps);
    let plan = match &alarms {
        None => route::plan_coverage(&o, wind)?,
        Some(path) => {
            let text = read(path)?;
            let alarms = csvio::read_alarms_csv(&text, &path.display().to_string())?;
            let flagged: Vec<SectionRef> = alarms
                .iter()
                .filter(|a| a.status != inline::Status::Ok)
                .map(|a| SectionRef {
                    row: a.row.clone(),
                    section: a.section,
                })
                .collect();
            route::plan_targeted(&o, &flagged, wind)?
        }
    };
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    let pb = progress_bar(plan.sorties.len() as u64 + 1, "writing");
    for s in &plan.sorties {
        let base = out.join(format!("sortie-{}", s.index));
        let with = |ext: &str| PathBuf::from(format!("{}.{ext}", base.display()));
        write_atomic(&with("plan"), export::qgc_plan(&plan, s).as_bytes())?;
        write_atomic(&with("waypoints"), export::qgc_wpl(&plan, s).as_bytes())?;
        write_atomic(
            &with("litchi.csv"),
            export::litchi_csv(&plan, s)?.as_bytes(),
        )?;
        write_atomic(&with("kml"), export::kml(&plan, s)?.as_bytes())?;
        write_atomic(&with("kmz"), &wpml::kmz(&plan, s, &o.config.dji)?)?;
        write_atomic(
            &with("manifest.toml"),
            export::thermal_manifest(&plan, &o, s)?.as_bytes(),
        )?;
        pb.inc(1);
    }
    remove_stale(&out, plan.sorties.len())?;
    write_atomic(
        &out.join("route.geojson"),
        export::geojson(&plan, &o).as_bytes(),
    )?;
    let summary = export::summary(&plan);
    let text = serde_json::to_string_pretty(&summary).context("serialising summary.json")? + "\n";
    write_atomic(&out.join("summary.json"), text.as_bytes())?;
    draw_atomic(&plan, &o, &out.join("map.svg"))?;
    draw_atomic(&plan, &o, &out.join("map.png"))?;
    pb.finish_and_clear();
    for w in &plan.warnings {
        eprintln!("warning: {w}");
    }
    if json {
        emit_json(&summary)?;
    } else {
        use std::fmt::Write as _;
        let mode = match plan.mode {
            PlanMode::Coverage => "coverage",
            PlanMode::Targeted => "targeted",
        };
        let mut text = String::new();
        let _ = writeln!(
            text,
            "{mode} plan: {} sorties, battery {:.0} s (reserve {:.0} s), wind {} m/s -> {}",
            plan.sorties.len(),
            plan.flight.battery_s,
            plan.flight.reserve_s,
            plan.flight.wind_mps,
            out.display()
        );
        for s in &plan.sorties {
            let _ = writeln!(
                text,
                "  sortie {}: rows {} | {:.0} ft, {:.0} s, margin {:.0} s",
                s.index,
                s.rows().join(","),
                s.distance_ft,
                s.flight_time_s,
                s.battery_margin_s
            );
            if plan.mode == PlanMode::Targeted {
                for l in &s.legs {
                    for &k in &l.sections {
                        let _ = writeln!(
                            text,
                            "    section {} (emitters {})",
                            route::section_id(&l.row, k),
                            route::section_emitters(&l.row, k).join(" ")
                        );
                    }
                }
            }
        }
        emit(&text)?;
    }
    Ok(ExitCode::SUCCESS)
}

/// Runs `orchard inline`.
pub fn run_inline(args: InlineArgs) -> anyhow::Result<ExitCode> {
    match args.command {
        InlineCommand::Simulate {
            orchard,
            rows,
            sections,
            seed,
            plug_prob,
            gusher_prob,
            dead_prob,
            harsh,
            out,
        } => {
            let layout: Vec<(String, u32)> = match &orchard {
                Some(p) => load_orchard(p)?
                    .rows
                    .iter()
                    .map(|r| (r.id.clone(), r.sections))
                    .collect(),
                None => {
                    anyhow::ensure!(
                        rows >= 1 && sections >= 1,
                        "--rows and --sections must be >= 1"
                    );
                    route::model::row_ids("A", rows)
                        .into_iter()
                        .map(|r| (r, sections))
                        .collect()
                }
            };
            let cfg = if harsh {
                inline::SprayConfig::harsh()
            } else {
                inline::SprayConfig::default()
            };
            let faults = inline::FaultConfig {
                plug_prob,
                gusher_prob,
                dead_prob,
                ..inline::FaultConfig::default()
            };
            let inst = inline::Installation::new(layout, &cfg, seed);
            let sim = inline::simulate(&inst, &cfg, &faults, seed)?;
            write_atomic(
                &out.join("healthy.csv"),
                csvio::write_flow_csv(&sim.healthy).as_bytes(),
            )?;
            write_atomic(
                &out.join("flow.csv"),
                csvio::write_flow_csv(&sim.flow).as_bytes(),
            )?;
            write_atomic(
                &out.join("truth.csv"),
                csvio::write_truth_csv(&sim.truth).as_bytes(),
            )?;
            let faulty = sim
                .truth
                .iter()
                .filter(|t| t.fault != inline::Fault::None)
                .count();
            emit(&format!(
                "{} sections ({faulty} faulty), {} + {} samples -> {}\n",
                sim.truth.len(),
                sim.healthy.len(),
                sim.flow.len(),
                out.display()
            ))?;
        }
        InlineCommand::Detect {
            flow,
            baseline,
            out,
            threshold,
            json,
        } => {
            // Refused before anything is read or written: the inputs stay untouched.
            for (role, input) in [("inspection spray", &flow), ("baseline", &baseline)] {
                anyhow::ensure!(
                    !same_file(&out, input),
                    "--out {} is the {role} {}: the alarms would overwrite it; choose another file",
                    out.display(),
                    input.display()
                );
            }
            let f = csvio::read_flow_csv(&read(&flow)?, &flow.display().to_string())?;
            let b = csvio::read_flow_csv(&read(&baseline)?, &baseline.display().to_string())?;
            for (role, input, samples) in
                [("inspection spray", &flow, &f), ("baseline", &baseline, &b)]
            {
                anyhow::ensure!(
                    !samples.is_empty(),
                    "{}: no samples, only a header: the {role} is needed to detect anything",
                    input.display()
                );
            }
            let mut cfg = inline::DetectConfig::default();
            if let Some(t) = threshold {
                cfg.threshold = t;
            }
            let alarms = inline::detect(&f, &b, &cfg)?;
            write_atomic(&out, csvio::write_alarms_csv(&alarms).as_bytes())?;
            let count = |s: inline::Status| alarms.iter().filter(|a| a.status == s).count();
            let counts = serde_json::json!({
                "sections": alarms.len(),
                "ok": count(inline::Status::Ok),
                "low_flow": count(inline::Status::LowFlow),
                "high_flow": count(inline::Status::HighFlow),
                "no_signal": count(inline::Status::NoSignal),
                "alarms": out.display().to_string(),
            });
            if json {
                emit_json(&counts)?;
            } else {
                emit(&format!(
                    "{} sections: {} ok, {} low_flow, {} high_flow, {} no_signal -> {}\n",
                    alarms.len(),
                    counts["ok"],
                    counts["low_flow"],
                    counts["high_flow"],
                    counts["no_signal"],
                    out.display()
                ))?;
            }
        }
        InlineCommand::Eval {
            alarms,
            truth,
            json,
        } => {
            let a = csvio::read_alarms_csv(&read(&alarms)?, &alarms.display().to_string())?;
            let t = csvio::read_truth_csv(&read(&truth)?, &truth.display().to_string())?;
            let s = inline::evaluate(&a, &t);
            let v = serde_json::json!({
                "counts": s,
                "plug_recall": s.plug_recall(),
                "gusher_recall": s.gusher_recall(),
                "false_alarm_rate": s.false_alarm_rate(),
            });
            if json {
                emit_json(&v)?;
            } else {
                emit(&format!(
                    "plug recall {:.3} ({}/{}), gusher recall {:.3} ({}/{}), false alarms {:.4} ({}/{}), dead {}/{}\n",
                    s.plug_recall(),
                    s.plugs_found,
                    s.plugs,
                    s.gusher_recall(),
                    s.gushers_found,
                    s.gushers,
                    s.false_alarm_rate(),
                    s.false_alarms,
                    s.healthy,
                    s.dead_found,
                    s.dead
                ))?;
            }
        }
    }
    Ok(ExitCode::SUCCESS)
}
