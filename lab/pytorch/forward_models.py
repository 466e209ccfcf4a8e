"""PyTorch reference forward models, scored on rlsysid's own metric, so every rlsysid learner compares with them side by side.

Trains, on one D4RL v2 training file, and scores on one or more test files:

* ``pets-ensemble`` -- a PETS-style probabilistic ensemble (Chua et al. 2018): 5 MLPs,
  4 x 200 SiLU, each outputting a Gaussian mean and log-variance over the standardised
  change of the state, trained on its own bootstrap of the transitions with the Gaussian
  NLL, PETS's soft bounds on the log-variance (learned max/min log-variance, softplus
  clamps, 0.01 x (max - min) penalty) and PETS's per-layer L2 weight decay; early
  stopping per member on held-out *training* episodes; rolled out with the ensemble mean.
* ``rollout-mlp`` -- one MLP of the same shape, deterministic, trained by backpropagating
  through 10 bootstrapped steps (its own predictions fed back, the dataset's actions),
  loss = MSE of the standardised states along the rollout; same early stopping.

Both see the Markov state s = (qpos without rootx, qvel) and the action, standardised,
and predict the standardised change of the full state (qpos including rootx, qvel).

They are scored next to two trivial predictors computed here with the same code:
``hold`` (q stays at the segment's true start) and ``constvel``
(q_{t0+k} = q_{t0} + k dt qvel_{t0}).

The metric is rlsysid's (`rlsysid eval`, shared/src/engine/rollout.rs, trainer/src/eval/):
an episode of T rows is cut into segments starting at rows 0, h, 2h, ... < T-1; each
segment starts from the true state at its start row t0 and predicts rows
t0+1 .. min(t0+h, T-1) by bootstrapping; row 0 is the truth, and a reset row t0 > 0 is
scored with the prediction that ended the previous segment. An episode's RMSE is taken
over rows 1..T-1 and all nq positions (rootx included) of qpos min-max scaled to [-1, 1]
per variable, the scaler fitted on all rows of the training file's kept episodes; the
reported number is the mean over episodes of the episode RMSEs (eval.json's
``rmse.mean``).

Run: see lab/pytorch/README.md. ``--self-test`` checks the trivial predictors and
the metric on synthetic trajectories in a few seconds.
"""

import argparse
import copy
import json
import math
import os
import platform
import sys
import time

import h5py
import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
import d4rl_like as dl  # noqa: E402  (the file reader, the env table, the metric)

PREDICTORS = ["hold", "constvel", "pets-ensemble", "rollout-mlp"]


def parse_args(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--train", help="D4RL v2 HDF5 training file")
    p.add_argument("--test", action="append", default=[], help="D4RL v2 HDF5 test file (repeatable)")
    p.add_argument("--out", help="output directory (reference.json, reference.md, model state dicts)")
    p.add_argument("--seconds", type=float, default=300.0, help="training budget per model, CPU seconds of this process")
    p.add_argument("--threads", type=int, default=1, help="torch threads")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--min-len", type=int, default=500, help="test episodes shorter than this are dropped")
    p.add_argument("--train-min-len", type=int, default=100,
                   help="training episodes shorter than this are dropped; the scaler is fitted on the kept ones "
                        "(100 = the quick preset's filter, which the shipped models' scalers use)")
    p.add_argument("--horizons", type=lambda s: [int(x) for x in s.split(",")], default=[1, 10, 50, 100, 200, 500, 1000],
                   help="comma-separated rollout lengths")
    p.add_argument("--dt", type=float, default=None, help="time step (default: the file's dt attribute, else the env's)")
    p.add_argument("--val-frac", type=float, default=0.2, help="fraction of the kept training episodes held out for early stopping")
    p.add_argument("--patience", type=int, default=20, help="epochs without a 1%% improvement of the held-out loss before stopping")
    p.add_argument("--ensemble", type=int, default=5)
    p.add_argument("--hidden", type=int, default=200)
    p.add_argument("--layers", type=int, default=4)
    p.add_argument("--batch", type=int, default=256)
    p.add_argument("--lr", type=float, default=1e-3)
    p.add_argument("--rollout-steps", type=int, default=10, help="steps of the rollout loss")
    p.add_argument("--grad-clip", type=float, default=10.0, help="gradient-norm clip of the rollout MLP (0: none)")
    p.add_argument("--max-epochs", type=lambda s: [int(x) for x in s.split(",")], default=[0],
                   help="PETS[,ROLLOUT]: stop the models after this many epochs (0: budget and early stopping only); "
                        "replays a run exactly when set to the epochs its reference.json records")
    p.add_argument("--only", choices=["all", "trivial", "pets-ensemble", "rollout-mlp"], default="all",
                   help="which learned models to train (the trivial predictors are always scored)")
    p.add_argument("--load", default=None,
                   help="score the models saved in this directory by an earlier run (same --train) instead of training")
    p.add_argument("--self-test", action="store_true", help="check the trivial predictors and the metric on synthetic data, then exit")
    a = p.parse_args(argv)
    if not a.self_test and (not a.train or not a.test or not a.out):
        p.error("--train, --test and --out are required (or --self-test)")
    if any(h < 1 for h in a.horizons):
        p.error("--horizons must be positive")
    return a


# ----------------------------------------------------------------------------- the evaluation protocol
# (the files, the scaler and the episode RMSE: lab/d4rl_like.py)

def segment_start(T, h):
    """For rows t = 1..T-1, the start row t0 of the segment that predicts row t (a reset
    row t0 > 0 is predicted by the segment that ends there)."""
    t = np.arange(1, T)
    return t, ((t - 1) // h) * h


def rollout_hold(ep, h, dt):
    pred = ep.qpos.copy()
    t, t0 = segment_start(len(ep.qpos), h)
    pred[t] = ep.qpos[t0]
    return pred


def rollout_constvel(ep, h, dt):
    pred = ep.qpos.copy()
    t, t0 = segment_start(len(ep.qpos), h)
    k = (t - t0).astype(np.float64)[:, None]
    pred[t] = (ep.qpos[t0].astype(np.float64) + k * dt * ep.qvel[t0].astype(np.float64)).astype(np.float32)
    return pred


def rollout_model(step, ep, h):
    """The rollout engine of shared/src/engine/rollout.rs for a Markov one-step model: all segments
    advance together, one batched call of `step(qpos, qvel, action) -> (qpos, qvel)` per
    step of the horizon. Returns the predicted qpos, T x nq (row 0 the truth)."""
    T = len(ep.qpos)
    starts = np.arange(0, T - 1, h)
    ends = np.minimum(starts + h, T - 1)
    pred = ep.qpos.copy()
    q = torch.from_numpy(ep.qpos[starts].copy())
    v = torch.from_numpy(ep.qvel[starts].copy())
    act = torch.from_numpy(ep.act)
    with torch.no_grad():
        for k in range(min(h, T - 1)):
            active = np.nonzero(starts + k < ends)[0]  # only the last segment can end early
            if len(active) < len(q):
                q, v, starts, ends = q[active], v[active], starts[active], ends[active]
            t = starts + k
            q, v = step(q, v, act[torch.from_numpy(t)])
            pred[t + 1] = q.numpy()
    return pred


def score(predict, episodes, horizons, scaler):
    """Mean over episodes of the episode RMSE, per horizon (and the per-episode values)."""
    out = {}
    for h in horizons:
        per = [dl.episode_rmse(ep.qpos, predict(ep, h), scaler) for ep in episodes]
        out[h] = {"mean": float(np.mean(per)), "per_episode": per}
    return out


# ----------------------------------------------------------------------------- models

class Standardiser(nn.Module):
    def __init__(self, x):
        super().__init__()
        x = torch.as_tensor(x, dtype=torch.float64)
        self.register_buffer("mean", x.mean(0).float())
        self.register_buffer("std", x.std(0).clamp_min(1e-6).float())

    def forward(self, x):
        return (x - self.mean) / self.std

    def inverse(self, z):
        return z * self.std + self.mean


class EnsembleLinear(nn.Module):
    """n independent linear layers applied to an (n, batch, in) tensor; PETS's truncated
    normal init (std 1/(2 sqrt(in)))."""

    def __init__(self, n, d_in, d_out):
        super().__init__()
        std = 1.0 / (2.0 * math.sqrt(d_in))
        self.weight = nn.Parameter(nn.init.trunc_normal_(torch.empty(n, d_in, d_out), std=std, a=-2 * std, b=2 * std))
        self.bias = nn.Parameter(torch.zeros(n, 1, d_out))

    def forward(self, x):
        return torch.baddbmm(self.bias, x, self.weight)


class EnsembleMLP(nn.Module):
    def __init__(self, n, d_in, d_out, hidden, layers):
        super().__init__()
        dims = [d_in] + [hidden] * layers + [d_out]
        self.layers = nn.ModuleList(EnsembleLinear(n, a, b) for a, b in zip(dims[:-1], dims[1:]))

    def forward(self, x):
        for i, layer in enumerate(self.layers):
            x = layer(x)
            if i < len(self.layers) - 1:
                x = F.silu(x)
        return x


class Dynamics(nn.Module):
    """Normalisation around a network f: (s without rootx, a) -> standardised Δ(qpos, qvel)."""

    def __init__(self, net, x_norm, y_norm, nq):
        super().__init__()
        self.net, self.x_norm, self.y_norm, self.nq = net, x_norm, y_norm, nq

    def inputs(self, q, v, a):
        return self.x_norm(torch.cat([q[..., 1:], v, a], -1))

    def mean_delta(self, q, v, a):
        """Standardised Δ averaged over the members (the ensemble mean), (batch, nq + nv)."""
        out = self.net(self.inputs(q, v, a).expand(self.net.layers[0].weight.shape[0], -1, -1))
        return out[..., : self.y_norm.mean.shape[0]].mean(0)

    def step(self, q, v, a):
        d = self.y_norm.inverse(self.mean_delta(q, v, a))
        return q + d[:, : self.nq], v + d[:, self.nq:]


class PetsEnsemble(nn.Module):
    """Gaussian heads with PETS's soft log-variance bounds."""

    DECAYS = [2.5e-5, 5e-5, 7.5e-5, 7.5e-5, 1e-4]  # PETS's HalfCheetah model, per layer

    def __init__(self, n, d_in, d_out, hidden, layers):
        super().__init__()
        self.d_out = d_out
        self.layers = EnsembleMLP(n, d_in, 2 * d_out, hidden, layers).layers
        self.max_logvar = nn.Parameter(torch.full((1, 1, d_out), 0.5))
        self.min_logvar = nn.Parameter(torch.full((1, 1, d_out), -10.0))

    def forward(self, x):
        return EnsembleMLP.forward(self, x)

    def gaussian(self, x):
        out = self.forward(x)
        mean, logvar = out[..., : self.d_out], out[..., self.d_out:]
        logvar = self.max_logvar - F.softplus(self.max_logvar - logvar)
        logvar = self.min_logvar + F.softplus(logvar - self.min_logvar)
        return mean, logvar

    def loss(self, x, y):
        mean, logvar = self.gaussian(x)
        nll = (((mean - y) ** 2) * torch.exp(-logvar) + logvar).mean((1, 2)).sum()
        decay = sum(d * 0.5 * (layer.weight ** 2).sum() for d, layer in zip(self.decay_list(), self.layers))
        return nll + decay + 0.01 * (self.max_logvar.sum() - self.min_logvar.sum())

    def decay_list(self):
        n = len(self.layers)
        return self.DECAYS if n == len(self.DECAYS) else [self.DECAYS[min(i, 4)] for i in range(n)]


def count_params(m):
    return sum(p.numel() for p in m.parameters())


def transitions(episodes, nq):
    """Inputs (qpos[1:], qvel, action) and targets Δ(qpos, qvel) of every transition."""
    x, y = [], []
    for ep in episodes:
        x.append(np.concatenate([ep.qpos[:-1, 1:], ep.qvel[:-1], ep.act[:-1]], 1))
        y.append(np.concatenate([ep.qpos[1:] - ep.qpos[:-1], ep.qvel[1:] - ep.qvel[:-1]], 1))
    return np.concatenate(x), np.concatenate(y)


class Budget:
    """Stops a training loop at an epoch boundary: early stopping (no member improved its
    held-out loss by 1 % for `patience` epochs), the CPU-second budget, or --max-epochs."""

    def __init__(self, args, n_members, max_epochs):
        self.seconds, self.patience, self.max_epochs = args.seconds, args.patience, max_epochs
        self.best = [math.inf] * n_members
        self.since = 0
        self.epochs = 0
        self.cpu0, self.wall0 = time.process_time(), time.time()
        self.reason = None
        self.curve = []

    def update(self, val_losses):
        """Records one epoch's held-out losses; returns the members that improved."""
        self.epochs += 1
        improved = [i for i, (v, b) in enumerate(zip(val_losses, self.best)) if v < b and (b == math.inf or (b - v) / abs(b) > 0.01)]
        for i in improved:
            self.best[i] = val_losses[i]
        self.since = 0 if improved else self.since + 1
        self.curve.append({"epoch": self.epochs, "cpu_s": round(self.cpu(), 2), "val": [float(v) for v in val_losses]})
        return improved

    def cpu(self):
        return time.process_time() - self.cpu0

    def done(self):
        if self.since >= self.patience:
            self.reason = f"early stopping ({self.patience} epochs without a 1% improvement)"
        elif self.cpu() >= self.seconds:
            self.reason = f"budget ({self.seconds:g} CPU s)"
        elif self.max_epochs and self.epochs >= self.max_epochs:
            self.reason = f"--max-epochs {self.max_epochs}"
        return self.reason is not None

    def record(self):
        return {"epochs": self.epochs, "stopped_by": self.reason, "train_cpu_s": round(self.cpu(), 1),
                "train_wall_s": round(time.time() - self.wall0, 1), "best_val": [float(b) for b in self.best],
                "curve": self.curve}


def train_pets(args, train_eps, val_eps, nq, gen, log):
    x, y = transitions(train_eps, nq)
    xv, yv = transitions(val_eps, nq)
    x_norm, y_norm = Standardiser(x), Standardiser(y)
    X, Y = x_norm(torch.from_numpy(x)), y_norm(torch.from_numpy(y))
    Xv, Yv = x_norm(torch.from_numpy(xv)), y_norm(torch.from_numpy(yv))
    E, N = args.ensemble, len(X)
    net = PetsEnsemble(E, X.shape[1], Y.shape[1], args.hidden, args.layers)
    opt = torch.optim.Adam(net.parameters(), lr=args.lr)
    boot = torch.from_numpy(gen.integers(0, N, size=(E, N)))  # each member's bootstrap of the transitions
    best = copy.deepcopy(net.state_dict())
    budget = Budget(args, E, args.max_epochs[0])
    log(f"pets-ensemble: {E} x {args.layers} x {args.hidden} SiLU, {count_params(net)} parameters, "
        f"{N} training / {len(Xv)} held-out transitions")
    while not budget.done():
        perm = torch.stack([boot[e][torch.from_numpy(gen.permutation(N))] for e in range(E)])
        net.train()
        for i in range(0, N, args.batch):
            idx = perm[:, i:i + args.batch]
            loss = net.loss(X[idx], Y[idx])
            opt.zero_grad()
            loss.backward()
            opt.step()
        with torch.no_grad():
            mean, _ = net.gaussian(Xv.expand(E, -1, -1))
            val = ((mean - Yv) ** 2).mean((1, 2)).tolist()  # MSE of each member's mean
        for e in budget.update(val):  # keep each member's best weights
            for k, p in net.state_dict().items():
                if k.startswith("layers."):
                    best[k][e] = p[e]
        best["max_logvar"], best["min_logvar"] = net.max_logvar.detach().clone(), net.min_logvar.detach().clone()
        if budget.epochs % 10 == 0:
            log(f"  epoch {budget.epochs} cpu {budget.cpu():.0f}s loss {loss.item():.4f} held-out MSE "
                + " ".join(f"{v:.4f}" for v in val))
    net.load_state_dict(best)
    net.eval()
    rec = budget.record()
    log(f"pets-ensemble: {rec['epochs']} epochs, {rec['train_cpu_s']} CPU s, stopped by {rec['stopped_by']}; best held-out MSE "
        + " ".join(f"{v:.4f}" for v in rec["best_val"]))
    return Dynamics(net, x_norm, y_norm, nq), rec


def windows(episodes, steps):
    """(episode index, start row) of every window of `steps` transitions inside an episode."""
    return np.array([(i, t) for i, ep in enumerate(episodes) for t in range(len(ep.qpos) - steps)], dtype=np.int64)


def stack(episodes):
    """Episodes concatenated into tensors, with each episode's row offset."""
    q = torch.from_numpy(np.concatenate([ep.qpos for ep in episodes]))
    v = torch.from_numpy(np.concatenate([ep.qvel for ep in episodes]))
    a = torch.from_numpy(np.concatenate([ep.act for ep in episodes]))
    off = np.cumsum([0] + [len(ep.qpos) for ep in episodes])[:-1]
    return q, v, a, off


def rollout_loss(model, s_norm, data, win, steps):
    """MSE of the standardised states (qpos incl. rootx, qvel) along `steps` bootstrapped steps."""
    q_all, v_all, a_all, off = data
    rows = torch.from_numpy(off[win[:, 0]] + win[:, 1])
    q, v = q_all[rows], v_all[rows]
    loss = 0.0
    for k in range(steps):
        q, v = model.step(q, v, a_all[rows + k])
        target = torch.cat([q_all[rows + k + 1], v_all[rows + k + 1]], 1)
        loss = loss + ((s_norm(torch.cat([q, v], 1)) - s_norm(target)) ** 2).mean()
    return loss / steps


def train_rollout_mlp(args, train_eps, val_eps, nq, gen, log):
    K = args.rollout_steps
    x, y = transitions(train_eps, nq)
    x_norm, y_norm = Standardiser(x), Standardiser(y)
    s_norm = Standardiser(np.concatenate([np.concatenate([ep.qpos, ep.qvel], 1) for ep in train_eps]))
    net = EnsembleMLP(1, x.shape[1], y.shape[1], args.hidden, args.layers)
    model = Dynamics(net, x_norm, y_norm, nq)
    opt = torch.optim.Adam(net.parameters(), lr=args.lr)
    data, vdata = stack(train_eps), stack(val_eps)
    win, vwin = windows(train_eps, K), windows(val_eps, K)
    best = copy.deepcopy(net.state_dict())
    budget = Budget(args, 1, args.max_epochs[-1])
    log(f"rollout-mlp: {args.layers} x {args.hidden} SiLU, {count_params(net)} parameters, {K}-step rollout loss, "
        f"{len(win)} training / {len(vwin)} held-out windows")
    while not budget.done():
        perm = win[gen.permutation(len(win))]
        for i in range(0, len(perm), args.batch):
            loss = rollout_loss(model, s_norm, data, perm[i:i + args.batch], K)
            opt.zero_grad()
            loss.backward()
            if args.grad_clip > 0:
                nn.utils.clip_grad_norm_(net.parameters(), args.grad_clip)
            opt.step()
        with torch.no_grad():
            val = rollout_loss(model, s_norm, vdata, vwin, K).item()
        if not math.isfinite(val):
            val = math.inf
        if budget.update([val]):
            best = copy.deepcopy(net.state_dict())
        if budget.epochs % 10 == 0:
            log(f"  epoch {budget.epochs} cpu {budget.cpu():.0f}s loss {loss.item():.4f} held-out {val:.4f}")
    net.load_state_dict(best)
    rec = budget.record()
    log(f"rollout-mlp: {rec['epochs']} epochs, {rec['train_cpu_s']} CPU s, stopped by {rec['stopped_by']}; "
        f"best held-out {K}-step loss {rec['best_val'][0]:.4f}")
    rec["normalisers"] = "x, Δ and state standardised with training-split mean/std"
    return model, rec


def load_models(directory, names, log):
    """The models an earlier run saved (architecture from its recorded arguments)."""
    models, records = {}, {}
    for name in names:
        path = os.path.join(directory, f"{name}.pt")
        ck = torch.load(path, weights_only=False)
        a, sd = ck["args"], ck["state_dict"]
        d_in, d_out = sd["x_norm.mean"].shape[0], sd["y_norm.mean"].shape[0]
        if name == "pets-ensemble":
            net = PetsEnsemble(a["ensemble"], d_in, d_out, a["hidden"], a["layers"])
        else:
            net = EnsembleMLP(1, d_in, d_out, a["hidden"], a["layers"])
        m = Dynamics(net, Standardiser(np.zeros((2, d_in))), Standardiser(np.zeros((2, d_out))), ck["nq"])
        m.load_state_dict(sd)
        m.eval()
        models[name], records[name] = m, dict(ck["record"], loaded_from=path)
        prev = os.path.join(directory, "reference.json")
        if os.path.exists(prev):
            with open(prev) as f:
                records[name]["trained_by"] = json.load(f)["command"]
        log(f"{name}: loaded {path}")
    return models, records


# ----------------------------------------------------------------------------- report

def fmt(x):
    if x is None or not math.isfinite(x):
        return "inf"
    if x != 0 and (abs(x) >= 1e4 or abs(x) < 1e-3):
        return f"{x:.2e}"
    return f"{x:.4f}" if abs(x) < 10 else f"{x:.1f}"


def markdown(rep):
    L = ["# Reference forward models on rlsysid's metric", "",
         f"Generated by `lab/pytorch/forward_models.py` ({rep['date']}). Command:", "",
         "```", rep["command"], "```", "",
         f"Training file `{rep['train']['file']}` ({rep['train']['env']}, dt {rep['train']['dt']}): "
         f"{rep['train']['episodes_kept']} of {rep['train']['episodes_in_file']} episodes with ≥ {rep['train']['min_len']} rows "
         f"({rep['train']['rows_kept']} rows; the scaler is fitted on them); "
         f"{len(rep['train']['train_episodes'])} train, {len(rep['train']['val_episodes'])} held out for early stopping.", "",
         "Metric: RMSE of the min-max scaled qpos (all nq positions, rootx included) over rows 1..T−1 of whole "
         "episodes, reset to the truth every h rows, bootstrapped in between (the rollout engine of "
         "`shared/src/engine/rollout.rs`); mean over episodes of the per-episode RMSE (eval.json's `rmse.mean`).", ""]
    for res in rep["results"]:
        hs = res["horizons"]
        L += [f"## `{res['file']}`: {len(res['episodes'])} episodes with ≥ {rep['args']['min_len']} rows "
              f"({sum(n for _, n in res['episodes'])} rows)", "",
              "| predictor | " + " | ".join(f"h = {h}" for h in hs) + " |",
              "|---|" + "---|" * len(hs)]
        for p in res["rmse"]:
            L.append(f"| {p} | " + " | ".join(fmt(res["rmse"][p][str(h)]) for h in hs) + " |")
        L += ["", f"Scoring wall time {res['eval_wall_s']} s.", ""]
    trained_by = sorted({m["trained_by"] for m in rep["models"].values() if "trained_by" in m})
    if trained_by:
        L += ["The models were loaded from an earlier run (`--load`), trained by:", "", "```", *trained_by, "```", ""]
    L += ["## Models", "", "| model | parameters | epochs | stopped by | training CPU s | training wall s | best held-out loss |",
          "|---|---|---|---|---|---|---|"]
    for name, m in rep["models"].items():
        L.append(f"| {name} | {m['parameters']} | {m['epochs']} | {m['stopped_by']} | {m['train_cpu_s']} | {m['train_wall_s']} | "
                 + ", ".join(f"{v:.4f}" for v in m["best_val"]) + " |")
    a = rep["args"]
    L += ["", f"Settings: seed {a['seed']}, {a['threads']} torch thread(s), budget {a['seconds']:g} CPU s per model, "
          f"batch {a['batch']}, Adam lr {a['lr']}, {a['layers']} × {a['hidden']} SiLU, ensemble of {a['ensemble']}, "
          f"rollout loss over {a['rollout_steps']} steps (grad-norm clip {a['grad_clip']}), patience {a['patience']} epochs, "
          f"held-out fraction {a['val_frac']}. torch {rep['versions']['torch']}, numpy {rep['versions']['numpy']}, "
          f"h5py {rep['versions']['h5py']}, Python {rep['versions']['python']}. Wall time of this run "
          f"({'scoring only, the models loaded' if a.get('load') else 'training and scoring'}) {rep['wall_s']} s. "
          "Held-out loss: per member, the MSE of the one-step mean on the standardised Δ (pets-ensemble); "
          "the 10-step rollout loss (rollout-mlp).", ""]
    return "\n".join(L)


# ----------------------------------------------------------------------------- self-test

def self_test():
    """Known answers: hold on a constant trajectory and constvel on a straight line have
    RMSE 0; the generic model rollout reproduces both closed forms; a constant offset of c
    in scaled units has RMSE c; segment starts follow the engine's rule."""
    T, nq, dt = 1000, 3, 0.01
    rng = np.random.default_rng(0)
    act = rng.uniform(-1, 1, (T, 2)).astype(np.float32)
    const = dl.Episode("const", np.tile(np.float32([0.3, -1.0, 2.0]), (T, 1)), np.zeros((T, nq), np.float32), act)
    vel = np.float32([0.5, -0.25, 1.0])
    line_q = (np.float32([0.1, 0.2, -0.3]) + (np.arange(T)[:, None] * dt * vel)).astype(np.float32)
    line = dl.Episode("line", line_q, np.tile(vel, (T, 1)), act)
    scaler = dl.MinMaxScaler.fit(np.concatenate([line.qpos, const.qpos]))
    hs = [1, 7, 10, 50, 999, 1000, 5000]
    hold_step = lambda q, v, a: (q, v)
    cv_step = lambda q, v, a: (q + dt * v, v)
    for h in hs:
        r = dl.episode_rmse(const.qpos, rollout_hold(const, h, dt), scaler)
        assert r == 0.0, f"hold on a constant trajectory h={h}: {r}"
        r = dl.episode_rmse(line.qpos, rollout_constvel(line, h, dt), scaler)
        assert r < 1e-6, f"constvel on a straight line h={h}: {r}"
        r = dl.episode_rmse(const.qpos, rollout_constvel(const, h, dt), scaler)
        assert r == 0.0, f"constvel on a constant trajectory h={h}: {r}"
        assert np.allclose(rollout_model(hold_step, line, h), rollout_hold(line, h, dt)), f"model rollout vs hold h={h}"
        assert np.allclose(rollout_model(cv_step, line, h), rollout_constvel(line, h, dt), atol=1e-4), f"model rollout vs constvel h={h}"
        if h > 1:
            assert dl.episode_rmse(line.qpos, rollout_hold(line, h, dt), scaler) > 0, "hold on a line must err"
    t, t0 = segment_start(6, 2)
    assert list(t0) == [0, 0, 2, 2, 4], list(t0)  # rows 1..5; reset row 2 predicted by segment 0
    off = np.float32(0.125) / scaler.gain  # 0.125 in scaled units on every variable
    r = dl.episode_rmse(line.qpos, line.qpos + off, scaler)
    assert abs(r - 0.125) < 1e-6, r
    assert dl.episode_rmse(line.qpos, np.full_like(line.qpos, np.inf), scaler) == math.inf
    print("self-test passed: hold = 0 on a constant trajectory, constvel = 0 on a straight line "
          f"(h = {', '.join(map(str, hs))}), model rollout matches both, offset metric, segment rule")


# ----------------------------------------------------------------------------- main

def main(argv=None):
    args = parse_args(argv)
    if args.self_test:
        self_test()
        return
    t_start = time.time()
    torch.set_num_threads(args.threads)
    torch.manual_seed(args.seed)
    torch.use_deterministic_algorithms(True)
    gen = np.random.default_rng(args.seed)
    os.makedirs(args.out, exist_ok=True)
    log_lines = []

    def log(msg):
        line = f"[{time.strftime('%H:%M:%S')}] {msg}"
        print(line, flush=True)
        log_lines.append(line)

    train = dl.read_episodes(args.train, args.train_min_len, args.dt)
    dt = train.dt
    nq = train.episodes[0].qpos.shape[1]
    nv = train.episodes[0].qvel.shape[1]
    scaler = dl.MinMaxScaler.fit(np.concatenate([ep.qpos for ep in train.episodes]))
    order = gen.permutation(len(train.episodes))
    n_val = max(1, int(round(args.val_frac * len(train.episodes))))
    val_eps = [train.episodes[i] for i in sorted(order[:n_val])]
    train_eps = [train.episodes[i] for i in sorted(order[n_val:])]
    if not train_eps:
        sys.exit("need at least two kept training episodes (one is held out)")
    log(f"{args.train}: {train.env}, dt {dt}, nq {nq}, nv {nv}; {len(train.episodes)} of {train.episodes_in_file} episodes "
        f"with >= {args.train_min_len} rows; {len(train_eps)} train / {len(val_eps)} held out")

    models, records = {}, {}
    wanted = [m for m in ("pets-ensemble", "rollout-mlp") if args.only in ("all", m)]
    if args.load:
        models, records = load_models(args.load, wanted, log)
    else:
        for name in wanted:
            train_fn = train_pets if name == "pets-ensemble" else train_rollout_mlp
            models[name], records[name] = train_fn(args, train_eps, val_eps, nq, gen, log)
            records[name]["parameters"] = count_params(models[name].net)
            torch.save({"state_dict": models[name].state_dict(), "nq": nq, "nv": nv, "dt": dt, "args": vars(args),
                        "record": records[name]}, os.path.join(args.out, f"{name}.pt"))

    predictors = {"hold": lambda ep, h: rollout_hold(ep, h, dt), "constvel": lambda ep, h: rollout_constvel(ep, h, dt)}
    if nq != nv:
        del predictors["constvel"]  # q and qvel of different dimensions (free joints): no constant-velocity line
    for name, m in models.items():
        predictors[name] = lambda ep, h, m=m: rollout_model(m.step, ep, h)

    results = []
    for path in args.test:
        t0 = time.time()
        test = dl.read_episodes(path, args.min_len, dt)
        if test.env != train.env and "unknown" not in (test.env, train.env):
            sys.exit(f"{path} is {test.env} but the training file is {train.env}")
        res = {"file": path, "env": test.env, "episodes": [[ep.name, len(ep.qpos)] for ep in test.episodes],
               "horizons": args.horizons, "rmse": {}, "per_episode": {}}
        for name, pred in predictors.items():
            s = score(pred, test.episodes, args.horizons, scaler)
            res["rmse"][name] = {str(h): (s[h]["mean"] if math.isfinite(s[h]["mean"]) else None) for h in args.horizons}
            res["per_episode"][name] = {str(h): [r if math.isfinite(r) else None for r in s[h]["per_episode"]] for h in args.horizons}
            log(f"{os.path.basename(path)} {name:14s} " + " ".join(f"h{h}={fmt(s[h]['mean'])}" for h in args.horizons))
        res["eval_wall_s"] = round(time.time() - t0, 1)
        results.append(res)

    rep = {
        "script": "lab/pytorch/forward_models.py",
        "command": " ".join([".venv-torch/bin/python", "lab/pytorch/forward_models.py"] + (argv if argv is not None else sys.argv[1:])),
        "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
        "args": vars(args),
        "versions": {"torch": torch.__version__, "numpy": np.__version__, "h5py": h5py.__version__,
                     "python": platform.python_version(), "machine": platform.machine(), "cpus": os.cpu_count()},
        "train": {"file": args.train, "env": train.env, "dt": dt, "nq": nq, "nv": nv, "min_len": args.train_min_len,
                  "episodes_in_file": train.episodes_in_file, "rows_in_file": train.rows_in_file,
                  "episodes_kept": len(train.episodes), "rows_kept": int(sum(len(e.qpos) for e in train.episodes)),
                  "train_episodes": [e.name for e in train_eps], "val_episodes": [e.name for e in val_eps]},
        "scaler": {"qpos_min": scaler.min.tolist(), "qpos_max": scaler.max.tolist(), "range": "minus_one_one"},
        "metric": "mean over episodes of the episode RMSE of min-max scaled qpos (rows 1..T-1, all nq), "
                  "segments at 0, h, 2h, ... < T-1 bootstrapped from the truth at their start (shared/src/engine/rollout.rs)",
        "models": records,
        "results": results,
        "wall_s": round(time.time() - t_start, 1),
    }
    with open(os.path.join(args.out, "reference.json"), "w") as f:
        json.dump(rep, f, indent=1)
    with open(os.path.join(args.out, "reference.md"), "w") as f:
        f.write(markdown(rep))
    with open(os.path.join(args.out, "train.log"), "w") as f:
        f.write("\n".join(log_lines) + "\n")
    log(f"wrote {args.out}/reference.json, reference.md, train.log" + ("" if args.load else " and the models' state dicts")
        + f" ({rep['wall_s']} s)")


if __name__ == "__main__":
    main()
