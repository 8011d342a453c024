//! Plots of gimbal runs with plotters: time series, spectra, Bode plots,
//! step responses and tracking. The file extension picks the backend
//! (`.png` bitmap or `.svg`).

use std::f64::consts::PI;
use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::Error;
use crate::config::{AXIS_NAMES, GimbalConfig};
use crate::linear::AxisModel;
use crate::metrics::Recording;
use crate::track::{FrameTrackReport, TrackReport};

type DrawResult = Result<(), Box<dyn std::error::Error>>;

const COLORS: [RGBColor; 4] = [
    RGBColor(200, 30, 30),
    RGBColor(30, 120, 30),
    RGBColor(30, 60, 200),
    RGBColor(160, 100, 0),
];

fn plot_err(path: &Path, e: impl std::fmt::Display) -> Error {
    Error::GimbalPlot {
        file: path.display().to_string(),
        message: e.to_string(),
    }
}

/// Runs `draw` on a PNG or SVG drawing area chosen by the extension of `path`.
macro_rules! with_backend {
    ($path:expr, $size:expr, $draw:ident $(, $arg:expr)*) => {{
        let path: &Path = $path;
        let r: DrawResult = match path.extension().and_then(|e| e.to_str()) {
            Some("svg") => {
                let root = SVGBackend::new(path, $size).into_drawing_area();
                $draw(&root $(, $arg)*).and_then(|_| root.present().map_err(|e| e.into()))
            }
            _ => {
                let root = BitMapBackend::new(path, $size).into_drawing_area();
                $draw(&root $(, $arg)*).and_then(|_| root.present().map_err(|e| e.into()))
            }
        };
        r.map_err(|e| plot_err(path, e))
    }};
}

fn range(vals: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = vals.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
        if v.is_finite() {
            (lo.min(v), hi.max(v))
        } else {
            (lo, hi)
        }
    });
    if !lo.is_finite() || !hi.is_finite() {
        return (-1.0, 1.0);
    }
    let pad = ((hi - lo) * 0.05).max(1e-9);
    (lo - pad, hi + pad)
}

fn series_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    title: &str,
    y_label: &str,
    t: &[f64],
    ys: &[Vec<f64>],
    names: &[&str],
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let (x0, x1) = range(t.iter().copied());
    let (y0, y1) = range(ys.iter().flat_map(|v| v.iter().copied()));
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 20))
        .margin(10)
        .x_label_area_size(35)
        .y_label_area_size(70)
        .build_cartesian_2d(x0..x1, y0..y1)?;
    chart
        .configure_mesh()
        .x_desc("time (s)")
        .y_desc(y_label)
        .draw()?;
    for (k, y) in ys.iter().enumerate() {
        let c = COLORS[k % COLORS.len()];
        chart
            .draw_series(LineSeries::new(t.iter().copied().zip(y.iter().copied()), c))?
            .label(names[k])
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()?;
    Ok(())
}

fn draw_time_series<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    rec: &Recording,
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let panels = root.split_evenly((3, 1));
    // One Vec per axis (AXIS_NAMES order) of a recorded per-sample [f64; 3] series.
    let axes = |v: &[[f64; 3]]| [0, 1, 2].map(|i| v.iter().map(|s| s[i]).collect::<Vec<f64>>());
    series_panel(
        &panels[0],
        "Camera pointing error under the flight profile",
        "error (deg)",
        &rec.t,
        &axes(&rec.error_deg),
        &AXIS_NAMES,
    )?;
    series_panel(
        &panels[1],
        "Drone (base) attitude",
        "angle (deg)",
        &rec.t,
        &axes(&rec.base_deg),
        &AXIS_NAMES,
    )?;
    series_panel(
        &panels[2],
        "Motor torque commands",
        "torque (N m)",
        &rec.t,
        &axes(&rec.torque_nm),
        &AXIS_NAMES,
    )?;
    Ok(())
}

/// Time series of a flight recording: pointing error, base attitude, torques.
///
/// # Errors
/// [`Error::GimbalPlot`] when drawing or writing fails.
pub fn time_series(rec: &Recording, path: &Path) -> Result<(), Error> {
    with_backend!(path, (1200, 1000), draw_time_series, rec)
}

/// Welch amplitude spectral density of `x` (sample rate `fs`) at `freqs`,
/// with 1 s Hann segments and 50 % overlap; single-bin DFTs keep this free
/// of an FFT dependency (plots only, not in the simulation loop).
pub fn spectrum(x: &[f64], fs: f64, freqs: &[f64]) -> Vec<f64> {
    let seg = (fs as usize).min(x.len()).max(16);
    let hop = seg / 2;
    let win: Vec<f64> = (0..seg)
        .map(|k| 0.5 - 0.5 * (2.0 * PI * k as f64 / seg as f64).cos())
        .collect();
    let wss: f64 = win.iter().map(|w| w * w).sum();
    let mut out = vec![0.0; freqs.len()];
    let mut n_seg = 0;
    let mut start = 0;
    while start + seg <= x.len() {
        let mean = x[start..start + seg].iter().sum::<f64>() / seg as f64;
        for (j, &f) in freqs.iter().enumerate() {
            let (mut re, mut im) = (0.0, 0.0);
            let w = 2.0 * PI * f / fs;
            for k in 0..seg {
                let v = (x[start + k] - mean) * win[k];
                let (s, c) = (w * k as f64).sin_cos();
                re += v * c;
                im -= v * s;
            }
            out[j] += (re * re + im * im) / (wss * fs) * 2.0;
        }
        n_seg += 1;
        start += hop;
    }
    out.iter()
        .map(|p| (p / n_seg.max(1) as f64).sqrt())
        .collect()
}

fn draw_spectra<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, rec: &Recording) -> DrawResult
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let fs = rec.rate_hz;
    let f_max = (0.45 * fs).min(500.0);
    let freqs: Vec<f64> = (0..240)
        .map(|k| (1f64.ln() + (f_max.ln()) * k as f64 / 239.0).exp())
        .collect();
    let panels = root.split_evenly((1, 2));
    for (p, axis) in [(0usize, 0usize), (1, 1)] {
        let base: Vec<f64> = rec.base_rate_deg_s.iter().map(|s| s[axis]).collect();
        let cam: Vec<f64> = rec.cam_rate_deg_s.iter().map(|s| s[axis]).collect();
        let sb = spectrum(&base, fs, &freqs);
        let sc = spectrum(&cam, fs, &freqs);
        let floor = 1e-6;
        let lo = sb
            .iter()
            .chain(sc.iter())
            .fold(f64::INFINITY, |a, &b| a.min(b.max(floor)));
        let hi = sb.iter().chain(sc.iter()).fold(0.0f64, |a, &b| a.max(b));
        let mut chart = ChartBuilder::on(&panels[p])
            .caption(
                format!("{} rate spectrum", AXIS_NAMES[axis]),
                ("sans-serif", 20),
            )
            .margin(10)
            .x_label_area_size(35)
            .y_label_area_size(70)
            .build_cartesian_2d((1.0..f_max).log_scale(), (lo * 0.5..hi * 2.0).log_scale())?;
        chart
            .configure_mesh()
            .x_desc("frequency (Hz)")
            .y_desc("ASD (deg/s/sqrt(Hz))")
            .draw()?;
        for (k, (name, s)) in [("gimbal base (after dampers)", &sb), ("camera", &sc)]
            .iter()
            .enumerate()
        {
            let c = COLORS[k];
            chart
                .draw_series(LineSeries::new(
                    freqs.iter().copied().zip(s.iter().map(|v| v.max(floor))),
                    c,
                ))?
                .label(*name)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c));
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()?;
    }
    Ok(())
}

/// Rate spectra of the base and the camera (roll and pitch).
///
/// # Errors
/// [`Error::GimbalPlot`] when drawing or writing fails.
pub fn spectra(rec: &Recording, path: &Path) -> Result<(), Error> {
    with_backend!(path, (1400, 600), draw_spectra, rec)
}

/// One Bode curve set: a label and a config.
pub type BodeCase<'a> = (&'a str, &'a GimbalConfig);

fn draw_bode<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    cases: &[BodeCase<'_>],
    axis: usize,
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let panels = root.split_evenly((2, 1));
    let models: Vec<(&str, AxisModel)> = cases
        .iter()
        .map(|(n, c)| (*n, AxisModel::new(c, axis)))
        .collect();
    let grid = models[0].1.grid();
    let (f0, f1) = (grid[0], grid[grid.len() - 1]);
    let mags: Vec<Vec<f64>> = models
        .iter()
        .map(|(_, m)| {
            grid.iter()
                .map(|&f| 20.0 * m.loop_tf(f).norm().max(1e-12).log10())
                .collect()
        })
        .collect();
    let phases: Vec<Vec<f64>> = models
        .iter()
        .map(|(_, m)| {
            let mut out = Vec::with_capacity(grid.len());
            let mut prev = m.loop_tf(grid[0]).arg();
            // Start in (-360, 0] deg so the -180 deg crossings read directly.
            let mut off = if prev > 0.0 { -2.0 * PI } else { 0.0 };
            for &f in &grid {
                let a = m.loop_tf(f).arg();
                if a - prev > PI {
                    off -= 2.0 * PI;
                } else if prev - a > PI {
                    off += 2.0 * PI;
                }
                prev = a;
                out.push((a + off).to_degrees());
            }
            out
        })
        .collect();
    let (m0, m1) = range(
        mags.iter()
            .flatten()
            .copied()
            .map(|v| v.clamp(-80.0, 120.0)),
    );
    let mut chart = ChartBuilder::on(&panels[0])
        .caption(
            format!(
                "Loop transfer L(jw), {} axis (broken at the motor torque)",
                AXIS_NAMES[axis]
            ),
            ("sans-serif", 20),
        )
        .margin(10)
        .x_label_area_size(35)
        .y_label_area_size(70)
        .build_cartesian_2d((f0..f1).log_scale(), m0..m1)?;
    chart
        .configure_mesh()
        .x_desc("frequency (Hz)")
        .y_desc("|L| (dB)")
        .draw()?;
    chart.draw_series(LineSeries::new(vec![(f0, 0.0), (f1, 0.0)], BLACK.mix(0.5)))?;
    for (k, (name, _)) in models.iter().enumerate() {
        let c = COLORS[k % COLORS.len()];
        chart
            .draw_series(LineSeries::new(
                grid.iter().copied().zip(mags[k].iter().copied()),
                c,
            ))?
            .label(*name)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()?;
    let (p0, p1) = range(phases.iter().flatten().copied());
    let mut chart = ChartBuilder::on(&panels[1])
        .margin(10)
        .x_label_area_size(35)
        .y_label_area_size(70)
        .build_cartesian_2d((f0..f1).log_scale(), p0.min(-200.0)..p1.max(-60.0))?;
    chart
        .configure_mesh()
        .x_desc("frequency (Hz)")
        .y_desc("phase (deg)")
        .draw()?;
    for lev in [-180.0, -540.0] {
        chart.draw_series(LineSeries::new(vec![(f0, lev), (f1, lev)], BLACK.mix(0.5)))?;
    }
    for (k, (_, _)) in models.iter().enumerate() {
        let c = COLORS[k % COLORS.len()];
        chart.draw_series(LineSeries::new(
            grid.iter().copied().zip(phases[k].iter().copied()),
            c,
        ))?;
    }
    Ok(())
}

/// Bode plot of the loop transfer of `axis` for one or more configs.
///
/// # Errors
/// [`Error::GimbalPlot`] when drawing or writing fails.
pub fn bode(cases: &[BodeCase<'_>], axis: usize, path: &Path) -> Result<(), Error> {
    if cases.is_empty() {
        return Ok(());
    }
    with_backend!(path, (1200, 900), draw_bode, cases, axis)
}

/// A step-response trace: label and `(t, response deg)` points.
pub type StepTrace<'a> = (&'a str, &'a [(f64, f64)]);

fn draw_steps<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    traces: &[StepTrace<'_>],
    title: &str,
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let (x0, x1) = range(traces.iter().flat_map(|(_, p)| p.iter().map(|q| q.0)));
    let (y0, y1) = range(
        traces
            .iter()
            .flat_map(|(_, p)| p.iter().map(|q| q.1))
            .chain([0.0, 11.0]),
    );
    let mut chart = ChartBuilder::on(root)
        .caption(title, ("sans-serif", 20))
        .margin(10)
        .x_label_area_size(35)
        .y_label_area_size(60)
        .build_cartesian_2d(x0..x1, y0..y1)?;
    chart
        .configure_mesh()
        .x_desc("time (s)")
        .y_desc("angle (deg)")
        .draw()?;
    for lev in [9.8, 10.2] {
        chart.draw_series(LineSeries::new(vec![(x0, lev), (x1, lev)], BLACK.mix(0.3)))?;
    }
    for (k, (name, pts)) in traces.iter().enumerate() {
        let c = COLORS[k % COLORS.len()];
        chart
            .draw_series(LineSeries::new(pts.iter().copied(), c))?
            .label(*name)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()?;
    Ok(())
}

/// 10 deg step responses (with the 2 % band).
///
/// # Errors
/// [`Error::GimbalPlot`] when drawing or writing fails.
pub fn steps(traces: &[StepTrace<'_>], title: &str, path: &Path) -> Result<(), Error> {
    with_backend!(path, (1000, 600), draw_steps, traces, title)
}

fn draw_track<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, r: &TrackReport) -> DrawResult
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let panels = root.split_evenly((3, 1));
    let a = &r.adaptive.series;
    let s = &r.servo.series;
    let t: Vec<f64> = a.iter().map(|v| v[0]).collect();
    series_panel(
        &panels[0],
        "Tree tracking: canopy-band elevation and camera pitch",
        "pitch (deg)",
        &t,
        &[
            a.iter().map(|v| v[1]).collect(),
            a.iter().map(|v| v[2]).collect(),
            s.iter().map(|v| v[2]).collect(),
        ],
        &["target (canopy band)", "camera, adaptive", "camera, servo"],
    )?;
    let ts: Vec<f64> = s.iter().map(|v| v[0]).collect();
    let n = t.len().min(ts.len());
    series_panel(
        &panels[1],
        "Band offset from the image centre",
        "offset (px)",
        &t[..n],
        &[
            a[..n].iter().map(|v| v[3]).collect(),
            s[..n].iter().map(|v| v[3]).collect(),
        ],
        &["adaptive (RLS drift estimate)", "integrating servo"],
    )?;
    // True drift rate of the target by finite differences (smoothed over 0.5 s).
    let k = 50usize;
    let truth: Vec<f64> = (0..a.len())
        .map(|i| {
            let (i0, i1) = (i.saturating_sub(k / 2), (i + k / 2).min(a.len() - 1));
            if a[i1][0] > a[i0][0] {
                (a[i1][1] - a[i0][1]) / (a[i1][0] - a[i0][0])
            } else {
                0.0
            }
        })
        .collect();
    series_panel(
        &panels[2],
        "Online drift estimate",
        "rate (deg/s)",
        &t,
        &[a.iter().map(|v| v[4]).collect(), truth],
        &["RLS estimate", "true target rate"],
    )?;
    Ok(())
}

/// Tracking plot: target vs camera pitch, band offset and drift estimate.
///
/// # Errors
/// [`Error::GimbalPlot`] when drawing or writing fails.
pub fn track(r: &TrackReport, path: &Path) -> Result<(), Error> {
    with_backend!(path, (1200, 1000), draw_track, r)
}

fn draw_track_frames<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    r: &FrameTrackReport,
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let panels = root.split_evenly((2, 1));
    let runs = [&r.hold, &r.servo, &r.adaptive];
    let n = runs.iter().map(|x| x.series.len()).min().unwrap_or(0);
    let t: Vec<f64> = r.hold.series[..n].iter().map(|v| v[0]).collect();
    let col = |k: usize| -> Vec<Vec<f64>> {
        runs.iter()
            .map(|x| x.series[..n].iter().map(|v| v[k]).collect())
            .collect()
    };
    let names = [
        "no tracking (gimbal holds)",
        "integrating servo",
        "adaptive (RLS)",
    ];
    series_panel(
        &panels[0],
        "Tracking from frames: band offset the loop sees (measured)",
        "offset (px)",
        &t,
        &col(3),
        &names,
    )?;
    let truth = col(5);
    if truth.iter().flatten().any(|v| v.is_finite()) {
        series_panel(
            &panels[1],
            "Where the band truly is (ground truth of the render)",
            "true offset (px)",
            &t,
            &truth,
            &names,
        )?;
    }
    Ok(())
}

/// Tracking-from-frames plot: the band's offset from the image centre along
/// the row without tracking, with the servo and with the adaptive loop, as
/// measured and (with a ground truth) as it truly is.
///
/// # Errors
/// [`Error::GimbalPlot`] when drawing or writing fails.
pub fn track_frames(r: &FrameTrackReport, path: &Path) -> Result<(), Error> {
    with_backend!(path, (1200, 800), draw_track_frames, r)
}
