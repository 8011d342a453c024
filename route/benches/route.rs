//! Route planner and in-line detector speed (targets of issue 8: 100 rows < 10 ms,
//! 1000 rows < 200 ms, 200 flagged sections < 1 s).
//!
//! `cargo bench -p orchard-route --bench route`

use std::hint::black_box;
use std::path::Path;
use std::time::Duration;

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use orchard_route::inline::{
    DetectConfig, FaultConfig, Installation, SprayConfig, detect, simulate,
};
use orchard_route::{
    Orchard, OrchardConfig, SectionRef, export, plan_coverage, plan_targeted, wpml,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const SAMPLE: &str = include_str!("../data/ORCHARD.toml");

/// `rows` rows of about 107 ft, 4 ft apart (so that even the 1000th row, 4000 ft
/// from home, fits in one battery).
fn orchard(rows: usize) -> Orchard {
    let text = SAMPLE
        .replace("rows = 8", &format!("rows = {rows}"))
        .replace("row_spacing_ft = 12.0", "row_spacing_ft = 4.0")
        .replace("lon = -85.2578 }", "lon = -85.2586 }");
    let cfg = OrchardConfig::from_toml(&text, "bench").expect("sample orchard parses");
    Orchard::new(cfg, Path::new(".")).expect("sample orchard builds")
}

fn flags(o: &Orchard, n: usize, seed: u64) -> Vec<SectionRef> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut out: Vec<SectionRef> = Vec::new();
    while out.len() < n {
        let r = &o.rows[rng.random_range(0..o.rows.len())];
        let s = SectionRef {
            row: r.id.clone(),
            section: rng.random_range(1..=r.sections),
        };
        // Non-adjacent, so that every flagged section is its own leg.
        if !out
            .iter()
            .any(|f| f.row == s.row && f.section.abs_diff(s.section) <= 1)
        {
            out.push(s);
        }
    }
    out
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("route");
    g.warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(3))
        .sample_size(20);
    for rows in [100usize, 1000] {
        let o = orchard(rows);
        g.bench_with_input(
            BenchmarkId::new("coverage_plan", format!("{rows}_rows")),
            &o,
            |b, o| b.iter(|| plan_coverage(black_box(o), 2.0).expect("plan")),
        );
    }
    let o = orchard(100);
    let p = plan_coverage(&o, 2.0).expect("plan");
    g.bench_function("coverage_export_all_formats_with_kmz/100_rows", |b| {
        b.iter(|| {
            let mut bytes = 0;
            for s in &p.sorties {
                bytes += export::qgc_plan(&p, s).len()
                    + export::qgc_wpl(&p, s).len()
                    + export::litchi_csv(&p, s).map_or(0, |x| x.len())
                    + export::kml(&p, s).map_or(0, |x| x.len())
                    + wpml::kmz(&p, s, &o.config.dji).map_or(0, |x| x.len());
            }
            bytes + export::geojson(&p, &o).len()
        })
    });
    let big = orchard(200);
    for n in [15usize, 50, 200] {
        let f = flags(&big, n, 42 + n as u64);
        let id = if n <= 15 { "held_karp" } else { "heuristic" };
        g.bench_with_input(
            BenchmarkId::new(format!("targeted_{id}"), format!("{n}_sections")),
            &f,
            |b, f| b.iter(|| plan_targeted(&big, black_box(f), 2.0).expect("plan")),
        );
    }
    let cfg = SprayConfig::default();
    let rows: Vec<(String, u32)> = (0..20).map(|i| (format!("R{i}"), 13)).collect();
    let inst = Installation::new(rows, &cfg, 1);
    let sim = simulate(&inst, &cfg, &FaultConfig::default(), 2).expect("simulate");
    g.bench_function("inline_detect/260_sections", |b| {
        b.iter(|| {
            detect(black_box(&sim.flow), &sim.healthy, &DetectConfig::default()).expect("detect")
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
