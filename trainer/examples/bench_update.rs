//! Benchmark of one training update, to compare with the PyTorch reference
//! `lab/pytorch/bench_update.py` (same sizes, losses and optimisers; `scripts/bench-train.sh`
//! runs both, alternating).
//!
//! - `--algo sac` (default): one SAC update (docs/method.md §3): TD target, twin quantile
//!   critics' step, temperature step, actor step, Polyak averaging.
//! - `--algo sl`: one supervised step (paper §4.1): actor forward, MSE of tanh(μ),
//!   backward, Adam.
//!
//! `cargo run --release -p rlsysid --example bench_update -- [--algo sac|sl] [--threads 2]
//! [--iters 20] [--warmup 3] [--hidden 512,512,512,512,512,512] [--batch 1024] [--quantiles 64]
//! [--window 20]`
//!
//! Prints one JSON line: the median and minimum wall time of one update and the total of
//! all timed updates (`--iters 1000 --warmup 0` is a whole run's worth of updates).

use std::time::Instant;

use candle_core::Device;
use rlsysid::learn::sl::{Sl, SlConfig};
use rlsysid::learn::{Batch, Sac, SacConfig};
use rlsysid_core::{Actor, NetworkSpec, Rng};

fn arg<T: std::str::FromStr>(name: &str, default: T) -> T {
    let args: Vec<String> = std::env::args().collect();
    args.iter()
        .rposition(|a| a == name)
        .and_then(|i| args.get(i + 1))
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

fn main() -> anyhow::Result<()> {
    let algo: String = arg("--algo", "sac".to_string());
    let threads: usize = arg("--threads", 2);
    rayon::ThreadPoolBuilder::new().num_threads(threads).build_global()?;
    let iters: usize = arg("--iters", 20);
    anyhow::ensure!(iters > 0, "--iters must be at least 1");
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
    let mut rng = Rng::new(9);
    let mut u = |lo: f64, hi: f64, k: usize| -> Vec<f32> { (0..k).map(|_| rng.uniform_range(lo, hi) as f32).collect() };
    let mut step: Box<dyn FnMut() -> anyhow::Result<()>> = match algo.as_str() {
        "sac" => {
            let cfg = SacConfig {
                critic_hidden: hidden.clone(),
                n_quantiles: n,
                batch_size: b,
                ..Default::default()
            };
            let mut sac = Sac::new(actor, cfg, 1)?;
            let batch = Batch {
                size: b,
                obs_act: u(-1.0, 1.0, b * (obs + act)),
                next_obs: u(-1.0, 1.0, b * obs),
                reward: u(-1.0, 0.0, b),
                done: (0..b).map(|i| if i % 100 == 0 { 1.0 } else { 0.0 }).collect(),
            };
            Box::new(move || sac.update(&batch).map(|_| ()))
        }
        "sl" => {
            let mut sl = Sl::new(actor, SlConfig::default());
            let (x, y) = (u(-1.0, 1.0, b * obs), u(-0.9, 0.9, b * act));
            Box::new(move || sl.update(&x, &y, b).map(|_| ()))
        }
        other => anyhow::bail!("--algo {other}: expected sac or sl"),
    };
    for _ in 0..warmup {
        step()?;
    }
    let mut t = Vec::with_capacity(iters);
    for _ in 0..iters {
        let t0 = Instant::now();
        step()?;
        t.push(t0.elapsed().as_secs_f64() * 1e3);
    }
    let total: f64 = t.iter().sum();
    t.sort_by(|a, b| a.total_cmp(b));
    println!(
        "{{\"runner\":\"rlsysid\",\"algo\":\"{algo}\",\"threads\":{threads},\"batch\":{b},\"hidden\":{hidden:?},\"quantiles\":{n},\"window\":{window},\"iters\":{iters},\"median_ms\":{:.2},\"min_ms\":{:.2},\"total_s\":{:.3}}}",
        t[t.len() / 2],
        t[0],
        total / 1e3
    );
    Ok(())
}
