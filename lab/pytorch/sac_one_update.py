"""SAC updates of rlsysid against d3rlpy 2.8.1's, from the same state, batch and noise (by
hand, never in CI).

    rlsysid train sac --preset quick --data D --threads 1 --seed S --episodes 1 --updates-per-episode 0 --out U0
    rlsysid train sac --preset quick --data D --threads 1 --seed S --episodes 1 --updates-per-episode N --out U1
    .venv-torch/bin/python lab/pytorch/sac_one_update.py U0/checkpoint.safetensors U1/checkpoint.safetensors

Both runs collect the same episode (same seed); U0 stops before any update, U1 after N.
From U0's checkpoint this script takes the actor, critics, targets, the replay buffer and
the generators' states; it reproduces rlsysid's batch (its sampling generator,
`ReplayBuffer::sample`) and its noise ε (the SAC generator, Box–Muller, drawn for the TD
target's next actions first and then for the actor loss's actions, as `Sac::update` does),
loads the weights into d3rlpy's SAC (QR critics, Mish encoders, as d3rlpy_sac.py builds it),
makes d3rlpy's `Normal.rsample` return μ + σ ε with those ε, runs `algo.update` N times and
compares every updated tensor and log α with U1's checkpoint.
"""

import json
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(__file__))
import d3rlpy_sac as R  # noqa: E402

MASK = (1 << 64) - 1


class RustRng:
    """shared/src/nn/rng.rs: xorshift128+; uniform from the top 53 bits; Lemire's `below`;
    Box–Muller keeping the cosine."""

    def __init__(self, s0, s1):
        self.s0, self.s1 = s0, s1

    def next_u64(self):
        s1 = self.s0
        s0 = self.s1
        result = (s0 + s1) & MASK
        self.s0 = s0
        s1 ^= (s1 << 23) & MASK
        self.s1 = s1 ^ s0 ^ (s1 >> 18) ^ (s0 >> 5)
        return result

    def uniform(self):
        return (self.next_u64() >> 11) * (1.0 / (1 << 53))

    def below(self, n):
        return (self.next_u64() * n) >> 64

    def normal(self):
        u1 = 1.0 - self.uniform()
        u2 = self.uniform()
        return np.sqrt(-2.0 * np.log(u1)) * np.cos(2.0 * np.pi * u2)


def batch_from_replay(t, window, row_dim, act_dim, size, rng):
    cap, row_cap, _rows_total, total, length = (int(x) for x in t["replay.scalars"])
    rows = t["replay.rows"].reshape(-1, row_dim)
    acts = t["replay.actions"].reshape(-1, act_dim)

    def win(end):
        return np.concatenate([rows[g % row_cap] for g in range(end + 1 - window, end + 1)])

    oldest = total - length
    s, a, r, s2, d = [], [], [], [], []
    for _ in range(size):
        k = (oldest + rng.below(length)) % cap
        s.append(win(int(t["replay.obs_end"][k])))
        a.append(acts[k])
        r.append([t["replay.rewards"][k]])
        s2.append(win(int(t["replay.next_end"][k])))
        d.append([float(t["replay.dones"][k])])
    f = lambda x: np.asarray(x, np.float32)
    return f(s), f(a), f(r), f(s2), f(d)


def main(u0, u1):
    import torch

    torch.set_num_threads(1)
    m0, t0 = R.read_model(u0)
    m1, t1 = R.read_model(u1)
    cfg, model = m0["config"], m0["model"]
    w, nq = model["window"], model["layout"]["nq"]
    row_dim = model["network"]["input_dim"] // w
    bs = cfg["sac"]["batch_size"]
    st = m0["learner"]
    n_updates = int(m1["counters"]["grad_steps"]) - int(m0["counters"]["grad_steps"])
    brng = RustRng(st["sample_rng"]["s0"], st["sample_rng"]["s1"])
    srng = RustRng(st["sac_rng"]["s0"], st["sac_rng"]["s1"])
    batches, eps = [], []
    for _ in range(n_updates):  # per update: a batch, then ε for the TD target, then for the actor loss
        batches.append(batch_from_replay(t0, w, row_dim, nq, bs, brng))
        eps += [np.array([srng.normal() for _ in range(bs * nq)], np.float32).reshape(bs, nq) for _ in range(2)]

    class A:
        hidden, layers, quantiles, batch, lr, gamma, tau = (
            cfg["sac"]["critic_hidden"][0], len(cfg["sac"]["critic_hidden"]), cfg["sac"]["n_quantiles"], bs,
            cfg["sac"]["actor_lr"], cfg["sac"]["gamma"], cfg["sac"]["tau"])

    meta = R.Meta.from_json(model)
    algo, _ = R.build_d3rlpy_sac(A, meta)
    mods = algo.impl.modules
    lin = lambda mod: [x for x in mod.modules() if isinstance(x, torch.nn.Linear)]
    with torch.no_grad():
        def put(layer, prefix, tens):
            layer.weight.copy_(torch.from_numpy(tens[prefix + ".weight"]))
            layer.bias.copy_(torch.from_numpy(tens[prefix + ".bias"]))
        pol = mods.policy
        for i, l in enumerate(lin(pol._encoder)):
            put(l, f"actor.trunk.{i}", t0)
        put(pol._mu, "actor.mu", t0)
        put(pol._logstd, "actor.log_std", t0)
        for k in range(2):
            for src, dst in ((f"critic{k}", mods.q_funcs[k]), (f"target{k}", mods.targ_q_funcs[k])):
                for i, l in enumerate(lin(dst._encoder)):
                    put(l, f"{src}.trunk.{i}", t0)
                put(dst._fc, f"{src}.head", t0)
    queue = [torch.from_numpy(e) for e in eps]
    orig = torch.distributions.Normal.rsample

    def rsample(self, sample_shape=torch.Size()):
        e = queue.pop(0)
        assert e.shape == self.loc.shape, (e.shape, self.loc.shape)
        return self.loc + self.scale * e

    torch.distributions.Normal.rsample = rsample
    try:
        outs = [algo.update(R.minibatch(*b)) for b in batches]
        out = outs[-1]
    finally:
        torch.distributions.Normal.rsample = orig
    assert not queue, "d3rlpy drew fewer noise tensors than rlsysid"
    got = {}
    for i, l in enumerate(lin(pol._encoder)):
        got[f"actor.trunk.{i}.weight"], got[f"actor.trunk.{i}.bias"] = l.weight, l.bias
    got["actor.mu.weight"], got["actor.mu.bias"] = pol._mu.weight, pol._mu.bias
    got["actor.log_std.weight"], got["actor.log_std.bias"] = pol._logstd.weight, pol._logstd.bias
    for k in range(2):
        for src, dst in ((f"critic{k}", mods.q_funcs[k]), (f"target{k}", mods.targ_q_funcs[k])):
            for i, l in enumerate(lin(dst._encoder)):
                got[f"{src}.trunk.{i}.weight"], got[f"{src}.trunk.{i}.bias"] = l.weight, l.bias
            got[f"{src}.head.weight"], got[f"{src}.head.bias"] = dst._fc.weight, dst._fc.bias
    worst = {}
    for name, v in got.items():
        a = v.detach().numpy()
        before, after = t0[name], t1[name]
        step = np.abs(after - before).max()
        diff = np.abs(a - after).max()
        worst[name] = (diff, step, float(np.abs(a - before).max()))
    from d3rlpy.models.torch import get_parameter

    la = float(get_parameter(mods.log_temp).item())
    mean = {k: float(np.mean([o[k] for o in outs])) for k in outs[0]}
    print(f"{n_updates} updates from the same state, batches and noise")
    print(f"d3rlpy, mean over the updates: {mean}")
    print(f"rlsysid, mean over the updates: " + json.dumps({k: v for k, v in json.loads(open(os.path.join(os.path.dirname(u1), 'metrics.jsonl')).readline()).items() if k in ('critic_loss', 'actor_loss', 'temp_loss', 'alpha', 'log_prob', 'q_mean')}))
    print(f"log α: d3rlpy {la:.9f}, rlsysid {m1['learner']['temp']['log_alpha']:.9f}")
    print(f"{'tensor':28s} {'max |d3rlpy − rlsysid|':>24s} {'max |rlsysid step|':>20s} {'max |d3rlpy step|':>18s}")
    for name, (diff, step, dstep) in worst.items():
        print(f"{name:28s} {diff:24.3e} {step:20.3e} {dstep:18.3e}")
    rel = max(d / max(s, 1e-30) for d, s, _ in worst.values())
    print(f"largest difference relative to the largest change of its tensor: {rel:.2e}")




def rust_rng_new(seed):
    """Rng::new: two SplitMix64 outputs."""
    x = seed & MASK

    def sm():
        nonlocal x
        x = (x + 0x9E3779B97F4A7C15) & MASK
        z = x
        z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & MASK
        z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & MASK
        return z ^ (z >> 31)

    s0 = sm()
    s1 = sm()
    return RustRng(s0, 1 if s0 == 0 and s1 == 0 else s1)


def replay_vs_env(u0, data_path):
    """The episode rlsysid collected into U0's replay buffer, replayed through the Python MDP:
    the same episode and start (the Rust env generator, seed + 2), the stored actions; every
    stored window and reward compared with the Python env's."""
    m0, t0 = R.read_model(u0)
    cfg, model = m0["config"], m0["model"]
    meta = R.Meta.from_json(model)
    data = R.load_d4rl(data_path, cfg["min_len"])
    w, nq = model["window"], model["layout"]["nq"]
    row_dim = model["network"]["input_dim"] // w
    rng = rust_rng_new(cfg["seed"] + 2)
    ep = rng.below(len(data.episodes))
    start = rng.below(min(cfg["env"]["max_start"], len(data.episodes[ep].qpos) - 2) + 1)
    env = R.ForwardMDP(meta, data.episodes, cfg["env"]["horizon"], cfg["env"]["max_start"])
    obs = env.reset_to(ep, start)
    cap, row_cap, _rt, total, length = (int(x) for x in t0["replay.scalars"])
    rows = t0["replay.rows"].reshape(-1, row_dim)
    acts = t0["replay.actions"].reshape(-1, nq)
    win = lambda end: np.concatenate([rows[g % row_cap] for g in range(end + 1 - w, end + 1)])
    d_obs = d_rew = d_rew_end = 0.0
    n_end = 0
    for k in range(total):
        d_obs = max(d_obs, float(np.abs(win(int(t0["replay.obs_end"][k])) - obs).max()))
        obs, r, done, info = env.step(acts[k])
        dr = abs(r - float(t0["replay.rewards"][k]))
        if info["rollout_end"]:
            d_rew_end = max(d_rew_end, dr / max(1.0, abs(r)))
            n_end += 1
        else:
            d_rew = max(d_rew, dr)
        assert bool(t0["replay.dones"][k]) == done, k
        d_obs = max(d_obs, float(np.abs(win(int(t0["replay.next_end"][k])) - obs).max()))
    print(f"episode {ep} from row {start}: {total} steps ({n_end} rollout ends) replayed; max |Δ| windows {d_obs:.2e}, "
          f"ordinary-step rewards {d_rew:.2e}, rollout-end rewards (relative) {d_rew_end:.2e}")


if __name__ == "__main__":
    if sys.argv[1] == "--replay":
        replay_vs_env(sys.argv[2], sys.argv[3])
    else:
        main(*sys.argv[1:3])
