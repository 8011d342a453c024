//! `report.html`: one self-contained page (inline CSS, PNGs as base64 data URIs,
//! no script, no network) a grower opens offline.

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
@media (max-width: 640px) {
  main { padding: 8px 10px 30px; }
  header { padding: 14px 12px; }
  table, thead, tbody, tr, td { display:block; width:100%; }
  thead { display:none; }
  tr { border-bottom:2px solid var(--line); padding:4px 0; }
  td { border:none; padding:3px 10px; }
  td[data-label]::before { content: attr(data-label) ": "; color:var(--muted); font-size:12px; }
  td.num { text-align:left; }
  .card { min-width: 0; flex: 1 1 40%; }
}
footer { color:var(--muted); font-size:12px; margin-top:30px; }
"#;

fn esc(s: &str) -> String {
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
fn status_words(s: Status) -> &'static str {
    match s {
        Status::Ok => "Working",
        Status::Plug => "Plugged",
        Status::PartialPlug => "Partly plugged",
        Status::Gusher => "Gusher (broken emitter)",
        Status::Inconclusive => "Cannot tell",
    }
}

fn zone_words(z: Option<Zone>) -> &'static str {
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

fn status_colour(s: Status) -> &'static str {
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
    let total_h = RULER_HEIGHT_CSS + panel_stride * panels.len() as f64;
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
            r#"<text x="{x:.1}" y="{:.1}" text-anchor="middle" font-size="12" font-weight="{weight}" fill="{colour}"><title>{}</title>{}</text><line x1="{x:.1}" x2="{x:.1}" y1="{:.1}" y2="{total_h}" stroke="{colour}" stroke-opacity="0.35" stroke-dasharray="3 4"/>"#,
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
    s.push_str("</svg></div>");
    Ok(s)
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
        "<header><h1>Spray fault report</h1><p>Flight <b>{}</b> &middot; {}</p></header><main>",
        esc(&report.manifest),
        esc(&report.tool)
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
            h.push_str(r#"<div class="tablewrap"><table class="inconclusive"><thead><tr><th>Row</th><th>Emitter</th><th>Position (ft)</th><th>Why it cannot be told</th></tr></thead><tbody>"#);
            for (r, e) in &inconclusive {
                let _ = write!(
                    h,
                    r##"<tr><td data-label="Row"><a href="#row-{}">{}</a></td><td data-label="Emitter"><b>{}</b></td><td data-label="Position (ft)" class="num">{:.1}</td><td data-label="Why">{}</td></tr>"##,
                    esc(&super::row_dir_name(&r.id)),
                    esc(&r.id),
                    esc(&e.id),
                    e.position_ft,
                    esc(e.reason.as_deref().unwrap_or("the evidence is too weak")),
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
        h.push_str("<table><thead><tr><th>Row</th><th>Emitter</th><th>Position (ft)</th><th>Problem</th><th>Where</th><th>Confidence</th><th>What to do</th></tr></thead><tbody>");
        for (r, e) in &faults {
            let _ = write!(
                h,
                r##"<tr><td data-label="Row"><a href="#row-{}">{}</a></td><td data-label="Emitter"><b>{}</b></td><td data-label="Position (ft)" class="num">{:.1}</td><td data-label="Problem"><span class="tag {}">{}</span></td><td data-label="Where">{}</td><td data-label="Confidence" class="num">{:.0} %</td><td data-label="What to do">{}</td></tr>"##,
                esc(&super::row_dir_name(&r.id)),
                esc(&r.id),
                esc(&e.id),
                e.position_ft,
                e.status.as_str(),
                status_words(e.status),
                zone_words(e.zone),
                e.score * 100.0,
                advice(e.status),
            );
        }
        h.push_str("</tbody></table>");
    }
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
        Ok(())
    }
}
