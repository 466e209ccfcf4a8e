//! Timing the core's whole-episode rollout on what is loaded, the same call natively and
//! in wasm (the browser test's `?bench=N`), to compare the two.

use serde::Serialize;
use web_time::Instant;

use super::playground::Playground;

/// One timed rollout of [`Playground::bench`](super::Playground::bench).
#[derive(Clone, Debug, Serialize)]
pub struct BenchRow {
    pub model: String,
    pub horizon: usize,
    pub episode_len: usize,
    /// Best of the repeats, ms.
    pub best_ms: f64,
    /// Median of the repeats, ms.
    pub median_ms: f64,
    pub rmse: f64,
}

impl Playground {
    /// Times the core's whole-episode `rollout` of every loaded model on the shown episode
    /// for each horizon (the same call natively and in wasm, to compare the two).
    pub fn bench(&self, horizons: &[usize], repeats: usize) -> Vec<BenchRow> {
        let Some(ep) = self.episode() else { return Vec::new() };
        let mut rows = Vec::new();
        for m in &self.models {
            for &h in horizons {
                let mut times = Vec::new();
                let mut rmse = f64::NAN;
                for _ in 0..repeats.max(1) {
                    let t = Instant::now();
                    // a single model: the core's rollout as before; an ensemble: the core's
                    // ensemble rollout (every member, then the mean and spread)
                    let r = match m.model.members.as_slice() {
                        [one] => rlsysid_core::rollout(one, ep, h, &self.similarity),
                        _ => m.model.rollout(ep, h, &self.similarity).map(|r| r.mean),
                    };
                    match r {
                        Ok(r) => rmse = r.rmse,
                        Err(_) => break,
                    }
                    times.push(t.elapsed().as_secs_f64() * 1e3);
                }
                if times.is_empty() {
                    continue;
                }
                times.sort_by(f64::total_cmp);
                rows.push(BenchRow {
                    model: m.label.clone(),
                    horizon: h,
                    episode_len: ep.len(),
                    best_ms: times[0],
                    median_ms: times[times.len() / 2],
                    rmse,
                });
            }
        }
        rows
    }
}
