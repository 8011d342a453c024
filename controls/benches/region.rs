//! Example-1 FTSHI feasible region (section 2.2.1): 1,000,000 (p, delta) points.
//!
//! `cargo bench -p orchard-controls --bench region`. The python-control/scipy
//! comparison is `controls/benches/python_region.py` (see BENCHMARKS.md).

use std::hint::black_box;

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use orchard_controls::hold::Hold;
use orchard_controls::parse::parse_tf;
use orchard_controls::region::{Grid, Method, Oracle, RegionConfig, feasible_region};

const EXAMPLE_1: &str = "(s-5)*(s^2+1)/((s+2)*(s+1)*(s^2+2*s+5))";
/// The grid of the target: 1000 duties x 1000 periods.
const SIDE: usize = 1000;
const DUTY: (f64, f64) = (0.001, 1.0);
const PERIOD_S: (f64, f64) = (0.05, 2.5);

fn bench_region(c: &mut Criterion) {
    let sys = parse_tf(EXAMPLE_1)
        .and_then(|g| g.to_ss())
        .expect("example 1 parses");
    let duty = Grid::new(DUTY.0, DUTY.1, SIDE);
    let period = Grid::new(PERIOD_S.0, PERIOD_S.1, SIDE);
    let oracle = Oracle::new(&sys, Method::Auto).expect("stable SISO plant");
    let (dv, pv) = (duty.values(), period.values());

    let mut group = c.benchmark_group("ftshi_region_example_1");
    group.sample_size(10);
    group.throughput(Throughput::Elements((SIDE * SIDE) as u64));
    group.bench_with_input(BenchmarkId::new("grid_only", "1000x1000"), &(), |b, _| {
        b.iter(|| black_box(oracle.grid(Hold::Ftshi, &dv, &pv)))
    });
    let cfg = RegionConfig::new(Hold::Ftshi, duty, period);
    group.bench_with_input(
        BenchmarkId::new("grid_plus_bisected_boundaries", "1000x1000"),
        &cfg,
        |b, cfg| b.iter(|| black_box(feasible_region(&sys, cfg).expect("region"))),
    );
    group.finish();

    // The exact reference path per point (augmented expm + zeros), for the ratio.
    let mut group = c.benchmark_group("ftshi_point_reference");
    let reference = Oracle::new(&sys, Method::Reference).expect("stable SISO plant");
    let small = Grid::new(DUTY.0, DUTY.1, 20).values();
    let small_p = Grid::new(PERIOD_S.0, PERIOD_S.1, 20).values();
    group.throughput(Throughput::Elements(400));
    group.bench_function("reference_20x20", |b| {
        b.iter(|| black_box(reference.grid(Hold::Ftshi, &small, &small_p)))
    });
    group.finish();
}

criterion_group!(benches, bench_region);
criterion_main!(benches);
