//! 60 s of 3-axis gimbal simulation at 8 kHz under the default flight profile
//! (target: under 1 s wall), and the full `evaluate` (flight + 3 steps + margins).
//!
//! `cargo bench -p orchard-gimbal --bench sim`

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use orchard_gimbal::config::GimbalConfig;
use orchard_gimbal::disturbance::Disturbances;
use orchard_gimbal::metrics::{FlightMetrics, evaluate};
use orchard_gimbal::sim::{RunOptions, run};

mod common;
use common::thread_cpu_s;

fn bench_sim(c: &mut Criterion) {
    let cfg = GimbalConfig::default();
    assert_eq!(cfg.sim.physics_rate_hz, 8000.0);
    let opts = RunOptions {
        duration_s: 60.0,
        disturbances: Disturbances::ALL,
        sensor_noise: true,
        seed: 0,
    };
    // CPU time per 60 s run, averaged over 5 runs.
    if let Some(t0) = thread_cpu_s() {
        let w0 = std::time::Instant::now();
        for _ in 0..5 {
            let mut m = FlightMetrics::new(&cfg, None);
            black_box(run(&cfg, &opts, &mut m));
        }
        if let Some(t1) = thread_cpu_s() {
            println!(
                "flight_60s_8khz_3axis: CPU {:.3} s per run, wall {:.3} s per run",
                (t1 - t0) / 5.0,
                w0.elapsed().as_secs_f64() / 5.0
            );
        }
    }
    let mut g = c.benchmark_group("gimbal_sim");
    g.sample_size(10);
    g.bench_function("flight_60s_8khz_3axis", |b| {
        b.iter(|| {
            let mut m = FlightMetrics::new(&cfg, None);
            let s = run(black_box(&cfg), &opts, &mut m);
            assert!(s.diverged.is_none());
            black_box(m.report())
        })
    });
    g.bench_function("evaluate_default", |b| {
        b.iter(|| black_box(evaluate(black_box(&cfg))))
    });
    g.finish();
}

criterion_group!(benches, bench_sim);
criterion_main!(benches);
