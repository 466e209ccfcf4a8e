"""Tables of the ablation runs of scripts/ablation/run.sh: per variant, the mean ± sample
std over seeds of the mean episode RMSE on the VAL episodes (never seen by the runs), for
the hedged model and for its best round without the hedge, with hold beside.

    python3 scripts/ablation/summary.py runs/ablation hopper [--md]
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
        for t in d.get("trivial", []):
            pass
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
    for name in order:
        seeds = runs[name]
        for label in ("hedged", "unhedged"):
            xs = {h: [g[label][h] for g, _ in seeds.values() if label in g and h in g[label]] for h in H}
            print(f"| {name} | {label} | {','.join(map(str, sorted(seeds)))} | " + " | ".join(cell(xs[h]) for h in H) + " |")


if __name__ == "__main__":
    main()
