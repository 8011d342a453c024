//! `orchard sip ...`: the Quanser pendulum dual-loop experiment of the study's
//! chapter 3 (the mini Segway's commands are in `segway.rs`).

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;
use clap::{Subcommand, ValueEnum};
use orchard_controls::hold::{Amplitude, Hold};
use orchard_controls::plot::plot_regions;
use orchard_controls::region::{Grid, Region};
use orchard_controls::sim::Trace;
use orchard_controls::sim::pendulum::{FrictionModel, SipParams};
use orchard_controls::sim::plots::{
    ComparisonCase, TrendCase, plot_comparison, plot_duty_trend, plot_run,
};
use orchard_controls::sim::segway::SegwayModel;
use orchard_controls::sim::sip::{self, SipConfig};
use orchard_controls::summary::Regions;
use orchard_controls::tables::{self, SipCases, SipRegionReport, SipRunSummary, TABLE_3_2_CASES};

use super::shi::emit;
use super::util::{print_json, write_atomic};

/// Arguments of `orchard sip`.
#[derive(clap::Args)]
pub struct SipArgs {
    #[command(subcommand)]
    command: SipCommand,
}

#[derive(Clone, Copy, ValueEnum, PartialEq, Eq)]
pub(crate) enum OuterHold {
    Spshi,
    Ftshi,
    Btshi,
}

impl From<OuterHold> for Hold {
    fn from(h: OuterHold) -> Hold {
        match h {
            OuterHold::Spshi => Hold::Spshi,
            OuterHold::Ftshi => Hold::Ftshi,
            OuterHold::Btshi => Hold::Btshi,
        }
    }
}

#[derive(Clone, Copy, ValueEnum)]
enum FrictionArg {
    /// Coulomb friction mu (Mc + Mp) g sgn(xdot), with sticking (3.17).
    Coulomb,
    /// The term as typeset in (3.26): mu (Mc + Mp) g xdot (viscous).
    Viscous,
    /// No cart friction beyond B_eq.
    None,
}

#[derive(Clone, Copy, ValueEnum)]
pub(crate) enum AmplitudeArg {
    /// Table 2.1 heights 1/p (SPSHI), 2/p (FTSHI): the default.
    UnitArea,
    /// Unit height, the waveform the DLQR design assumes.
    UnitHeight,
}

impl From<AmplitudeArg> for Amplitude {
    fn from(a: AmplitudeArg) -> Amplitude {
        match a {
            AmplitudeArg::UnitArea => Amplitude::UnitArea,
            AmplitudeArg::UnitHeight => Amplitude::UnitHeight,
        }
    }
}

#[derive(Clone, Copy, ValueEnum)]
pub(crate) enum ModelArg {
    /// The matrices printed as (4.32) (reproduce the printed gains).
    Printed,
    /// (4.31) from Table 4.1 with the shaft friction K_f.
    Table41,
    /// (4.31) from Table 4.1 with K_f = 0, as the text states.
    Table41NoKf,
}

impl From<ModelArg> for SegwayModel {
    fn from(m: ModelArg) -> SegwayModel {
        match m {
            ModelArg::Printed => SegwayModel::Printed,
            ModelArg::Table41 => SegwayModel::Table41,
            ModelArg::Table41NoKf => SegwayModel::Table41NoShaftFriction,
        }
    }
}

#[derive(Subcommand)]
enum SipCommand {
    /// Inner-loop LQR (Q = diag(35, 350, 0.1, 0.1), R = 0.02) and the outer DLQR.
    #[command(allow_negative_numbers = true)]
    Design {
        /// Outer hold of the printed K_d.
        #[arg(long, value_enum, default_value = "spshi")]
        hold: OuterHold,
        /// Outer period delta (s).
        #[arg(long, default_value_t = 0.3, allow_hyphen_values = true)]
        period: f64,
        /// Outer duty cycle p.
        #[arg(long, default_value_t = 0.2, allow_hyphen_values = true)]
        duty: f64,
        /// Print JSON; otherwise a table.
        #[arg(long)]
        json: bool,
    },
    /// The 300 s protocol: 50 s inner loop only, then 50 s at p = 0.2 .. 1.0.
    #[command(allow_negative_numbers = true)]
    Simulate {
        #[command(flatten)]
        opts: SipSimOpts,
        /// Run all four cases (SPSHI/FTSHI x 0.3/0.4 s) in parallel: Table 3.2, Fig. 3.15.
        #[arg(long, conflicts_with_all = ["hold", "period"])]
        all: bool,
        /// Write the time series (or, with --all, the segment table) as CSV.
        #[arg(long)]
        csv: Option<PathBuf>,
        /// Plot the time series (Figs. 3.10-3.13) or, with --all, the trends (Fig. 3.15).
        #[arg(long)]
        plot: Option<PathBuf>,
        /// Also plot the best SPSHI and FTSHI segments (δ = 0.3 s) against the
        /// inner loop only (Fig. 3.14).
        #[arg(long)]
        plot_best: Option<PathBuf>,
        /// Print JSON; otherwise a table.
        #[arg(long)]
        json: bool,
    },
    /// Feasible p-delta regions of the stabilised SIP for both outputs (Fig. 3.6).
    #[command(allow_negative_numbers = true)]
    Region {
        /// Holds to evaluate (default: all three switched holds).
        #[arg(long, value_enum, value_delimiter = ',')]
        hold: Vec<OuterHold>,
        /// Duty grid LO:HI:N.
        #[arg(long, default_value = "0.01:1:100", allow_hyphen_values = true)]
        duty: String,
        /// Period grid LO:HI:N (s).
        #[arg(long, default_value = "0.01:1:100", allow_hyphen_values = true)]
        period: String,
        /// Draw the overlaid regions (both outputs) (.png or .svg).
        #[arg(long)]
        plot: Option<PathBuf>,
        /// Print JSON; otherwise a table.
        #[arg(long)]
        json: bool,
    },
}

#[derive(clap::Args)]
struct SipSimOpts {
    /// Outer hold.
    #[arg(long, value_enum)]
    hold: Option<OuterHold>,
    /// Outer period delta (s) (a multiple of the 2 ms inner tick).
    #[arg(long, allow_hyphen_values = true)]
    period: Option<f64>,
    /// Coulomb friction coefficient mu (thesis: 1.45, which the motor cannot overcome).
    #[arg(long, default_value_t = sip::CALIBRATED_MU, allow_hyphen_values = true)]
    mu: f64,
    /// Friction model.
    #[arg(long, value_enum, default_value = "coulomb")]
    friction: FrictionArg,
    /// Height convention of the applied SHI waveform.
    #[arg(long, value_enum, default_value = "unit-area")]
    amplitude: AmplitudeArg,
    /// Length of each protocol segment (s).
    #[arg(long, default_value_t = 50.0, allow_hyphen_values = true)]
    segment: f64,
    /// Duty cycles of the dual-loop segments.
    #[arg(long, value_delimiter = ',', default_values_t = sip::PROTOCOL_DUTIES.to_vec(), allow_hyphen_values = true)]
    duties: Vec<f64>,
    /// Stiction: static over kinetic (Coulomb) cart friction F_s / F_c (>= 1; 1 = the
    /// study's pure Coulomb model). A stuck cart breaks away only above F_s.
    #[arg(long, default_value_t = 1.0, allow_hyphen_values = true)]
    static_friction_ratio: f64,
    /// Stribeck velocity v_s in m/s (>= 0): the friction limit falls from F_s to F_c as
    /// F_c + (F_s - F_c) exp(-(v / v_s)^2); 0 = F_s acts only while the cart is stuck.
    #[arg(
        long,
        default_value_t = 0.0,
        value_name = "M_PER_S",
        allow_hyphen_values = true
    )]
    stribeck_velocity: f64,
    /// Amplifier/motor dead zone in V (>= 0): commands below it give no force, larger
    /// ones lose it (u - dz sgn u).
    #[arg(
        long,
        default_value_t = 0.0,
        value_name = "V",
        allow_hyphen_values = true
    )]
    dead_zone: f64,
}

/// Runs `orchard sip`.
pub fn run_sip(args: SipArgs) -> anyhow::Result<ExitCode> {
    match args.command {
        SipCommand::Design {
            hold,
            period,
            duty,
            json,
        } => emit(json, &tables::sip_design_report(hold.into(), period, duty)?)?,
        SipCommand::Simulate {
            opts,
            all,
            csv,
            plot,
            plot_best,
            json,
        } => {
            if let Some(path) = &plot_best {
                sip_plot_best(&opts, path)?;
            }
            if all {
                sip_simulate_all(&opts, csv.as_deref(), plot.as_deref(), json)?;
            } else {
                sip_simulate(&opts, csv.as_deref(), plot.as_deref(), json)?;
            }
        }
        SipCommand::Region {
            hold,
            duty,
            period,
            plot,
            json,
        } => sip_region(&hold, &duty, &period, plot.as_deref(), json)?,
    }
    Ok(ExitCode::SUCCESS)
}

/// Writes a time series as CSV (`t_s,x_mm,angle_deg,u_v,w_v`).
pub(crate) fn write_trace_csv(path: &Path, trace: &Trace) -> anyhow::Result<()> {
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record(["t_s", "x_mm", "angle_deg", "u_v", "w_v"])?;
    for i in 0..trace.t_s.len() {
        w.write_record([
            format!("{:.4}", trace.t_s[i]),
            format!("{:.5}", trace.x_m[i] * 1e3),
            format!("{:.5}", trace.angle_rad[i].to_degrees()),
            format!("{:.5}", trace.u_v[i]),
            format!("{:.5}", trace.w_v[i]),
        ])?;
    }
    let bytes = w.into_inner().context("finishing CSV")?;
    write_atomic(path, &bytes)
}

fn sip_config(opts: &SipSimOpts, hold: Hold, period: f64) -> SipConfig {
    let mut cfg = SipConfig {
        hold,
        period_s: period,
        friction: match opts.friction {
            FrictionArg::Coulomb => FrictionModel::Coulomb,
            FrictionArg::Viscous => FrictionModel::ViscousAsPrinted,
            FrictionArg::None => FrictionModel::None,
        },
        segment_s: opts.segment,
        duties: opts.duties.clone(),
        applied_amplitude: opts.amplitude.into(),
        static_friction_ratio: opts.static_friction_ratio,
        stribeck_velocity_m_s: opts.stribeck_velocity,
        dead_zone_v: opts.dead_zone,
        ..SipConfig::default()
    };
    cfg.params.mu = opts.mu;
    cfg
}

fn sip_simulate(
    opts: &SipSimOpts,
    csv: Option<&Path>,
    plot: Option<&Path>,
    json: bool,
) -> anyhow::Result<()> {
    let defaults = SipConfig::default();
    let hold = opts.hold.map_or(defaults.hold, Hold::from);
    let cfg = sip_config(opts, hold, opts.period.unwrap_or(defaults.period_s));
    let run = sip::simulate(&cfg)?;
    if let Some(path) = csv {
        write_trace_csv(path, &run.trace)?;
    }
    if let Some(path) = plot {
        let title = format!(
            "SIP dual loop, {} delta = {} s (simulation)",
            hold.name().to_uppercase(),
            cfg.period_s
        );
        plot_run(path, &title, &run.trace, "pendulum angle")?;
    }
    emit(json, &SipRunSummary::new(&run, &cfg))
}

/// Fig. 3.14: the best SPSHI and FTSHI segments at δ = 0.3 s against the
/// inner-loop-only segment.
fn sip_plot_best(opts: &SipSimOpts, path: &Path) -> anyhow::Result<()> {
    let configs = [Hold::Spshi, Hold::Ftshi].map(|h| sip_config(opts, h, 0.3));
    let runs = sip::simulate_many(&configs)?;
    let seg_s = configs[0].segment_s;
    let mut cases = vec![ComparisonCase {
        label: "inner loop only".into(),
        trace: &runs[0].trace,
        t0_s: 0.0,
        t1_s: seg_s,
    }];
    for (cfg, run) in configs.iter().zip(&runs) {
        let Some((k, best)) = tables::best_segment(&run.segments) else {
            anyhow::bail!("the {} run has no outer-loop segment", cfg.hold);
        };
        cases.push(ComparisonCase {
            label: format!(
                "{} \u{3b4} = 0.3 s, p = {}",
                cfg.hold.name().to_ascii_uppercase(),
                best.duty.unwrap_or(f64::NAN)
            ),
            trace: &run.trace,
            t0_s: k as f64 * seg_s,
            t1_s: (k + 1) as f64 * seg_s,
        });
    }
    plot_comparison(
        path,
        "SIP: best dual-loop segments vs inner loop only (Fig. 3.14, simulation)",
        &cases,
    )?;
    Ok(())
}

fn sip_simulate_all(
    opts: &SipSimOpts,
    csv: Option<&Path>,
    plot: Option<&Path>,
    json: bool,
) -> anyhow::Result<()> {
    let configs = TABLE_3_2_CASES.map(|(h, p)| SipConfig {
        trace_decimation: 0,
        ..sip_config(opts, h, p)
    });
    let runs = sip::simulate_many(&configs)?;
    if let Some(path) = csv {
        let mut w = csv::Writer::from_writer(Vec::new());
        w.write_record([
            "hold",
            "period_s",
            "segment",
            "duty",
            "x_abs_avg_mm",
            "u_abs_avg_v",
            "w_abs_avg_v",
        ])?;
        for (cfg, run) in configs.iter().zip(&runs) {
            for s in &run.segments {
                w.write_record([
                    cfg.hold.name().to_string(),
                    cfg.period_s.to_string(),
                    s.label.clone(),
                    s.duty.map_or(String::new(), |d| d.to_string()),
                    format!("{:.4}", s.x_abs_avg_mm),
                    format!("{:.4}", s.u_abs_avg_v),
                    format!("{:.4}", s.w_abs_avg_v),
                ])?;
            }
        }
        write_atomic(path, &w.into_inner().context("finishing CSV")?)?;
    }
    if let Some(path) = plot {
        let trend: Vec<TrendCase<'_>> = configs
            .iter()
            .zip(&runs)
            .map(|(c, r)| TrendCase {
                label: format!("{} delta = {} s", c.hold.name().to_uppercase(), c.period_s),
                segments: &r.segments,
            })
            .collect();
        plot_duty_trend(
            path,
            "SIP dual loop: trends of Table 3.2 (simulation)",
            &trend,
        )?;
    }
    emit(json, &SipCases::new(&configs, &runs))
}

fn sip_region(
    holds: &[OuterHold],
    duty: &str,
    period: &str,
    plot: Option<&Path>,
    json: bool,
) -> anyhow::Result<()> {
    let (duty, period) = (Grid::parse(duty)?, Grid::parse(period)?);
    let holds: Vec<Hold> = if holds.is_empty() {
        vec![Hold::Btshi, Hold::Spshi, Hold::Ftshi]
    } else {
        holds.iter().map(|h| (*h).into()).collect()
    };
    let d = sip::design(&SipParams::default(), sip::INNER_Q_DIAG, sip::INNER_R)?;
    let regions = holds
        .iter()
        .map(|h| sip::region(&d, *h, duty, period))
        .collect::<Result<Vec<_>, _>>()?;
    if let Some(path) = plot {
        let both: Vec<Region> = regions.iter().map(|r| r.both.clone()).collect();
        plot_regions(
            path,
            &both,
            "SIP p-delta feasible regions, both outputs (Fig. 3.6)",
        )?;
    }
    let reports: Vec<SipRegionReport<'_>> = regions.iter().map(SipRegionReport::from).collect();
    match (json, reports.as_slice()) {
        (true, [one]) => print_json(one),
        (true, _) => print_json(&Regions { regions: reports }),
        (false, _) => {
            for r in &reports {
                emit(false, r)?;
            }
            Ok(())
        }
    }
}
