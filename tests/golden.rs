//! Golden tests that pin the product: one rendered flight per emitter type goes
//! through `orchard inspect`, and its `report.json` and a digest of its
//! inspection mosaic must match the files in `tests/golden/product/`.
//!
//! Statuses, zones, verdicts and emitter ids must match exactly; scores within
//! 0.005, emitter panorama positions within 0.5 px, the panorama scale within
//! 1e-6 relative. The mosaic digest is the mean grey of the inspection PNG in a
//! 24 x 4 grid of cells (and its size), which must match within 1 grey level:
//! it pins the stitch without depending on PNG encoder bytes.
//!
//! A deliberate change of behaviour regenerates the files with
//! `REGENERATE=1 cargo test --test tests golden::`; review the diff before
//! committing it.

use std::path::{Path, PathBuf};

use serde_json::Value;

use crate::util::run_ok;

fn golden_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/golden/product")
}

/// Mean grey of `png` in a `gx` x `gy` grid, row-major, and its size.
fn mosaic_digest(png: &Path, gx: usize, gy: usize) -> Value {
    let img = image::open(png)
        .expect("mosaic PNG decodes")
        .to_luma_alpha8();
    let (w, h) = (img.width() as usize, img.height() as usize);
    let mut cells = Vec::with_capacity(gx * gy);
    for cy in 0..gy {
        for cx in 0..gx {
            let (x0, x1) = (cx * w / gx, (cx + 1) * w / gx);
            let (y0, y1) = (cy * h / gy, (cy + 1) * h / gy);
            let (mut sum, mut n) = (0.0f64, 0usize);
            for y in y0..y1 {
                for x in x0..x1 {
                    let p = img.get_pixel(x as u32, y as u32);
                    if p[1] > 0 {
                        sum += f64::from(p[0]);
                        n += 1;
                    }
                }
            }
            cells.push(if n > 0 {
                Value::from((sum / n as f64 * 100.0).round() / 100.0)
            } else {
                Value::Null
            });
        }
    }
    serde_json::json!({"width": w, "height": h, "grid": [gx, gy], "mean_grey": cells})
}

/// The parts of a report that must not change: everything but the tool
/// version, with warnings kept (their text is part of what a grower reads).
fn pinned(report: &Value) -> Value {
    let mut r = report.clone();
    if let Some(o) = r.as_object_mut() {
        o.remove("tool");
    }
    r
}

fn close(a: &Value, b: &Value, path: &str, errs: &mut Vec<String>) {
    let tol = |key: &str| -> Option<f64> {
        match key {
            k if k.ends_with("score") => Some(0.005),
            k if k.contains("panorama_px") => Some(0.5),
            k if k.ends_with("ft_per_px") => Some(1e-6),
            k if k.ends_with("x0_px") => Some(0.5),
            k if k.contains("mean_grey") => Some(1.0),
            _ => None,
        }
    };
    match (a, b) {
        (Value::Object(x), Value::Object(y)) => {
            let mut keys: Vec<&String> = x.keys().chain(y.keys()).collect();
            keys.sort();
            keys.dedup();
            for k in keys {
                let p = format!("{path}.{k}");
                match (x.get(k), y.get(k)) {
                    (Some(u), Some(v)) => close(u, v, &p, errs),
                    _ => errs.push(format!("{p}: present in only one of them")),
                }
            }
        }
        (Value::Array(x), Value::Array(y)) => {
            if x.len() != y.len() {
                errs.push(format!("{path}: {} vs {} entries", x.len(), y.len()));
                return;
            }
            for (i, (u, v)) in x.iter().zip(y).enumerate() {
                close(u, v, &format!("{path}[{i}]"), errs);
            }
        }
        (Value::Number(u), Value::Number(v)) => {
            let (u, v) = (
                u.as_f64().unwrap_or(f64::NAN),
                v.as_f64().unwrap_or(f64::NAN),
            );
            let ok = match tol(path) {
                Some(t) if path.ends_with("ft_per_px") => (u - v).abs() <= t * v.abs().max(1e-12),
                Some(t) => (u - v).abs() <= t,
                None => u == v,
            };
            if !ok {
                errs.push(format!("{path}: {u} vs golden {v}"));
            }
        }
        _ => {
            if a != b {
                errs.push(format!("{path}: {a} vs golden {b}"));
            }
        }
    }
}

fn check_golden(name: &str, scenario: &str, seed: u64, length_ft: f64) {
    let tmp = tempfile::tempdir().expect("tempdir");
    let flight = tmp.path().join("flight");
    let out = tmp.path().join("out");
    crate::util::render(scenario, seed, length_ft, &flight, &[]);
    run_ok(&[
        "inspect",
        flight.join("flight.toml").to_str().expect("utf-8"),
        "--out",
        out.to_str().expect("utf-8"),
    ]);
    let report: Value = serde_json::from_str(
        &std::fs::read_to_string(out.join("report.json")).expect("report.json"),
    )
    .expect("report.json is JSON");
    let got = serde_json::json!({
        "report": pinned(&report),
        "mosaic": mosaic_digest(&out.join("A/inspection.png"), 24, 4),
    });
    let path = golden_dir().join(format!("{name}.json"));
    if std::env::var_os("REGENERATE").is_some() {
        std::fs::create_dir_all(golden_dir()).expect("golden dir");
        let text = serde_json::to_string_pretty(&got).expect("json");
        std::fs::write(&path, format!("{text}\n")).expect("write golden");
        return;
    }
    let want: Value = serde_json::from_str(
        &std::fs::read_to_string(&path)
            .unwrap_or_else(|e| panic!("{}: {e} (run with REGENERATE=1)", path.display())),
    )
    .expect("golden is JSON");
    let mut errs = Vec::new();
    close(&got, &want, "", &mut errs);
    assert!(
        errs.is_empty(),
        "{name} differs from {} (REGENERATE=1 rewrites it after a deliberate change):\n{}",
        path.display(),
        errs.join("\n")
    );
}

#[test]
fn golden_hadar_hot_day() {
    check_golden("hadar-hot-seed7-60ft", "hadar-hot", 7, 60.0);
}

#[test]
fn golden_spinner_cold_day() {
    check_golden("spinner-cold-seed7-45ft", "spinner-cold", 7, 45.0);
}

/// The comparison itself must fail on a changed status and on a moved score.
#[test]
fn golden_comparison_catches_changes() {
    let a = serde_json::json!({"rows": [{"emitters": [{"status": "ok", "score": 0.40}]}]});
    let mut errs = Vec::new();
    close(&a, &a, "", &mut errs);
    assert!(errs.is_empty());
    let b = serde_json::json!({"rows": [{"emitters": [{"status": "plug", "score": 0.40}]}]});
    close(&a, &b, "", &mut errs);
    assert_eq!(errs.len(), 1, "{errs:?}");
    let c = serde_json::json!({"rows": [{"emitters": [{"status": "ok", "score": 0.41}]}]});
    errs.clear();
    close(&a, &c, "", &mut errs);
    assert_eq!(errs.len(), 1, "{errs:?}");
}
