#!/usr/bin/env python3
"""Markdown tables of D4RL-like files for data/README.md (from the files themselves).

    .venv-datagen/bin/python lab/datagen/table.py data/*-mixed-*-v2.hdf5

One table of files (episodes, rows, lengths, size) and one of levels per file (episodes,
rows, mean return +- std, D4RL normalised score, mean / max rootx gain per episode, mean
length), read from the root attribute ``levels`` and the episode metadata.
"""

import json
import os
import sys

import h5py
import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
import d4rl_like as dl  # noqa: E402  (the episodes of a file, the levels)


def main(paths):
    files, levels = [], []
    for p in paths:
        with h5py.File(p, "r") as f:
            L = np.array([b - a for a, b in dl.episode_bounds(f["terminals"][()], f["timeouts"][()])])
            info = json.loads(f.attrs["levels"])
            eps = json.loads(f["metadata/episode_policies"][()])
            name = os.path.basename(p)
            files.append(f"| `{name}` | {f.attrs['env_id']} | {f.attrs['seed']} | {L.size} | "
                         f"{L.sum()} | {L.min()} / {int(np.median(L))} / {L.max()} | "
                         f"{(L >= 100).sum()} | {(L >= 500).sum()} | "
                         f"{os.path.getsize(p) / 1e6:.1f} MB |")
            for lv, d in sorted(info.items(), key=lambda kv: dl.LEVELS.index(kv[0])):
                ll = [e["length"] for e in eps if e["level"] == lv]
                levels.append(f"| `{name}` | {lv} | {d['episodes']} | {d['rows']} | "
                              f"{np.mean(ll):.0f} | {d['return_mean']:.0f} ± {d['return_std']:.0f} | "
                              f"{d['normalised']:.1f} | {d['rootx_gain_mean']:.2f} / "
                              f"{d['rootx_gain_max']:.2f} |")
    print("| file | env | seed | episodes | rows | len min / median / max | eps >= 100 | "
          "eps >= 500 | size |")
    print("|---|---|---|---|---|---|---|---|---|")
    print("\n".join(files))
    print()
    print("| file | level | episodes | rows | mean len | return (mean ± std) | normalised | "
          "rootx gain m (mean / max) |")
    print("|---|---|---|---|---|---|---|---|")
    print("\n".join(levels))


if __name__ == "__main__":
    main(sys.argv[1:])
