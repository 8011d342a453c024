//! Each auto-tuner on one axis (pitch) of the default plant (target: under
//! 5 s per axis).
//!
//! `cargo bench -p orchard-gimbal --bench tune`

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use orchard_gimbal::config::GimbalConfig;
use orchard_gimbal::tune::{Method, RelayRule, tune_axis};

mod common;
use common::thread_cpu_s;

fn bench_tune(c: &mut Criterion) {
    let cfg = GimbalConfig::default();
    // CPU and wall time of one run of each tuner on each axis.
    for m in [
        Method::Relay(RelayRule::TyreusLuyben),
        Method::Sweep,
        Method::Optimize,
    ] {
        for axis in 0..3 {
            let (c0, w0) = (thread_cpu_s(), std::time::Instant::now());
            let ok = tune_axis(&cfg, axis, m).is_ok();
            if let (Some(c0), Some(c1)) = (c0, thread_cpu_s()) {
                println!(
                    "{} axis {axis}: CPU {:.2} s, wall {:.2} s (ok: {ok})",
                    m.name(),
                    c1 - c0,
                    w0.elapsed().as_secs_f64()
                );
            }
        }
    }
    let mut g = c.benchmark_group("gimbal_tune_per_axis");
    g.sample_size(10);
    for (name, m) in [
        (
            "relay_tyreus_luyben",
            Method::Relay(RelayRule::TyreusLuyben),
        ),
        ("sweep_chirp_loop_shaping", Method::Sweep),
        ("optimize_itae_nelder_mead", Method::Optimize),
    ] {
        for (axis, axis_name) in [(1usize, "pitch"), (2, "yaw")] {
            g.bench_function(format!("{name}/{axis_name}"), |b| {
                b.iter(|| black_box(tune_axis(black_box(&cfg), axis, m)))
            });
        }
    }
    g.finish();
}

criterion_group!(benches, bench_tune);
criterion_main!(benches);
