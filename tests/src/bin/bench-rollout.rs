//! Benchmark: one whole-episode rollout of 1000 steps (1001 rows) at h = 50 (and h = 500)
//! with the paper's network (6 × 512 Mish, w = 20, Hopper dimensions), natively. Writes
//! the untrained model and the episode to `target/bench-rollout/` so the Node benchmark
//! (`tests/node/bench.mjs`) and the PyTorch reference (`lab/pytorch/bench_rollout.py`)
//! time exactly the same work. Prints one JSON line per horizon with the median.
//!
//! Run: `cargo run --release -p rlsysid-tests --bin bench-rollout [-- REPS]`.

use std::time::Instant;

use rlsysid_core::{rollout, EpisodeSet, ForwardModel, ModelConfig, ModelMeta, SimilarityConfig};

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let reps: usize = std::env::args().nth(1).map(|s| s.parse()).transpose()?.unwrap_or(15);
    let mut set = EpisodeSet::for_env(rlsysid_core::EnvKind::Hopper);
    set.episodes.push(rlsysid_tests::synthetic_episode(0, 1001));
    let meta = ModelMeta::fit(&set, &ModelConfig::default(), rlsysid_core::Algorithm::Untrained)?;
    let model = ForwardModel::init(meta, 7)?;
    let dir = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../target/bench-rollout");
    std::fs::create_dir_all(&dir)?;
    std::fs::write(dir.join("paper-model.safetensors"), model.to_bytes()?)?;
    std::fs::write(dir.join("episode-1000.safetensors"), set.to_bytes()?)?;
    let threads = std::env::var("RAYON_NUM_THREADS").unwrap_or_else(|_| "default".into());
    let ep = &set.episodes[0];
    for h in [50usize, 500] {
        let sim = SimilarityConfig::default();
        rollout(&model, ep, h, &sim)?;
        let times: Vec<f64> = (0..reps)
            .map(|_| {
                let t = Instant::now();
                let r = rollout(&model, ep, h, &sim).expect("rollout");
                std::hint::black_box(r.rmse);
                t.elapsed().as_secs_f64() * 1e3
            })
            .collect();
        let r = rollout(&model, ep, h, &sim)?;
        let bytes: Vec<u8> = r.qpos.iter().flat_map(|x| x.to_le_bytes()).collect();
        std::fs::write(dir.join(format!("native-qpos-h{h}.f32")), bytes)?;
        let min = times.iter().copied().fold(f64::INFINITY, f64::min);
        println!(
            "{{\"runner\":\"native\",\"horizon\":{h},\"steps\":1000,\"params\":{},\"threads\":\"{threads}\",\"reps\":{reps},\"median_ms\":{:.2},\"min_ms\":{min:.2}}}",
            model.meta.network.num_params(),
            median(times)
        );
    }
    Ok(())
}
