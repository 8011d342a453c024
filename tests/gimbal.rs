//! End-to-end tests of `orchard gimbal simulate|tune|track|config` (issue 7).

use crate::util;

/// The keys FORMATS.md section 5 requires.
const KEYS: [&str; 9] = [
    "rms_pointing_error_deg",
    "peak_pointing_error_deg",
    "camera_rate_jitter_deg_s",
    "transmissibility_db",
    "step_overshoot_pct",
    "step_settling_ms",
    "phase_margin_deg",
    "gain_margin_db",
    "drift_deg_per_min",
];

fn json(s: &str) -> serde_json::Value {
    serde_json::from_str(s).expect("stdout is one JSON object")
}

fn num(v: &serde_json::Value, k: &str) -> f64 {
    v[k].as_f64()
        .unwrap_or_else(|| panic!("{k} is not a number: {}", v[k]))
}

fn write_config(dir: &tempfile::TempDir, name: &str, text: &str) -> String {
    let p = dir.path().join(name);
    std::fs::write(&p, text).expect("write config");
    p.to_string_lossy().into_owned()
}

#[test]
fn default_simulation_meets_the_targets() {
    let v = json(&util::run_ok(&["gimbal", "simulate", "--json"]));
    for k in KEYS {
        assert!(v.get(k).is_some(), "missing key {k}");
    }
    assert!(v["stable"].as_bool().unwrap_or(false), "{}", v["verdict"]);
    // The targets, met by the optimiser's gains shipped as the default.
    assert!(num(&v, "rms_pointing_error_deg") <= 0.035);
    assert!(num(&v, "camera_rate_jitter_deg_s") <= 3.5);
    assert!(num(&v, "step_overshoot_pct") <= 10.0);
    assert!(num(&v, "step_settling_ms") <= 150.0);
    assert!(num(&v, "phase_margin_deg") >= 45.0);
    assert!(num(&v, "gain_margin_db") >= 6.0);
    assert!(num(&v, "drift_deg_per_min") <= 0.1);
    let tr = v["transmissibility_db"].as_object().expect("object");
    let blade = tr["blade_pass_150hz"].as_f64().expect("blade-pass line");
    assert!(blade <= -40.0, "{blade}");
    assert!(tr.values().all(|x| x.as_f64().is_some_and(f64::is_finite)));
}

#[test]
fn bad_configs_give_one_line_errors_naming_the_field() {
    let dir = tempfile::tempdir().expect("tempdir");
    for (text, needle) in [
        (
            "[links.inertia_kgm2]\nroll = -1e-4\n",
            "links.inertia_kgm2.roll",
        ),
        ("[camera]\nmass_kg = -0.31\n", "camera.mass_kg"),
        ("[sim]\ncontrol_rate_hz = 0.0\n", "sim.control_rate_hz"),
        ("[sim]\nphysics_rate_hz = 0.0\n", "sim.physics_rate_hz"),
        (
            "[motor.pitch]\ntorque_limt_nm = 0.1\n",
            "motor.pitch.torque_limt_nm",
        ),
        ("[flight]\nwind_mps = 12.0\n", "flight.wind_mps"),
        ("[sim\n", "config"),
    ] {
        let p = write_config(&dir, "bad.toml", text);
        let out = util::run(&["gimbal", "simulate", &p, "--json"]);
        assert!(!out.status.success(), "{text} was accepted");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(needle), "{text}: stderr {err}");
        assert_eq!(err.trim().lines().count(), 1, "one line: {err}");
        assert!(!err.contains("panicked"), "{err}");
    }
}

#[test]
fn destabilising_gains_give_an_unstable_verdict_without_nan() {
    let dir = tempfile::tempdir().expect("tempdir");
    // Ten times the pitch rate gain and no notch: the bracket resonance goes unstable.
    let p = write_config(
        &dir,
        "hot.toml",
        "[sim]\nduration_s = 5.0\n[controller.axis.pitch]\nrate_kp = 0.17\nnotches = []\n",
    );
    let out = util::run(&["gimbal", "simulate", &p, "--json"]);
    assert_eq!(
        out.status.code(),
        Some(3),
        "exit code for an unstable verdict"
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("unstable"), "{err}");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        !stdout.contains("NaN") && !stdout.contains("null"),
        "{stdout}"
    );
    let v = json(&stdout);
    assert_eq!(v["stable"], serde_json::Value::Bool(false));
    for k in KEYS.iter().filter(|k| **k != "transmissibility_db") {
        assert!(num(&v, k).is_finite(), "{k}");
    }
}

#[test]
fn relay_and_sweep_tuners_report_gains_and_metrics() {
    for method in ["relay", "sweep"] {
        let out = util::run(&["gimbal", "tune", "--method", method, "--json"]);
        // Issue 18: the relay tuner must give a stable loop on the default gimbal.
        if method == "relay" {
            assert_eq!(out.status.code(), Some(0), "{method}: {:?}", out.status);
        } else {
            assert!(
                matches!(out.status.code(), Some(0) | Some(3)),
                "{method}: {:?}",
                out.status
            );
        }
        let v = json(&String::from_utf8_lossy(&out.stdout));
        let axes = v["tuning"]["axes"].as_array().expect("axes");
        assert_eq!(axes.len(), 3, "{method}");
        for a in axes {
            assert!(
                a["gains"]["rate_kp"].as_f64().is_some_and(|x| x > 0.0),
                "{method}: {a}"
            );
            if method == "relay" {
                assert!(num(&a["analysis"], "phase_margin_deg") >= 45.0, "{a}");
                assert!(num(&a["analysis"], "gain_margin_db") >= 6.0, "{a}");
            }
        }
        for k in KEYS {
            assert!(v["metrics"].get(k).is_some(), "{method}: {k}");
        }
        if method == "relay" {
            assert_eq!(v["metrics"]["stable"], serde_json::Value::Bool(true));
        }
    }
}

#[test]
#[ignore = "about 10 s in a debug build; `cargo test -- --ignored` runs it"]
fn optimiser_meets_every_target_and_writes_a_config() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("tuned.toml");
    let o = out.to_string_lossy().into_owned();
    let v = json(&util::run_ok(&[
        "gimbal", "tune", "--method", "optimize", "--json", "--write", &o,
    ]));
    let targets = v["metrics"]["targets"].as_object().expect("targets");
    assert!(
        targets.values().all(|t| t["met"].as_bool() == Some(true)),
        "{targets:?}"
    );
    let again = json(&util::run_ok(&["gimbal", "simulate", &o, "--json"]));
    assert!(again["stable"].as_bool().unwrap_or(false));
}

#[test]
fn tracking_with_drift_estimation_beats_the_plain_servo() {
    let v = json(&util::run_ok(&[
        "gimbal",
        "track",
        "--json",
        "--duration",
        "20",
    ]));
    let a = num(&v["adaptive"], "rms_offset_px");
    let s = num(&v["servo"], "rms_offset_px");
    assert!(a < s, "adaptive {a} px vs servo {s} px");
    assert!(a < 2.0, "{a}");
}

/// A row whose canopy band sinks by 1.5 m over 15 s, filmed by a camera
/// pitching +-3 deg at 0.4 Hz with the drone (issue 18): the frames' CSV.
fn sinking_row_csv() -> String {
    let (h_px, vfov_deg, standoff_m) = (512.0f64, 35.0f64, 6.1f64);
    let f = h_px / 2.0 / (vfov_deg.to_radians() / 2.0).tan();
    let mut s = String::from("t_s,canopy_row_px,camera_tilt_down_deg\n");
    for k in 0..=450 {
        let t = k as f64 / 30.0;
        let height = 0.5 + 1.5 * t / 15.0;
        let tilt = 3.0 * (2.0 * std::f64::consts::PI * 0.4 * t).sin();
        let row = h_px / 2.0 + f * ((height / standoff_m).atan() - tilt.to_radians()).tan();
        s.push_str(&format!("{t:.4},{row:.2},{tilt:.4}\n"));
    }
    s
}

#[test]
fn tracking_from_frames_keeps_the_canopy_centred() {
    let dir = tempfile::tempdir().expect("tempdir");
    let frames = write_config(&dir, "frames.csv", &sinking_row_csv());
    let series = dir.path().join("series.csv");
    let v = json(&util::run_ok(&[
        "gimbal",
        "track",
        "--frames",
        &frames,
        "--series",
        &series.to_string_lossy(),
        "--json",
    ]));
    let hold = num(&v["hold"], "rms_offset_px");
    let servo = num(&v["servo"], "rms_offset_px");
    let adaptive = num(&v["adaptive"], "rms_offset_px");
    // Without tracking the band drifts with the canopy: f (atan(2/D) - atan(0.5/D)) px at the end.
    let f = 256.0 / 17.5f64.to_radians().tan();
    let end = f * ((2.0f64 / 6.1).atan() - (0.5f64 / 6.1).atan());
    assert!(num(&v["hold"], "peak_offset_px") > 0.9 * end, "{v}");
    assert!(servo < 0.2 * hold && adaptive < 0.2 * hold, "{v}");
    let text = std::fs::read_to_string(&series).expect("series");
    assert!(text.starts_with("t_s,hold_px,servo_px,adaptive_px"));
    assert!(text.lines().count() > 1000);
    // A bad file is one line naming the line.
    let bad = write_config(&dir, "bad.csv", "t_s,canopy_row_px\n0,100\nx,1\n");
    let out = util::run(&["gimbal", "track", "--frames", &bad]);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("line 3"), "{err}");
}

#[test]
fn simulate_writes_plots_and_config_round_trips() {
    let dir = tempfile::tempdir().expect("tempdir");
    let d = dir.path().to_string_lossy().into_owned();
    util::run_ok(&["gimbal", "simulate", "--duration", "3", "--plot", &d]);
    for f in [
        "time_series.png",
        "spectra.png",
        "bode_pitch.png",
        "steps.png",
    ] {
        let len = std::fs::metadata(dir.path().join(f))
            .map(|m| m.len())
            .unwrap_or(0);
        assert!(len > 1000, "{f}: {len} bytes");
    }
    let text = util::run_ok(&["gimbal", "config"]);
    let p = write_config(&dir, "default.toml", &text);
    let a = json(&util::run_ok(&[
        "gimbal",
        "simulate",
        &p,
        "--json",
        "--duration",
        "3",
    ]));
    let b = json(&util::run_ok(&[
        "gimbal",
        "simulate",
        "--json",
        "--duration",
        "3",
    ]));
    assert_eq!(a["rms_pointing_error_deg"], b["rms_pointing_error_deg"]);
}

/// Issue 18.3: a rendered row with the canopy rising and waving (15 % grade,
/// 0.5 ft terrain wave) under a hard-mounted camera pitching with the drone
/// (2.5 deg), measured from its frames and replayed through the gimbal
/// simulation, scored against the render's ground truth of the band.
#[cfg(feature = "vision")]
#[test]
fn tracking_from_a_rendered_video_keeps_the_true_canopy_centred() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("row");
    let row = out.to_str().expect("utf-8");
    util::run_ok(&["gimbal", "render-row", "--out", row]);
    let video = out.join("A-inspection.mp4");
    let truth = out.join("A-canopy.csv");
    let (video, truth) = (
        video.to_str().expect("utf-8"),
        truth.to_str().expect("utf-8"),
    );
    // The measurement file, in the format gimbal reads.
    let m = out.join("m.json");
    let m = m.to_str().expect("utf-8");
    util::run_ok(&["gimbal", "measure", video, "--out", m, "--attitude", truth]);
    let log = json(&std::fs::read_to_string(m).expect("m.json"));
    assert_eq!(log["image_height_px"].as_f64(), Some(256.0));
    // 45 deg across 336 px: 2 atan(128 / 405.6) = 35.03 deg.
    assert!((num(&log, "vfov_deg") - 35.03).abs() < 0.01);
    let v = json(&util::run_ok(&[
        "gimbal",
        "track",
        "--measurements",
        m,
        "--truth",
        truth,
        "--json",
    ]));
    let t = |run: &str| num(&v[run], "rms_true_offset_px");
    let recorded = num(&v["recorded_true"], "rms_px");
    let best = t("servo").min(t("adaptive"));
    // Without tracking the band wanders: the video as filmed (pitch and
    // terrain) and the stabilised gimbal holding its first pointing (terrain).
    assert!(recorded > 15.0 && t("hold") > 15.0, "{v}");
    // Tracking removes at least two thirds of the true RMS offset either way.
    assert!(best < recorded / 3.0 && best < t("hold") / 3.0, "{v}");
    // The measure itself: no frame lost, its error well inside the band's swing.
    assert_eq!(v["frames_found"], v["frames"]);
    assert!(num(&v["measure_error"], "rms_px") < 12.0, "{v}");
    // --video measures on the fly: the same report.
    let w = json(&util::run_ok(&[
        "gimbal",
        "track",
        "--video",
        video,
        "--attitude",
        truth,
        "--truth",
        truth,
        "--json",
    ]));
    assert!((num(&w["servo"], "rms_true_offset_px") - t("servo")).abs() < 0.05);
}
