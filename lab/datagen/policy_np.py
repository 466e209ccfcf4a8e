"""The trained behaviour policies (SB3 SAC actors) in plain numpy, for the data generator.

The generator's venv has no PyTorch (and CI never installs it), so the committed policy
files under ``data/policies/`` are safetensors files of the actor's weights, read here
by hand (the format is an 8-byte little-endian header length, a JSON header naming each
tensor's dtype, shape and byte range, then the raw little-endian bytes) and run as SB3
runs its SAC actor:

    h      = relu(W2 relu(W1 o + b1) + b2)          (latent_pi.0, latent_pi.2; any depth)
    mean   = W_mu h + b_mu
    logstd = clip(W_ls h + b_ls, -20, 2)
    u      = mean + exp(logstd) * eps,  eps ~ N(0, I)   (deterministic: u = mean)
    a      = tanh(u)                                   (the Hopper/Walker2d/HalfCheetah
                                                        action boxes are [-1, 1])
    log pi(a|o) = sum N(u; mean, std) - sum log(1 - a^2 + 1e-6)    (SB3's formula)

PPO policies (SB3's MlpPolicy, tanh MLP, state-independent log_std, observations
normalised by the VecNormalize statistics frozen into the file):

    o'     = clip((o - obs_rms.mean) / sqrt(obs_rms.var + eps), -clip_obs, clip_obs)
    mean   = action_net(tanh MLP(o')),  u = mean + exp(log_std) * eps
    a      = clip(u, -1, 1)        log pi = Gaussian log-density of the UNCLIPPED u

``load_policy`` picks the class from the file's ``algo`` metadata.
``export_policies.py`` (PyTorch venv) checks that this gives SB3's actions to 1e-5.
"""

from __future__ import annotations

import json
import math
import struct

import numpy as np

LOG_STD_MIN, LOG_STD_MAX = -20.0, 2.0
_DTYPES = {"F32": np.float32, "F64": np.float64}


def read_safetensors(path):
    """(tensors dict name -> ndarray, metadata dict) of a safetensors file."""
    with open(path, "rb") as f:
        raw = f.read()
    (n,) = struct.unpack("<Q", raw[:8])
    header = json.loads(raw[8:8 + n])
    meta = header.pop("__metadata__", {}) or {}
    base = 8 + n
    out = {}
    for name, d in header.items():
        b, e = d["data_offsets"]
        arr = np.frombuffer(raw[base + b:base + e], dtype=np.dtype(_DTYPES[d["dtype"]]).newbyteorder("<"))
        out[name] = arr.reshape(d["shape"]).astype(np.float64)
    return out, meta


def _linear_layers(t, prefix):
    """(weight, bias) of the Linear layers <prefix>.0, <prefix>.2, ... of an SB3 Sequential
    (an activation between each two)."""
    layers, i = [], 0
    while f"{prefix}.{i}.weight" in t:
        layers.append((t[f"{prefix}.{i}.weight"], t[f"{prefix}.{i}.bias"]))
        i += 2
    return layers


class SACPolicy:
    """An SB3 SAC actor loaded from a safetensors file of its state dict."""

    def __init__(self, path):
        self.path = path
        t, self.meta = read_safetensors(path)
        self.layers = _linear_layers(t, "latent_pi")  # SB3's Sequential: Linear, ReLU, ...
        self.w_mu, self.b_mu = t["mu.weight"], t["mu.bias"]
        self.w_ls, self.b_ls = t["log_std.weight"], t["log_std.bias"]
        self.obs_dim = self.layers[0][0].shape[1] if self.layers else self.w_mu.shape[1]
        self.act_dim = self.w_mu.shape[0]

    def dist(self, obs):
        """(mean, log_std) of the pre-tanh Gaussian for obs (rows or one row)."""
        h = np.asarray(obs, dtype=np.float64)
        for w, b in self.layers:
            h = np.maximum(h @ w.T + b, 0.0)
        mean = h @ self.w_mu.T + self.b_mu
        log_std = np.clip(h @ self.w_ls.T + self.b_ls, LOG_STD_MIN, LOG_STD_MAX)
        return mean, log_std

    def log_prob(self, obs, action):
        """SB3's log-density of a squashed action (inverts tanh as SB3 does)."""
        mean, log_std = self.dist(obs)
        eps = float(np.finfo(np.float32).eps)  # SB3's TanhBijector.inverse clamp
        a = np.clip(np.asarray(action, dtype=np.float64), -1.0 + eps, 1.0 - eps)
        u = np.arctanh(a)
        return self._logp(u, a, mean, log_std)

    @staticmethod
    def _logp(u, a, mean, log_std):
        z = (u - mean) / np.exp(log_std)
        lp = np.sum(-0.5 * z * z - log_std - 0.5 * math.log(2 * math.pi), axis=-1)
        return lp - np.sum(np.log(1.0 - a * a + 1e-6), axis=-1)

    def act(self, obs, rng=None, deterministic=False):
        """(action, log-prob) for one observation; rng: numpy Generator for the noise."""
        mean, log_std = self.dist(obs)
        if deterministic:
            u = mean
        else:
            u = mean + np.exp(log_std) * rng.standard_normal(mean.shape)
        a = np.tanh(u)
        return a, float(self._logp(u, a, mean, log_std))


class PPOPolicy:
    """An SB3 PPO MlpPolicy (acting part) with its frozen observation normaliser."""

    def __init__(self, path):
        self.path = path
        t, self.meta = read_safetensors(path)
        self.layers = _linear_layers(t, "mlp_extractor.policy_net")  # Linear, Tanh, ...
        self.w, self.b = t["action_net.weight"], t["action_net.bias"]
        self.log_std = t["log_std"]
        self.mean_o, self.var_o = t.get("obs_rms.mean"), t.get("obs_rms.var")
        self.clip_obs = float(self.meta.get("clip_obs", 10.0))
        self.eps = float(self.meta.get("obs_epsilon", 1e-8))
        self.act_dim = self.w.shape[0]

    def normalise(self, obs):
        o = np.asarray(obs, dtype=np.float64)
        if self.mean_o is None:
            return o
        return np.clip((o - self.mean_o) / np.sqrt(self.var_o + self.eps),
                       -self.clip_obs, self.clip_obs)

    def dist(self, obs):
        h = self.normalise(obs)
        for w, b in self.layers:
            h = np.tanh(h @ w.T + b)
        mean = h @ self.w.T + self.b
        return mean, np.broadcast_to(self.log_std, mean.shape)

    @staticmethod
    def _logp(u, mean, log_std):
        z = (u - mean) / np.exp(log_std)
        return np.sum(-0.5 * z * z - log_std - 0.5 * math.log(2 * math.pi), axis=-1)

    def act(self, obs, rng=None, deterministic=False):
        """(clipped action, log-density of the unclipped one) for one observation."""
        mean, log_std = self.dist(obs)
        u = mean if deterministic else mean + np.exp(log_std) * rng.standard_normal(mean.shape)
        return np.clip(u, -1.0, 1.0), float(self._logp(u, mean, log_std))


def load_policy(path):
    """SACPolicy or PPOPolicy, from the file's ``algo`` metadata (SAC if absent)."""
    _, meta = read_safetensors(path)
    return PPOPolicy(path) if meta.get("algo", "sac").lower() == "ppo" else SACPolicy(path)
