#!/usr/bin/env python3
"""Time h5py reading every D4RL key of FILE into numpy; print the median as one JSON line.

    python lab/datagen/bench_h5py.py FILE [--reps 7]

Each repetition opens the file, reads observations, actions, rewards, terminals,
timeouts, next_observations, infos/qpos and infos/qvel fully into numpy arrays
(dataset[()]) and closes it; the wall time of the whole repetition is measured.
Output: {"file", "rows", "reps", "median_ms", "min_ms", "max_ms", "times_ms", "h5py", "hdf5"}.
"""
import argparse
import json
import time

import h5py
import numpy as np

KEYS = ["observations", "actions", "rewards", "terminals", "timeouts",
        "next_observations", "infos/qpos", "infos/qvel"]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("file")
    ap.add_argument("--reps", type=int, default=7)
    args = ap.parse_args()
    times, rows = [], None
    for _ in range(args.reps):
        t0 = time.perf_counter()
        with h5py.File(args.file, "r") as f:
            data = {k: f[k][()] for k in KEYS}
        times.append((time.perf_counter() - t0) * 1e3)
        rows = int(data["observations"].shape[0])
        del data
    print(json.dumps({"file": args.file, "rows": rows, "reps": args.reps,
                      "median_ms": round(float(np.median(times)), 3),
                      "min_ms": round(min(times), 3), "max_ms": round(max(times), 3),
                      "times_ms": [round(t, 3) for t in times],
                      "h5py": h5py.__version__, "hdf5": h5py.version.hdf5_version}))


if __name__ == "__main__":
    main()
