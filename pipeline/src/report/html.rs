//! `report.html`: one self-contained page (inline CSS, PNGs as base64 data URIs,
//! inline SVG map, no script, no network) a grower opens offline, on a desktop
//! or on a phone in the block.
//!
//! # Method
//! The page is plain HTML and CSS. Wide content scrolls only inside its own box
//! (the panorama strips); the tables turn into one card per emitter below
//! [`PHONE_BREAK_PX`] so nothing runs off a phone's screen, and the map is an SVG
//! with a `viewBox` that scales to the page width. Each panorama has a foot
//! ruler under it, drawn from the row's `x0_px` and `ft_per_px`
//! (`column = x0_px + ft / ft_per_px`), so a position in the table can be found
//! on the image.

use std::fmt::Write as _;

use base64::Engine as _;
use orchard_formats::{Report, ReportRow, SprayPolarity, Status, Verdict, Zone};

use super::RowImages;
use super::png::{Rgba, difference_rgba, downsample, grey_rgba, png_bytes};
use crate::Error;

/// Start of the classifier's warning for a row inspected without a clear run
/// (shown in view, not among the folded technical notes).
const NO_CLEAR_PREFIX: &str = "no clear run";

/// Height of one panorama strip on the page, CSS pixels.
const PANEL_HEIGHT_CSS: f64 = 150.0;
/// Height of the caption bar above each strip, CSS pixels.
const CAPTION_HEIGHT_CSS: f64 = 22.0;
/// Height of the emitter-id ruler above the strips, CSS pixels.
const RULER_HEIGHT_CSS: f64 = 26.0;
/// Embedded images are shrunk so they are at most this wide, pixels (page weight).
const MAX_EMBED_WIDTH_PX: usize = 6000;
/// Height of the foot ruler under the strips, CSS pixels.
const FT_RULER_HEIGHT_CSS: f64 = 30.0;
/// Labelled foot-ruler ticks are at least this far apart, CSS pixels.
const FT_RULER_MAJOR_MIN_CSS: f64 = 56.0;
/// Unlabelled ticks are at least this far apart, CSS pixels.
const FT_RULER_MINOR_MIN_CSS: f64 = 7.0;
/// Below this page width the tables become cards (the CSS media query).
pub const PHONE_BREAK_PX: u32 = 640;

const STYLE: &str = r#"
:root { --ink:#1f2a22; --muted:#5d6b61; --line:#d9e0da; --bg:#f6f8f5;
  --plug:#c62828; --partial:#e07b00; --gusher:#1565c0; --ok:#2e7d32; }
* { box-sizing: border-box; }
body { margin:0; font: 15px/1.45 system-ui, -apple-system, "Segoe UI", Roboto, sans-serif;
  color:var(--ink); background:var(--bg); }
header { background:#234d2c; color:#fff; padding:18px 28px; }
header h1 { margin:0; font-size:24px; }
header p { margin:4px 0 0; opacity:.85; }
main { padding: 8px 28px 40px; max-width: 1400px; }
h2 { font-size:19px; margin:28px 0 8px; }
.cards { display:flex; flex-wrap:wrap; gap:12px; margin:16px 0; }
.card { background:#fff; border:1px solid var(--line); border-radius:8px; padding:10px 16px; min-width:150px; }
.card .n { font-size:26px; font-weight:700; }
.card .l { color:var(--muted); font-size:13px; }
.card.bad .n { color:var(--plug); }
.card.good .n { color:var(--ok); }
.polarity { background:#fff; border-left:5px solid #6a8f71; padding:8px 14px; margin:10px 0; }
table { border-collapse:collapse; background:#fff; border:1px solid var(--line); }
th, td { padding:6px 12px; text-align:left; border-bottom:1px solid var(--line); }
th { background:#eef2ee; font-size:13px; color:var(--muted); }
td.num { text-align:right; font-variant-numeric: tabular-nums; }
.tag { display:inline-block; padding:1px 8px; border-radius:10px; color:#fff; font-size:13px; font-weight:600; }
.tag.plug { background:var(--plug); } .tag.partial_plug { background:var(--partial); }
.tag.gusher { background:var(--gusher); } .tag.ok { background:var(--ok); }
.warn { background:#fff8e1; border:1px solid #f0d58a; border-radius:6px; padding:6px 12px; margin:6px 0; }
.failed { background:#fdecea; border-color:#f3b7b1; }
.row { background:#fff; border:1px solid var(--line); border-radius:8px; padding:12px 16px; margin:18px 0; }
.row h2 { margin-top:4px; }
.strip { overflow-x:auto; border:1px solid var(--line); background:#fafafa; }
.legend { color:var(--muted); font-size:13px; margin:6px 0 10px; }
.legend span { margin-right:16px; }
.sw { display:inline-block; width:12px; height:12px; vertical-align:-1px; margin-right:4px; border-radius:2px; }
svg text { font-family: system-ui, sans-serif; }
details { margin:14px 0; } summary { cursor:pointer; color:var(--muted); }
.tag.inconclusive { background:#6d6d6d; }
td, .warn, p { overflow-wrap:anywhere; }
a.nav { display:inline-block; padding:2px 10px; border-radius:12px; background:#234d2c; color:#fff;
  text-decoration:none; font-size:13px; font-weight:600; margin-right:6px; }
.ll { color:var(--muted); font-size:12px; font-variant-numeric: tabular-nums; white-space:nowrap; }
header .when { margin-top:8px; opacity:1; }
header .when b { font-weight:700; }
.map .mapsvg { display:block; width:100%; max-width:900px; height:auto; border:1px solid var(--line);
  border-radius:8px; background:#eef3ea; }
.maplegend { display:flex; flex-wrap:wrap; gap:4px 16px; }
.maplegend span { margin-right:0; }
.sw.round { border-radius:50%; }
.note { color:var(--muted); font-size:13px; margin:4px 0; }
.nomap { color:var(--muted); }
.rowends { font-size:14px; margin:4px 0 8px; }
@media (max-width: 640px) {
  main { padding: 8px 10px 30px; }
  header { padding: 14px 12px; }
  table, thead, tbody, tr, td { display:block; width:100%; }
  table { border:none; background:none; }
  thead { display:none; }
  tr { background:#fff; border:1px solid var(--line); border-radius:8px; padding:6px 0; margin:0 0 10px; }
  td { border:none; padding:3px 10px; }
  td[data-label]::before { content: attr(data-label) ": "; color:var(--muted); font-size:12px; }
  td.num { text-align:left; }
  .card { min-width: 0; flex: 1 1 40%; }
  .row { padding:10px 8px; }
}
footer { color:var(--muted); font-size:12px; margin-top:30px; }
"#;

pub(crate) fn esc(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => o.push_str("&amp;"),
            '<' => o.push_str("&lt;"),
            '>' => o.push_str("&gt;"),
            '"' => o.push_str("&quot;"),
            '\'' => o.push_str("&#39;"),
            _ => o.push(c),
        }
    }
    o
}

/// Grower-facing name of a status.
pub(crate) fn status_words(s: Status) -> &'static str {
    match s {
        Status::Ok => "Working",
        Status::Plug => "Plugged",
        Status::PartialPlug => "Partly plugged",
        Status::Gusher => "Gusher (broken emitter)",
        Status::Inconclusive => "Cannot tell",
    }
}

pub(crate) fn zone_words(z: Option<Zone>) -> &'static str {
    match z {
        None => "",
        Some(Zone::Upper) => "upper emitters",
        Some(Zone::Lower) => "lower emitter",
        Some(Zone::Whole) => "whole manifold / tree",
    }
}

fn advice(s: Status) -> &'static str {
    match s {
        Status::Ok => "",
        Status::Plug => "Clean or replace the emitter.",
        Status::PartialPlug => "Check the emitter and filter for debris.",
        Status::Gusher => "Emitter broken or missing: replace it.",
        Status::Inconclusive => "Check this emitter by eye, or fly this stretch again.",
    }
}

pub(crate) fn status_colour(s: Status) -> &'static str {
    match s {
        Status::Ok => "#2e7d32",
        Status::Plug => "#c62828",
        Status::PartialPlug => "#e07b00",
        Status::Gusher => "#1565c0",
        Status::Inconclusive => "#6d6d6d",
    }
}

fn data_uri(rgba: Rgba) -> Result<String, Error> {
    let bytes = png_bytes(rgba.0, rgba.1, &rgba.2).map_err(|message| Error::Image {
        path: "report.html".into(),
        message,
    })?;
    Ok(format!(
        "data:image/png;base64,{}",
        base64::engine::general_purpose::STANDARD.encode(bytes)
    ))
}

/// The stacked strips of one row (baseline, inspection, visible light when
/// given, difference) as an inline SVG, scrolling sideways.
fn row_svg(row: &ReportRow, img: &RowImages) -> Result<String, Error> {
    let (h, w) = img.inspection.dim();
    if h == 0 || w == 0 {
        return Ok(String::new());
    }
    let f = (h as f64 / PANEL_HEIGHT_CSS)
        .floor()
        .max((w as f64 / MAX_EMBED_WIDTH_PX as f64).ceil())
        .max(1.0) as usize;
    // CSS px per panorama px.
    let k = PANEL_HEIGHT_CSS / h as f64;
    let width_css = (w as f64 * k).ceil();
    let mut panels: Vec<(&str, String)> = vec![
        (
            "Baseline: the same row sprayed with every emitter working",
            data_uri(grey_rgba(&downsample(&img.baseline, f)))?,
        ),
        (
            "This inspection",
            data_uri(grey_rgba(&downsample(&img.inspection, f)))?,
        ),
    ];
    if let Some(r) = &img.rgb {
        panels.push((
            "Visible light (the inspection pass, registered by its edges)",
            data_uri(grey_rgba(&downsample(r, f)))?,
        ));
    }
    if let Some(d) = &img.difference {
        panels.push((
            "Change in spray effect: red = less spray than the baseline, blue = extra water",
            data_uri(difference_rgba(&downsample(d, f)))?,
        ));
    }
    let panel_stride = CAPTION_HEIGHT_CSS + PANEL_HEIGHT_CSS;
    let panels_end = RULER_HEIGHT_CSS + panel_stride * panels.len() as f64;
    let ruler = row
        .panorama
        .as_ref()
        .and_then(|p| foot_ruler_svg(p.x0_px, p.ft_per_px, k, width_css, panels_end));
    let total_h = panels_end
        + if ruler.is_some() {
            FT_RULER_HEIGHT_CSS
        } else {
            0.0
        };
    let mut s = String::new();
    let _ = write!(
        s,
        r#"<div class="strip"><svg xmlns="http://www.w3.org/2000/svg" width="{width_css}" height="{total_h}" viewBox="0 0 {width_css} {total_h}" role="img" aria-label="Row {} panoramas">"#,
        esc(&row.id)
    );
    // Ruler with emitter ids.
    for e in &row.emitters {
        let Some([px, _]) = e.panorama_px else {
            continue;
        };
        let x = px * k;
        let colour = status_colour(e.status);
        let weight = if e.status == Status::Ok { "400" } else { "700" };
        let _ = write!(
            s,
            r#"<text x="{x:.1}" y="{:.1}" text-anchor="middle" font-size="12" font-weight="{weight}" fill="{colour}"><title>{}</title>{}</text><line x1="{x:.1}" x2="{x:.1}" y1="{:.1}" y2="{panels_end}" stroke="{colour}" stroke-opacity="0.35" stroke-dasharray="3 4"/>"#,
            RULER_HEIGHT_CSS - 10.0,
            esc(&format!(
                "{} at {:.1} ft: {} {}",
                e.id,
                e.position_ft,
                status_words(e.status),
                zone_words(e.zone)
            )),
            esc(&e.id),
            RULER_HEIGHT_CSS - 6.0,
        );
    }
    for (i, (caption, uri)) in panels.iter().enumerate() {
        let top = RULER_HEIGHT_CSS + panel_stride * i as f64;
        let _ = write!(
            s,
            r##"<rect x="0" y="{top}" width="{width_css}" height="{CAPTION_HEIGHT_CSS}" fill="#eef2ee"/><text x="8" y="{:.1}" font-size="13" fill="#1f2a22">{}</text><image x="0" y="{:.1}" width="{width_css}" height="{PANEL_HEIGHT_CSS}" preserveAspectRatio="none" href="{uri}"/>"##,
            top + 15.0,
            esc(caption),
            top + CAPTION_HEIGHT_CSS,
        );
        // Fault boxes on every strip.
        for m in &img.marks {
            let Some(e) = row.emitters.get(m.emitter) else {
                continue;
            };
            let colour = status_colour(e.status);
            let y0 = top + CAPTION_HEIGHT_CSS + m.y0.max(0.0) * k;
            let y1 = top + CAPTION_HEIGHT_CSS + m.y1.min(h as f64) * k;
            let _ = write!(
                s,
                r#"<rect x="{:.1}" y="{y0:.1}" width="{:.1}" height="{:.1}" fill="none" stroke="{colour}" stroke-width="2.5" rx="3"/>"#,
                m.x0 * k,
                ((m.x1 - m.x0) * k).max(2.0),
                (y1 - y0).max(2.0),
            );
            if i == 0 || i == 1 {
                let _ = write!(
                    s,
                    r#"<text x="{:.1}" y="{:.1}" font-size="12" font-weight="700" fill="{colour}" stroke="white" stroke-width="3" paint-order="stroke">{}</text>"#,
                    m.x0 * k + 3.0,
                    (y0 + 13.0).min(top + CAPTION_HEIGHT_CSS + PANEL_HEIGHT_CSS - 3.0),
                    esc(&e.id),
                );
            }
        }
    }
    if let Some(r) = ruler {
        s.push_str(&r);
    }
    s.push_str("</svg></div>");
    Ok(s)
}

/// Tick spacing of the foot ruler: `(major_ft, minor_ft)` for `ft_per_css`
/// feet per CSS pixel, majors at least [`FT_RULER_MAJOR_MIN_CSS`] apart (1, 2, 5
/// times a power of ten) and the finest of 5, 2 or 1 minors per major that keeps
/// [`FT_RULER_MINOR_MIN_CSS`].
pub(crate) fn ruler_steps_ft(ft_per_css: f64) -> (f64, f64) {
    let want = FT_RULER_MAJOR_MIN_CSS * ft_per_css;
    let p = 10f64.powf(want.log10().floor());
    let major = [1.0, 2.0, 5.0, 10.0]
        .into_iter()
        .map(|m| m * p)
        .find(|v| *v >= want * (1.0 - 1e-9))
        .unwrap_or(10.0 * p);
    let minor = [5.0, 2.0, 1.0]
        .into_iter()
        .map(|n| major / n)
        .find(|m| m / ft_per_css >= FT_RULER_MINOR_MIN_CSS)
        .unwrap_or(major);
    (major, minor)
}

/// The foot ruler band under the strips (`top` CSS px down, `width_css` wide):
/// a tick every minor step of row position and a label every major step, at
/// CSS x `(x0_px + ft / ft_per_px) * k`. `None` when the scale is unusable.
fn foot_ruler_svg(x0_px: f64, ft_per_px: f64, k: f64, width_css: f64, top: f64) -> Option<String> {
    if !(ft_per_px.is_finite() && ft_per_px > 0.0 && x0_px.is_finite() && k > 0.0) {
        return None;
    }
    let ft_per_css = ft_per_px / k;
    let (major, minor) = ruler_steps_ft(ft_per_css);
    let ft_at = |x_css: f64| (x_css / k - x0_px) * ft_per_px;
    let (ft_lo, ft_hi) = (ft_at(0.0), ft_at(width_css));
    let mut s = String::new();
    let _ = write!(
        s,
        r##"<g class="ftruler"><rect x="0" y="{top}" width="{width_css}" height="{FT_RULER_HEIGHT_CSS}" fill="#ffffff"/><line x1="0" x2="{width_css}" y1="{top}" y2="{top}" stroke="#1f2a22"/>"##
    );
    let first = (ft_lo / minor).ceil() as i64;
    let last = (ft_hi / minor).floor() as i64;
    let per_major = (major / minor).round().max(1.0) as i64;
    for i in first..=last {
        let ft = i as f64 * minor;
        let x = (x0_px + ft / ft_per_px) * k;
        let is_major = i.rem_euclid(per_major) == 0;
        let len = if is_major { 9.0 } else { 4.0 };
        let _ = write!(
            s,
            r##"<line x1="{x:.1}" x2="{x:.1}" y1="{top}" y2="{:.1}" stroke="#1f2a22"/>"##,
            top + len
        );
        if is_major {
            let weight = if i == 0 { "700" } else { "400" };
            let label = if major >= 1.0 {
                format!("{}", ft.round())
            } else {
                format!("{ft:.1}")
            };
            let _ = write!(
                s,
                r##"<text x="{x:.1}" y="{:.1}" text-anchor="middle" font-size="11" font-weight="{weight}" fill="#1f2a22">{label} ft</text>"##,
                top + 22.0,
            );
        }
    }
    s.push_str("</g>");
    Some(s)
}

/// The navigate cell of an emitter's table line: a `geo:` link, or a dash.
fn navigate_cell(e: &orchard_formats::EmitterReport) -> String {
    super::map::navigate_link(e.lat_deg, e.lon_deg, &e.id)
        .unwrap_or_else(|| r#"<span class="ll">no position</span>"#.into())
}

/// "Flown 2026-07-14 at 10:32:05Z" from the report's ISO 8601 `flown_at`.
fn flown_text(flown_at: Option<&str>) -> String {
    match flown_at {
        Some(t) => match t.split_once('T') {
            Some((date, time)) => format!("Flown <b>{}</b> at <b>{}</b>", esc(date), esc(time)),
            None => format!("Flown <b>{}</b>", esc(t)),
        },
        None => "Flight time not recorded (no telemetry)".into(),
    }
}

/// The weather as used, with what it implies for the spray.
fn weather_text(report: &Report) -> String {
    match &report.weather {
        Some(w) => {
            let expected = w.expected_polarity();
            let agree = if expected == report.spray_polarity {
                "as the videos show".to_string()
            } else {
                format!(
                    "but the videos show {} spray",
                    report.spray_polarity.as_str()
                )
            };
            format!(
                "Weather as used: air <b>{:.0} &deg;F</b>, water <b>{:.0} &deg;F</b> ({} expected, {agree})",
                w.air_temp_f,
                w.water_temp_f,
                expected.as_str(),
            )
        }
        None => "Weather not given (spray polarity from the videos)".into(),
    }
}

fn polarity_text(p: SprayPolarity) -> &'static str {
    match p {
        SprayPolarity::Cooling => {
            "<b>Spray cooled the canopy</b> (water colder than the air). Where an emitter is plugged the \
             canopy stays warmer than in the baseline; a gusher leaves a cold streak."
        }
        SprayPolarity::Warming => {
            "<b>Spray warmed the canopy</b> (water warmer than the air). Where an emitter is plugged the \
             canopy stays colder than in the baseline; a gusher leaves a warm streak."
        }
    }
}

/// The whole `report.html` page. `images[i]` belongs to `report.rows[i]`.
///
/// # Errors
/// [`Error::Image`] if a panorama cannot be PNG-encoded.
pub fn report_html(report: &Report, images: &[Option<RowImages>]) -> Result<String, Error> {
    let strips = report
        .rows
        .iter()
        .zip(images)
        .map(|(row, img)| {
            img.as_ref()
                .map(|img| row_strips_html(row, img))
                .transpose()
        })
        .collect::<Result<Vec<_>, _>>()?;
    report_html_from_strips(report, &strips)
}

/// What `report.html` shows of one row's images (the legend and the stacked
/// panorama strips, with the thumbnails embedded), for
/// [`report_html_from_strips`]: a writer that streams rows makes it when the
/// row is done and drops the row's full-size images.
///
/// # Errors
/// [`Error::Image`] if a panorama cannot be PNG-encoded.
pub fn row_strips_html(row: &ReportRow, img: &RowImages) -> Result<String, Error> {
    let mut h = String::from(
        r#"<div class="legend"><span><i class="sw" style="background:#c62828"></i>plugged</span><span><i class="sw" style="background:#e07b00"></i>partly plugged</span><span><i class="sw" style="background:#1565c0"></i>gusher</span><span>Scroll sideways to follow the row; emitter ids are on top.</span></div>"#,
    );
    h.push_str(&row_svg(row, img)?);
    Ok(h)
}

/// As [`report_html`], with each row's images given as its
/// [`row_strips_html`] (`strips[i]` belongs to `report.rows[i]`).
///
/// # Errors
/// None today; the `Result` matches [`report_html`].
pub fn report_html_from_strips(
    report: &Report,
    strips: &[Option<String>],
) -> Result<String, Error> {
    let n_rows = report.rows.len();
    let failed: Vec<&ReportRow> = report
        .rows
        .iter()
        .filter(|r| r.emitters.is_empty())
        .collect();
    let n_emitters: usize = report.rows.iter().map(|r| r.emitters.len()).sum();
    let faults: Vec<(&ReportRow, &orchard_formats::EmitterReport)> = report
        .rows
        .iter()
        .flat_map(|r| r.emitters.iter().map(move |e| (r, e)))
        .filter(|(_, e)| e.status.is_fault())
        .collect();
    let not_judgeable: Vec<&ReportRow> = report
        .rows
        .iter()
        .filter(|r| r.verdict == Verdict::NotJudgeable)
        .collect();
    let inconclusive: Vec<(&ReportRow, &orchard_formats::EmitterReport)> = report
        .rows
        .iter()
        .filter(|r| r.verdict != Verdict::NotJudgeable)
        .flat_map(|r| r.emitters.iter().map(move |e| (r, e)))
        .filter(|(_, e)| e.status == Status::Inconclusive)
        .collect();
    let count = |s: Status| faults.iter().filter(|(_, e)| e.status == s).count();

    let mut h = String::new();
    let _ = write!(
        h,
        r#"<!DOCTYPE html><html lang="en"><head><meta charset="utf-8"><meta name="viewport" content="width=device-width, initial-scale=1"><title>Spray fault report: {}</title><style>{STYLE}</style></head><body>"#,
        esc(&report.manifest)
    );
    let _ = write!(
        h,
        r#"<header><h1>Spray fault report</h1><p>Flight <b>{}</b> &middot; {}</p><p class="when">{} &middot; {}</p></header><main>"#,
        esc(&report.manifest),
        esc(&report.tool),
        flown_text(report.flown_at.as_deref()),
        weather_text(report),
    );
    // Summary cards.
    let fault_class = if faults.is_empty() { "good" } else { "bad" };
    let _ = write!(
        h,
        r#"<div class="cards"><div class="card {fault_class}"><div class="n">{}</div><div class="l">emitters need attention</div></div><div class="card"><div class="n">{n_emitters}</div><div class="l">emitters checked</div></div><div class="card"><div class="n">{}</div><div class="l">rows inspected{}</div></div><div class="card"><div class="n">{} / {} / {}</div><div class="l">plugged / partly plugged / gushers</div></div></div>"#,
        faults.len(),
        n_rows - failed.len(),
        if failed.is_empty() {
            String::new()
        } else {
            format!(" ({} could not be read)", failed.len())
        },
        count(Status::Plug),
        count(Status::PartialPlug),
        count(Status::Gusher),
    );
    // What could not be judged comes first and in view: an abstention is not an all-clear.
    if !not_judgeable.is_empty() || !inconclusive.is_empty() {
        h.push_str(r#"<h2 id="not-judged">Not judged: look again</h2>"#);
        for r in &not_judgeable {
            let _ = write!(
                h,
                r#"<div class="warn failed">Row <b>{}</b> could not be judged: {}. No emitter of this row was called ok or faulty.</div>"#,
                esc(&r.id),
                esc(r
                    .verdict_reason
                    .as_deref()
                    .unwrap_or("the spray does not show")),
            );
        }
        if !inconclusive.is_empty() {
            h.push_str(r#"<div class="tablewrap"><table class="inconclusive"><thead><tr><th>Row</th><th>Emitter</th><th>Position (ft)</th><th>Why it cannot be told</th><th>Navigate</th></tr></thead><tbody>"#);
            for (r, e) in &inconclusive {
                let _ = write!(
                    h,
                    r##"<tr><td data-label="Row"><a href="#row-{}">{}</a></td><td data-label="Emitter"><b>{}</b></td><td data-label="Position (ft)" class="num">{:.1}</td><td data-label="Why">{}</td><td data-label="Navigate">{}</td></tr>"##,
                    esc(&super::row_dir_name(&r.id)),
                    esc(&r.id),
                    esc(&e.id),
                    e.position_ft,
                    esc(e.reason.as_deref().unwrap_or("the evidence is too weak")),
                    navigate_cell(e),
                );
            }
            h.push_str("</tbody></table></div>");
        }
    }
    let _ = write!(
        h,
        r#"<div class="polarity">{}</div>"#,
        polarity_text(report.spray_polarity)
    );
    // Fault table.
    h.push_str("<h2>Emitters to check</h2>");
    if faults.is_empty() {
        h.push_str("<p>No faults found: every emitter sprayed as it did in the baseline.</p>");
    } else {
        h.push_str(r#"<table class="faults"><thead><tr><th>Row</th><th>Emitter</th><th>Position (ft)</th><th>Problem</th><th>Where</th><th>Confidence</th><th>What to do</th><th>Navigate</th></tr></thead><tbody>"#);
        for (r, e) in &faults {
            let _ = write!(
                h,
                r##"<tr><td data-label="Row"><a href="#row-{}">{}</a></td><td data-label="Emitter"><b>{}</b></td><td data-label="Position (ft)" class="num">{:.1}</td><td data-label="Problem"><span class="tag {}">{}</span></td><td data-label="Where">{}</td><td data-label="Confidence" class="num">{:.0} %</td><td data-label="What to do">{}</td><td data-label="Navigate">{}</td></tr>"##,
                esc(&super::row_dir_name(&r.id)),
                esc(&r.id),
                esc(&e.id),
                e.position_ft,
                e.status.as_str(),
                status_words(e.status),
                zone_words(e.zone),
                e.score * 100.0,
                advice(e.status),
                navigate_cell(e),
            );
        }
        h.push_str("</tbody></table>");
    }
    h.push_str(&super::map::map_section(report));
    // Warnings.
    let warnings: Vec<(&str, &str)> = report
        .rows
        .iter()
        .flat_map(|r| r.warnings.iter().map(move |w| (r.id.as_str(), w.as_str())))
        .collect();
    if !warnings.is_empty() {
        // Failed rows first and in view; the technical notes folded away.
        let (failed_w, notes): (Vec<_>, Vec<_>) = warnings
            .into_iter()
            .partition(|(row, _)| failed.iter().any(|f| f.id == *row));
        if !failed_w.is_empty() {
            h.push_str("<h2>Rows that could not be inspected</h2>");
            for (row, w) in failed_w {
                let _ = write!(
                    h,
                    r#"<div class="warn failed">Row <b>{}</b>: {}</div>"#,
                    esc(row),
                    esc(w)
                );
            }
        }
        // A row classified without its clear run is less certain: say so in view.
        let (no_clear, notes): (Vec<_>, Vec<_>) = notes
            .into_iter()
            .partition(|(_, w)| w.starts_with(NO_CLEAR_PREFIX));
        for (row, w) in no_clear {
            let _ = write!(
                h,
                r#"<div class="warn">Row <b>{}</b>: {}</div>"#,
                esc(row),
                esc(w)
            );
        }
        if !notes.is_empty() {
            let _ = write!(
                h,
                "<details><summary>{} technical note(s) from stitching and classification</summary>",
                notes.len()
            );
            for (row, w) in notes {
                let _ = write!(
                    h,
                    r#"<div class="warn">Row <b>{}</b>: {}</div>"#,
                    esc(row),
                    esc(w)
                );
            }
            h.push_str("</details>");
        }
    }
    // Rows.
    for (i, row) in report.rows.iter().enumerate() {
        let n_faults = row.emitters.iter().filter(|e| e.status.is_fault()).count();
        let _ = write!(
            h,
            r#"<section class="row" id="row-{}"><h2>Row {}</h2>"#,
            esc(&super::row_dir_name(&row.id)),
            esc(&row.id)
        );
        if row.emitters.is_empty() {
            h.push_str(r#"<div class="warn failed">This row could not be inspected; see the warnings above.</div></section>"#);
            continue;
        }
        let n_inconclusive = row
            .emitters
            .iter()
            .filter(|e| e.status == Status::Inconclusive)
            .count();
        let _ = write!(
            h,
            "<p>{} emitters, {}{}.</p>",
            row.emitters.len(),
            match n_faults {
                _ if row.verdict == Verdict::NotJudgeable => "not judged (see above)".to_string(),
                0 => "no fault found".to_string(),
                1 => "1 needs attention".to_string(),
                n => format!("{n} need attention"),
            },
            if n_inconclusive > 0 && row.verdict != Verdict::NotJudgeable {
                format!(", {n_inconclusive} could not be judged")
            } else {
                String::new()
            }
        );
        if let (Some(a), Some(b)) = (row.start, row.end) {
            let _ = write!(
                h,
                r#"<p class="rowends">0 ft end: {} &nbsp; Far end: {}</p>"#,
                super::map::navigate_link(Some(a.lat_deg), Some(a.lon_deg), "the 0 ft end")
                    .unwrap_or_else(|| "unknown".into()),
                super::map::navigate_link(Some(b.lat_deg), Some(b.lon_deg), "the far end")
                    .unwrap_or_else(|| "unknown".into()),
            );
        }
        if let Some(Some(strip)) = strips.get(i) {
            h.push_str(strip);
        }
        h.push_str("</section>");
    }
    h.push_str("<footer>Generated offline by orchard. The panoramas compare this inspection with a baseline spray of the same row; colours are relative, not calibrated temperatures.</footer></main></body></html>\n");
    Ok(h)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn html_is_self_contained_and_escapes_text() -> Result<(), Error> {
        let (report, images) = crate::report::tests::sample_report();
        let html = report_html(&report, &images)?;
        assert!(html.starts_with("<!DOCTYPE html>"));
        assert!(html.contains("data:image/png;base64,"));
        assert!(!html.contains("href=\"http") && !html.contains("src=\"http"));
        assert!(!html.contains("<script"));
        assert!(html.contains("a &lt;warning&gt; &amp; more"));
        assert!(html.contains("Plugged"));
        assert!(html.contains("could not be inspected"));
        // Three strips for the processed row: baseline, inspection, difference.
        assert_eq!(html.matches("<image ").count(), 3);
        // No positions: the map says so in one line, no geo: links.
        assert_eq!(html.matches(r#"class="nomap""#).count(), 1);
        assert!(!html.contains("geo:"));
        Ok(())
    }

    #[test]
    fn geo_report_has_map_pins_links_and_header() -> Result<(), Error> {
        let (mut report, images) = crate::report::tests::sample_report();
        let row = &mut report.rows[0];
        row.start = Some(orchard_formats::GeoPoint {
            lat_deg: 36.75,
            lon_deg: -119.77,
        });
        row.end = Some(orchard_formats::GeoPoint {
            lat_deg: 36.75,
            lon_deg: -119.7699,
        });
        row.emitters[1].lat_deg = Some(36.75);
        row.emitters[1].lon_deg = Some(-119.769_98);
        report.flown_at = Some("2026-07-14T10:32:05Z".into());
        report.weather = Some(orchard_formats::Weather {
            air_temp_f: 91.0,
            water_temp_f: 64.0,
        });
        let html = report_html(&report, &images)?;
        assert_eq!(html.matches(r#"class="pin""#).count(), 1);
        assert!(html.contains(r#"href="geo:36.7500000,-119.7699800""#));
        assert!(html.contains("Flown <b>2026-07-14</b> at <b>10:32:05Z</b>"));
        assert!(html.contains(
            "air <b>91 &deg;F</b>, water <b>64 &deg;F</b> (cooling expected, as the videos show)"
        ));
        assert!(!html.contains(r#"class="nomap""#));
        Ok(())
    }

    #[test]
    fn foot_ruler_ticks_sit_on_the_row_positions() {
        // 0.1 ft per panorama px, 2 CSS px per panorama px: 0.05 ft per CSS px,
        // majors at least 56 CSS px = 2.8 ft apart -> 5 ft, minors 1 ft (20 CSS px).
        assert_eq!(ruler_steps_ft(0.05), (5.0, 1.0));
        // A coarse panorama: 1 ft per CSS px -> majors at least 56 ft -> 100 ft, minors 20 ft.
        assert_eq!(ruler_steps_ft(1.0), (100.0, 20.0));
        let svg = foot_ruler_svg(10.0, 0.1, 2.0, 300.0, 0.0).unwrap_or_default();
        // The 0 ft tick at column x0 = 10 px -> 20 CSS px; 5 ft at (10 + 50) * 2 = 120.
        assert!(svg.contains(r#"<line x1="20.0" x2="20.0""#), "{svg}");
        assert!(svg.contains(r##"x="120.0" y="22.0" text-anchor="middle" font-size="11" font-weight="400" fill="#1f2a22">5 ft"##), "{svg}");
        // Left of x0 the ruler runs into negative feet (the row's 0 ft end is inside the image).
        assert!(foot_ruler_svg(10.0, f64::NAN, 2.0, 300.0, 0.0).is_none());
    }
}
