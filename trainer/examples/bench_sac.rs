//! Benchmark of one SAC update at the paper's configuration (docs/method.md §3), to compare with the
//! PyTorch reference `trainer/bench/sac_update.py` (same sizes, losses and optimisers).
//!
//! `cargo run --release -p rlsysid --example bench_sac -- [--threads 2] [--iters 20]
//! [--hidden 512,512,512,512,512,512] [--batch 1024] [--quantiles 64]`
//! Prints the median and minimum wall time of one update, and of its parts.

use std::time::Instant;

use candle_core::Device;
use rlsysid::learn::{Batch, Sac, SacConfig};
use rlsysid_core::{Actor, NetworkSpec, Rng};

fn arg<T: std::str::FromStr>(name: &str, default: T) -> T {
    let args: Vec<String> = std::env::args().collect();
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1))
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

fn main() -> anyhow::Result<()> {
    let threads: usize = arg("--threads", 2);
    std::env::set_var("RAYON_NUM_THREADS", threads.to_string());
    let _ = rayon::ThreadPoolBuilder::new().num_threads(threads).build_global();
    let iters: usize = arg("--iters", 20);
    let warmup: usize = arg("--warmup", 3);
    let (window, row, act): (usize, usize, usize) = (arg("--window", 20), arg("--row", 14), arg("--act", 6));
    let hidden: Vec<usize> = arg("--hidden", "512,512,512,512,512,512".to_string())
        .split(',')
        .filter_map(|s| s.parse().ok())
        .collect();
    let b: usize = arg("--batch", 1024);
    let n: usize = arg("--quantiles", 64);
    let obs = window * row;
    let actor = Actor::init(&NetworkSpec::new(obs, hidden.clone(), act), 0, &Device::Cpu)?;
    let cfg = SacConfig {
        critic_hidden: hidden.clone(),
        n_quantiles: n,
        batch_size: b,
        ..Default::default()
    };
    let mut sac = Sac::new(actor, cfg, 1)?;
    let mut rng = Rng::new(9);
    let mut u = |lo: f64, hi: f64, k: usize| -> Vec<f32> { (0..k).map(|_| rng.uniform_range(lo, hi) as f32).collect() };
    let batch = Batch {
        size: b,
        obs_act: u(-1.0, 1.0, b * (obs + act)),
        next_obs: u(-1.0, 1.0, b * obs),
        reward: u(-1.0, 0.0, b),
        done: (0..b).map(|i| if i % 100 == 0 { 1.0 } else { 0.0 }).collect(),
    };
    for _ in 0..warmup {
        sac.update(&batch)?;
    }
    let mut t = Vec::with_capacity(iters);
    for _ in 0..iters {
        let t0 = Instant::now();
        sac.update(&batch)?;
        t.push(t0.elapsed().as_secs_f64() * 1e3);
    }
    let min = t.iter().cloned().fold(f64::INFINITY, f64::min);
    println!("rlsysid candle threads={threads} batch={b} hidden={hidden:?} quantiles={n}");
    println!("median_ms {:.1} min_ms {:.1}", median(&mut t), min);
    Ok(())
}
