//! Speed of the chapter 3-4 experiments: the 300 s SIP protocol (500 Hz inner loop,
//! 1 kHz plant integration), the full mini-Segway G_Rc x G_Rd sweep (parallel), and
//! the Riccati solves of the two designs.
//!
//! `cargo bench -p orchard-controls --bench sim`

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::{DMatrix, DVector};
use orchard_controls::lqr::{dlqr, lqr};
use orchard_controls::sim::pendulum::{InputModel, SipParams};
use orchard_controls::sim::segway_experiment::{self as ms, G_RC_SWEEP, G_RD_SWEEP, SegwayConfig};
use orchard_controls::sim::sip::{self, SipConfig};

fn bench_sim(c: &mut Criterion) {
    let mut group = c.benchmark_group("experiments");
    group.sample_size(10);
    let cfg = SipConfig {
        trace_decimation: 0,
        ..SipConfig::default()
    };
    group.bench_function("sip_protocol_300s", |b| {
        b.iter(|| sip::simulate(black_box(&cfg)))
    });
    let seg = SegwayConfig::default();
    group.bench_function("segway_protocol_180s", |b| {
        b.iter(|| ms::simulate(black_box(&seg)))
    });
    group.bench_function("segway_sweep_7x6_cells_30s", |b| {
        b.iter(|| ms::tune(black_box(&seg), &G_RC_SWEEP, &G_RD_SWEEP, &|| {}))
    });
    group.finish();

    let mut group = c.benchmark_group("riccati");
    let (a, bm) = SipParams::default().linearise(InputModel::Voltage);
    let q = DMatrix::from_diagonal(&DVector::from_row_slice(&sip::INNER_Q_DIAG));
    let r = DMatrix::from_element(1, 1, sip::INNER_R);
    group.bench_function("sip_care_4x1", |b| {
        b.iter(|| lqr(black_box(&a), &bm, &q, &r))
    });
    let d = ms::design(&seg.params, seg.model, 0.9).expect("the Segway design exists");
    let dt = orchard_controls::discretize::shi_c2d(
        &d.closed_loop,
        orchard_controls::hold::Hold::Spshi,
        0.2,
        0.2,
        orchard_controls::hold::Amplitude::UnitHeight,
    )
    .expect("valid SHI parameters");
    let qd = DMatrix::from_diagonal(&DVector::from_row_slice(&ms::OUTER_Q_DIAG));
    let rd = DMatrix::identity(2, 2) * 0.3;
    group.bench_function("segway_dare_6x2", |b| {
        b.iter(|| dlqr(black_box(&dt.a), &dt.b, &qd, &rd))
    });
    group.finish();
}

criterion_group!(benches, bench_sim);
criterion_main!(benches);
