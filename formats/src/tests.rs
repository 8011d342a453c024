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
        ("palette = \"white-hot\"", "palette = \"sepia\"", "sepia"),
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

// See: issue 16, items 2 and 8: limits checked before any per-emitter allocation,
// duplicate positions and case-colliding row ids named.
#[test]
fn limits_are_checked_before_allocating() {
    for (from, to, needle) in [
        ("count = 13", "count = 1000000000", "at most 5000 emitters"),
        ("count = 13", "count = 5001", "at most 5000 emitters"),
        ("spacing_ft = 6.0", "spacing_ft = 1e6", "would reach"),
        ("first_ft = 3.0", "first_ft = 1e300", "beyond"),
        ("start_ft = 0.0", "start_ft = -20000.0", "beyond"),
        ("standoff_ft = 20.0", "standoff_ft = 1e9", "standoff"),
        ("position_ft = 4.5", "position_ft = 1e12", "beyond"),
        ("position_ft = 4.5", "position_ft = nan", "finite"),
        ("standoff_ft = 20.0", "standoff_ft = inf", "finite"),
    ] {
        let text = MANIFEST.replacen(from, to, 1);
        assert_ne!(text, MANIFEST, "{from}");
        let t0 = std::time::Instant::now();
        let err = Manifest::from_toml_str(&text).expect_err(to);
        assert!(err.to_string().contains(needle), "{to}: {err}");
        assert!(!err.to_string().contains('\n'), "{to}: one line: {err}");
        // No list of a billion emitters was built on the way to the error.
        assert!(t0.elapsed().as_secs_f64() < 1.0, "{to}: {:?}", t0.elapsed());
    }
    // The limits themselves are accepted: 1667 Hadar manifolds over 10 000 ft.
    let text = MANIFEST.replacen("count = 13", "count = 1667", 1);
    let m = Manifest::from_toml_str(&text).expect("at the limit");
    assert_eq!(m.rows[0].emitter_positions().len(), 1667);
}

#[test]
fn duplicate_positions_and_case_colliding_ids_are_named() {
    // B1 at 0.4572 m = 1.5 ft; move B2 onto it.
    let text = MANIFEST.replacen("position_ft = 4.5", "position_ft = 1.5", 1);
    let err = Manifest::from_toml_str(&text).expect_err("duplicate position");
    let msg = err.to_string();
    assert!(
        msg.contains("\"B1\"") && msg.contains("\"B2\"") && msg.contains("duplicate position"),
        "{msg}"
    );
    let text = MANIFEST.replacen("id = \"B\"", "id = \"a\"", 1);
    let err = Manifest::from_toml_str(&text).expect_err("case collision");
    assert!(err.to_string().contains("letter case"), "{err}");
}

/// Random inputs for the manifest parser (issue 16, item 5). The default case
/// count keeps this to about a second; run longer with
/// `PROPTEST_CASES=100000 cargo test -p orchard-formats fuzz`.
mod fuzz {
    use super::*;
    use proptest::prelude::*;

    /// TOML scalars that stress validation: huge, negative, non-finite, wrong types.
    fn scalar() -> impl Strategy<Value = String> {
        prop_oneof![
            any::<i64>().prop_map(|x| x.to_string()),
            any::<u64>().prop_map(|x| x.to_string()),
            any::<f64>().prop_map(|x| format!("{x:e}")),
            Just("nan".to_string()),
            Just("-inf".to_string()),
            Just("1e308".to_string()),
            "[a-zA-Z0-9_./ -]{0,12}".prop_map(|s| format!("{s:?}")),
            Just("[]".to_string()),
            Just("{}".to_string()),
        ]
    }

    /// Checks what a successful parse promises: bounded, finite, sorted emitters.
    fn check_ok(m: &Manifest) {
        assert!(m.rows.len() <= manifest::MAX_ROWS);
        for r in &m.rows {
            let e = r.emitter_positions();
            assert!(!e.is_empty() && e.len() <= manifest::MAX_EMITTERS_PER_ROW);
            assert!(e.windows(2).all(|w| w[0].position_ft <= w[1].position_ft));
            assert!(
                e.iter()
                    .all(|x| x.position_ft.abs() <= manifest::MAX_ROW_LENGTH_FT)
            );
            assert!(r.standoff_ft > 0.0 && r.standoff_ft.is_finite());
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

        /// Any text: an error or a valid manifest, never a panic.
        #[test]
        fn any_text_is_handled(text in "\\PC{0,400}") {
            if let Ok(m) = Manifest::from_toml_str(&text) {
                check_ok(&m);
            }
        }

        /// The example with one value replaced, a line dropped or a line doubled.
        #[test]
        fn mutated_manifests_are_handled(
            line in 0usize..64,
            value in scalar(),
            op in 0u8..3,
        ) {
            let lines: Vec<&str> = MANIFEST.lines().collect();
            let i = line % lines.len();
            let mut out: Vec<String> = lines.iter().map(|l| (*l).to_string()).collect();
            match op {
                0 => {
                    if let Some((k, _)) = lines[i].split_once('=') {
                        out[i] = format!("{k}= {value}");
                    }
                }
                1 => {
                    out.remove(i);
                }
                _ => out.insert(i, lines[i].to_string()),
            }
            let text = out.join("\n");
            let t0 = std::time::Instant::now();
            if let Ok(m) = Manifest::from_toml_str(&text) {
                check_ok(&m);
            }
            prop_assert!(t0.elapsed().as_secs_f64() < 1.0, "slow: {text}");
        }
    }
}
