"""Tables of the ablation runs of lab/ablation/run.sh: per variant, the mean ± sample
std over seeds of the mean episode RMSE on the VAL episodes (never seen by the runs), for
the hedged model and for its best round without the hedge, with hold beside.

    python3 lab/ablation/summary.py runs/ablation hopper [--md]
"""

import glob
import json
import os
import statistics as st
import sys

H = [10, 50, 100, 200, 500]


def load(root, env):
    runs = {}
    for f in sorted(glob.glob(os.path.join(root, env, "*", "val", "eval.json"))):
        run = f.split(os.sep)[-3]
        name, seed = run.rsplit("-s", 1)
        d = json.load(open(f))
        got = {}
        for e in d["entries"]:
            got.setdefault(e["model"], {})[e["horizon"]] = e["rmse"]["mean"]
        runs.setdefault(name, {})[int(seed)] = (got, d)
    return runs


def hold(d):
    out = {}
    for e in d["entries"]:
        if e["model"] == "hold":
            out[e["horizon"]] = e["rmse"]["mean"]
    return out


def cell(xs):
    if not xs:
        return "–"
    if len(xs) == 1:
        return f"{xs[0]:.4f}"
    return f"{st.mean(xs):.4f} ± {st.stdev(xs):.4f}"


def main():
    root, env = sys.argv[1], sys.argv[2]
    runs = load(root, env)
    print(f"| variant | model | seeds | " + " | ".join(f"h = {h}" for h in H) + " |")
    print("|---|---|---|" + "---|" * len(H))
    order = sorted(runs, key=lambda n: (n != "base", n))
    labels = ("hedged", "unhedged") if "--unhedged" in sys.argv else ("hedged",)
    for name in order:
        seeds = runs[name]
        for label in labels:
            xs = {h: [g[label][h] for g, _ in seeds.values() if label in g and h in g[label]] for h in H}
            print(f"| {name} | {label} | {','.join(map(str, sorted(seeds)))} | " + " | ".join(cell(xs[h]) for h in H) + " |")


    # hold on the same episodes (any run's eval: the val episodes are the same)
    any_eval = next(iter(next(iter(runs.values())).values()))[1]
    ho = {}
    for t in any_eval["trivial"]:
        if t["model"] == "hold":
            ho[t["horizon"]] = t["rmse"]["mean"]
    print("| hold (trivial) | – | – | " + " | ".join(f"{ho[h]:.4f}" if h in ho else "–" for h in H) + " |")
    # the PyTorch rollout MLP of lab/pytorch/ trained on the same FIT part
    ref = os.path.join(root, "reference", env, "reference.json")
    if os.path.exists(ref):
        r = json.load(open(ref))
        for res in r["results"]:
            for name, hs in res["rmse"].items():
                if name in ("rollout-mlp", "pets-ensemble"):
                    cells = [f"{hs[str(h)]:.4f}" if str(h) in hs else "–" for h in H]
                    print(f"| PyTorch {name} (reference) | – | {r['args']['seed']} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
