"""PyTorch reference of one training update, for comparison with
`cargo run --release -p rlsysid --example bench_update` (scripts/bench-train.sh runs both).

--algo sac (default): one SAC update, same sizes and losses as trainer/src/learn/sac.rs
(d3rlpy's formulation): Hopper inputs (window w = 20 rows of 14 features, 6 actions), actor
and twin critics 6 × 512 Mish, 64 quantiles, batch 1024, quantile Huber loss κ = 1,
temperature step, Adam lr 3e-4, Polyak τ = 0.005.
--algo sl: one supervised step as trainer/src/learn/sl.rs: MSE of tanh(μ(x)), Adam on the
trunk and the μ head.

Prints one JSON line: median and minimum wall time of one update, total of the timed ones.
Run by hand (never in CI) with the venv of lab/pytorch/setup.sh (docs/toolchain.md):
    .venv-torch/bin/python lab/pytorch/bench_update.py --threads 2
"""
import argparse
import json
import math
import statistics
import time

import torch
import torch.nn as nn
import torch.nn.functional as F


def mlp(inp, hidden, out):
    layers, d = [], inp
    for h in hidden:
        layers += [nn.Linear(d, h), nn.Mish()]
        d = h
    return nn.Sequential(*layers), nn.Linear(d, out)


class Actor(nn.Module):
    def __init__(self, obs, act, hidden):
        super().__init__()
        self.trunk, self.mu = mlp(obs, hidden, act)
        self.log_std = nn.Linear(hidden[-1], act)

    def sample(self, x):
        h = self.trunk(x)
        mu, ls = self.mu(h), self.log_std(h).clamp(-20.0, 2.0)
        eps = torch.randn_like(mu)
        u = mu + ls.exp() * eps
        a = torch.tanh(u)
        gauss = -0.5 * eps * eps - ls - 0.5 * math.log(2 * math.pi)
        corr = 2.0 * (math.log(2.0) - u - F.softplus(-2.0 * u))
        return a, (gauss - corr).sum(-1, keepdim=True)


class Critic(nn.Module):
    def __init__(self, inp, hidden, n):
        super().__init__()
        self.trunk, self.head = mlp(inp, hidden, n)

    def forward(self, x):
        return self.head(self.trunk(x))


def quantile_huber(theta, y, taus):
    # theta (B, n) over i, y (B, m) over j: Σ_i mean_j |τ_i − 1{y_j − θ_i < 0}| Huber(y_j − θ_i)
    d = y.unsqueeze(2) - theta.unsqueeze(1)  # (B, m, n)
    huber = torch.where(d.abs() < 1.0, 0.5 * d * d, d.abs() - 0.5)
    w = (taus.view(1, 1, -1) - (d.detach() < 0).float()).abs()
    return (w * huber).sum(2).mean(1).mean()


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--algo", choices=["sac", "sl"], default="sac")
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--iters", type=int, default=20)
    p.add_argument("--warmup", type=int, default=3)
    p.add_argument("--window", type=int, default=20)
    p.add_argument("--row", type=int, default=14)
    p.add_argument("--act", type=int, default=6)
    p.add_argument("--hidden", type=str, default="512,512,512,512,512,512")
    p.add_argument("--batch", type=int, default=1024)
    p.add_argument("--quantiles", type=int, default=64)
    a = p.parse_args()
    torch.set_num_threads(a.threads)
    torch.manual_seed(0)
    hidden = [int(h) for h in a.hidden.split(",")]
    obs_dim, act_dim, n, b = a.window * a.row, a.act, a.quantiles, a.batch
    actor = Actor(obs_dim, act_dim, hidden)
    critics = nn.ModuleList([Critic(obs_dim + act_dim, hidden, n) for _ in range(2)])
    targets = nn.ModuleList([Critic(obs_dim + act_dim, hidden, n) for _ in range(2)])
    targets.load_state_dict(critics.state_dict())
    log_alpha = torch.zeros(1, requires_grad=True)
    opt_a = torch.optim.Adam(actor.parameters(), lr=3e-4)
    opt_c = torch.optim.Adam(critics.parameters(), lr=3e-4)
    opt_t = torch.optim.Adam([log_alpha], lr=3e-4)
    taus = (2 * torch.arange(n, dtype=torch.float32) + 1) / (2 * n)
    gamma, tau, target_entropy = 0.99, 0.005, -float(act_dim)
    obs = torch.rand(b, obs_dim) * 2 - 1
    act = torch.rand(b, act_dim) * 2 - 1
    rew = -torch.rand(b, 1)
    done = (torch.rand(b, 1) < 0.01).float()
    nxt = torch.rand(b, obs_dim) * 2 - 1

    def update():
        with torch.no_grad():
            a2, lp2 = actor.sample(nxt)
            x2 = torch.cat([nxt, a2], 1)
            q = torch.stack([t(x2) for t in targets])  # (2, B, n)
            idx = q.mean(2).argmin(0)  # per sample: the critic with the lowest mean
            chosen = q.gather(0, idx.view(1, -1, 1).expand(1, b, n))[0]
            y = rew + gamma * (1 - done) * (chosen - log_alpha.exp() * lp2)
        x = torch.cat([obs, act], 1)
        closs = sum(quantile_huber(c(x), y, taus) for c in critics)
        opt_c.zero_grad()
        closs.backward()
        opt_c.step()
        a, lp = actor.sample(obs)
        tloss = -(log_alpha.exp() * (lp.detach() + target_entropy)).mean()
        opt_t.zero_grad()
        tloss.backward()
        opt_t.step()
        xa = torch.cat([obs, a], 1)
        qa = torch.min(*[c(xa).mean(1, keepdim=True) for c in critics])
        aloss = (log_alpha.exp().detach() * lp - qa).mean()
        opt_a.zero_grad()
        aloss.backward()
        opt_a.step()
        with torch.no_grad():
            for pt, ps in zip(targets.parameters(), critics.parameters()):
                pt.mul_(1 - tau).add_(ps, alpha=tau)

    opt_sl = torch.optim.Adam(list(actor.trunk.parameters()) + list(actor.mu.parameters()), lr=3e-4)
    y_sl = torch.rand(b, act_dim) * 1.8 - 0.9

    def sl_step():
        u = torch.tanh(actor.mu(actor.trunk(obs)))
        loss = F.mse_loss(u, y_sl)
        opt_sl.zero_grad()
        loss.backward()
        opt_sl.step()

    step = update if a.algo == "sac" else sl_step
    for _ in range(a.warmup):
        step()
    times = []
    for _ in range(a.iters):
        t0 = time.perf_counter()
        step()
        times.append(time.perf_counter() - t0)
    print(json.dumps({
        "runner": "pytorch", "version": torch.__version__, "algo": a.algo, "threads": a.threads,
        "batch": b, "hidden": hidden, "quantiles": n, "window": a.window, "iters": a.iters,
        "median_ms": round(statistics.median(times) * 1e3, 2), "min_ms": round(min(times) * 1e3, 2),
        "total_s": round(sum(times), 3),
    }))


if __name__ == "__main__":
    main()
