//! `orchard shi ...` and `orchard sysid ...`.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, bail};
use clap::{Subcommand, ValueEnum};
use orchard_controls::discretize::shi_c2d;
use orchard_controls::hold::{Amplitude, Hold};
use orchard_controls::lti::{StateSpace, Timebase};
use orchard_controls::nalgebra::DMatrix;
use orchard_controls::num_complex::Complex64;
use orchard_controls::region::{Grid, Method, RegionConfig, StructuralZero, feasible_region};
use orchard_controls::{hil, parse, plot, prbs, sysid, zeros};
use serde_json::{Value, json};

use super::util::{print_json, progress_bar};

/// Arguments of `orchard shi`.
#[derive(clap::Args)]
pub struct ShiArgs {
    #[command(subcommand)]
    command: ShiCommand,
}

/// Arguments of `orchard sysid`.
#[derive(clap::Args)]
pub struct SysidArgs {
    #[command(subcommand)]
    command: SysidCommand,
}

/// The plant: a transfer function or a state-space file.
#[derive(clap::Args, Clone)]
struct PlantArgs {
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
enum HoldArg {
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
    Discretize {
        #[command(flatten)]
        plant: PlantArgs,
        /// Hold shape.
        #[arg(long, value_enum)]
        hold: HoldArg,
        /// Sampling period delta in seconds.
        #[arg(long, allow_hyphen_values = true)]
        period: f64,
        /// Duty cycle p in (0, 1] (the ZOSHI ignores it).
        #[arg(long, default_value_t = 1.0, allow_hyphen_values = true)]
        duty: f64,
        /// Hold height convention (zeros and poles do not depend on it).
        #[arg(long, value_enum, default_value_t)]
        amplitude: AmplitudeArg,
        /// Print JSON (the only output format).
        #[arg(long)]
        json: bool,
    },
    /// Transmission zeros of the plant, or of its DT system with --hold/--period.
    Zeros {
        #[command(flatten)]
        plant: PlantArgs,
        /// Hold shape; with --period, the zeros of the DT system.
        #[arg(long, value_enum, requires = "period")]
        hold: Option<HoldArg>,
        /// Sampling period in seconds.
        #[arg(long, requires = "hold", allow_hyphen_values = true)]
        period: Option<f64>,
        /// Duty cycle p in (0, 1].
        #[arg(long, default_value_t = 1.0, allow_hyphen_values = true)]
        duty: f64,
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
    /// Feasible p-delta region (minimum-phase DT system) on a grid, boundaries refined.
    Region {
        #[command(flatten)]
        plant: PlantArgs,
        /// Hold shape.
        #[arg(long, value_enum)]
        hold: HoldArg,
        /// Duty grid LO:HI:N.
        #[arg(long)]
        duty: String,
        /// Period grid LO:HI:N in seconds.
        #[arg(long)]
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
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
    /// Overlay of several holds' feasible regions (Figs. 2.2 (d), 2.4).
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
        #[arg(long)]
        duty: String,
        /// Period grid LO:HI:N in seconds.
        #[arg(long)]
        period: String,
        /// Plot title.
        #[arg(long, default_value = "Feasible regions")]
        title: String,
        /// Draw the overlay (.png or .svg).
        #[arg(long)]
        plot: PathBuf,
        /// Print JSON (one region object per hold).
        #[arg(long)]
        json: bool,
    },
    /// Pole-zero map of the DT systems of all holds (Fig. 2.3).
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
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
    /// HIL robustness study: the hold through an RC low-pass (Table 2.3, Fig. 2.10).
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
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
}

#[derive(Subcommand)]
enum SysidCommand {
    /// Maximal-length PRBS (LFSR) of order 2..=20, optionally shaped by a hold.
    Prbs {
        /// LFSR order (period 2^order - 1).
        #[arg(long, default_value_t = 11)]
        order: u32,
        /// Samples to print/plot (default: one period).
        #[arg(long)]
        samples: Option<usize>,
        /// Hold that shapes the sequence in the plot.
        #[arg(long, value_enum)]
        hold: Option<HoldArg>,
        /// Sampling period in seconds (for the shaped waveform).
        #[arg(long, default_value_t = 0.5)]
        period: f64,
        /// Duty cycle (for the shaped waveform).
        #[arg(long, default_value_t = 0.3)]
        duty: f64,
        /// Plant whose response to the shaped PRBS is plotted too (Fig. 2.7).
        #[arg(long)]
        tf: Option<String>,
        /// Draw the shaped PRBS of every hold (and the responses with --tf), Figs. 2.6/2.7.
        #[arg(long)]
        plot: Option<PathBuf>,
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
    /// q-Markov COVER identification of a hold-driven plant from PRBS data (Table 2.2).
    Qmarkov {
        #[command(flatten)]
        plant: PlantArgs,
        /// Hold shape.
        #[arg(long, value_enum)]
        hold: HoldArg,
        /// Sampling period in seconds.
        #[arg(long, allow_hyphen_values = true)]
        period: f64,
        /// Duty cycle p in (0, 1].
        #[arg(long, default_value_t = 1.0, allow_hyphen_values = true)]
        duty: f64,
        /// PRBS order.
        #[arg(long, default_value_t = 11)]
        prbs_order: u32,
        /// Model order (default: the plant's order).
        #[arg(long)]
        order: Option<usize>,
        /// Number of Markov/covariance parameters matched (q).
        #[arg(long)]
        q: Option<usize>,
        /// Standard deviation of white noise added to the measured output.
        #[arg(long, default_value_t = 0.0)]
        noise: f64,
        /// Seed of the noise.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Also write the simulated experiment as CSV (`k,u,y`).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
    /// q-Markov COVER (and ERA) identification from measured data (CSV with columns u,y).
    Identify {
        /// CSV file with a header and columns `u` and `y` (other columns are ignored).
        #[arg(long)]
        data: PathBuf,
        /// Sampling period of the data in seconds.
        #[arg(long, allow_hyphen_values = true)]
        period: f64,
        /// Model order.
        #[arg(long)]
        order: usize,
        /// Number of Markov/covariance parameters matched (q).
        #[arg(long)]
        q: Option<usize>,
        /// Estimate a direct feedthrough D (by default D = 0, a strictly proper model).
        #[arg(long)]
        feedthrough: bool,
        /// Print JSON.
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
            json: _,
        } => {
            let sys = load_plant(&plant)?;
            let dt = shi_c2d(&sys, hold.into(), period, duty, amplitude.into())?;
            let (zeros, mp) = zeros_json(&dt);
            print_json(&json!({
                "hold": Hold::from(hold).name(),
                "period_s": period,
                "duty": Hold::from(hold).effective_duty(duty),
                "amplitude": match amplitude { AmplitudeArg::UnitHeight => "unit-height", AmplitudeArg::UnitArea => "unit-area" },
                "Ad": matrix_json(&dt.a),
                "Bd": matrix_json(&dt.b),
                "Cd": matrix_json(&dt.c),
                "Dd": matrix_json(&dt.d),
                "poles": complex_json(&dt.try_poles()?),
                "zeros": zeros,
                "minimum_phase": mp,
            }))?;
        }
        ShiCommand::Zeros {
            plant,
            hold,
            period,
            duty,
            json: _,
        } => {
            let sys = load_plant(&plant)?;
            let sys = match (hold, period) {
                (Some(h), Some(p)) => shi_c2d(&sys, h.into(), p, duty, Amplitude::UnitHeight)?,
                _ => sys,
            };
            let z = zeros::transmission_zeros(&sys)?;
            let bandwidth_hz = match (sys.timebase, sys.inputs(), sys.outputs()) {
                (Timebase::Continuous, 1, 1) => sys
                    .to_tf(0, 0)?
                    .bandwidth_rad_s()
                    .map(|w| w / std::f64::consts::TAU),
                _ => None,
            };
            print_json(&json!({
                "bandwidth_hz": bandwidth_hz,
                "timebase": match sys.timebase { Timebase::Continuous => "continuous", Timebase::Discrete { .. } => "discrete" },
                "zeros": complex_json(&z),
                "zeros_abs": z.iter().map(|z| z.norm()).collect::<Vec<_>>(),
                "poles": complex_json(&sys.try_poles()?),
                "minimum_phase": zeros::is_minimum_phase(&sys)?,
            }))?;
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
            json: _,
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
            print_json(&region_json(&region))?;
        }
        ShiCommand::Overlay {
            plant,
            holds,
            duty,
            period,
            title,
            plot: plot_path,
            json: _,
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
            print_json(&json!({ "regions": regions.iter().map(region_json).collect::<Vec<_>>() }))?;
        }
        ShiCommand::Pzmap {
            plant,
            period,
            duty,
            plot: plot_path,
            json: _,
        } => {
            let sys = load_plant(&plant)?;
            let mut sets = Vec::new();
            let mut out = serde_json::Map::new();
            let mut poles = Vec::new();
            for hold in [Hold::Spshi, Hold::Ftshi, Hold::Btshi, Hold::Zoshi] {
                let dt = shi_c2d(&sys, hold, period, duty, Amplitude::UnitHeight)?;
                let z = zeros::transmission_zeros(&dt)?;
                poles = dt.try_poles()?;
                out.insert(
                    hold.name().into(),
                    json!({ "zeros": complex_json(&z), "zeros_abs": z.iter().map(|z| z.norm()).collect::<Vec<_>>(),
                            "minimum_phase": zeros::is_minimum_phase(&dt)? }),
                );
                sets.push(plot::ZeroSet {
                    label: format!("{} zeros", plot::hold_label(hold)),
                    zeros: z,
                    hold,
                });
            }
            if let Some(path) = &plot_path {
                let title = format!("Pole-zero map, \u{3b4} = {period} s, p = {duty}");
                plot::plot_pole_zero(path, &poles, &sets, &title)?;
            }
            out.insert("poles".into(), complex_json(&poles));
            out.insert("period_s".into(), json!(period));
            out.insert("duty".into(), json!(duty));
            print_json(&Value::Object(out))?;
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
            json: _,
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
            print_json(&serde_json::to_value(&study).context("serialising the HIL study")?)?;
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// Runs `orchard sysid`.
pub fn run_sysid(args: SysidArgs) -> anyhow::Result<ExitCode> {
    match args.command {
        SysidCommand::Prbs {
            order,
            samples,
            hold,
            period,
            duty,
            tf,
            plot: plot_path,
            json: _,
        } => {
            let seq = prbs::Prbs::new(order)?;
            let n = samples.unwrap_or(seq.period());
            let values = seq.sequence(n);
            if let Some(path) = &plot_path {
                let plant = tf
                    .as_deref()
                    .map(|t| parse::parse_tf(t).and_then(|g| g.to_ss()))
                    .transpose()?;
                let holds: Vec<Hold> = match hold {
                    Some(h) => vec![h.into()],
                    None => Hold::ALL.to_vec(),
                };
                prbs::plot_shaped(path, &values, &holds, period, duty, plant.as_ref())?;
            }
            print_json(&json!({
                "order": order,
                "period": seq.period(),
                "taps": seq.taps(),
                "balance": values.iter().sum::<f64>(),
                "sequence": values,
            }))?;
        }
        SysidCommand::Qmarkov {
            plant,
            hold,
            period,
            duty,
            prbs_order,
            order,
            q,
            noise,
            seed,
            out,
            json: _,
        } => {
            let sys = load_plant(&plant)?;
            let hold: Hold = hold.into();
            let exp = sysid::Experiment {
                hold,
                period_s: period,
                duty,
                prbs_order,
                noise_std: noise,
                seed,
                ..sysid::Experiment::default()
            };
            let data = sysid::simulate_experiment(&sys, &exp)?;
            if let Some(path) = &out {
                write_io_csv(path, &data.u, &data.y)?;
            }
            let order = order.unwrap_or(sys.order());
            if order == 0 {
                bail!(
                    "identification needs a model order >= 1 (the plant has no states; pass --order)"
                );
            }
            let q = q.unwrap_or(sysid::default_q(order));
            // A strictly proper plant gives strictly proper DT systems: fix D = 0.
            let feedthrough = if sys.d.iter().all(|&v| v == 0.0) {
                sysid::Feedthrough::Zero
            } else {
                sysid::Feedthrough::Estimate
            };
            let model = sysid::qmarkov_cover_with(&data.u, &data.y, order, q, period, feedthrough)?;
            let era = sysid::era_with(&data.u, &data.y, order, period, feedthrough)?;
            let analytic = shi_c2d(&sys, hold, period, duty, Amplitude::UnitHeight)?;
            print_json(&json!({
                "hold": hold.name(),
                "period_s": period,
                "duty": hold.effective_duty(duty),
                "prbs_order": prbs_order,
                "order": order,
                "q": q,
                "samples": data.u.len(),
                "Ad": matrix_json(&model.a),
                "Bd": matrix_json(&model.b),
                "Cd": matrix_json(&model.c),
                "Dd": matrix_json(&model.d),
                "identified": model_summary(&model)?,
                "era": model_summary(&era)?,
                "analytic": model_summary(&analytic)?,
            }))?;
        }
        SysidCommand::Identify {
            data,
            period,
            order,
            q,
            feedthrough,
            json: _,
        } => {
            if !(period.is_finite() && period > 0.0) {
                bail!("sampling period must be a positive finite number of seconds, got {period}");
            }
            let (u, y) = read_io_csv(&data)?;
            let ft = if feedthrough {
                sysid::Feedthrough::Estimate
            } else {
                sysid::Feedthrough::Zero
            };
            let q = q.unwrap_or(sysid::default_q(order));
            let model = sysid::qmarkov_cover_with(&u, &y, order, q, period, ft)?;
            let era = sysid::era_with(&u, &y, order, period, ft)?;
            print_json(&json!({
                "samples": u.len(),
                "period_s": period,
                "order": order,
                "q": q,
                "Ad": matrix_json(&model.a),
                "Bd": matrix_json(&model.b),
                "Cd": matrix_json(&model.c),
                "Dd": matrix_json(&model.d),
                "identified": model_summary(&model)?,
                "era": model_summary(&era)?,
            }))?;
        }
    }
    Ok(ExitCode::SUCCESS)
}

#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct SsFile {
    #[serde(rename = "A")]
    a: Vec<Vec<f64>>,
    #[serde(rename = "B")]
    b: Vec<Vec<f64>>,
    #[serde(rename = "C")]
    c: Vec<Vec<f64>>,
    #[serde(rename = "D", default)]
    d: Option<Vec<Vec<f64>>>,
}

fn to_matrix(name: &str, rows: &[Vec<f64>]) -> anyhow::Result<DMatrix<f64>> {
    let ncols = rows.first().map_or(0, Vec::len);
    if rows.is_empty() || ncols == 0 {
        bail!("state-space matrix {name} is empty");
    }
    if let Some((i, r)) = rows.iter().enumerate().find(|(_, r)| r.len() != ncols) {
        bail!(
            "dimension mismatch: row {i} of {name} has {} entries, row 0 has {ncols}",
            r.len()
        );
    }
    Ok(DMatrix::from_fn(rows.len(), ncols, |i, j| rows[i][j]))
}

fn load_plant(args: &PlantArgs) -> anyhow::Result<StateSpace> {
    let sys = match (&args.tf, &args.ss) {
        (Some(expr), _) => parse::parse_tf(expr)?.to_ss()?,
        (None, Some(path)) => load_ss(path)?,
        (None, None) => bail!("give the plant with --tf EXPR or --ss FILE.json"),
    };
    Ok(match args.output {
        Some(k) => sys.select_output(k)?,
        None => sys,
    })
}

fn load_ss(path: &Path) -> anyhow::Result<StateSpace> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let f: SsFile =
        serde_json::from_str(&text).with_context(|| format!("parsing {}", path.display()))?;
    let a = to_matrix("A", &f.a)?;
    let b = to_matrix("B", &f.b)?;
    let c = to_matrix("C", &f.c)?;
    let d = match &f.d {
        Some(d) => to_matrix("D", d)?,
        None => DMatrix::zeros(c.nrows(), b.ncols()),
    };
    Ok(StateSpace::new(a, b, c, d)?)
}

fn matrix_json(m: &DMatrix<f64>) -> Value {
    json!(
        (0..m.nrows())
            .map(|i| (0..m.ncols()).map(|j| m[(i, j)]).collect::<Vec<_>>())
            .collect::<Vec<_>>()
    )
}

/// Poles, zeros (with their magnitudes) and minimum phase of an identified or
/// analytic discrete model, as printed by `sysid`.
fn model_summary(s: &StateSpace) -> anyhow::Result<Value> {
    let p = s.try_poles()?;
    let z = zeros::transmission_zeros(s)?;
    Ok(json!({
        "poles": complex_json(&p),
        "poles_abs": p.iter().map(|v| v.norm()).collect::<Vec<_>>(),
        "zeros": complex_json(&z),
        "zeros_abs": z.iter().map(|v| v.norm()).collect::<Vec<_>>(),
        "minimum_phase": zeros::is_minimum_phase(s)?,
    }))
}

fn complex_json(v: &[Complex64]) -> Value {
    json!(v.iter().map(|z| [z.re, z.im]).collect::<Vec<_>>())
}

/// Zeros and minimum phase, or nulls for a non-square system.
fn zeros_json(sys: &StateSpace) -> (Value, Value) {
    match zeros::transmission_zeros(sys) {
        Ok(z) => {
            let mp = z.iter().all(|&z| zeros::is_stable_zero(z, sys.timebase));
            (complex_json(&z), json!(mp))
        }
        Err(_) => (Value::Null, Value::Null),
    }
}

fn region_json(r: &orchard_controls::region::Region) -> Value {
    json!({
        "hold": r.hold.name(),
        "duty": r.duty,
        "period": r.period,
        "feasible": r.feasible,
        "smallest_period_by_duty": r.smallest_period_by_duty,
        "largest_duty_by_period": r.largest_duty_by_period,
        "period_intervals_by_duty": r.period_intervals_by_duty,
    })
}

fn write_io_csv(path: &Path, u: &[f64], y: &[f64]) -> anyhow::Result<()> {
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record(["k", "u", "y"])?;
    for (k, (a, b)) in u.iter().zip(y).enumerate() {
        w.write_record([k.to_string(), a.to_string(), b.to_string()])?;
    }
    let bytes = w.into_inner().context("writing CSV")?;
    super::util::write_atomic(path, &bytes)
}

fn read_io_csv(path: &Path) -> anyhow::Result<(Vec<f64>, Vec<f64>)> {
    let mut r =
        csv::Reader::from_path(path).with_context(|| format!("reading {}", path.display()))?;
    let headers = r
        .headers()
        .with_context(|| format!("reading the header of {}", path.display()))?
        .clone();
    let col = |name: &str| {
        headers
            .iter()
            .position(|h| h.trim() == name)
            .with_context(|| format!("{}: no column {name:?} (need u and y)", path.display()))
    };
    let (iu, iy) = (col("u")?, col("y")?);
    let (mut u, mut y) = (Vec::new(), Vec::new());
    for (line, rec) in r.records().enumerate() {
        let rec = rec.with_context(|| format!("{}: record {}", path.display(), line + 1))?;
        let get = |i: usize, name: &str| -> anyhow::Result<f64> {
            rec.get(i)
                .and_then(|v| v.trim().parse::<f64>().ok())
                .with_context(|| format!("{}: record {}: bad {name}", path.display(), line + 1))
        };
        u.push(get(iu, "u")?);
        y.push(get(iy, "y")?);
    }
    Ok((u, y))
}
