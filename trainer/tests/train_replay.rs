//! The replay buffer stores each step once; the windows it rebuilds must equal, bit for
//! bit, the observations the forward-model environment produced — across rollout-end
//! resets (whole window replaced by the truth), episode ends, and ring wrap-around.

mod common;

use common::load;

use rlsysid::learn::ReplayBuffer;
use rlsysid_core::{EnvConfig, ForwardEnv, ModelConfig, ModelMeta, Rng};

type Tr = (Vec<f32>, Vec<f32>, f32, Vec<f32>, bool);

/// Runs `episodes` env episodes with random actions into `buf`; returns what the env gave.
fn collect(
    meta: &ModelMeta,
    set: &rlsysid_core::EpisodeSet,
    h: usize,
    buf: &mut ReplayBuffer,
    episodes: usize,
) -> (Vec<Tr>, usize) {
    let mut env = ForwardEnv::new(
        meta,
        &set.episodes,
        EnvConfig {
            horizon: h,
            ..EnvConfig::default()
        },
        3,
    )
    .unwrap();
    let mut rng = Rng::new(11);
    let mut out = Vec::new();
    let mut resets = 0;
    for _ in 0..episodes {
        let mut obs = env.reset();
        buf.begin_episode(&obs);
        loop {
            let u: Vec<f32> = (0..meta.layout.nq)
                .map(|_| rng.uniform_range(-1.0, 1.0) as f32)
                .collect();
            let s = env.step(&u).unwrap();
            buf.push(&u, &s);
            if s.rollout_end && !s.done {
                resets += 1;
            }
            out.push((obs.clone(), u, s.reward, s.obs.clone(), s.done));
            if s.done {
                break;
            }
            obs = s.obs;
        }
    }
    (out, resets)
}

#[test]
fn rebuilt_windows_equal_env_observations() {
    let set = load("hopper-train-v2.hdf5");
    let cfg = ModelConfig {
        window: 6,
        hidden: vec![4],
        ..ModelConfig::default()
    };
    let meta = ModelMeta::fit(&set, &cfg, rlsysid_core::Algorithm::Sac).unwrap();
    let d = meta.layout.dim();
    let h = 7; // many rollout-end resets
    let mut buf = ReplayBuffer::new(100_000, 6, d, meta.layout.nq, h);
    let (seen, resets) = collect(&meta, &set, h, &mut buf, 3);
    assert_eq!(buf.len(), seen.len());
    let mut shifts = 0;
    for (i, want) in seen.iter().enumerate() {
        let got = buf.get(i);
        assert_eq!(&got, want, "transition {i}");
        if want.0[d..] == want.3[..want.3.len() - d] {
            shifts += 1; // a FIFO step
        }
    }
    assert!(shifts + resets >= seen.len() - 3 && shifts < seen.len());
    assert!(resets > 20, "the data should exercise resets ({resets})");
    // one row per step plus w rows per reset and per episode start, nothing more
    eprintln!(
        "steps {} resets {resets} shifts {shifts} rows {}",
        seen.len(),
        buf.rows_total()
    );
    assert_eq!(buf.rows_total() as usize, seen.len() - resets + 6 * (resets + 3));
    let bpt = buf.bytes_per_transition();
    let windows = (2 * 6 * d * 4) as f64;
    assert!(
        bpt < windows / 3.0,
        "{bpt} bytes per transition vs {windows} for stored window pairs"
    );
}

#[test]
fn ring_wrap_keeps_the_newest_transitions_exact() {
    let set = load("hopper-train-v2.hdf5");
    let cfg = ModelConfig {
        window: 5,
        hidden: vec![4],
        ..ModelConfig::default()
    };
    let meta = ModelMeta::fit(&set, &cfg, rlsysid_core::Algorithm::Sac).unwrap();
    let mut buf = ReplayBuffer::new(300, 5, meta.layout.dim(), meta.layout.nq, 10);
    let (seen, _) = collect(&meta, &set, 10, &mut buf, 4);
    assert!(seen.len() > 1000);
    assert!(buf.len() > 250 && buf.len() <= 300, "{}", buf.len());
    let off = seen.len() - buf.len();
    for i in 0..buf.len() {
        assert_eq!(buf.get(i), seen[off + i], "transition {i} after wrap-around");
    }
    // a sampled batch is made of held transitions
    let b = buf.sample(64, &mut Rng::new(1));
    let od = 5 * meta.layout.dim();
    for r in 0..64 {
        let s = &b.obs_act[r * (od + meta.layout.nq)..r * (od + meta.layout.nq) + od];
        assert!(
            seen[off..].iter().any(|t| t.0 == s && t.2 == b.reward[r]),
            "sample {r} not in the buffer"
        );
    }
}
