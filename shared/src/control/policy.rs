//! A control policy in the format of `data/policies/`: the actor of a stable-baselines3
//! SAC or PPO agent, its weights in a safetensors file with flat string metadata (`algo`,
//! `env`, `level`, `clip_obs`, `obs_epsilon`), run deterministically — the action a policy
//! takes when it is evaluated. The same computation as the numpy runner the data generator
//! plays the behaviour policies with (`lab/datagen/policy_np.py`), in f64, so that native,
//! wasm and Python give one action for one observation:
//!
//! - SAC: h = relu(W_k … relu(W_1 o + b_1) … + b_k), a = tanh(W_μ h + b_μ);
//! - PPO: o' = clip((o − m)/√(v + ε), −c, c) with the frozen VecNormalize statistics (m, v),
//!   h = tanh MLP(o'), a = clip(W h + b, −1, 1).
//!
//! The action boxes of Hopper, Walker2d and HalfCheetah are [−1, 1], which both squashes
//! assume.

use std::collections::HashMap;

use safetensors::{Dtype, SafeTensors};

use crate::envs::EnvKind;
use crate::error::{CoreError, Result};

/// Which agent's actor the file holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PolicyAlgo {
    /// SB3 SAC: ReLU trunk `latent_pi.{0,2,…}`, μ head `mu`, a = tanh(μ).
    Sac,
    /// SB3 PPO MlpPolicy: tanh trunk `mlp_extractor.policy_net.{0,2,…}`, `action_net`,
    /// observations normalised by the frozen `obs_rms.{mean,var}`, a = clip(μ, −1, 1).
    Ppo,
}

/// One dense layer, y = W x + b (W row-major, `out` × `inp`).
#[derive(Clone, Debug, PartialEq)]
struct Dense {
    w: Vec<f64>,
    b: Vec<f64>,
    inp: usize,
    out: usize,
}

impl Dense {
    fn apply(&self, x: &[f64], y: &mut Vec<f64>) {
        y.clear();
        y.extend(self.b.iter().enumerate().map(|(o, b)| {
            let row = &self.w[o * self.inp..(o + 1) * self.inp];
            b + row.iter().zip(x).map(|(w, x)| w * x).sum::<f64>()
        }));
    }
}

/// The frozen observation normaliser of a PPO policy.
#[derive(Clone, Debug, PartialEq)]
struct ObsNorm {
    mean: Vec<f64>,
    /// 1/√(var + ε) per variable.
    inv_std: Vec<f64>,
    clip: f64,
}

/// A deterministic control policy of one system.
#[derive(Clone, Debug, PartialEq)]
pub struct Policy {
    pub algo: PolicyAlgo,
    /// The system it controls (`env` metadata).
    pub env: EnvKind,
    /// Its level where it is a behaviour policy of the data (`random`, `medium`, `expert`).
    pub level: Option<String>,
    trunk: Vec<Dense>,
    head: Dense,
    norm: Option<ObsNorm>,
}

/// The most bytes a policy file may have (the shipped ones are ≈ 25 KB; SB3's default SAC
/// actor of 2 × 256 is ≈ 0.3 MB).
pub const MAX_POLICY_BYTES: u64 = 64 << 20;

fn bad(detail: String) -> CoreError {
    CoreError::Metadata {
        what: "policy file".into(),
        detail,
    }
}

/// Tensor `name` as f64 values (stored as F32 or F64) with its shape.
fn tensor(st: &SafeTensors, name: &str) -> Result<(Vec<usize>, Vec<f64>)> {
    let t = st.tensor(name).map_err(|_| CoreError::Tensor {
        what: "policy file".into(),
        tensor: name.into(),
        detail: "is missing".into(),
    })?;
    let v: Vec<f64> = match t.dtype() {
        Dtype::F32 => t
            .data()
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]) as f64)
            .collect(),
        Dtype::F64 => t
            .data()
            .chunks_exact(8)
            .map(|c| f64::from_le_bytes([c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7]]))
            .collect(),
        d => {
            return Err(CoreError::Tensor {
                what: "policy file".into(),
                tensor: name.into(),
                detail: format!("has dtype {d:?}, expected F32 or F64"),
            })
        }
    };
    if let Some(i) = v.iter().position(|x| !x.is_finite()) {
        return Err(CoreError::NonFinite(format!("policy tensor {name}[{i}]")));
    }
    Ok((t.shape().to_vec(), v))
}

/// The layer `prefix` (`prefix.weight` of shape (out, in), `prefix.bias` (out,)), reading
/// `inp` inputs.
fn dense(st: &SafeTensors, prefix: &str, inp: usize) -> Result<Dense> {
    let (ws, w) = tensor(st, &format!("{prefix}.weight"))?;
    let (bs, b) = tensor(st, &format!("{prefix}.bias"))?;
    if ws.len() != 2 || ws[1] != inp || bs != [ws[0]] {
        return Err(bad(format!(
            "{prefix}: weight {ws:?} and bias {bs:?} do not make a layer of {inp} inputs"
        )));
    }
    Ok(Dense { w, b, inp, out: ws[0] })
}

impl Policy {
    /// Reads a policy file (bytes), checked: every layer's shape against the one before,
    /// the observation and action sizes against its system's, finite weights.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self> {
        let not_st = |e: safetensors::SafeTensorError| CoreError::NotSafetensors {
            what: "policy file".into(),
            detail: e.to_string(),
        };
        let (_, header) = SafeTensors::read_metadata(bytes).map_err(not_st)?;
        let meta: HashMap<String, String> = header.metadata().clone().unwrap_or_default();
        let st = SafeTensors::deserialize(bytes).map_err(not_st)?;
        let env_name = meta
            .get("env")
            .ok_or_else(|| bad("no `env` metadata: not a policy of data/policies".into()))?;
        let env = EnvKind::parse(env_name).ok_or_else(|| bad(format!("unknown system `{env_name}`")))?;
        let algo = match meta.get("algo").map(|a| a.to_ascii_lowercase()).as_deref() {
            None | Some("sac") => PolicyAlgo::Sac,
            Some("ppo") => PolicyAlgo::Ppo,
            Some(other) => return Err(bad(format!("algo `{other}`: a policy is an SB3 sac or ppo actor"))),
        };
        let (obs_dim, act_dim) = (env.obs_dim(), env.act_dim());
        let (trunk_prefix, head_name) = match algo {
            PolicyAlgo::Sac => ("latent_pi", "mu"),
            PolicyAlgo::Ppo => ("mlp_extractor.policy_net", "action_net"),
        };
        let mut trunk = Vec::new();
        let mut inp = obs_dim;
        while st.tensor(&format!("{trunk_prefix}.{}.weight", 2 * trunk.len())).is_ok() {
            let l = dense(&st, &format!("{trunk_prefix}.{}", 2 * trunk.len()), inp)?;
            inp = l.out;
            trunk.push(l);
        }
        let head = dense(&st, head_name, inp)?;
        if head.out != act_dim {
            return Err(bad(format!(
                "{head_name} gives {} actions, and {} takes {act_dim}",
                head.out,
                env.name()
            )));
        }
        let norm = match algo {
            PolicyAlgo::Ppo if st.tensor("obs_rms.mean").is_ok() => {
                let (ms, mean) = tensor(&st, "obs_rms.mean")?;
                let (vs, var) = tensor(&st, "obs_rms.var")?;
                if ms != [obs_dim] || vs != [obs_dim] || var.iter().any(|v| *v < 0.0) {
                    return Err(bad(format!(
                        "obs_rms: mean {ms:?} and var {vs:?} (≥ 0) for {obs_dim} observations"
                    )));
                }
                let num = |key: &str, default: f64| -> Result<f64> {
                    meta.get(key).map_or(Ok(default), |s| {
                        s.parse::<f64>()
                            .ok()
                            .filter(|x| x.is_finite() && *x >= 0.0)
                            .ok_or_else(|| bad(format!("{key} `{s}` is not a number ≥ 0")))
                    })
                };
                let (clip, eps) = (num("clip_obs", 10.0)?, num("obs_epsilon", 1e-8)?);
                let inv_std = var.iter().map(|v| 1.0 / (v + eps).sqrt()).collect();
                Some(ObsNorm { mean, inv_std, clip })
            }
            _ => None,
        };
        Ok(Policy {
            algo,
            env,
            level: meta.get("level").cloned(),
            trunk,
            head,
            norm,
        })
    }

    /// Reads the policy file at `path`, bounded ([`MAX_POLICY_BYTES`]).
    #[cfg(not(target_arch = "wasm32"))]
    pub fn read(path: &std::path::Path) -> Result<Self> {
        let bytes = crate::io::st::read_file(path, "policy file", MAX_POLICY_BYTES)?;
        Self::from_bytes(&bytes).map_err(|e| match e {
            CoreError::Metadata { detail, .. } => CoreError::Metadata {
                what: format!("policy file {}", path.display()),
                detail,
            },
            e => e,
        })
    }

    /// Observations it takes (the system's).
    pub fn obs_dim(&self) -> usize {
        self.env.obs_dim()
    }

    /// Actions it gives (the system's).
    pub fn act_dim(&self) -> usize {
        self.head.out
    }

    /// The deterministic action for observation `obs` (obs_dim) into `action` (act_dim).
    pub fn act(&self, obs: &[f64], action: &mut [f64]) -> Result<()> {
        if obs.len() != self.obs_dim() || action.len() != self.act_dim() {
            return Err(CoreError::Mismatch(format!(
                "an observation of {} and an action of {} for a {} policy of {} and {}",
                obs.len(),
                action.len(),
                self.env.name(),
                self.obs_dim(),
                self.act_dim()
            )));
        }
        if let Some(i) = obs.iter().position(|x| !x.is_finite()) {
            return Err(CoreError::NonFinite(format!("observation[{i}] given to the policy")));
        }
        let mut h: Vec<f64> = match &self.norm {
            Some(n) => obs
                .iter()
                .zip(n.mean.iter().zip(&n.inv_std))
                .map(|(o, (m, s))| ((o - m) * s).clamp(-n.clip, n.clip))
                .collect(),
            None => obs.to_vec(),
        };
        let mut y = Vec::new();
        for l in &self.trunk {
            l.apply(&h, &mut y);
            match self.algo {
                PolicyAlgo::Sac => y.iter_mut().for_each(|v| *v = v.max(0.0)),
                PolicyAlgo::Ppo => y.iter_mut().for_each(|v| *v = v.tanh()),
            }
            std::mem::swap(&mut h, &mut y);
        }
        self.head.apply(&h, &mut y);
        for (a, u) in action.iter_mut().zip(&y) {
            *a = match self.algo {
                PolicyAlgo::Sac => u.tanh(),
                PolicyAlgo::Ppo => u.clamp(-1.0, 1.0),
            };
        }
        Ok(())
    }
}
