"""Splits a D4RL-layout training file into a fitting part and a validation part by episode.

Why: an ablation must be judged on episodes the run never saw, and never on the test file.
The `rollout` learner already holds out every fifth training episode (the last of each
group of five) to pick its best round and fit its hedge, so those episodes are not unseen
either. This script takes every fifth episode at another offset (index % 5 == OFFSET) of
the training file into VAL and the rest into FIT; the ablations train on FIT and are scored
on VAL with `rlsysid eval`.

Episodes end where `terminals` or `timeouts` is set, as rlsysid reads them. Every per-row
dataset (top level and `infos/`) is cut the same way; `metadata/` and the file's attributes
are copied, with `n_episodes`, `n_steps`, `split` and `note` rewritten.

    python lab/ablation/split.py data/hopper-mixed-train-v2.hdf5 --out runs/ablation/data
"""

import argparse
import os
import sys

import h5py
import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
import d4rl_like as dl  # noqa: E402  (the episodes of a file)


def episode_bounds(f):
    """The file's episodes (d4rl_like.episode_bounds); a file whose last row ends no
    episode is refused (its tail would be split as if it were whole)."""
    term, tout = np.asarray(f["terminals"]), np.asarray(f["timeouts"])
    if len(term) == 0 or not (term[-1] or tout[-1]):
        sys.exit(f"split.py: {f.filename}: the last row does not end an episode")
    return dl.episode_bounds(term, tout)


def write(src, path, rows, n_eps, split):
    tmp = path + ".partial"
    with h5py.File(tmp, "w") as out:
        for k, v in src.attrs.items():
            out.attrs[k] = v
        out.attrs["n_episodes"] = np.int64(n_eps)
        out.attrs["n_steps"] = np.int64(len(rows))
        out.attrs["split"] = split
        out.attrs["note"] = f"{split} part of {os.path.basename(src.filename)} (lab/ablation/split.py)"

        def copy(name, obj):
            if isinstance(obj, h5py.Dataset):
                if name.startswith("metadata/") or obj.shape == () or obj.shape[0] != src["actions"].shape[0]:
                    out.create_dataset(name, data=obj[()])
                else:
                    out.create_dataset(name, data=np.asarray(obj)[rows])

        src.visititems(copy)
    os.replace(tmp, path)


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("data")
    p.add_argument("--out", required=True, help="folder for <stem>-fit.hdf5 and <stem>-val.hdf5")
    p.add_argument("--offset", type=int, default=2, help="episodes with index %% 5 == OFFSET go to VAL")
    a = p.parse_args()
    os.makedirs(a.out, exist_ok=True)
    stem = os.path.basename(a.data).removesuffix(".hdf5")
    with h5py.File(a.data, "r") as f:
        eps = episode_bounds(f)
        fit = [i for i in range(len(eps)) if i % 5 != a.offset]
        val = [i for i in range(len(eps)) if i % 5 == a.offset]
        for name, sel in (("fit", fit), ("val", val)):
            rows = np.concatenate([np.arange(*eps[i]) for i in sel])
            path = os.path.join(a.out, f"{stem}-{name}.hdf5")
            write(f, path, rows, len(sel), name)
            print(f"{path}: {len(sel)} episodes, {len(rows)} rows")


if __name__ == "__main__":
    main()
