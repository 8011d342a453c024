//! `orchard sip ...` and `orchard segway ...`: the pendulum and mini-Segway dual-loop
//! experiments of the study's chapters 3-4.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, bail};
use clap::{Subcommand, ValueEnum};
use orchard_controls::hold::{Amplitude, Hold};
use orchard_controls::nalgebra::DMatrix;
use orchard_controls::num_complex::Complex64;
use orchard_controls::plot::{plot_labelled_regions, plot_regions};
use orchard_controls::region::{Grid, Region, RegionConfig, feasible_region};
use orchard_controls::sim::pendulum::{FrictionModel, SipParams};
use orchard_controls::sim::plots::{
    ComparisonCase, TrendCase, plot_comparison, plot_duty_trend, plot_run, plot_tune,
};
use orchard_controls::sim::segway::{SegwayModel, SegwayParams};
use orchard_controls::sim::segway_experiment::{
    self as ms, G_RC_SWEEP, G_RD_SWEEP, SegwayConfig, TuneCell,
};
use orchard_controls::sim::sip::{self, SipConfig, SipRun};
use orchard_controls::sim::{Segment, Trace};
use serde_json::{Value, json};

use super::util::{print_json, progress_bar, write_atomic};

/// Arguments of `orchard sip`.
#[derive(clap::Args)]
pub struct SipArgs {
    #[command(subcommand)]
    command: SipCommand,
}

/// Arguments of `orchard segway`.
#[derive(clap::Args)]
pub struct SegwayArgs {
    #[command(subcommand)]
    command: SegwayCommand,
}

#[derive(Clone, Copy, ValueEnum, PartialEq, Eq)]
enum OuterHold {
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
enum AmplitudeArg {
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
enum ModelArg {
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
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
    /// The 300 s protocol: 50 s inner loop only, then 50 s at p = 0.2 .. 1.0.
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
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
    /// Feasible p-delta regions of the stabilised SIP for both outputs (Fig. 3.6).
    Region {
        /// Holds to evaluate (default: all three switched holds).
        #[arg(long, value_enum, value_delimiter = ',')]
        hold: Vec<OuterHold>,
        /// Duty grid LO:HI:N.
        #[arg(long, default_value = "0.01:1:100")]
        duty: String,
        /// Period grid LO:HI:N (s).
        #[arg(long, default_value = "0.01:1:100")]
        period: String,
        /// Draw the overlaid regions (both outputs) (.png or .svg).
        #[arg(long)]
        plot: Option<PathBuf>,
        /// Print JSON.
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
}

#[derive(Subcommand)]
enum SegwayCommand {
    /// Inner LQR_c (Q_ci, R_c = G_Rc I) and the outer SPSHI-DLQR (Q_di, R_d = G_Rd I).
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
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
    /// Protocol run: inner loop only, then one segment per G_Rd (Fig. 4.19, Table 4.4).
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
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
    /// The G_Rc x G_Rd sweep in parallel (Tables 4.2-4.4, Figs. 4.16, 4.21).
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
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
    /// SPSHI feasible regions of the stabilised Segway's cart path (Figs. 4.7, 4.17).
    Region {
        /// Inner weight gains, one region each.
        #[arg(long, value_delimiter = ',', default_values_t = vec![0.8, 0.9, 1.0], allow_hyphen_values = true)]
        gain_rc: Vec<f64>,
        /// Duty grid LO:HI:N.
        #[arg(long, default_value = "0.01:1:100")]
        duty: String,
        /// Period grid LO:HI:N (s).
        #[arg(long, default_value = "0.01:1:100")]
        period: String,
        /// Draw the regions (.png or .svg).
        #[arg(long)]
        plot: Option<PathBuf>,
        /// Print JSON.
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

/// Runs `orchard sip`.
pub fn run_sip(args: SipArgs) -> anyhow::Result<ExitCode> {
    match args.command {
        SipCommand::Design {
            hold,
            period,
            duty,
            json,
        } => sip_design(hold.into(), period, duty, json),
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
                sip_simulate_all(&opts, csv.as_deref(), plot.as_deref(), json)
            } else {
                sip_simulate(&opts, csv.as_deref(), plot.as_deref(), json)
            }
        }
        SipCommand::Region {
            hold,
            duty,
            period,
            plot,
            json,
        } => sip_region(&hold, &duty, &period, plot.as_deref(), json),
    }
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
        } => segway_design(gain_rc, gain_rd, period, duty, model.into(), json),
        SegwayCommand::Simulate {
            gain_rc,
            gain_rd,
            opts,
            csv,
            plot,
            json,
        } => segway_simulate(
            gain_rc,
            gain_rd,
            &opts,
            csv.as_deref(),
            plot.as_deref(),
            json,
        ),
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
            )
        }
        SegwayCommand::Region {
            gain_rc,
            duty,
            period,
            plot,
            json,
        } => segway_region(&gain_rc, &duty, &period, plot.as_deref(), json),
    }
}

// ---------------------------------------------------------------- helpers

fn rows(m: &DMatrix<f64>) -> Vec<Vec<f64>> {
    (0..m.nrows())
        .map(|r| m.row(r).iter().copied().collect())
        .collect()
}

fn complex_list(z: &[Complex64]) -> Vec<[f64; 2]> {
    z.iter().map(|c| [c.re, c.im]).collect()
}

fn check_positive(name: &str, v: f64) -> anyhow::Result<()> {
    if !(v.is_finite() && v > 0.0) {
        bail!("{name} must be a positive number, got {v}");
    }
    Ok(())
}

fn parse_grid(flag: &str, spec: &str) -> anyhow::Result<Grid> {
    let parts: Vec<&str> = spec.split(':').collect();
    let [lo, hi, n] = parts.as_slice() else {
        bail!("--{flag} must be LO:HI:N, got {spec:?}");
    };
    let lo: f64 = lo
        .trim()
        .parse()
        .with_context(|| format!("--{flag} LO in {spec:?}"))?;
    let hi: f64 = hi
        .trim()
        .parse()
        .with_context(|| format!("--{flag} HI in {spec:?}"))?;
    let n: usize = n
        .trim()
        .parse()
        .with_context(|| format!("--{flag} N in {spec:?}"))?;
    if !(lo.is_finite() && hi.is_finite() && lo > 0.0 && hi >= lo && (1..=2000).contains(&n)) {
        bail!("--{flag} needs 0 < LO <= HI and 1 <= N <= 2000, got {spec:?}");
    }
    Ok(Grid::new(lo, hi, n))
}

fn write_trace_csv(path: &Path, trace: &Trace) -> anyhow::Result<()> {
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

fn print_segments(title: &str, segments: &[Segment], best: f64) {
    println!("{title}");
    println!(
        "  {:<16} {:>6} {:>12} {:>10} {:>10} {:>11}",
        "segment", "p", "|x|avg mm", "|u|avg V", "|w|avg V", "|angle| deg"
    );
    for s in segments {
        let p = s.duty.map_or("-".to_string(), |d| format!("{d}"));
        println!(
            "  {:<16} {:>6} {:>12.3} {:>10.3} {:>10.4} {:>11.3}",
            s.label, p, s.x_abs_avg_mm, s.u_abs_avg_v, s.w_abs_avg_v, s.angle_abs_avg_deg
        );
    }
    println!("  best reduction of |x|avg vs inner loop: {best:.2} %");
}

fn segments_json(segments: &[Segment]) -> Value {
    let list: Vec<Value> = segments
        .iter()
        .map(|s| {
            let mut v = json!({
                "label": s.label,
                "duty": s.duty,
                "x_abs_avg_mm": finite_or_null(s.x_abs_avg_mm),
                "u_abs_avg_v": s.u_abs_avg_v,
                "w_abs_avg_v": s.w_abs_avg_v,
                "angle_abs_avg_deg": s.angle_abs_avg_deg,
            });
            if let Some(g) = s.gain_rd {
                v["gain_rd"] = json!(g);
            }
            v
        })
        .collect();
    Value::Array(list)
}

fn finite_or_null(v: f64) -> Value {
    if v.is_finite() { json!(v) } else { Value::Null }
}

// ---------------------------------------------------------------- sip

fn sip_design(hold: Hold, period: f64, duty: f64, json: bool) -> anyhow::Result<ExitCode> {
    let params = SipParams::default();
    let d = sip::design(&params, sip::INNER_Q_DIAG, sip::INNER_R)?;
    let kd = sip::outer_design(&d, hold, period, duty, sip::OUTER_Q_DIAG, sip::OUTER_R)?;
    let (af, bf) = params.linearise(orchard_controls::sim::pendulum::InputModel::Force);
    if json {
        print_json(&json!({
            "A": rows(&d.a),
            "B": rows(&d.b),
            "K": rows(&d.inner.gain),
            "closed_loop_poles": complex_list(&d.inner.closed_loop_poles),
            "input": "voltage",
            "state": ["x_c", "alpha", "xdot_c", "alphadot"],
            "sign_convention": "u = -K x (the thesis prints -K)",
            "closed_loop_A": rows(&d.closed_loop.a),
            "bandwidth_hz": {"cart": d.bandwidths_hz()[0], "angle": d.bandwidths_hz()[1]},
            "force_input_model": {"A": rows(&af), "B": rows(&bf)},
            "outer": {
                "hold": hold.name(), "period_s": period, "duty": duty,
                "Kd": rows(&kd.gain),
                "closed_loop_poles": complex_list(&kd.closed_loop_poles),
            },
        }))?;
    } else {
        println!("SIP inner loop (voltage input, u = -K x)");
        println!(
            "  K = {:?}",
            d.inner
                .gain
                .row(0)
                .iter()
                .map(|v| round(*v, 3))
                .collect::<Vec<_>>()
        );
        println!(
            "  closed-loop poles: {}",
            fmt_poles(&d.inner.closed_loop_poles)
        );
        println!("outer DLQR, {} delta = {period} s, p = {duty}", hold.name());
        println!(
            "  Kd = {:?}",
            kd.gain
                .row(0)
                .iter()
                .map(|v| round(*v, 3))
                .collect::<Vec<_>>()
        );
        println!("  closed-loop poles: {}", fmt_poles(&kd.closed_loop_poles));
    }
    Ok(ExitCode::SUCCESS)
}

fn round(v: f64, digits: i32) -> f64 {
    let s = 10f64.powi(digits);
    (v * s).round() / s
}

fn fmt_poles(p: &[Complex64]) -> String {
    p.iter()
        .map(|z| {
            if z.im.abs() < 1e-12 {
                format!("{:.4}", z.re)
            } else {
                format!("{:.4}{:+.4}i", z.re, z.im)
            }
        })
        .collect::<Vec<_>>()
        .join(", ")
}

fn sip_config(opts: &SipSimOpts, hold: Hold, period: f64) -> anyhow::Result<SipConfig> {
    check_positive("--segment", opts.segment)?;
    if !(opts.mu.is_finite() && opts.mu >= 0.0) {
        bail!("--mu must be a non-negative number, got {}", opts.mu);
    }
    let friction = match opts.friction {
        FrictionArg::Coulomb => FrictionModel::Coulomb,
        FrictionArg::Viscous => FrictionModel::ViscousAsPrinted,
        FrictionArg::None => FrictionModel::None,
    };
    let mut cfg = SipConfig {
        hold,
        period_s: period,
        friction,
        segment_s: opts.segment,
        duties: opts.duties.clone(),
        applied_amplitude: opts.amplitude.into(),
        ..SipConfig::default()
    };
    cfg.params.mu = opts.mu;
    Ok(cfg)
}

fn sip_summary(run: &SipRun, cfg: &SipConfig) -> Value {
    json!({
        "segments": segments_json(&run.segments),
        "best_reduction_pct": run.best_reduction_pct,
        "hold": cfg.hold.name(),
        "period_s": cfg.period_s,
        "mu": cfg.params.mu,
        "stayed_upright": run.stayed_upright,
        "inner_gain": run.inner_gain,
        "outer_gains": run.outer_gains,
    })
}

fn sip_simulate(
    opts: &SipSimOpts,
    csv: Option<&Path>,
    plot: Option<&Path>,
    json: bool,
) -> anyhow::Result<ExitCode> {
    let hold = opts.hold.unwrap_or(OuterHold::Spshi).into();
    let period = opts.period.unwrap_or(0.3);
    let cfg = sip_config(opts, hold, period)?;
    let run = sip::simulate(&cfg)?;
    if let Some(path) = csv {
        write_trace_csv(path, &run.trace)?;
    }
    if let Some(path) = plot {
        let title = format!(
            "SIP dual loop, {} delta = {period} s (simulation)",
            hold.name().to_uppercase()
        );
        plot_run(path, &title, &run.trace, "pendulum angle")?;
    }
    if json {
        print_json(&sip_summary(&run, &cfg))?;
    } else {
        let title = format!(
            "SIP 300 s protocol, {} delta = {period} s, mu = {}",
            hold.name(),
            cfg.params.mu
        );
        print_segments(&title, &run.segments, run.best_reduction_pct);
        if !run.stayed_upright {
            println!("  the pendulum fell");
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// Fig. 3.14: the best SPSHI and FTSHI segments at δ = 0.3 s (lowest |x|avg of each
/// run) against the inner-loop-only segment.
fn sip_plot_best(opts: &SipSimOpts, path: &Path) -> anyhow::Result<()> {
    let configs = [Hold::Spshi, Hold::Ftshi]
        .iter()
        .map(|&h| sip_config(opts, h, 0.3))
        .collect::<anyhow::Result<Vec<_>>>()?;
    let runs = sip::simulate_many(&configs)?;
    let seg_s = configs[0].segment_s;
    let mut cases = vec![ComparisonCase {
        label: "inner loop only".into(),
        trace: &runs[0].trace,
        t0_s: 0.0,
        t1_s: seg_s,
    }];
    for (cfg, run) in configs.iter().zip(&runs) {
        let Some((k, best)) = run
            .segments
            .iter()
            .enumerate()
            .skip(1)
            .min_by(|a, b| a.1.x_abs_avg_mm.total_cmp(&b.1.x_abs_avg_mm))
        else {
            bail!("the {} run has no outer-loop segment", cfg.hold);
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
) -> anyhow::Result<ExitCode> {
    let cases = [
        (Hold::Spshi, 0.3),
        (Hold::Spshi, 0.4),
        (Hold::Ftshi, 0.3),
        (Hold::Ftshi, 0.4),
    ];
    let configs = cases
        .iter()
        .map(|&(h, p)| {
            let mut c = sip_config(opts, h, p)?;
            c.trace_decimation = 0;
            Ok(c)
        })
        .collect::<anyhow::Result<Vec<_>>>()?;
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
    if json {
        let list: Vec<Value> = configs
            .iter()
            .zip(&runs)
            .map(|(c, r)| sip_summary(r, c))
            .collect();
        let best = runs
            .iter()
            .map(|r| r.best_reduction_pct)
            .fold(f64::NEG_INFINITY, f64::max);
        print_json(&json!({"cases": list, "best_reduction_pct": best}))?;
    } else {
        for (c, r) in configs.iter().zip(&runs) {
            let title = format!("{} delta = {} s", c.hold.name(), c.period_s);
            print_segments(&title, &r.segments, r.best_reduction_pct);
        }
    }
    Ok(ExitCode::SUCCESS)
}

fn region_json(r: &Region) -> Value {
    json!({
        "hold": r.hold.name(),
        "duty": r.duty,
        "period": r.period,
        "feasible": r.feasible,
        "smallest_period_by_duty": r.smallest_period_by_duty,
        "largest_duty_by_period": r.largest_duty_by_period,
    })
}

fn sip_region(
    holds: &[OuterHold],
    duty: &str,
    period: &str,
    plot: Option<&Path>,
    json: bool,
) -> anyhow::Result<ExitCode> {
    let duty = parse_grid("duty", duty)?;
    let period = parse_grid("period", period)?;
    if duty.hi > 1.0 {
        bail!("--duty values must lie in (0, 1]");
    }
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
    if json {
        let list: Vec<Value> = regions
            .iter()
            .map(|r| {
                let mut v = region_json(&r.both);
                v["cart"] = region_json(&r.cart);
                v["angle"] = region_json(&r.angle);
                v
            })
            .collect();
        if list.len() == 1 {
            print_json(&list[0])?;
        } else {
            print_json(&json!({"regions": list}))?;
        }
    } else {
        for r in &regions {
            let min = |v: &[Option<f64>]| v.iter().flatten().fold(f64::INFINITY, |a, b| a.min(*b));
            println!(
                "{}: smallest feasible period {:.4} s (cart {:.4}, angle {:.4}); at p = 1: {}",
                r.both.hold.name(),
                min(&r.both.smallest_period_by_duty),
                min(&r.cart.smallest_period_by_duty),
                min(&r.angle.smallest_period_by_duty),
                r.both
                    .smallest_period_by_duty
                    .last()
                    .copied()
                    .flatten()
                    .map_or("none".into(), |v| format!("{v:.4} s")),
            );
        }
    }
    Ok(ExitCode::SUCCESS)
}

// ---------------------------------------------------------------- segway

fn segway_design(
    g_rc: f64,
    g_rd: f64,
    period: f64,
    duty: f64,
    model: SegwayModel,
    json: bool,
) -> anyhow::Result<ExitCode> {
    check_positive("--gain-rc", g_rc)?;
    check_positive("--gain-rd", g_rd)?;
    let d = ms::design(&SegwayParams::default(), model, g_rc)?;
    let kd = ms::outer_design(&d, Hold::Spshi, period, duty, g_rd)?;
    if json {
        print_json(&json!({
            "A": rows(&d.a),
            "B": rows(&d.b),
            "K": rows(&d.inner.gain),
            "closed_loop_poles": complex_list(&d.inner.closed_loop_poles),
            "state": ["x", "xdot", "theta", "thetadot", "phi", "phidot"],
            "gain_rc": g_rc,
            "bandwidth_hz": {"cart": d.bandwidths_hz()[0], "pitch": d.bandwidths_hz()[1]},
            "outer": {
                "hold": "spshi", "period_s": period, "duty": duty, "gain_rd": g_rd,
                "Kd": rows(&kd.gain),
                "closed_loop_poles": complex_list(&kd.closed_loop_poles),
            },
        }))?;
    } else {
        println!("mini Segway LQR_c, G_Rc = {g_rc} (v = -K x)");
        for r in 0..2 {
            println!(
                "  K[{r}] = {:?}",
                d.inner
                    .gain
                    .row(r)
                    .iter()
                    .map(|v| round(*v, 3))
                    .collect::<Vec<_>>()
            );
        }
        println!(
            "  closed-loop poles: {}",
            fmt_poles(&d.inner.closed_loop_poles)
        );
        println!("LQR_d, SPSHI delta = {period} s, p = {duty}, G_Rd = {g_rd}");
        for r in 0..2 {
            println!(
                "  Kd[{r}] = {:?}",
                kd.gain
                    .row(r)
                    .iter()
                    .map(|v| round(*v, 3))
                    .collect::<Vec<_>>()
            );
        }
    }
    Ok(ExitCode::SUCCESS)
}

fn segway_config(opts: &SegwaySimOpts, g_rc: f64, g_rd: Vec<f64>) -> anyhow::Result<SegwayConfig> {
    check_positive("--segment", opts.segment)?;
    check_positive("--gain-rc", g_rc)?;
    for g in &g_rd {
        check_positive("--gain-rd", *g)?;
    }
    if !(opts.coulomb.is_finite() && opts.coulomb >= 0.0) {
        bail!(
            "--coulomb must be a non-negative torque, got {}",
            opts.coulomb
        );
    }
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
    Ok(cfg)
}

fn segway_simulate(
    g_rc: f64,
    g_rd: Vec<f64>,
    opts: &SegwaySimOpts,
    csv: Option<&Path>,
    plot: Option<&Path>,
    json: bool,
) -> anyhow::Result<ExitCode> {
    let cfg = segway_config(opts, g_rc, g_rd)?;
    let run = ms::simulate(&cfg)?;
    if let Some(path) = csv {
        write_trace_csv(path, &run.trace)?;
    }
    if let Some(path) = plot {
        let title =
            format!("mini Segway, G_Rc = {g_rc}, SPSHI delta = 0.2 s, p = 0.2 (simulation)");
        plot_run(path, &title, &run.trace, "body pitch")?;
    }
    if json {
        print_json(&json!({
            "segments": segments_json(&run.segments),
            "best_reduction_pct": run.best_reduction_pct,
            "gain_rc": g_rc,
            "stable": run.stable,
            "inner_gain": run.inner_gain,
        }))?;
    } else {
        print_segments(
            &format!("mini Segway, G_Rc = {g_rc}"),
            &run.segments,
            run.best_reduction_pct,
        );
        if !run.stable {
            println!("  the robot fell or ran away");
        }
    }
    Ok(ExitCode::SUCCESS)
}

fn segway_tune(
    g_rc: &[f64],
    g_rd: &[f64],
    opts: &SegwaySimOpts,
    csv: Option<&Path>,
    plot: Option<&Path>,
    json: bool,
) -> anyhow::Result<ExitCode> {
    if g_rc.is_empty() {
        bail!("--gain-rc needs at least one value");
    }
    let cfg = segway_config(opts, g_rc[0], g_rd.to_vec())?;
    let total = (g_rc.len() * (1 + g_rd.len())) as u64;
    let pb = progress_bar(total, "segway tune");
    let cells = ms::tune(&cfg, g_rc, g_rd, &|| pb.inc(1))?;
    pb.finish_and_clear();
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
        for c in &cells {
            w.write_record([
                c.g_rc.to_string(),
                c.g_rd.map_or(String::new(), |g| g.to_string()),
                c.stable.to_string(),
                format!("{:.4}", c.segment.x_abs_avg_mm),
                format!("{:.4}", c.segment.angle_abs_avg_deg),
                format!("{:.4}", c.segment.u_abs_avg_v),
                format!("{:.4}", c.segment.w_abs_avg_v),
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
    let table = tune_table(g_rc, &cells);
    if json {
        print_json(&json!({"cells": cells_json(&cells), "by_gain_rc": table}))?;
    } else {
        println!(
            "mini Segway tuning, {} cells of {} s",
            cells.len(),
            opts.segment
        );
        println!(
            "  {:>6} {:>6} {:>7} {:>12} {:>12} {:>10} {:>10}",
            "G_Rc", "G_Rd", "stable", "|x|avg mm", "|theta| deg", "|u|avg V", "|w|avg V"
        );
        for c in &cells {
            println!(
                "  {:>6} {:>6} {:>7} {:>12.3} {:>12.3} {:>10.3} {:>10.4}",
                c.g_rc,
                c.g_rd.map_or("-".into(), |g| g.to_string()),
                c.stable,
                c.segment.x_abs_avg_mm,
                c.segment.angle_abs_avg_deg,
                c.segment.u_abs_avg_v,
                c.segment.w_abs_avg_v
            );
        }
        for row in table.iter().filter(|_| !g_rd.is_empty()) {
            match (
                row["best_reduction_pct"].as_f64(),
                row["best_gain_rd"].as_f64(),
            ) {
                (Some(r), Some(g)) => println!(
                    "  G_Rc = {}: best reduction {r:.1} % at G_Rd = {g}",
                    row["gain_rc"]
                ),
                _ => println!("  G_Rc = {}: no stable outer-loop cell", row["gain_rc"]),
            }
        }
    }
    Ok(ExitCode::SUCCESS)
}

fn cells_json(cells: &[TuneCell]) -> Value {
    Value::Array(
        cells
            .iter()
            .map(|c| {
                json!({
                    "gain_rc": c.g_rc,
                    "gain_rd": c.g_rd,
                    "stable": c.stable,
                    "x_abs_avg_mm": finite_or_null(c.segment.x_abs_avg_mm),
                    "theta_abs_avg_deg": c.segment.angle_abs_avg_deg,
                    "u_abs_avg_v": c.segment.u_abs_avg_v,
                    "w_abs_avg_v": c.segment.w_abs_avg_v,
                })
            })
            .collect(),
    )
}

/// Per G_Rc: the inner-only |x|avg, the best G_Rd and its reduction (Table 4.3's summary).
fn tune_table(g_rc: &[f64], cells: &[TuneCell]) -> Vec<Value> {
    g_rc.iter()
        .map(|g| {
            let inner = cells
                .iter()
                .find(|c| c.g_rc == *g && c.g_rd.is_none())
                .map(|c| c.segment.x_abs_avg_mm);
            let best = cells
                .iter()
                .filter(|c| c.g_rc == *g && c.g_rd.is_some() && c.stable)
                .min_by(|a, b| a.segment.x_abs_avg_mm.total_cmp(&b.segment.x_abs_avg_mm));
            let reduction = match (inner, best) {
                (Some(i), Some(b)) if i.is_finite() && i > 0.0 => {
                    Some(100.0 * (1.0 - b.segment.x_abs_avg_mm / i))
                }
                _ => None,
            };
            json!({
                "gain_rc": g,
                "inner_x_abs_avg_mm": inner.and_then(|v| v.is_finite().then_some(v)),
                "best_gain_rd": best.and_then(|b| b.g_rd),
                "best_reduction_pct": reduction,
            })
        })
        .collect()
}

fn segway_region(
    g_rc: &[f64],
    duty: &str,
    period: &str,
    plot: Option<&Path>,
    json: bool,
) -> anyhow::Result<ExitCode> {
    let duty = parse_grid("duty", duty)?;
    let period = parse_grid("period", period)?;
    if duty.hi > 1.0 {
        bail!("--duty values must lie in (0, 1]");
    }
    for g in g_rc {
        check_positive("--gain-rc", *g)?;
    }
    let regions = g_rc
        .iter()
        .map(|g| -> anyhow::Result<Region> {
            let d = ms::design(&SegwayParams::default(), SegwayModel::Printed, *g)?;
            let sys = ms::cart_path(&d)?;
            Ok(feasible_region(
                &sys,
                &RegionConfig::new(Hold::Spshi, duty, period),
            )?)
        })
        .collect::<anyhow::Result<Vec<_>>>()?;
    if let Some(path) = plot {
        let labels: Vec<String> = g_rc.iter().map(|g| format!("G_Rc = {g}")).collect();
        plot_labelled_regions(
            path,
            &regions,
            &labels,
            "mini Segway SPSHI feasible regions, cart displacement (Figs. 4.7, 4.17)",
        )?;
    }
    let min = |r: &Region| {
        r.smallest_period_by_duty
            .iter()
            .flatten()
            .fold(f64::INFINITY, |a, b| a.min(*b))
    };
    if json {
        let list: Vec<Value> = g_rc
            .iter()
            .zip(&regions)
            .map(|(g, r)| {
                let mut v = region_json(r);
                v["gain_rc"] = json!(g);
                v["smallest_feasible_period_s"] = finite_or_null(min(r));
                v
            })
            .collect();
        print_json(&json!({"regions": list}))?;
    } else {
        for (g, r) in g_rc.iter().zip(&regions) {
            println!(
                "G_Rc = {g}: smallest feasible period {:.4} s; ZOH (p = 1): {}",
                min(r),
                r.smallest_period_by_duty
                    .last()
                    .copied()
                    .flatten()
                    .map_or("none".into(), |v| format!("{v:.4} s"))
            );
        }
    }
    Ok(ExitCode::SUCCESS)
}
