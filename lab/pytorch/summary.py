"""Summary of the reference runs: reads DIR/<env>/reference.json for every env found and
writes DIR/README.md (one h = 50 table across envs in the shape of the paper's Table 2,
then per env and test file the RMSE at every h).

    .venv-torch/bin/python lab/pytorch/summary.py docs/results/reference
"""

import glob
import json
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from forward_models import fmt  # noqa: E402


def main(root):
    reps = {}
    for path in sorted(glob.glob(os.path.join(root, "*", "reference.json"))):
        with open(path) as f:
            reps[os.path.basename(os.path.dirname(path))] = json.load(f)
    if not reps:
        sys.exit(f"no */reference.json under {root}")
    preds = ["hold", "constvel", "pets-ensemble", "rollout-mlp"]
    L = ["# Reference forward models: results", "",
         "Written by `lab/pytorch/summary.py` from the `reference.json` files beside it; how they were made: "
         "[lab/pytorch/README.md](../../../lab/pytorch/README.md). RMSE of the scaled qpos "
         "(`rlsysid eval`'s metric: whole episodes, reset to the truth every h rows, mean over episodes "
         "of the test episodes with at least `--min-len` rows)."
         + (" What the numbers mean and where they differ from the goals they were measured for: [NOTES.md](NOTES.md)."
            if os.path.exists(os.path.join(root, "NOTES.md")) else ""), "",
         "## h = 50, every env and test file", "",
         "| env | test file | episodes | " + " | ".join(preds) + " |", "|---|---|---|" + "---|" * len(preds)]
    for env, rep in reps.items():
        for res in rep["results"]:
            r = res["rmse"]
            L.append(f"| {env} | `{os.path.basename(res['file'])}` | {len(res['episodes'])} (≥ {rep['args']['min_len']} rows) | "
                     + " | ".join(fmt(r[p]["50"]) if p in r and "50" in r[p] else "–" for p in preds) + " |")
    for env, rep in reps.items():
        L += ["", f"## {env}", "", f"Trained on `{rep['train']['file']}` (episodes of ≥ {rep['train']['min_len']} rows, "
              f"which also fit the scaler); details in [{env}/reference.md]({env}/reference.md).", ""]
        for res in rep["results"]:
            hs = res["horizons"]
            L += [f"`{res['file']}` ({len(res['episodes'])} episodes of ≥ {rep['args']['min_len']} rows):", "",
                  "| predictor | " + " | ".join(f"h = {h}" for h in hs) + " |", "|---|" + "---|" * len(hs)]
            for p in res["rmse"]:
                L.append(f"| {p} | " + " | ".join(fmt(res["rmse"][p][str(h)]) for h in hs) + " |")
            L.append("")
        L += ["| model | epochs | stopped by | training CPU s | training wall s |", "|---|---|---|---|---|"]
        for name, m in rep["models"].items():
            L.append(f"| {name} | {m['epochs']} | {m['stopped_by']} | {m['train_cpu_s']} | {m['train_wall_s']} |")
    with open(os.path.join(root, "README.md"), "w") as f:
        f.write("\n".join(L) + "\n")
    print(f"wrote {os.path.join(root, 'README.md')} ({', '.join(reps)})")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "docs/results/reference")
