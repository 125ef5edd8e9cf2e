//! Reading an MDF 4 log of 1 hour at 100 Hz with 60 float channels (360 000 records, 176 MB)
//! through `vestim::log::read_any`, as every command that reads logs does.
//!
//! The file: `VESTIM_MDF_BENCH_FILE` when set (BENCHMARKS.md uses the one asammdf writes with
//! `scripts/mdf_fixtures.py bench FILE`, timed there by asammdf too with
//! `scripts/mdf_fixtures.py time FILE`), else one written by vestim's own MDF writer.

use criterion::{criterion_group, criterion_main, Criterion};
use std::path::PathBuf;
use vestim::log::{ChannelInfo, Log};

fn bench_file() -> PathBuf {
    if let Some(p) = std::env::var_os("VESTIM_MDF_BENCH_FILE") {
        return PathBuf::from(p);
    }
    let path = std::env::temp_dir().join(format!("vestim-bench-{}.mf4", std::process::id()));
    let n = 360_000;
    let mut infos = vec![ChannelInfo::new("t", "s", "time")];
    let mut cols = vec![(0..n).map(|k| k as f64 * 0.01).collect::<Vec<f64>>()];
    for c in 0..60 {
        infos.push(ChannelInfo::new(&format!("Ch{c:02}"), "m/s", ""));
        cols.push(
            (0..n)
                .map(|k| ((k as f64 * 0.01) * (0.01 + 0.001 * c as f64)).sin() * (c + 1) as f64)
                .collect(),
        );
    }
    Log::from_columns(infos, cols)
        .unwrap()
        .write_mdf(&path)
        .unwrap();
    path
}

fn bench(c: &mut Criterion) {
    let path = bench_file();
    let log = vestim::log::read_any(&path, None).unwrap();
    assert_eq!((log.len(), log.channels().len()), (360_000, 61));
    let mut g = c.benchmark_group("mdf");
    g.sample_size(10);
    g.bench_function("read_any 1 h x 100 Hz x 60 channels", |b| {
        b.iter(|| vestim::log::read_any(&path, None).unwrap())
    });
    g.finish();
    if std::env::var_os("VESTIM_MDF_BENCH_FILE").is_none() {
        let _ = std::fs::remove_file(&path);
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
