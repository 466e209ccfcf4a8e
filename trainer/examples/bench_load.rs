//! Loading benchmark: `cargo run --release -p rlsysid --example bench_load -- FILE [N]`.
//!
//! Runs [`rlsysid::data::load_datasets`] on FILE N times (default 7; min length 1, the
//! consistency check on, i.e. everything training pays for) and prints one JSON line with
//! the median, like `lab/datagen/bench_h5py.py` does for h5py, so the two compare.

use std::path::PathBuf;
use std::time::Instant;

use rlsysid::data::{load_datasets, LoadOptions};

fn main() -> anyhow::Result<()> {
    let mut args = std::env::args().skip(1);
    let file = PathBuf::from(
        args.next()
            .ok_or_else(|| anyhow::anyhow!("usage: bench_load FILE [REPS]"))?,
    );
    let reps: usize = args.next().map(|s| s.parse()).transpose()?.unwrap_or(7).max(1);
    let opts = LoadOptions {
        min_len: 1,
        ..LoadOptions::default()
    };
    let mut times = Vec::with_capacity(reps);
    let (mut rows, mut episodes) = (0, 0);
    for _ in 0..reps {
        let t0 = Instant::now();
        let set = load_datasets(std::slice::from_ref(&file), &opts)?;
        times.push(t0.elapsed().as_secs_f64() * 1e3);
        rows = set.episodes.iter().map(|e| e.len()).sum::<usize>();
        episodes = set.episodes.len();
    }
    let mut sorted = times.clone();
    sorted.sort_by(f64::total_cmp);
    let median = sorted[sorted.len() / 2];
    let r3 = |x: f64| (x * 1e3).round() / 1e3;
    println!(
        "{}",
        serde_json::json!({
            "file": file.display().to_string(),
            "rows": rows,
            "episodes": episodes,
            "reps": reps,
            "median_ms": r3(median),
            "min_ms": r3(sorted[0]),
            "max_ms": r3(sorted[sorted.len() - 1]),
            "times_ms": times.iter().map(|&t| r3(t)).collect::<Vec<_>>(),
            "reader": "rlsysid load_datasets (hdf5-metno)",
        })
    );
    Ok(())
}
