//! Native timing of the playground's rollouts, to set beside the browser's (the browser
//! test reports each rollout's `work_ms`): the bundled models on the bundled episode the
//! playground opens on (the longest), h = 50 and h = 500, through the playground's chunked
//! path and through the core's `rollout` directly.
//!
//!   cargo run --release -p rlsysid-web --example bench_rollout [-- REPEATS]

use std::time::Instant;

use rlsysid_core::{rollout, SimilarityConfig};
use rlsysid_web::{Playground, Settings};

fn main() {
    let repeats: usize = std::env::args().nth(1).and_then(|s| s.parse().ok()).unwrap_or(5);
    let mut p = Playground::with_bundled(Settings::default());
    let ep = p.episode().expect("bundled episodes").clone();
    println!("episode {} ({} steps); {repeats} repeats, best time", ep.name, ep.len());
    for m in &p.models {
        for h in [50, 500] {
            let mut best = f64::INFINITY;
            let mut r = None;
            for _ in 0..repeats {
                let t = Instant::now();
                r = Some(rollout(&m.model, &ep, h, &SimilarityConfig::default()).expect("rollout"));
                best = best.min(t.elapsed().as_secs_f64() * 1e3);
            }
            let r = r.unwrap();
            println!(
                "native rollout  {:<10} h = {h:>3}: {best:8.2} ms  (RMSE {:.4}, mean rollout-end similarity {:.3})",
                m.label, r.rmse, r.mean_rollout_reward
            );
        }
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
}
