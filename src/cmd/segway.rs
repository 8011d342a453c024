//! `orchard segway ...`: the mini Segway dual-loop experiment of the study's chapter 4.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;
use clap::Subcommand;
use orchard_controls::plot::plot_labelled_regions;
use orchard_controls::region::Grid;
use orchard_controls::sim::plots::{plot_run, plot_tune};
use orchard_controls::sim::segway::SegwayParams;
use orchard_controls::sim::segway_experiment::{self as ms, G_RC_SWEEP, G_RD_SWEEP, SegwayConfig};
use orchard_controls::summary::Regions;
use orchard_controls::tables::{self, SegwayRegionReport, SegwayRunSummary};

use super::shi::emit;
use super::sip::{AmplitudeArg, ModelArg, write_trace_csv};
use super::util::{print_json, progress_bar, write_atomic};

/// Arguments of `orchard segway`.
#[derive(clap::Args)]
pub struct SegwayArgs {
    #[command(subcommand)]
    command: SegwayCommand,
}

#[derive(Subcommand)]
enum SegwayCommand {
    /// Inner LQR_c (Q_ci, R_c = G_Rc I) and the outer SPSHI-DLQR (Q_di, R_d = G_Rd I).
    #[command(allow_negative_numbers = true)]
    Design {
        /// Inner weight gain G_Rc.
        #[arg(long, default_value_t = 1.0, allow_hyphen_values = true)]
        gain_rc: f64,
        /// Outer weight gain G_Rd.
        #[arg(long, default_value_t = 0.3, allow_hyphen_values = true)]
        gain_rd: f64,
        /// Outer period delta (s).
        #[arg(long, default_value_t = 0.2, allow_hyphen_values = true)]
        period: f64,
        /// Outer duty cycle p.
        #[arg(long, default_value_t = 0.2, allow_hyphen_values = true)]
        duty: f64,
        /// Design model.
        #[arg(long, value_enum, default_value = "printed")]
        model: ModelArg,
        /// Print JSON; otherwise a table.
        #[arg(long)]
        json: bool,
    },
    /// Protocol run: inner loop only, then one segment per G_Rd (Fig. 4.19, Table 4.4).
    #[command(allow_negative_numbers = true)]
    Simulate {
        /// Inner weight gain G_Rc.
        #[arg(long, default_value_t = 0.9, allow_hyphen_values = true)]
        gain_rc: f64,
        /// Outer weight gains G_Rd, one segment each.
        #[arg(long, value_delimiter = ',', default_values_t = G_RD_SWEEP.to_vec(), allow_hyphen_values = true)]
        gain_rd: Vec<f64>,
        #[command(flatten)]
        opts: SegwaySimOpts,
        /// Write the time series as CSV.
        #[arg(long)]
        csv: Option<PathBuf>,
        /// Plot the time series (.png or .svg).
        #[arg(long)]
        plot: Option<PathBuf>,
        /// Print JSON; otherwise a table.
        #[arg(long)]
        json: bool,
    },
    /// The G_Rc x G_Rd sweep in parallel (Tables 4.2-4.4, Figs. 4.16, 4.21).
    #[command(allow_negative_numbers = true)]
    Tune {
        /// Inner weight gains.
        #[arg(long, value_delimiter = ',', default_values_t = G_RC_SWEEP.to_vec(), allow_hyphen_values = true)]
        gain_rc: Vec<f64>,
        /// Outer weight gains (each cell also runs with the inner loop only).
        #[arg(long, value_delimiter = ',', default_values_t = G_RD_SWEEP.to_vec(), allow_hyphen_values = true)]
        gain_rd: Vec<f64>,
        /// Sweep the inner loop only (Table 4.2, Fig. 4.16): ignores --gain-rd.
        #[arg(long)]
        inner_only: bool,
        #[command(flatten)]
        opts: SegwaySimOpts,
        /// Write the sweep table as CSV.
        #[arg(long)]
        csv: Option<PathBuf>,
        /// Plot the tuning trends (.png or .svg).
        #[arg(long)]
        plot: Option<PathBuf>,
        /// Print JSON; otherwise a table.
        #[arg(long)]
        json: bool,
    },
    /// SPSHI feasible regions of the stabilised Segway's cart path (Figs. 4.7, 4.17).
    #[command(allow_negative_numbers = true)]
    Region {
        /// Inner weight gains, one region each.
        #[arg(long, value_delimiter = ',', default_values_t = vec![0.8, 0.9, 1.0], allow_hyphen_values = true)]
        gain_rc: Vec<f64>,
        /// Duty grid LO:HI:N.
        #[arg(long, default_value = "0.01:1:100", allow_hyphen_values = true)]
        duty: String,
        /// Period grid LO:HI:N (s).
        #[arg(long, default_value = "0.01:1:100", allow_hyphen_values = true)]
        period: String,
        /// Draw the regions (.png or .svg).
        #[arg(long)]
        plot: Option<PathBuf>,
        /// Print JSON; otherwise a table.
        #[arg(long)]
        json: bool,
    },
}

#[derive(clap::Args)]
struct SegwaySimOpts {
    /// Length of each segment (or sweep cell) (s).
    #[arg(long, default_value_t = 30.0, allow_hyphen_values = true)]
    segment: f64,
    /// Coulomb friction torque per wheel (N m).
    #[arg(long, default_value_t = SegwayParams::default().coulomb_nm, allow_hyphen_values = true)]
    coulomb: f64,
    /// Height convention of the applied SHI waveform.
    #[arg(long, value_enum, default_value = "unit-area")]
    amplitude: AmplitudeArg,
    /// Design model.
    #[arg(long, value_enum, default_value = "printed")]
    model: ModelArg,
    /// Seed of the IMU noise.
    #[arg(long, default_value_t = 6)]
    seed: u64,
    /// Sensor-to-motor delay in 10 ms inner ticks (the Wi-Fi round trip; 0 = none).
    #[arg(long, default_value_t = 0)]
    delay_ticks: usize,
}

/// Runs `orchard segway`.
pub fn run_segway(args: SegwayArgs) -> anyhow::Result<ExitCode> {
    match args.command {
        SegwayCommand::Design {
            gain_rc,
            gain_rd,
            period,
            duty,
            model,
            json,
        } => emit(
            json,
            &tables::segway_design_report(gain_rc, gain_rd, period, duty, model.into())?,
        )?,
        SegwayCommand::Simulate {
            gain_rc,
            gain_rd,
            opts,
            csv,
            plot,
            json,
        } => {
            let cfg = segway_config(&opts, gain_rc, gain_rd)?;
            let run = ms::simulate(&cfg)?;
            if let Some(path) = &csv {
                write_trace_csv(path, &run.trace)?;
            }
            if let Some(path) = &plot {
                let title = format!(
                    "mini Segway, G_Rc = {gain_rc}, SPSHI delta = {} s, p = {} (simulation)",
                    cfg.period_s, cfg.duty
                );
                plot_run(path, &title, &run.trace, "body pitch")?;
            }
            emit(json, &SegwayRunSummary { run: &run, gain_rc })?;
        }
        SegwayCommand::Tune {
            gain_rc,
            gain_rd,
            inner_only,
            opts,
            csv,
            plot,
            json,
        } => {
            let gain_rd = if inner_only { Vec::new() } else { gain_rd };
            segway_tune(
                &gain_rc,
                &gain_rd,
                &opts,
                csv.as_deref(),
                plot.as_deref(),
                json,
            )?;
        }
        SegwayCommand::Region {
            gain_rc,
            duty,
            period,
            plot,
            json,
        } => segway_region(&gain_rc, &duty, &period, plot.as_deref(), json)?,
    }
    Ok(ExitCode::SUCCESS)
}

fn segway_config(opts: &SegwaySimOpts, g_rc: f64, g_rd: Vec<f64>) -> anyhow::Result<SegwayConfig> {
    let mut cfg = SegwayConfig {
        g_rc,
        g_rd,
        segment_s: opts.segment,
        model: opts.model.into(),
        seed: opts.seed,
        applied_amplitude: opts.amplitude.into(),
        loop_delay_ticks: opts.delay_ticks,
        ..SegwayConfig::default()
    };
    cfg.params.coulomb_nm = opts.coulomb;
    Ok(tables::checked_segway_config(cfg)?)
}

fn segway_tune(
    g_rc: &[f64],
    g_rd: &[f64],
    opts: &SegwaySimOpts,
    csv: Option<&Path>,
    plot: Option<&Path>,
    json: bool,
) -> anyhow::Result<()> {
    let Some(&first) = g_rc.first() else {
        anyhow::bail!("--gain-rc needs at least one value");
    };
    let cfg = segway_config(opts, first, g_rd.to_vec())?;
    let total = (g_rc.len() * (1 + g_rd.len())) as u64;
    let pb = progress_bar(total, "segway tune");
    let cells = ms::tune(&cfg, g_rc, g_rd, &|| pb.inc(1))?;
    pb.finish_and_clear();
    let report = tables::tune_report(g_rc, &cells, cfg.segment_s);
    if let Some(path) = csv {
        let mut w = csv::Writer::from_writer(Vec::new());
        w.write_record([
            "gain_rc",
            "gain_rd",
            "stable",
            "x_abs_avg_mm",
            "theta_abs_avg_deg",
            "u_abs_avg_v",
            "w_abs_avg_v",
        ])?;
        for c in &report.cells {
            w.write_record([
                c.gain_rc.to_string(),
                c.gain_rd.map_or(String::new(), |g| g.to_string()),
                c.stable.to_string(),
                format!("{:.4}", c.x_abs_avg_mm),
                format!("{:.4}", c.theta_abs_avg_deg),
                format!("{:.4}", c.u_abs_avg_v),
                format!("{:.4}", c.w_abs_avg_v),
            ])?;
        }
        write_atomic(path, &w.into_inner().context("finishing CSV")?)?;
    }
    if let Some(path) = plot {
        plot_tune(
            path,
            "mini Segway LQR_c / LQR_d tuning (simulation)",
            &cells,
        )?;
    }
    emit(json, &report)
}

fn segway_region(
    g_rc: &[f64],
    duty: &str,
    period: &str,
    plot: Option<&Path>,
    json: bool,
) -> anyhow::Result<()> {
    let (duty, period) = (Grid::parse(duty)?, Grid::parse(period)?);
    let regions = g_rc
        .iter()
        .map(|g| tables::segway_region(*g, duty, period))
        .collect::<Result<Vec<_>, _>>()?;
    if let Some(path) = plot {
        let labels: Vec<String> = g_rc.iter().map(|g| format!("G_Rc = {g}")).collect();
        plot_labelled_regions(
            path,
            &regions,
            &labels,
            "mini Segway SPSHI feasible regions, cart displacement (Figs. 4.7, 4.17)",
        )?;
    }
    let reports: Vec<SegwayRegionReport<'_>> = g_rc
        .iter()
        .zip(&regions)
        .map(|(g, r)| SegwayRegionReport::new(r, *g))
        .collect();
    if json {
        print_json(&Regions { regions: reports })
    } else {
        for r in &reports {
            emit(false, r)?;
        }
        Ok(())
    }
}
