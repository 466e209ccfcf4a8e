#!/usr/bin/env python3
"""Tables of the model-quality report (docs/results/models.md): rlsysid's models beside the trivial
predictors and the PyTorch references, measured on the same episodes with the same metric.

Reads the `eval.json` files written by `rlsysid eval` (models + hold/constvel) and the
`reference.json` files written by lab/pytorch/forward_models.py (PETS-style ensemble,
rollout-loss MLP), matched by test file, and prints Markdown:

    python3 lab/models/report.py docs/results/models > docs/results/models/tables.md

Layout expected under DIR: <env>/<tag>/eval.json (tag: test or unseen; env: hopper,
walker2d, halfcheetah for the scripted files, <env>-mixed for the D4RL-like ones), and the
references in docs/results/reference/<env>/reference.json. Where an eval.json has the
model-as-a-simulator rows, a table of them follows (whole episodes without resets: the
return's relative error, terminations, the motion's spectral similarity), and where the
test file labels each row's level (infos/level of the D4RL-like files, read with h5py when
it is installed), the return's error per level. Needs only the standard library (h5py for
the per-level table).
"""
import json
import os
import sys

HS = [10, 50, 100, 200, 500, 1000]
ENVS = ["hopper", "walker2d", "halfcheetah", "hopper-mixed", "walker2d-mixed", "halfcheetah-mixed"]
REPO = os.path.join(os.path.dirname(__file__), "..", "..")
REF = os.path.join(os.path.dirname(__file__), "..", "..", "docs", "results", "reference")
sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
import d4rl_like as dl  # noqa: E402  (the levels of a file's episodes)


def fmt(x):
    if x is None:
        return "–"
    if abs(x) >= 100 or (abs(x) < 1e-3 and x != 0):
        return f"{x:.2e}"
    return f"{x:.3f}"


def reference(env, test_file):
    p = os.path.join(REF, env, "reference.json")
    if not os.path.exists(p):
        return {}
    base = os.path.basename(test_file)
    for r in json.load(open(p))["results"]:
        if os.path.basename(r["file"]) == base:
            return {k: {int(h): v for h, v in d.items()} for k, d in r["rmse"].items()}
    return {}


def table(ev):
    """rows: predictor -> {h: rmse}, plus skill per model."""
    rows, skill, algo = {}, {}, {}
    for e in ev["entries"]:
        rows.setdefault(e["model"], {})[e["horizon"]] = e["rmse"]["mean"]
        skill.setdefault(e["model"], {})[e["horizon"]] = e["skill"]
        algo[e["model"]] = e["algorithm"]
    hold = {}
    for e in ev["trivial"]:
        # the trivial rows are scored in the first model's scaling; every model here is
        # fitted on the same training file, so all share it
        rows.setdefault(e["model"], {})[e["horizon"]] = e["rmse"]["mean"]
        if e["model"] == "hold":
            hold[e["horizon"]] = e["rmse"]["mean"]
    return rows, skill, algo, hold


def levels(data_file, names):
    """The level of each episode (by its index in the file, the `#k` of its name), from the
    file's infos/level (d4rl_like.episode_levels); {} without h5py or without levels."""
    try:
        import h5py
    except ImportError:
        return {}
    p = data_file if os.path.isabs(data_file) else os.path.join(REPO, data_file)
    if not os.path.exists(p):
        return {}
    with h5py.File(p, "r") as f:
        lab = dl.episode_levels(f)
    if lab is None:
        return {}
    out = {}
    for n in names:
        tail = n.rsplit("#", 1)[-1]
        if tail.isdigit() and int(tail) < len(lab):
            out[n] = lab[int(tail)]
    return out


def simulator(ev):
    """The model-as-a-simulator rows of one eval.json (whole episodes, no resets)."""
    rows = [e for e in ev.get("simulator", []) if e.get("horizon") is None]
    if not rows:
        return []
    out = ["The model as a simulator (whole episodes from the first row, no resets; the "
           "environment's reward and termination from the predicted states and the recorded "
           "actions):\n",
           "| predictor | return: true / predicted (mean) | relative error (mean ± std) | "
           "early / missed terminations | spectral similarity | dominant-frequency error (Hz) |",
           "|---|---|---|---|---|---|"]
    for e in rows:
        r, sp, fq = e["return_rel_error"], e["spectral_similarity"], e["dominant_freq_error_hz"]
        out.append(f"| {e['model']} | {e['return_true_mean']:.1f} / {e['return_pred_mean']:.1f} | "
                   f"{r['mean']:.3f} ± {r['std']:.3f} | {e['early_terminations']} / {e['missed_terminations']} | "
                   f"{sp['mean']:.3f} | {fq['mean']:.2f} |")
    out.append("")
    lv = levels(ev["data"], [p["episode"] for p in rows[0]["per_episode"]])
    if lv:
        order = dl.LEVELS
        names = sorted(set(lv.values()), key=lambda n: order.index(n) if n in order else len(order))
        out.append("Relative error of the whole-episode return by the episode's level "
                   "(mean over its episodes, |predicted − true| / |true|):\n")
        out.append("| predictor | " + " | ".join(f"{n} ({sum(1 for v in lv.values() if v == n)})" for n in names) + " |")
        out.append("|---|" + "---|" * len(names))
        for e in rows:
            cells = []
            for n in names:
                errs = [abs(p["return_pred"] - p["return_true"]) / max(abs(p["return_true"]), 1e-9)
                        for p in e["per_episode"] if lv.get(p["episode"]) == n]
                cells.append(f"{sum(errs) / len(errs):.3f}" if errs else "–")
            out.append(f"| {e['model']} | " + " | ".join(cells) + " |")
        out.append("")
    return out


def main(d):
    out = []
    summary = []
    for env in ENVS:
        for tag in ["test", "unseen"]:
            p = os.path.join(d, env, tag, "eval.json")
            if not os.path.exists(p):
                continue
            ev = json.load(open(p))
            rows, skill, algo, hold = table(ev)
            ref = reference(env, ev["data"])
            hs = [h for h in HS if h in ev["horizons"]]
            n = len(ev["episodes"])
            out.append(f"### {env}: `{os.path.basename(ev['data'])}` ({n} episodes, {tag})\n")
            out.append("| predictor | " + " | ".join(f"h = {h}" for h in hs) + " |")
            out.append("|---|" + "---|" * len(hs))
            for name in ["hold", "constvel"]:
                if name in rows:
                    out.append(f"| {name} (trivial) | " + " | ".join(fmt(rows[name].get(h)) for h in hs) + " |")
            for name, r in ref.items():
                if name in ("hold", "constvel"):
                    continue
                out.append(f"| {name} (PyTorch reference) | " + " | ".join(fmt(r.get(h)) for h in hs) + " |")
            for name in rows:
                if name in ("hold", "constvel"):
                    continue
                out.append(f"| **{name}** ({algo[name]}) | " + " | ".join(fmt(rows[name].get(h)) for h in hs) + " |")
            out.append("")
            out.append("Skill 1 − RMSE/RMSE_hold:\n")
            out.append("| model | " + " | ".join(f"h = {h}" for h in hs) + " |")
            out.append("|---|" + "---|" * len(hs))
            for name in skill:
                out.append(f"| {name} | " + " | ".join(fmt(skill[name].get(h)) for h in hs) + " |")
            for name, r in ref.items():
                if name in ("hold", "constvel"):
                    continue
                out.append(
                    f"| {name} (reference) | "
                    + " | ".join(fmt(1 - r[h] / hold[h]) if h in r and hold.get(h) else "–" for h in hs)
                    + " |"
                )
            out.append("")
            out.extend(simulator(ev))
            if tag == "test":
                s = {"env": env, "hold": rows.get("hold", {}).get(50), "constvel": rows.get("constvel", {}).get(50)}
                for name, r in ref.items():
                    if name not in ("hold", "constvel"):
                        s[name] = r.get(50)
                for name in rows:
                    if name not in ("hold", "constvel"):
                        s[name] = rows[name].get(50)
                summary.append(s)
    cols = []
    for s in summary:
        for k in s:
            if k != "env" and k not in cols:
                cols.append(k)
    head = ["## h = 50 on each env's test file (the shape of the paper's Table 2)\n",
            "| env | " + " | ".join(cols) + " |", "|---|" + "---|" * len(cols)]
    for s in summary:
        head.append(f"| {s['env']} | " + " | ".join(fmt(s.get(c)) for c in cols) + " |")
    print("\n".join(head + [""] + out))


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "docs/results/models")
