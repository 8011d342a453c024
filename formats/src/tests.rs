use crate::*;

const MANIFEST: &str = r#"
[camera]
model = "flir-vue-pro-r-336"
hfov_deg = 45.0
palette = "white-hot"

[weather]
air_temp_f = 78.0
water_temp_f = 66.0

[[row]]
id = "A"
emitter = "hadar-7110"
baseline = "A-baseline.mp4"
inspection = "A-inspection.mp4"
clear = "A-clear.mp4"
standoff_ft = 20.0
start_ft = 0.0
direction = "forward"

  [row.layout]
  first_ft = 3.0
  spacing_ft = 6.0
  count = 13
  prefix = "A"

[[row]]
id = "B"
emitter = "spinner"
baseline = "B-baseline.mp4"
inspection = "B-inspection.mp4"
standoff_m = 6.0
direction = "reverse"

  [[row.emitters]]
  id = "B2"
  position_ft = 4.5
  [[row.emitters]]
  id = "B1"
  position_m = 0.4572
"#;

#[test]
fn parses_the_formats_example() -> Result<(), Error> {
    let m = Manifest::from_toml_str(MANIFEST)?;
    assert_eq!(m.rows.len(), 2);
    assert_eq!(m.camera.palette, Palette::WhiteHot);
    assert_eq!(
        m.weather.map(|w| w.expected_polarity()),
        Some(SprayPolarity::Cooling)
    );
    let a = m.rows[0].emitter_positions();
    assert_eq!(a.len(), 13);
    assert_eq!(a[1].id, "A2");
    assert_eq!(a[1].position_ft, 9.0);
    let b = &m.rows[1];
    assert!((b.standoff_ft - 6.0 / 0.3048).abs() < 1e-9);
    assert_eq!(b.direction, Direction::Reverse);
    let be = b.emitter_positions();
    assert_eq!(be[0].id, "B1");
    assert!((be[0].position_ft - 1.5).abs() < 1e-9);
    Ok(())
}

#[test]
fn round_trips_through_toml() -> Result<(), Error> {
    let m = Manifest::from_toml_str(MANIFEST)?;
    let again = Manifest::from_toml_str(&m.to_toml_string()?)?;
    assert_eq!(m, again);
    Ok(())
}

#[test]
fn unknown_field_is_named() {
    let text = MANIFEST.replace("standoff_ft = 20.0", "standof_ft = 20.0");
    let err = Manifest::from_toml_str(&text).expect_err("typo must fail");
    assert!(err.to_string().contains("standof_ft"), "{err}");
}

#[test]
fn both_units_is_an_error() {
    let text = MANIFEST.replace("standoff_ft = 20.0", "standoff_ft = 20.0\nstandoff_m = 6.0");
    let err = Manifest::from_toml_str(&text).expect_err("both units must fail");
    assert!(err.to_string().contains("standoff_ft"), "{err}");
}

#[test]
fn bad_values_are_rejected() {
    for (from, to, needle) in [
        ("hfov_deg = 45.0", "hfov_deg = 0.0", "hfov_deg"),
        ("standoff_ft = 20.0", "standoff_ft = -1.0", "standoff"),
        ("spacing_ft = 6.0", "spacing_ft = 0.0", "spacing"),
        ("count = 13", "count = 0", "count"),
        ("id = \"B\"", "id = \"A\"", "duplicate row id"),
        (
            "palette = \"white-hot\"",
            "palette = \"rainbow\"",
            "rainbow",
        ),
    ] {
        let text = MANIFEST.replacen(from, to, 1);
        let err = Manifest::from_toml_str(&text).expect_err(to);
        assert!(err.to_string().contains(needle), "{to}: {err}");
    }
}

#[test]
fn report_json_matches_the_formats_example() -> Result<(), Box<dyn std::error::Error>> {
    let text = r#"{
  "tool": "orchard 0.1.0", "manifest": "flight.toml", "spray_polarity": "cooling",
  "rows": [{"id": "A",
    "panorama": {"inspection": "A/inspection.png", "baseline": "A/baseline.png", "ft_per_px": 0.031, "x0_px": 168.0},
    "emitters": [
      {"id": "A1", "position_ft": 3.0, "status": "ok", "zone": null, "score": 0.04, "panorama_px": [264.8, 130.0]},
      {"id": "A2", "position_ft": 9.0, "status": "partial_plug", "zone": "upper", "score": 0.91, "panorama_px": [458.4, 96.0]}
    ],
    "warnings": []}]}"#;
    let r: Report = serde_json::from_str(text)?;
    assert_eq!(r.rows[0].emitters[1].status, Status::PartialPlug);
    assert_eq!(r.rows[0].emitters[1].zone, Some(Zone::Upper));
    let back: Report = serde_json::from_str(&serde_json::to_string(&r)?)?;
    assert_eq!(r, back);
    Ok(())
}

/// The commented example manifest of the repository stays valid.
#[test]
fn the_example_manifest_parses() -> Result<(), Box<dyn std::error::Error>> {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/flight.toml");
    let m = Manifest::load(&path)?;
    assert_eq!(m.rows.len(), 2);
    assert_eq!(m.rows[0].emitter_positions().len(), 13);
    assert_eq!(m.rows[1].direction, Direction::Reverse);
    assert!((m.rows[1].standoff_ft - 6.0 / 0.3048).abs() < 1e-9);
    Ok(())
}
