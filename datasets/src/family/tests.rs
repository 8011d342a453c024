//! Tests of the scene families: the default is the original model, every
//! family has its structure, and the truth is what the physics renders.

use super::drift::Drift;
use super::spray::{Spray, wetting};
use super::trellis::Trellis;
use super::*;
use crate::formats::{Status, Zone};
use crate::scene::Material;

fn scenario(name: &str) -> Scenario {
    Scenario::by_name(name).expect("built-in scenario")
}

/// Builds a scene of `family` and hands back the spray model with it.
fn built(family: &str, name: &str, seed: u64, length_ft: f64) -> (Scene, FamilyReport, Spray) {
    let s = scenario(name);
    let mut sc = Scene::new(&s, seed, length_ft).expect("scene");
    let (report, spray) = match family {
        "trellis" => {
            let t = Trellis::build(&mut sc, &s);
            (t.report(), t.into_spray())
        }
        _ => {
            let d = Drift::build(&mut sc, &s);
            (d.report(), d.into_spray())
        }
    };
    (sc, report, spray)
}

#[test]
fn orchard_is_the_original_model_and_unknown_names_fail() -> Result<(), Error> {
    let s = scenario("hadar-hot");
    let a = Scene::new(&s, 4, 30.0)?;
    let b = Scene::with_family(&s, 4, 30.0, "orchard")?;
    assert_eq!(b.family_name(), "orchard");
    assert!(b.family_report().is_none());
    for i in 0..300 {
        let (x, y) = (i as f64 * 0.1, (i % 40) as f64 * 0.3);
        for run in Run::ALL {
            assert_eq!(a.sample(run, x, y), b.sample(run, x, y));
        }
    }
    assert_eq!(a.emitters, b.emitters);
    let e = Scene::with_family(&s, 4, 30.0, "vineyard").expect_err("unknown family");
    assert!(
        e.to_string().contains("trellis") && e.to_string().contains("vineyard"),
        "{e}"
    );
    Ok(())
}

#[test]
fn families_have_their_structure_and_are_seeded() -> Result<(), Error> {
    let s = scenario("hadar-hot");
    for (family, want) in [
        (
            "trellis",
            &[
                "Leaf",
                "Trunk",
                "Pole",
                "Line",
                "Ground",
                "Background",
                "Emitter",
            ][..],
        ),
        (
            "drift",
            &["Leaf", "Trunk", "Line", "Ground", "Background", "Emitter"][..],
        ),
    ] {
        let sc = Scene::with_family(&s, 3, 60.0, family)?;
        assert_eq!(sc.family_name(), family);
        let mut counts = std::collections::HashMap::new();
        let (mut gaps, mut inner) = (0usize, 0usize);
        for i in 0..600 {
            for j in 0..130 {
                let (x, y) = (i as f64 * 0.1 + 0.013, -0.5 + j as f64 * 0.1);
                let m = sc.sample(Run::Clear, x, y).material;
                *counts.entry(format!("{m:?}")).or_insert(0usize) += 1;
                if (3.5..8.5).contains(&y) {
                    inner += 1;
                    gaps += usize::from(m == Material::Background);
                }
            }
        }
        for m in want {
            assert!(
                counts.get(*m).copied().unwrap_or(0) > 5,
                "{family} {m}: {counts:?}"
            );
        }
        let frac = gaps as f64 / inner as f64;
        let range = if family == "trellis" {
            0.12..0.6
        } else {
            0.02..0.4
        };
        assert!(range.contains(&frac), "{family}: gap fraction {frac}");
        let again = Scene::with_family(&s, 3, 60.0, family)?;
        let other = Scene::with_family(&s, 4, 60.0, family)?;
        assert_eq!(
            sc.temperature_f(Run::Inspection, 12.3, 4.5),
            again.temperature_f(Run::Inspection, 12.3, 4.5)
        );
        assert_ne!(
            sc.temperature_f(Run::Clear, 12.3, 4.5),
            other.temperature_f(Run::Clear, 12.3, 4.5)
        );
    }
    Ok(())
}

/// Every fault is refined to nozzles of its truth zone, and the wetness the
/// renderer paints at each nozzle's plume centre follows its flow: plugged
/// nozzles lose most of their wetting, partly plugged ones part of it, the
/// unit's other nozzles keep theirs (less when a gusher takes the pressure).
#[test]
fn truth_zone_and_flow_are_what_the_spray_renders() {
    let mut single_nozzle_faults = 0;
    for family in ["trellis", "drift"] {
        for seed in 1..=6 {
            let (sc, report, spray) = built(family, "mixed-long", seed, 120.0);
            let zones = &report.spray.nozzle_zones;
            for d in &report.spray.faults {
                let u = sc
                    .emitters
                    .iter()
                    .position(|e| e.id == d.id)
                    .expect("fault unit");
                let e = &sc.emitters[u];
                assert_eq!(
                    (e.status, e.zone, e.flow_fraction),
                    (d.status, Some(d.zone), d.flow_fraction)
                );
                for &k in &d.nozzles {
                    assert!(
                        d.zone == Zone::Whole || zones[k] == d.zone,
                        "{family} {d:?}"
                    );
                }
                let in_zone = zones
                    .iter()
                    .filter(|z| d.zone == Zone::Whole || **z == d.zone)
                    .count();
                if d.nozzles.len() < in_zone {
                    single_nozzle_faults += 1;
                }
                let gusher = d.status == Status::Gusher;
                for k in 0..zones.len() {
                    let own_base = spray.own_wetting(Run::Baseline, u, k);
                    let own_insp = spray.own_wetting(Run::Inspection, u, k);
                    let hit = d.nozzles.contains(&k);
                    let ratio = own_insp / own_base;
                    let ok = match (d.status, hit) {
                        (Status::Plug, true) | (Status::Gusher, true) => own_insp == 0.0,
                        (Status::PartialPlug, true) => (0.3..0.9).contains(&ratio),
                        (_, false) if gusher => (0.7..1.0).contains(&ratio),
                        (_, false) => ratio == 1.0,
                        _ => false,
                    };
                    assert!(
                        ok,
                        "{family} seed {seed} {} nozzle {k} hit={hit}: {own_insp:.3} vs {own_base:.3}",
                        d.id
                    );
                    // What the renderer paints there drops with it.
                    if hit && d.status == Status::Plug {
                        let cb = spray.plume_centre(Run::Baseline, u, k);
                        let ci = spray.plume_centre(Run::Inspection, u, k);
                        let base = spray.wetness(Run::Baseline, cb.0, cb.1);
                        let insp = spray.wetness(Run::Inspection, ci.0, ci.1);
                        assert!(
                            insp < 0.8 * base,
                            "{family} seed {seed} {} nozzle {k}: {insp:.3} vs {base:.3}",
                            d.id
                        );
                    }
                }
            }
            // Healthy units spray the same in both runs (up to the wind change).
            for (u, e) in sc.emitters.iter().enumerate() {
                if e.status == Status::Ok {
                    for k in 0..zones.len() {
                        let (cb, ci) = (
                            spray.plume_centre(Run::Baseline, u, k),
                            spray.plume_centre(Run::Inspection, u, k),
                        );
                        let (b, i) = (
                            spray.wetness(Run::Baseline, cb.0, cb.1),
                            spray.wetness(Run::Inspection, ci.0, ci.1),
                        );
                        assert!(
                            (b - i).abs() < 0.15 * b.max(0.1)
                                || report.spray.faults.iter().any(|d| {
                                    let v =
                                        sc.emitters.iter().position(|x| x.id == d.id).unwrap_or(0);
                                    v.abs_diff(u) <= 1
                                }),
                            "{family} seed {seed} healthy {} nozzle {k}: {b} vs {i}",
                            e.id
                        );
                    }
                }
            }
        }
    }
    assert!(
        single_nozzle_faults > 3,
        "nozzle-level faults drawn: {single_nozzle_faults}"
    );
}

#[test]
fn gusher_jets_land_half_a_foot_to_three_feet_away_in_any_direction() {
    let (mut up, mut down, mut left, mut right) = (0, 0, 0, 0);
    for family in ["trellis", "drift"] {
        for seed in 1..=12 {
            let (sc, report, spray) = built(family, "mixed-long", seed, 120.0);
            for d in report
                .spray
                .faults
                .iter()
                .filter(|d| d.status == Status::Gusher)
            {
                let (dx, dy) = d.jet_landing_ft.expect("gusher lands");
                let dist = (dx * dx + dy * dy).sqrt();
                assert!((0.5 - 1e-9..=3.0 + 1e-9).contains(&dist), "{dist}");
                let e = sc.emitters.iter().find(|e| e.id == d.id).expect("unit");
                let j = e.jet.expect("truth jet");
                let spot = wetting(d.spot_dose.expect("dose")).min(0.97);
                assert!(spray.wetness(Run::Inspection, j.to.0, j.to.1) >= spot - 1e-9);
                let dose = d.spot_dose.unwrap_or(0.0);
                assert!((0.4..=1.6).contains(&dose));
                up += usize::from(dy > 0.3);
                down += usize::from(dy < -0.3);
                left += usize::from(dx < -0.3);
                right += usize::from(dx > 0.3);
            }
        }
    }
    assert!(
        up > 0 && down > 0 && left > 0 && right > 0,
        "{up} {down} {left} {right}"
    );
}

#[test]
fn drift_plumes_vary_by_half_and_spray_effects_span_weak_to_strong() {
    let (mut lo, mut hi) = (f64::MAX, f64::MIN);
    let (mut sunny, mut weak, mut strong) = (0, 0, 0);
    for seed in 1..=30 {
        let (_, r, _) = built("drift", "hadar-hot", seed, 30.0);
        lo = lo.min(r.spray.plume_size_range.0);
        hi = hi.max(r.spray.plume_size_range.1);
        assert!((0.3 - 1e-9..=20.0 + 1e-9).contains(&r.effect_x_noise));
        assert!(r.effect_f < 0.0, "hot day: the spray cools");
        weak += usize::from(r.effect_x_noise < 1.0);
        strong += usize::from(r.effect_x_noise > 5.0);
        sunny += usize::from(r.sunny);
        let wind = r.spray.wind_dx_ft[1].abs();
        assert!((0.5..=2.3).contains(&wind), "{wind}");
    }
    assert!(lo < 0.6 && hi > 1.4, "plume sizes {lo}..{hi}");
    assert!(
        weak > 0 && strong > 0 && sunny > 0 && sunny < 30,
        "{weak} {strong} {sunny}"
    );
}

/// The apparent spray effect measured on the rendered leaves (wet minus dry
/// leaves of the same run) has the drawn sign and size: near zero when the
/// family drew less than the pixel noise, clearly visible when it drew more.
#[test]
fn the_rendered_spray_effect_is_the_drawn_one() -> Result<(), Error> {
    for family in ["trellis", "drift"] {
        for (name, seed) in [("hadar-hot", 2u64), ("hadar-cold", 5), ("spinner-hot", 7)] {
            let s = scenario(name);
            let sc = Scene::with_family(&s, seed, 24.0, family)?;
            let r = sc.family_report().ok_or(Error::InvalidOption {
                message: "no report".into(),
            })?;
            let (mut wet, mut nw, mut dry, mut nd) = (0.0, 0, 0.0, 0);
            for i in 0..480 {
                for j in 0..100 {
                    let (x, y) = (i as f64 * 0.05, 1.0 + j as f64 * 0.1);
                    let smp = sc.sample(Run::Baseline, x, y);
                    if smp.material != Material::Leaf {
                        continue;
                    }
                    let clear = sc.sample(Run::Clear, x, y).temperature_f;
                    let air_shift = sc.conditions(Run::Baseline).air_temp_f
                        - sc.conditions(Run::Clear).air_temp_f;
                    let d = smp.temperature_f - clear - air_shift;
                    if (0.5..0.7).contains(&smp.wetness) {
                        wet += d;
                        nw += 1;
                    } else if smp.wetness < 0.02 {
                        dry += d;
                        nd += 1;
                    }
                }
            }
            assert!(
                nw > 100 && nd > 20,
                "{family} {name}: {nw} wet, {nd} dry leaf points"
            );
            let measured = wet / nw as f64 - dry / nd as f64;
            // At W = 0.6 exactly the effect is effect_f; the 0.5-0.7 bin spans +-17 %,
            // and the airborne mist and the wet-film shading add a little.
            let tol = 0.25 * r.effect_f.abs() + 0.06;
            assert!(
                (measured - r.effect_f).abs() < tol,
                "{family} {name} seed {seed}: measured {measured:.3} F, drawn {:.3} F",
                r.effect_f
            );
            assert_eq!(
                sc.spray_polarity() == crate::formats::SprayPolarity::Cooling,
                r.effect_f < 0.0
            );
        }
    }
    Ok(())
}
