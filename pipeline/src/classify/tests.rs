//! Classifier tests on panoramas sampled straight from the datasets' true
//! temperature field, through a simulated automatic gain (an unknown affine
//! grey mapping per run), sensor noise and a few pixels of misregistration.

use super::decide::{FALLBACK_SCORE_SCALE, abstain};
use super::*;
use ndarray::Array2;
use orchard_datasets::scenario::Scenario;
use orchard_datasets::scene::{Run, Scene};
use orchard_formats::{EmitterSpec, Palette};
use orchard_formats::{Verdict, Zone};
use rand::{Rng, RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use rayon::prelude::*;

/// The tests' random generator: seeded, so every run renders the same panoramas.
fn seeded_rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

/// A standard normal distribution.
fn std_normal() -> Normal<f64> {
    // Mean 0 and standard deviation 1 are valid parameters.
    Normal::new(0.0, 1.0).expect("standard normal")
}

/// Feet per pixel of the FLIR Vue Pro R 336 at 20 ft with a 45 degree field of view.
const FT_PER_PX: f64 = 0.049_313;
/// Height of the panorama's top row and its row count (12.6 ft of view).
const TOP_FT: f64 = 12.3;
const ROWS: usize = 256;
/// Sensor noise, degrees F (NETD ~0.05 C), after stitching's averaging.
const NOISE_F: f64 = 0.08;

#[derive(Clone)]
pub(crate) struct Sim {
    pub scene: Scene,
    pub inspection: Array2<f32>,
    pub baseline: Array2<f32>,
    pub clear: Array2<f32>,
    pub x0_px: f64,
    pub emitters: Vec<EmitterSpec>,
}

#[allow(clippy::too_many_arguments)]
fn render(
    scene: &Scene,
    run: Run,
    x0_ft: f64,
    cols: usize,
    shift: (f64, f64),
    gain: f64,
    offset: f64,
    seed: u64,
) -> Array2<f32> {
    let data: Vec<f32> = (0..ROWS)
        .into_par_iter()
        .flat_map_iter(|y| {
            let mut rng = seeded_rng(seed ^ (y as u64).wrapping_mul(0x9E37));
            let normal = std_normal();
            let h = TOP_FT - (y as f64 + shift.1) * FT_PER_PX;
            (0..cols)
                .map(|x| {
                    let r = x0_ft + (x as f64 + shift.0) * FT_PER_PX;
                    let t = scene.temperature_f(run, r, h) + NOISE_F * normal.sample(&mut rng);
                    (gain * t + offset) as f32
                })
                .collect::<Vec<_>>()
        })
        .collect();
    Array2::from_shape_vec((ROWS, cols), data).expect("shape")
}

pub(crate) fn simulate(name: &str, seed: u64, length_ft: f64, palette: Palette) -> Sim {
    let sc = Scenario::by_name(name).expect("scenario");
    let scene = Scene::new(&sc, seed, length_ft).expect("scene");
    let margin_ft = 6.0;
    let x0_ft = -margin_ft;
    let cols = ((length_ft + 2.0 * margin_ft) / FT_PER_PX) as usize;
    let mut rng = seeded_rng(seed ^ 0xA6C);
    let sign = if palette == Palette::WhiteHot {
        1.0
    } else {
        -1.0
    };
    let mut run = |r: Run, shifted: bool| {
        let gain = sign * rng.random_range(2.0..8.0);
        let offset = rng.random_range(-300.0..300.0);
        let shift = if shifted {
            (rng.random_range(-2.0..2.0), rng.random_range(-2.0..2.0))
        } else {
            (0.0, 0.0)
        };
        render(&scene, r, x0_ft, cols, shift, gain, offset, rng.next_u64())
    };
    let inspection = run(Run::Inspection, false);
    let baseline = run(Run::Baseline, true);
    let clear = run(Run::Clear, true);
    let emitters = scene
        .emitters
        .iter()
        .map(|e| EmitterSpec {
            id: e.id.clone(),
            position_ft: e.position_ft,
        })
        .collect();
    Sim {
        scene,
        inspection,
        baseline,
        clear,
        x0_px: -x0_ft / FT_PER_PX,
        emitters,
    }
}

pub(crate) fn classify_sim(
    sim: &Sim,
    palette: Palette,
) -> Result<(RowEffects, RowClassification), Error> {
    classify_sim_with(sim, palette, true)
}

/// As [`classify_sim`], with or without the clear run.
pub(crate) fn classify_sim_with(
    sim: &Sim,
    palette: Palette,
    with_clear: bool,
) -> Result<(RowEffects, RowClassification), Error> {
    let input = RowInput {
        id: "A",
        kind: sim.scene.emitter_kind,
        emitters: &sim.emitters,
        inspection: sim.inspection.view(),
        baseline: sim.baseline.view(),
        clear: with_clear.then(|| sim.clear.view()),
        ft_per_px: FT_PER_PX,
        x0_px: sim.x0_px,
        palette,
    };
    let fx = row_effects(&input)?;
    let c = classify_row(
        &input,
        &fx,
        fx.polarity.polarity,
        &ClassifierConfig::default(),
    )?;
    Ok((fx, c))
}

/// Wrong conclusive calls; an `inconclusive` emitter is not a mistake but
/// counts against the abstention budget: the rendered flights here show their
/// spray well above the pixel noise, where at most 5 % of the emitters may be
/// inconclusive (issue 12's target), so more than that is reported as a mistake too.
fn mistakes(sim: &Sim, c: &RowClassification) -> Vec<String> {
    let mut out = Vec::new();
    let n_inconclusive = c
        .emitters
        .iter()
        .filter(|r| r.status == Status::Inconclusive)
        .count();
    if n_inconclusive * 20 > c.emitters.len() {
        out.push(format!(
            "{n_inconclusive} of {} emitters inconclusive (verdict {:?}: {:?}; {:?})",
            c.emitters.len(),
            c.verdict,
            c.verdict_reason,
            c.emitters
                .iter()
                .filter(|r| r.status == Status::Inconclusive)
                .map(|r| format!("{}: {}", r.id, r.reason.as_deref().unwrap_or("")))
                .collect::<Vec<_>>()
        ));
    }
    for ((t, r), f) in sim.scene.emitters.iter().zip(&c.emitters).zip(&c.features) {
        if r.status == Status::Inconclusive {
            continue;
        }
        if t.status != r.status || t.zone != r.zone {
            out.push(format!(
                "{}: truth {:?}/{:?} got {:?}/{:?} ({f:?})",
                t.id, t.status, t.zone, r.status, r.zone
            ));
        }
    }
    out
}

#[test]
#[ignore = "diagnostic printout for tuning"]
fn print_features() -> Result<(), Error> {
    for (name, seed, pal) in [
        ("hadar-hot", 3, Palette::WhiteHot),
        ("hadar-cold", 5, Palette::BlackHot),
        ("spinner-cold", 3, Palette::WhiteHot),
        ("spinner-hot", 4, Palette::WhiteHot),
        ("clean", 2, Palette::WhiteHot),
    ] {
        let len = Scenario::by_name(name).expect("scenario").default_length_ft;
        let sim = simulate(name, seed, len, pal);
        let (fx, c) = classify_sim(&sim, pal)?;
        println!(
            "== {name} seed {seed}: polarity {:?} truth {:?} warnings {:?}",
            fx.polarity,
            sim.scene.spray_polarity(),
            c.warnings
        );
        let hft = |y: f64| TOP_FT - y * FT_PER_PX;
        println!(
            "band top {:.2} ft bottom {:.2} ft",
            hft(c.canopy_band_px.0),
            hft(c.canopy_band_px.1)
        );
        for ((t, r), f) in sim.scene.emitters.iter().zip(&c.emitters).zip(&c.features) {
            println!(
                "{:>4} {:>12} {:>6} | {:>12} {:>6} {:.2} | up {:?} lo {:?} ex {:.2} @ {:.1} ft dx {:.2} ft",
                t.id,
                format!("{:?}", t.status),
                format!("{:?}", t.zone.map(|z| z.as_str())),
                format!("{:?}", r.status),
                format!("{:?}", r.zone.map(|z| z.as_str())),
                r.score,
                f.remaining_upper.map(|v| (v * 100.0).round() / 100.0),
                f.remaining_lower.map(|v| (v * 100.0).round() / 100.0),
                f.excess_peak,
                f.excess_height_ft,
                (f.x_px - (sim.x0_px + t.position_ft / FT_PER_PX)) * FT_PER_PX,
            );
        }
    }
    Ok(())
}

#[test]
fn hadar_hot_experiment_one_is_recovered() -> Result<(), Error> {
    let sim = simulate("hadar-hot", 3, 78.0, Palette::WhiteHot);
    let (fx, c) = classify_sim(&sim, Palette::WhiteHot)?;
    assert_eq!(fx.polarity.polarity, SprayPolarity::Cooling);
    let m = mistakes(&sim, &c);
    assert!(m.is_empty(), "{m:#?}");
    Ok(())
}

#[test]
fn every_scenario_both_palettes_on_unseen_seeds() -> Result<(), Error> {
    // Seeds other than the ones the thresholds were looked at with (3, 4, 5, 2).
    for (name, seed, pal) in [
        ("hadar-hot", 11, Palette::BlackHot),
        ("hadar-cold", 12, Palette::WhiteHot),
        ("spinner-cold", 13, Palette::BlackHot),
        ("spinner-hot", 14, Palette::WhiteHot),
        ("clean", 15, Palette::WhiteHot),
    ] {
        let len = Scenario::by_name(name).expect("scenario").default_length_ft;
        let sim = simulate(name, seed, len, pal);
        let (fx, c) = classify_sim(&sim, pal)?;
        assert_eq!(fx.polarity.polarity, sim.scene.spray_polarity(), "{name}");
        let m = mistakes(&sim, &c);
        assert!(m.is_empty(), "{name} seed {seed}: {m:#?}");
        assert_eq!(c.emitters.len(), sim.emitters.len());
    }
    Ok(())
}

#[test]
fn mixed_long_row() -> Result<(), Error> {
    let sim = simulate("mixed-long", 21, 300.0, Palette::WhiteHot);
    let (_, c) = classify_sim(&sim, Palette::WhiteHot)?;
    let m = mistakes(&sim, &c);
    assert!(m.len() <= 1, "{m:#?}");
    Ok(())
}

// ---- rows without a clear run ----

#[test]
#[ignore = "diagnostic printout for tuning the no-clear fallback"]
fn print_features_without_clear() -> Result<(), Error> {
    for (name, seed, pal) in [
        ("hadar-hot", 3, Palette::WhiteHot),
        ("hadar-cold", 5, Palette::BlackHot),
        ("spinner-cold", 3, Palette::WhiteHot),
        ("spinner-hot", 4, Palette::WhiteHot),
    ] {
        let len = Scenario::by_name(name).expect("scenario").default_length_ft;
        let sim = simulate(name, seed, len, pal);
        let (fx, c) = classify_sim_with(&sim, pal, false)?;
        println!("== {name} seed {seed}: {:?} {:?}", fx.polarity, c.warnings);
        for ((t, r), f) in sim.scene.emitters.iter().zip(&c.emitters).zip(&c.features) {
            println!(
                "{:>4} {:?}/{:?} -> {:?}/{:?} {:.2} | up {:?} lo {:?} ex {:.2}",
                t.id,
                t.status,
                t.zone,
                r.status,
                r.zone,
                r.score,
                f.remaining_upper,
                f.remaining_lower,
                f.excess_peak
            );
        }
    }
    Ok(())
}

/// Faults and zones of every scenario, both palettes, both polarities, with
/// the clear run withheld: the unsprayed reference comes from the baseline.
#[test]
fn without_clear_run_every_scenario_both_palettes() -> Result<(), Error> {
    for (name, seed, pal, max_mistakes) in [
        ("hadar-hot", 31, Palette::WhiteHot, 0),
        ("hadar-hot", 32, Palette::BlackHot, 0),
        ("hadar-cold", 33, Palette::WhiteHot, 0),
        ("hadar-cold", 34, Palette::BlackHot, 0),
        ("spinner-cold", 35, Palette::BlackHot, 0),
        ("spinner-hot", 36, Palette::WhiteHot, 0),
        ("clean", 37, Palette::WhiteHot, 0),
    ] {
        let len = Scenario::by_name(name).expect("scenario").default_length_ft;
        let sim = simulate(name, seed, len, pal);
        let (fx, c) = classify_sim_with(&sim, pal, false)?;
        assert!(fx.is_fallback());
        assert_eq!(
            fx.polarity.polarity,
            sim.scene.spray_polarity(),
            "{name} {pal:?}"
        );
        assert!(
            c.warnings.iter().any(|w| w.starts_with("no clear run")),
            "{:?}",
            c.warnings
        );
        let m = mistakes(&sim, &c);
        assert!(
            m.len() <= max_mistakes,
            "{name} seed {seed} {pal:?}: {m:#?}"
        );
        assert_eq!(c.emitters.len(), sim.emitters.len());
    }
    Ok(())
}

/// With the clear run withheld the scores are pulled toward 0.5 and the
/// polarity confidence is lower than with it, for the same panoramas.
#[test]
fn without_clear_run_scores_and_confidence_are_lower() -> Result<(), Error> {
    let sim = simulate("hadar-hot", 3, 78.0, Palette::WhiteHot);
    let (fx_c, c_c) = classify_sim_with(&sim, Palette::WhiteHot, true)?;
    let (fx_n, c_n) = classify_sim_with(&sim, Palette::WhiteHot, false)?;
    assert!(!fx_c.is_fallback() && fx_n.is_fallback());
    assert!(fx_n.polarity.confidence < fx_c.polarity.confidence);
    assert!(!c_c.warnings.iter().any(|w| w.starts_with("no clear run")));
    // The reported score is the shipped calibration (monotone) of the raw one.
    for r in &c_n.emitters {
        let bound = super::calibrate::calibrated_score(r.status, 0.5 + 0.5 * FALLBACK_SCORE_SCALE);
        assert!(r.score <= bound + 1e-12, "{r:?}");
    }
    Ok(())
}

/// Without a clear run and without any unsprayed canopy beyond the row's
/// outer emitters in view (panoramas cropped half a spacing beyond them), the
/// unsprayed level still follows from the wetting modulation between the
/// emitters.
#[test]
fn without_clear_run_from_the_modulation_alone() -> Result<(), Error> {
    for (name, seed, pal) in [
        ("hadar-hot", 41, Palette::WhiteHot),
        ("hadar-cold", 42, Palette::BlackHot),
        ("spinner-hot", 43, Palette::BlackHot),
        ("spinner-cold", 44, Palette::WhiteHot),
    ] {
        let len = Scenario::by_name(name).expect("scenario").default_length_ft;
        let mut sim = simulate(name, seed, len, pal);
        let g = ZoneGeometry::of(sim.scene.emitter_kind);
        let first = sim.emitters[0].position_ft;
        let last = sim.emitters[sim.emitters.len() - 1].position_ft;
        let col = |ft: f64| (sim.x0_px + ft / FT_PER_PX).round() as usize;
        let (a, b) = (
            col(first - 0.5 * g.spacing_ft),
            col(last + 0.5 * g.spacing_ft),
        );
        let crop = |p: &Array2<f32>| p.slice(ndarray::s![.., a..b]).to_owned();
        sim.inspection = crop(&sim.inspection);
        sim.baseline = crop(&sim.baseline);
        sim.clear = crop(&sim.clear);
        sim.x0_px -= a as f64;
        let (fx, c) = classify_sim_with(&sim, pal, false)?;
        assert_eq!(fx.polarity.polarity, sim.scene.spray_polarity(), "{name}");
        let m = mistakes(&sim, &c);
        assert!(m.is_empty(), "{name} seed {seed} {pal:?}: {m:#?}");
    }
    Ok(())
}

/// A "baseline" that was never sprayed (the clear run passed as baseline) has
/// no wetting pattern: without a clear run the row is `not_judgeable`, with one
/// clear reason and what to do, instead of inventing faults or failing; its
/// polarity reading carries no weight in the flight's vote.
#[test]
fn without_clear_run_an_unsprayed_baseline_is_not_judgeable() -> Result<(), Error> {
    let sim = simulate("hadar-hot", 45, 40.0, Palette::WhiteHot);
    let input = RowInput {
        id: "A",
        kind: sim.scene.emitter_kind,
        emitters: &sim.emitters,
        inspection: sim.inspection.view(),
        baseline: sim.clear.view(),
        clear: None,
        ft_per_px: FT_PER_PX,
        x0_px: sim.x0_px,
        palette: Palette::WhiteHot,
    };
    let fx = row_effects(&input)?;
    assert_eq!(fx.polarity.confidence, 0.0);
    assert_eq!(flight_polarity(&[fx.polarity]), None);
    let c = classify_row(
        &input,
        &fx,
        fx.polarity.polarity,
        &ClassifierConfig::default(),
    )?;
    assert_eq!(c.verdict, Verdict::NotJudgeable);
    let reason = c.verdict_reason.as_deref().unwrap_or_default();
    assert!(
        reason.contains("no clear run") && reason.contains("fly the clear run"),
        "{reason}"
    );
    assert_eq!(inconclusive_ids(&c).len(), c.emitters.len());
    assert!(c.marks.is_empty());
    Ok(())
}

// ---- abstention ----

fn inconclusive_ids(c: &RowClassification) -> Vec<&str> {
    c.emitters
        .iter()
        .filter(|r| r.status == Status::Inconclusive)
        .map(|r| r.id.as_str())
        .collect()
}

/// Emitters the inspection video never filmed (the pass ended early) are
/// `inconclusive` with a reason that says so, never `ok`; the filmed ones are
/// still called right.
#[test]
fn unfilmed_emitters_are_inconclusive_not_ok() -> Result<(), Error> {
    let mut sim = simulate("hadar-hot", 51, 60.0, Palette::WhiteHot);
    // The inspection stops at 40 ft: every column past it is uncovered.
    let cut = (sim.x0_px + 40.0 / FT_PER_PX) as usize;
    sim.inspection
        .slice_mut(ndarray::s![.., cut..])
        .fill(f32::NAN);
    let (_, c) = classify_sim(&sim, Palette::WhiteHot)?;
    assert_eq!(c.verdict, Verdict::Judged);
    for (t, r) in sim.scene.emitters.iter().zip(&c.emitters) {
        if t.position_ft > 42.0 {
            assert_eq!(
                r.status,
                Status::Inconclusive,
                "{} at {} ft",
                t.id,
                t.position_ft
            );
            assert!(
                r.reason.as_deref().is_some_and(|w| w.contains("cover")),
                "{r:?}"
            );
        }
        if t.position_ft < 37.0 {
            assert_ne!(
                r.status,
                Status::Inconclusive,
                "{} at {} ft: {r:?}",
                t.id,
                t.position_ft
            );
            assert_eq!((r.status, r.zone), (t.status, t.zone), "{}", t.id);
        }
    }
    Ok(())
}

/// Adds zero-mean noise of `k` times each panorama's own spread of values.
fn bury_in_noise(a: &mut Array2<f32>, k: f64, seed: u64) {
    let v: Vec<f64> = a
        .iter()
        .filter(|v| v.is_finite())
        .map(|&v| f64::from(v))
        .collect();
    let mean = v.iter().sum::<f64>() / v.len() as f64;
    let sd = (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / v.len() as f64).sqrt();
    let mut rng = seeded_rng(seed);
    let normal = std_normal();
    a.mapv_inplace(|x| x + (k * sd * normal.sample(&mut rng)) as f32);
}

/// A spray buried in noise (every panorama's pixel noise several times the
/// whole scene's contrast): the row is `not_judgeable`, with advice, and makes
/// no fault call at all, though the flight has faults.
#[test]
fn a_spray_the_video_cannot_show_is_not_judged() -> Result<(), Error> {
    let mut sim = simulate("hadar-hot", 52, 60.0, Palette::WhiteHot);
    assert!(sim.scene.emitters.iter().any(|e| e.status != Status::Ok));
    bury_in_noise(&mut sim.inspection, 4.0, 1);
    bury_in_noise(&mut sim.baseline, 4.0, 2);
    bury_in_noise(&mut sim.clear, 4.0, 3);
    let input = RowInput {
        id: "A",
        kind: sim.scene.emitter_kind,
        emitters: &sim.emitters,
        inspection: sim.inspection.view(),
        baseline: sim.baseline.view(),
        clear: Some(sim.clear.view()),
        ft_per_px: FT_PER_PX,
        x0_px: sim.x0_px,
        palette: Palette::WhiteHot,
    };
    // The row is classified as not judgeable (never failed); it must never
    // make fault calls.
    let fx = row_effects(&input)?;
    match classify_row(
        &input,
        &fx,
        fx.polarity.polarity,
        &ClassifierConfig::default(),
    ) {
        Err(e) => panic!("a row with unreadable spray must be not judgeable, not fail: {e}"),
        Ok(c) => {
            assert_eq!(c.verdict, Verdict::NotJudgeable, "{:?}", c.warnings);
            assert!(
                c.verdict_reason
                    .as_deref()
                    .is_some_and(|r| r.contains("fly again")),
                "{:?}",
                c.verdict_reason
            );
            assert_eq!(inconclusive_ids(&c).len(), c.emitters.len());
            assert!(c.marks.is_empty());
        }
    }
    Ok(())
}

/// The abstention rule itself: a plug call close to a working emitter's ratio
/// (in units of the row's ratio noise) becomes inconclusive; a clear one stays.
#[test]
fn weak_fault_calls_abstain_by_the_row_noise() {
    let f = |u: f64| EmitterFeatures {
        x_px: 0.0,
        remaining_upper: Some(u),
        remaining_lower: Some(1.0),
        excess_peak: 0.0,
        excess_height_ft: 5.0,
    };
    let call = |_r: f64| Decision {
        status: Status::PartialPlug,
        zone: Some(Zone::Upper),
        score: 0.9,
        reason: None,
    };
    // Noise 0.05: a ratio of 0.7 is 6 widths below 1 -> kept.
    let d = abstain(call(0.7), &f(0.7), 1.0, 0.05, false);
    assert_eq!(d.status, Status::PartialPlug);
    // Noise 0.2: the same ratio is 1.5 widths below 1 -> inconclusive.
    let d = abstain(call(0.7), &f(0.7), 1.0, 0.2, false);
    assert_eq!(d.status, Status::Inconclusive);
    assert!(
        d.reason
            .as_deref()
            .is_some_and(|r| r.contains("noise widths"))
    );
    // Thin coverage wins over everything else.
    let d = abstain(call(0.1), &f(0.1), 0.3, 0.05, false);
    assert!(
        d.reason.as_deref().is_some_and(|r| r.contains("30 %")),
        "{d:?}"
    );
}

/// Issue 16, item 4: an inspection that ends inside the row (a short video).
/// The inspection is cut a little past an emitter, so that emitter's canopy
/// core is filmed but part of the window its extra water is searched in is
/// not. No emitter may be called a gusher it is not from that edge, and the
/// emitters beyond the cut are `inconclusive` with a reason, never `ok`.
#[test]
fn an_inspection_ending_inside_the_row_makes_no_edge_gusher() -> Result<(), Error> {
    for (name, seed, pal) in [
        ("spinner-cold", 13, Palette::BlackHot),
        ("hadar-hot", 53, Palette::WhiteHot),
    ] {
        let len = Scenario::by_name(name).expect("scenario").default_length_ft;
        let sim = simulate(name, seed, len, pal);
        let g = ZoneGeometry::of(sim.scene.emitter_kind);
        let n = sim.emitters.len();
        // Every faulty emitter of the middle half and its ok neighbours, cut at
        // 0.35 and 0.45 spacings past them (beyond the core, inside the window).
        let mut cuts = Vec::new();
        for (j, t) in sim
            .scene
            .emitters
            .iter()
            .enumerate()
            .take(3 * n / 4)
            .skip(n / 4)
        {
            let next_ok = sim
                .scene
                .emitters
                .get(j + 1)
                .is_some_and(|e| e.status == Status::Ok);
            if t.status != Status::Ok || next_ok {
                for frac in [0.35, 0.45] {
                    cuts.push(t.position_ft + frac * g.spacing_ft);
                }
            }
        }
        assert!(cuts.len() >= 4, "{name}: {cuts:?}");
        for cut_ft in cuts {
            let mut s = sim.clone();
            let col = (s.x0_px + cut_ft / FT_PER_PX).round() as usize;
            s.inspection
                .slice_mut(ndarray::s![.., col..])
                .fill(f32::NAN);
            let (_, c) = classify_sim(&s, pal)?;
            for (t, r) in s.scene.emitters.iter().zip(&c.emitters) {
                if r.status == Status::Gusher {
                    assert_eq!(
                        t.status,
                        Status::Gusher,
                        "{name}: cut at {cut_ft:.1} ft: {} at {} ft called a gusher ({r:?})",
                        t.id,
                        t.position_ft
                    );
                }
                if t.position_ft - g.core_half_ft > cut_ft + 0.1 {
                    assert_eq!(
                        r.status,
                        Status::Inconclusive,
                        "{name}: cut {cut_ft:.1} ft: {r:?}"
                    );
                    assert!(
                        r.reason.as_deref().is_some_and(|w| w.contains("cover")),
                        "{r:?}"
                    );
                }
            }
        }
    }
    Ok(())
}
