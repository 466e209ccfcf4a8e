//! Native timing of the playground's rollouts, to set beside the browser's
//! (`node tests/browser/run.mjs` runs the same [`Playground::bench`] in wasm): the bundled
//! models on the bundled episode the playground opens on (the longest), h = 50 and h = 500,
//! the core's whole-episode `rollout`; then the playground's chunked path, and the scores
//! over every episode of the file.
//!
//!   RAYON_NUM_THREADS=1 cargo run --release -p rlsysid-web --no-default-features --example bench_rollout [-- REPEATS]
//!
//! (the native app runs rollouts on one thread, as here with `RAYON_NUM_THREADS=1`; without
//! it candle spreads each small matmul over all cores, which is slower).

use std::time::Instant;

use rlsysid_web::{Playground, Settings};

fn main() {
    let repeats: usize = std::env::args().nth(1).and_then(|s| s.parse().ok()).unwrap_or(7);
    let mut p = Playground::with_bundled(Settings::default());
    let ep = p.episode().expect("bundled episodes");
    let threads = std::env::var("RAYON_NUM_THREADS").unwrap_or_else(|_| "all cores".into());
    println!(
        "episode {} ({} steps); best and median of {repeats}; threads: {threads}",
        ep.name,
        ep.len()
    );
    for r in p.bench(&[50, 500], repeats) {
        println!(
            "native rollout  {:<10} h = {:>3}: best {:8.2} ms, median {:8.2} ms  (RMSE {:.4})",
            r.model, r.horizon, r.best_ms, r.median_ms, r.rmse
        );
    }
    let t = Instant::now();
    p.run_to_end();
    let total = t.elapsed().as_secs_f64() * 1e3;
    for pa in &p.panels {
        for run in &pa.runs {
            println!(
                "playground path {:<10} h = {:>3}: {:8.2} ms of work",
                run.label,
                pa.horizon,
                run.work.as_secs_f64() * 1e3
            );
        }
    }
    println!("playground: all rollouts of both panels in {total:.1} ms");
    let t = Instant::now();
    p.run_scores_to_end();
    let total = t.elapsed().as_secs_f64() * 1e3;
    for f in &p.file_scores {
        for m in &f.models {
            println!(
                "over the file     {:<10} h = {:>3}: {} episodes in {:8.2} ms of work (RMSE {:.4}, skill {:.3})",
                m.label,
                f.horizon,
                m.count(),
                m.work.as_secs_f64() * 1e3,
                m.mean_rmse().unwrap_or(f64::NAN),
                m.skill().unwrap_or(f64::NAN)
            );
        }
    }
    println!("playground: the scores over the file of both panels in {total:.1} ms");
}
