//! The trained actor written in the format of `data/policies/`: a stable-baselines3 SAC
//! actor's state dict (`latent_pi.{0,2,…}` ReLU trunk, `mu` head, a = tanh μ, and a
//! `log_std` head) in a safetensors file with flat string metadata, so that the core's
//! [`Policy`](rlsysid_core::Policy), the numpy runner (`lab/datagen/policy_np.py`) and SB3
//! itself play it in real MuJoCo unchanged.
//!
//! The agent's networks read standardised observations (o − μ)/σ; the file's first layer
//! reads raw ones: W₀′ = W₀ diag(1/σ), b₀′ = b₀ − W₀′ μ, the same function exactly in
//! real arithmetic. The `log_std` head is constant, log 0.1: TD3 has no learned spread,
//! and a sampled action is then the deterministic one with the exploration noise the
//! model's rollouts used (σ = 0.1 before the squash).

use std::collections::HashMap;

use safetensors::tensor::TensorView;
use safetensors::Dtype;

use super::relu_mlp::ReluMlp;
use super::transitions::ObsNorm;

/// The `format` metadata of an offline policy.
pub const FORMAT: &str = "rlsysid offline policy (SB3 SAC actor weights; run by lab/datagen/policy_np.py)";

/// The policy file's bytes: `actor` (standardised inputs) folded with `norm`, for system
/// `env` (its `EnvKind::name`, lower case), with `meta` beside `algo`, `env`, `level` and
/// `format`.
pub fn policy_bytes(actor: &ReluMlp, norm: &ObsNorm, env: &str, meta: &[(String, String)]) -> anyhow::Result<Vec<u8>> {
    let vecs = actor.to_vecs()?;
    let layers = actor.dims.len();
    let mut named: Vec<(String, Vec<usize>, Vec<f32>)> = Vec::new();
    for (l, &(inp, out)) in actor.dims.iter().enumerate() {
        let (mut w, mut b) = (vecs[2 * l].clone(), vecs[2 * l + 1].clone());
        if l == 0 {
            anyhow::ensure!(
                norm.mean.len() == inp,
                "the observation statistics do not fit the actor"
            );
            for o in 0..out {
                let row = &mut w[o * inp..(o + 1) * inp];
                for ((x, &m), &s) in row.iter_mut().zip(&norm.mean).zip(&norm.std) {
                    *x /= s;
                    b[o] -= *x * m;
                }
            }
        }
        let name = if l + 1 == layers {
            "mu".to_string()
        } else {
            format!("latent_pi.{}", 2 * l)
        };
        named.push((format!("{name}.weight"), vec![out, inp], w));
        named.push((format!("{name}.bias"), vec![out], b));
        if l + 1 == layers {
            named.push(("log_std.weight".into(), vec![out, inp], vec![0.0; out * inp]));
            named.push(("log_std.bias".into(), vec![out], vec![(0.1f32).ln(); out]));
        }
    }
    let bytes: Vec<(String, Vec<usize>, Vec<u8>)> = named
        .into_iter()
        .map(|(n, s, v)| (n, s, v.iter().flat_map(|x| x.to_le_bytes()).collect()))
        .collect();
    let views = bytes
        .iter()
        .map(|(n, s, b)| Ok((n.clone(), TensorView::new(Dtype::F32, s.clone(), b)?)))
        .collect::<Result<Vec<_>, safetensors::SafeTensorError>>()?;
    let mut m: HashMap<String, String> = meta.iter().cloned().collect();
    m.insert("algo".into(), "sac".into());
    m.insert("env".into(), env.to_string());
    m.insert("level".into(), "offline".into());
    m.insert("format".into(), FORMAT.into());
    Ok(safetensors::serialize(views, Some(m))?)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learn::dense::Mat;
    use rlsysid_core::{EnvKind, Policy, Rng};

    /// The core reads the file back as an SB3 SAC actor of the system, and its action on a
    /// raw observation equals the agent's on the standardised one.
    #[test]
    fn the_core_plays_the_written_actor() {
        let env = EnvKind::Hopper;
        let (od, ad) = (env.obs_dim(), env.act_dim());
        let mut rng = Rng::new(4);
        let actor = ReluMlp::init(od, &[8, 8], ad, &mut rng).unwrap();
        let norm = ObsNorm {
            mean: (0..od).map(|i| i as f32 * 0.1).collect(),
            std: (0..od).map(|i| 0.5 + i as f32 * 0.2).collect(),
        };
        let bytes = policy_bytes(&actor, &norm, "hopper", &[("updates".into(), "7".into())]).unwrap();
        let p = Policy::from_bytes(&bytes).unwrap();
        assert_eq!(p.env, env);
        assert_eq!(p.level.as_deref(), Some("offline"));
        let raw: Vec<f64> = (0..od).map(|i| (i as f64 * 0.37).sin()).collect();
        let mut a = vec![0.0; ad];
        p.act(&raw, &mut a).unwrap();
        let mut s = vec![0f32; od];
        norm.apply(&raw, &mut s);
        let mut t = super::super::relu_mlp::ReluTape::default();
        actor.forward(Mat::row_major(&s, 1, od), &mut t).unwrap();
        for (x, u) in a.iter().zip(&t.out) {
            assert!((x - u.tanh() as f64).abs() < 1e-5, "{a:?} vs {:?}", t.out);
        }
    }
}
