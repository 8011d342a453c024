//! `orchard shi ...` (the sysid commands are in `sysid.rs`).

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::{Subcommand, ValueEnum};
use orchard_controls::hold::{Amplitude, Hold};
use orchard_controls::lti::StateSpace;
use orchard_controls::region::{Grid, Method, RegionConfig, StructuralZero, feasible_region};
use orchard_controls::summary;
use orchard_controls::{hil, parse, plot};

use super::util::{print_json, progress_bar};

/// Prints `value` as JSON with `--json`, else its human summary.
pub(crate) fn emit<T: serde::Serialize + std::fmt::Display>(
    json: bool,
    value: &T,
) -> anyhow::Result<()> {
    if json {
        print_json(value)
    } else {
        use std::io::Write;
        writeln!(std::io::stdout().lock(), "{value}").context("writing to stdout")
    }
}

/// Arguments of `orchard shi`.
#[derive(clap::Args)]
pub struct ShiArgs {
    #[command(subcommand)]
    command: ShiCommand,
}

/// The plant: a transfer function or a state-space file.
#[derive(clap::Args, Clone)]
pub(crate) struct PlantArgs {
    /// Rational function of s, e.g. "(s-5)*(s^2+1)/((s+2)*(s+1)*(s^2+2*s+5))".
    #[arg(long, conflicts_with = "ss", required_unless_present = "ss")]
    tf: Option<String>,
    /// JSON file {"A": [[..]], "B": [[..]], "C": [[..]], "D": [[..]]}.
    #[arg(long)]
    ss: Option<PathBuf>,
    /// Use only output row K (0-based) of a multi-output system.
    #[arg(long)]
    output: Option<usize>,
}

#[derive(Clone, Copy, ValueEnum)]
pub(crate) enum HoldArg {
    Zoshi,
    Spshi,
    Ftshi,
    Btshi,
}

impl From<HoldArg> for Hold {
    fn from(h: HoldArg) -> Hold {
        match h {
            HoldArg::Zoshi => Hold::Zoshi,
            HoldArg::Spshi => Hold::Spshi,
            HoldArg::Ftshi => Hold::Ftshi,
            HoldArg::Btshi => Hold::Btshi,
        }
    }
}

#[derive(Clone, Copy, ValueEnum, Default)]
enum AmplitudeArg {
    /// Unit peak height, as in the closed forms (2.12)-(2.14).
    #[default]
    UnitHeight,
    /// Table 2.1 heights 1/p (SPSHI) and 2/p (FTSHI, BTSHI).
    UnitArea,
}

impl From<AmplitudeArg> for Amplitude {
    fn from(a: AmplitudeArg) -> Amplitude {
        match a {
            AmplitudeArg::UnitHeight => Amplitude::UnitHeight,
            AmplitudeArg::UnitArea => Amplitude::UnitArea,
        }
    }
}

#[derive(Subcommand)]
enum ShiCommand {
    /// Exact DT system of the plant driven by a hold: Ad, Bd, Cd, Dd, poles, zeros.
    #[command(allow_negative_numbers = true)]
    Discretize {
        #[command(flatten)]
        plant: PlantArgs,
        /// Hold shape.
        #[arg(long, value_enum)]
        hold: HoldArg,
        /// Sampling period delta in seconds.
        #[arg(long)]
        period: f64,
        /// Duty cycle p in (0, 1] (the ZOSHI ignores it).
        #[arg(long, default_value_t = 1.0)]
        duty: f64,
        /// Hold height convention (zeros and poles do not depend on it).
        #[arg(long, value_enum, default_value_t)]
        amplitude: AmplitudeArg,
        /// Print JSON (FORMATS.md section 5); otherwise a short summary.
        #[arg(long)]
        json: bool,
    },
    /// Transmission zeros of the plant, or of its DT system with --hold/--period.
    #[command(allow_negative_numbers = true)]
    Zeros {
        #[command(flatten)]
        plant: PlantArgs,
        /// Hold shape; with --period, the zeros of the DT system.
        #[arg(long, value_enum, requires = "period")]
        hold: Option<HoldArg>,
        /// Sampling period in seconds.
        #[arg(long, requires = "hold")]
        period: Option<f64>,
        /// Duty cycle p in (0, 1].
        #[arg(long, default_value_t = 1.0)]
        duty: f64,
        /// Print JSON; otherwise a short summary.
        #[arg(long)]
        json: bool,
    },
    /// Feasible p-delta region (minimum-phase DT system) on a grid, boundaries refined.
    ///
    /// Grids are limited to 100000 points per axis and 4000000 in all (about 5 s of
    /// CPU; the memory budget is 2 GiB): the boundaries are bisected past the grid,
    /// so a coarse grid gives the same boundaries.
    #[command(allow_negative_numbers = true)]
    Region {
        #[command(flatten)]
        plant: PlantArgs,
        /// Hold shape.
        #[arg(long, value_enum)]
        hold: HoldArg,
        /// Duty grid LO:HI:N.
        #[arg(long, allow_hyphen_values = true)]
        duty: String,
        /// Period grid LO:HI:N in seconds.
        #[arg(long, allow_hyphen_values = true)]
        period: String,
        /// Bisection tolerance of the boundaries (period in s and duty).
        #[arg(long, default_value_t = orchard_controls::region::DEFAULT_BOUNDARY_TOL)]
        tol: f64,
        /// Use the exact (slow) reference method at every point.
        #[arg(long)]
        reference: bool,
        /// Divide out the structural z = 1 zero of a constant hold when the plant has
        /// a zero at s = 0 (the study's Fig. 3.6 convention; default: count it).
        #[arg(long)]
        factor_unit_zero: bool,
        /// Draw the region (.png or .svg).
        #[arg(long)]
        plot: Option<PathBuf>,
        /// Print JSON; otherwise a short summary.
        #[arg(long)]
        json: bool,
    },
    /// Overlay of several holds' feasible regions (Figs. 2.2 (d), 2.4).
    #[command(allow_negative_numbers = true)]
    Overlay {
        #[command(flatten)]
        plant: PlantArgs,
        /// Holds to overlay.
        #[arg(
            long,
            value_enum,
            value_delimiter = ',',
            default_value = "spshi,ftshi,btshi"
        )]
        holds: Vec<HoldArg>,
        /// Duty grid LO:HI:N.
        #[arg(long, allow_hyphen_values = true)]
        duty: String,
        /// Period grid LO:HI:N in seconds.
        #[arg(long, allow_hyphen_values = true)]
        period: String,
        /// Plot title.
        #[arg(long, default_value = "Feasible regions")]
        title: String,
        /// Draw the overlay (.png or .svg).
        #[arg(long)]
        plot: PathBuf,
        /// Print JSON (one region object per hold); otherwise a short summary.
        #[arg(long)]
        json: bool,
    },
    /// Pole-zero map of the DT systems of all holds (Fig. 2.3).
    #[command(allow_negative_numbers = true)]
    Pzmap {
        #[command(flatten)]
        plant: PlantArgs,
        /// Sampling period in seconds.
        #[arg(long, default_value_t = 0.5)]
        period: f64,
        /// Duty cycle of the switched holds.
        #[arg(long, default_value_t = 0.8)]
        duty: f64,
        /// Draw the map (.png or .svg).
        #[arg(long)]
        plot: Option<PathBuf>,
        /// Print JSON; otherwise a short summary.
        #[arg(long)]
        json: bool,
    },
    /// HIL robustness study: the hold through an RC low-pass (Table 2.3, Fig. 2.10).
    #[command(allow_negative_numbers = true)]
    Hil {
        #[command(flatten)]
        plant: PlantArgs,
        /// Sampling period in seconds.
        #[arg(long, default_value_t = 0.5)]
        period: f64,
        /// Duty cycles.
        #[arg(long, value_delimiter = ',', default_value = "0.6,0.3")]
        duty: Vec<f64>,
        /// Capacitances in microfarads (R = 1 kOhm).
        #[arg(long, value_delimiter = ',', default_value = "1,3.3,10,47,100")]
        capacitance_uf: Vec<f64>,
        /// Resistance in ohms.
        #[arg(long, default_value_t = 1000.0)]
        resistance_ohm: f64,
        /// PRBS order of the identification experiment.
        #[arg(long, default_value_t = 11)]
        prbs_order: u32,
        /// Draw the real-zero locations vs C (.png or .svg, Fig. 2.10).
        #[arg(long)]
        plot: Option<PathBuf>,
        /// Draw the RC-filtered hold signals (.png or .svg, Fig. 2.9).
        #[arg(long)]
        plot_signals: Option<PathBuf>,
        /// Print JSON; otherwise a short summary.
        #[arg(long)]
        json: bool,
    },
}

/// Runs `orchard shi`.
pub fn run_shi(args: ShiArgs) -> anyhow::Result<ExitCode> {
    match args.command {
        ShiCommand::Discretize {
            plant,
            hold,
            period,
            duty,
            amplitude,
            json,
        } => {
            let sys = load_plant(&plant)?;
            let d = summary::discretization(&sys, hold.into(), period, duty, amplitude.into())?;
            emit(json, &d)?;
        }
        ShiCommand::Zeros {
            plant,
            hold,
            period,
            duty,
            json,
        } => {
            let sys = load_plant(&plant)?;
            let sys = match (hold, period) {
                (Some(h), Some(p)) => orchard_controls::discretize::shi_c2d(
                    &sys,
                    h.into(),
                    p,
                    duty,
                    Amplitude::UnitHeight,
                )?,
                _ => sys,
            };
            emit(json, &summary::zeros_report(&sys)?)?;
        }
        ShiCommand::Region {
            plant,
            hold,
            duty,
            period,
            tol,
            reference,
            factor_unit_zero,
            plot: plot_path,
            json,
        } => {
            let sys = load_plant(&plant)?;
            let cfg = RegionConfig {
                boundary_tol: tol,
                method: if reference {
                    Method::Reference
                } else {
                    Method::Auto
                },
                structural_zero: if factor_unit_zero {
                    StructuralZero::FactorOut
                } else {
                    StructuralZero::Count
                },
                ..RegionConfig::new(hold.into(), Grid::parse(&duty)?, Grid::parse(&period)?)
            };
            let pb = progress_bar(1, "region");
            let region = feasible_region(&sys, &cfg)?;
            pb.finish_and_clear();
            if let Some(path) = &plot_path {
                let title = format!("{} feasible region", plot::hold_label(region.hold));
                plot::plot_regions(path, std::slice::from_ref(&region), &title)?;
            }
            emit(json, &region)?;
        }
        ShiCommand::Overlay {
            plant,
            holds,
            duty,
            period,
            title,
            plot: plot_path,
            json,
        } => {
            let sys = load_plant(&plant)?;
            let (dg, pg) = (Grid::parse(&duty)?, Grid::parse(&period)?);
            let pb = progress_bar(holds.len() as u64, "regions");
            let mut regions = Vec::new();
            for h in holds {
                regions.push(feasible_region(&sys, &RegionConfig::new(h.into(), dg, pg))?);
                pb.inc(1);
            }
            pb.finish_and_clear();
            plot::plot_regions(&plot_path, &regions, &title)?;
            if json {
                print_json(&summary::Regions { regions })?;
            } else {
                for r in &regions {
                    emit(false, r)?;
                }
            }
        }
        ShiCommand::Pzmap {
            plant,
            period,
            duty,
            plot: plot_path,
            json,
        } => {
            let sys = load_plant(&plant)?;
            let map = summary::pole_zero_map(&sys, period, duty)?;
            if let Some(path) = &plot_path {
                let sets: Vec<plot::ZeroSet> = map
                    .zero_sets
                    .iter()
                    .map(|(hold, z)| plot::ZeroSet {
                        label: format!("{} zeros", plot::hold_label(*hold)),
                        zeros: z.clone(),
                        hold: *hold,
                    })
                    .collect();
                let title = format!("Pole-zero map, \u{3b4} = {period} s, p = {duty}");
                plot::plot_pole_zero(path, &map.pole_values, &sets, &title)?;
            }
            emit(json, &map)?;
        }
        ShiCommand::Hil {
            plant,
            period,
            duty,
            capacitance_uf,
            resistance_ohm,
            prbs_order,
            plot: plot_path,
            plot_signals,
            json,
        } => {
            let sys = load_plant(&plant)?;
            let cfg = hil::HilConfig {
                period_s: period,
                duties: duty,
                capacitances_uf: capacitance_uf,
                resistance_ohm,
                prbs_order,
                ..hil::HilConfig::default()
            };
            let pb = progress_bar(1, "HIL study");
            let study = hil::hil_study(&sys, &cfg)?;
            pb.finish_and_clear();
            if let Some(path) = &plot_path {
                hil::plot_real_zeros(path, &study)?;
            }
            if let Some(path) = &plot_signals {
                hil::plot_filtered_signals(path, &cfg)?;
            }
            emit(json, &study)?;
        }
    }
    Ok(ExitCode::SUCCESS)
}

pub(crate) fn load_plant(args: &PlantArgs) -> anyhow::Result<StateSpace> {
    let sys = match (&args.tf, &args.ss) {
        (Some(expr), _) => parse::parse_tf(expr)?.to_ss()?,
        (None, Some(path)) => {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("reading {}", path.display()))?;
            StateSpace::from_json(&text).with_context(|| format!("{}", path.display()))?
        }
        (None, None) => anyhow::bail!("give the plant with --tf EXPR or --ss FILE.json"),
    };
    Ok(match args.output {
        Some(k) => sys.select_output(k)?,
        None => sys,
    })
}
