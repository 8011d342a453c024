//! Property tests of the SRT reader on random input (bounded: 256 cases of
//! at most ~60 fragments each, a 2 s timeout per case). Crashers found while
//! writing these are kept as plain regression tests at the end.

use std::path::Path;

use orchard_camera::srt::{SrtOptions, parse_srt};
use proptest::prelude::*;

/// Fragments of real SRT dialects, plus noise, to be shuffled together.
fn fragment() -> impl Strategy<Value = String> {
    prop_oneof![
        (0u32..7_200_000, 0u32..2000).prop_map(|(a, d)| {
            let f = |ms: u32| {
                format!(
                    "{:02}:{:02}:{:02},{:03}",
                    ms / 3_600_000,
                    ms / 60_000 % 60,
                    ms / 1000 % 60,
                    ms % 1000
                )
            };
            format!("{}\n{} --> {}\n", a % 97, f(a), f(a + d))
        }),
        (-100.0f64..100.0, -200.0f64..200.0).prop_map(|(a, b)| format!(
            "[latitude: {a:.6}] [longtitude: {b:.6}] [altitude: 12.5]\n"
        )),
        (-100.0f64..100.0, -200.0f64..200.0)
            .prop_map(|(a, b)| format!("GPS({a:.4},{b:.4},16) BAROMETER:1.9\n")),
        (-200.0f64..200.0, -100.0f64..100.0).prop_map(|(a, b)| format!(
            "F/2.8, SS 30, GPS ({a:.4}, {b:.4}, 17), D 2.0m, H 3.0m, H.S n/a\n"
        )),
        Just("[rel_alt: 5.0 abs_alt: 105.0]</font>\n".to_string()),
        Just("<font size=\"36\">FrameCnt : 1, DiffTime : 33ms\n".to_string()),
        Just("HOME(149.0251,-20.2532) 2017.08.05 14:11:51\n".to_string()),
        Just("G.PRY (-24.4°, 0.0°, 110.4°)\n".to_string()),
        Just("\n".to_string()),
        Just("[latitude: N/A] [longitude: 0.0]\n".to_string()),
        Just("00:00:0".to_string()),
        Just("GPS(1.2".to_string()),
        "[ -~]{0,40}\n",
        "\\PC{0,12}",
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, timeout: 2000, ..ProptestConfig::default() })]

    /// Never a panic; when records come out they are in time order and every
    /// position is a valid, non-(0,0) WGS-84 coordinate.
    #[test]
    fn random_srt_text_never_panics(frags in proptest::collection::vec(fragment(), 0..60)) {
        let text: String = frags.concat();
        if let Ok(t) = parse_srt(&text, Path::new("random.SRT"), &SrtOptions::default()) {
            prop_assert!(!t.records.is_empty());
            for w in t.records.windows(2) {
                prop_assert!(w[0].t_s <= w[1].t_s);
            }
            for r in &t.records {
                prop_assert!(r.t_s.is_finite() && r.t_end_s.is_finite());
                match (r.lat_deg, r.lon_deg) {
                    (Some(la), Some(lo)) => {
                        prop_assert!(la.abs() <= 90.0 && lo.abs() <= 180.0);
                        prop_assert!(!(la == 0.0 && lo == 0.0));
                    }
                    (None, None) => {}
                    other => prop_assert!(false, "half a position: {:?}", other),
                }
            }
        }
    }

    /// Random bytes (not even UTF-8) never panic the file reader.
    #[test]
    fn random_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..2000)) {
        let dir = tempfile::tempdir().map_err(|e| TestCaseError::fail(e.to_string()))?;
        let p = dir.path().join("bytes.SRT");
        std::fs::write(&p, &bytes).map_err(|e| TestCaseError::fail(e.to_string()))?;
        let _ = orchard_camera::srt::read_srt(&p, &SrtOptions::default());
    }

    /// Well-formed bracket cues come back with the values written.
    #[test]
    fn bracket_cues_round_trip(vals in proptest::collection::vec((-89.0f64..89.0, -179.0f64..179.0, 0.0f64..500.0), 1..40)) {
        let mut text = String::new();
        for (i, (la, lo, alt)) in vals.iter().enumerate() {
            let ms = i * 33;
            text.push_str(&format!(
                "{}\n00:00:{:02},{:03} --> 00:00:{:02},{:03}\n<font size=\"28\">FrameCnt: {}\n[latitude: {la:.6}] [longitude: {lo:.6}] [rel_alt: {alt:.3} abs_alt: {:.3}]</font>\n\n",
                i + 1, ms / 1000, ms % 1000, (ms + 33) / 1000, (ms + 33) % 1000, i + 1, alt + 100.0
            ));
        }
        let t = parse_srt(&text, Path::new("rt.SRT"), &SrtOptions::default()).map_err(|e| TestCaseError::fail(e.to_string()))?;
        prop_assert_eq!(t.records.len(), vals.len());
        for (r, (la, lo, alt)) in t.records.iter().zip(&vals) {
            let want = |v: f64, d: i32| (v * 10f64.powi(d)).round() / 10f64.powi(d);
            let (wla, wlo) = (want(*la, 6), want(*lo, 6));
            if wla == 0.0 && wlo == 0.0 {
                prop_assert!(r.lat_deg.is_none());
            } else {
                prop_assert!((r.lat_deg.unwrap_or(f64::NAN) - wla).abs() < 1e-9);
                prop_assert!((r.lon_deg.unwrap_or(f64::NAN) - wlo).abs() < 1e-9);
            }
            prop_assert!((r.rel_alt_m.unwrap_or(f64::NAN) - want(*alt, 3)).abs() < 1e-9);
        }
    }
}
