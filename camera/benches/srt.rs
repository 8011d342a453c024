//! Parsing the SRT of a 20-minute flight at 30 Hz (36,000 cues, the Neo 2
//! bracket dialect with its long `pp_*` fields, ~13 MB): issue 13 target
//! < 0.2 s. `cargo bench -p orchard-camera --bench srt`.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use orchard_camera::srt::{SrtOptions, parse_srt};

fn flight(cues: usize) -> String {
    let mut s = String::with_capacity(cues * 400);
    for i in 0..cues {
        let t0 = i * 1000 / 30;
        let t1 = (i + 1) * 1000 / 30;
        let ts = |ms: usize| {
            format!(
                "{:02}:{:02}:{:02},{:03}",
                ms / 3_600_000,
                ms / 60_000 % 60,
                ms / 1000 % 60,
                ms % 1000
            )
        };
        s.push_str(&format!(
            "{}\n{} --> {}\n<font size=\"28\">FrameCnt: {}, DiffTime: 33ms\n2026-05-15 08:{:02}:{:02}.{:03}\n\
             [iso: 400] [shutter: 1/640.0] [fnum: 2.2] [ev: 0] [ct: 5631] [color_md: default] [ae_meter_md: 0] \
             [latitude: {:.6}] [longitude: {:.6}] [rel_alt: {:.3} abs_alt: {:.3}] [vsync: {}] [eis: normal] \
             [shift x: 0.00, y: 0.00] [pp_vsync:{}] [pp_timestamp:0] [pp_target:0.996, -0.004, -0.053, -0.075] \
             [pp_current:0.996, -0.004, -0.053, -0.076] [pp_limit_ratio:1.0000] [pp_over_image_border:0] [pp_warp_status:0] [pp_imu_td:0]</font>\n\n",
            i + 1,
            ts(t0),
            ts(t1),
            i + 1,
            (t0 / 60_000) % 60,
            (t0 / 1000) % 60,
            t0 % 1000,
            45.607181 + i as f64 * 1e-6,
            13.753860 + i as f64 * 1e-6,
            10.0 + (i % 100) as f64 * 0.1,
            113.9 + (i % 100) as f64 * 0.1,
            1602 + i,
            1602 + i
        ));
    }
    s
}

/// CPU time of this thread (user + system), s, from `/proc/thread-self/stat`
/// (the machine is shared, so wall time alone overstates the cost).
fn thread_cpu_s() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/thread-self/stat").ok()?;
    let rest = stat.rsplit_once(')')?.1;
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ticks: f64 = f.get(11)?.parse::<f64>().ok()? + f.get(12)?.parse::<f64>().ok()?;
    Some(ticks / 100.0)
}

fn bench(c: &mut Criterion) {
    let text = flight(36_000);
    const RUNS: usize = 10;
    let (cpu0, wall0) = (thread_cpu_s(), std::time::Instant::now());
    for _ in 0..RUNS {
        let t = parse_srt(
            std::hint::black_box(&text),
            std::path::Path::new("flight.SRT"),
            &SrtOptions::default(),
        );
        assert!(t.is_ok_and(|t| t.records.len() == 36_000));
    }
    let wall = wall0.elapsed().as_secs_f64() / RUNS as f64;
    if let (Some(a), Some(b)) = (cpu0, thread_cpu_s()) {
        println!(
            "srt 20 min @ 30 Hz ({:.1} MB, 36000 cues): {:.3} s CPU, {wall:.3} s wall per parse (mean of {RUNS})",
            text.len() as f64 / 1e6,
            (b - a) / RUNS as f64
        );
    }
    let mut g = c.benchmark_group("srt");
    g.sample_size(10);
    g.throughput(Throughput::Bytes(text.len() as u64));
    g.bench_function("parse_20min_30hz", |b| {
        b.iter(|| {
            let t = parse_srt(
                std::hint::black_box(&text),
                std::path::Path::new("flight.SRT"),
                &SrtOptions::default(),
            );
            assert!(t.is_ok_and(|t| t.records.len() == 36_000));
        });
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
