//! `orchard sysid ...`: PRBS excitation and q-Markov COVER identification.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;
use clap::Subcommand;
use orchard_controls::hold::Hold;
use orchard_controls::summary::{self, identify, identify_experiment};
use orchard_controls::{parse, prbs, sysid};

use super::shi::{HoldArg, PlantArgs, emit, load_plant};

/// Arguments of `orchard sysid`.
#[derive(clap::Args)]
pub struct SysidArgs {
    #[command(subcommand)]
    command: SysidCommand,
}

#[derive(Subcommand)]
enum SysidCommand {
    /// Maximal-length PRBS (LFSR) of order 2..=20, optionally shaped by a hold.
    #[command(allow_negative_numbers = true)]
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
        /// Print JSON; otherwise a short summary.
        #[arg(long)]
        json: bool,
    },
    /// q-Markov COVER identification of a hold-driven plant from PRBS data (Table 2.2).
    #[command(allow_negative_numbers = true)]
    Qmarkov {
        #[command(flatten)]
        plant: PlantArgs,
        /// Hold shape.
        #[arg(long, value_enum)]
        hold: HoldArg,
        /// Sampling period in seconds.
        #[arg(long)]
        period: f64,
        /// Duty cycle p in (0, 1].
        #[arg(long, default_value_t = 1.0)]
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
        /// Print JSON; otherwise a short summary.
        #[arg(long)]
        json: bool,
    },
    /// q-Markov COVER (and ERA) identification from measured data (CSV with columns u,y).
    #[command(allow_negative_numbers = true)]
    Identify {
        /// CSV file with a header and columns `u` and `y` (other columns are ignored).
        #[arg(long)]
        data: PathBuf,
        /// Sampling period of the data in seconds.
        #[arg(long)]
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
        /// Print JSON; otherwise a short summary.
        #[arg(long)]
        json: bool,
    },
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
            json,
        } => {
            orchard_controls::hold::check_period_duty(period, duty)?;
            let report = summary::prbs_report(order, samples)?;
            if let Some(path) = &plot_path {
                let plant = tf
                    .as_deref()
                    .map(|t| parse::parse_tf(t).and_then(|g| g.to_ss()))
                    .transpose()?;
                let holds: Vec<Hold> = match hold {
                    Some(h) => vec![h.into()],
                    None => Hold::ALL.to_vec(),
                };
                prbs::plot_shaped(path, &report.sequence, &holds, period, duty, plant.as_ref())?;
            }
            emit(json, &report)?;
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
            json,
        } => {
            let sys = load_plant(&plant)?;
            let exp = sysid::Experiment {
                hold: hold.into(),
                period_s: period,
                duty,
                prbs_order,
                noise_std: noise,
                seed,
                ..sysid::Experiment::default()
            };
            let (id, data) = identify_experiment(&sys, &exp, order, q)?;
            if let Some(path) = &out {
                write_io_csv(path, &data.u, &data.y)?;
            }
            emit(json, &id)?;
        }
        SysidCommand::Identify {
            data,
            period,
            order,
            q,
            feedthrough,
            json,
        } => {
            let (u, y) = read_io_csv(&data)?;
            let ft = if feedthrough {
                sysid::Feedthrough::Estimate
            } else {
                sysid::Feedthrough::Zero
            };
            emit(json, &identify(&u, &y, order, q, period, ft)?)?;
        }
    }
    Ok(ExitCode::SUCCESS)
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
