#!/usr/bin/env python3
"""Write a D4RL-size (default 1,000,000 transitions) Hopper file for loading benchmarks.

Cheap by design: it simulates ``--sim-steps`` real Hopper-v5 transitions with the same
policies as generate.py, then tiles whole simulated episodes until ``--rows`` rows are
reached. Tiled copies shift rootx (infos/qpos[:, 0]) by a constant per copy, which
leaves observations untouched (rootx is not observed), so every row still satisfies the
consistency check of docs/method.md §1.1 (observations == qpos[1:] ++ clip(qvel, ±10)) and next_observations
is still the real next observation. The final episode is cut at exactly ``--rows`` rows
and marked ``timeouts`` (a time-limit cut). Layout and attributes are those of
generate.py (plus ``tiled_from_steps``). The output must NEVER be committed: write it
outside the repository or under an ignored path.

    python lab/datagen/make_big.py /tmp/hopper-big-v2.hdf5 [--rows 1000000] [--seed 7]
"""
import argparse
import json
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import generate as g  # noqa: E402


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("out")
    ap.add_argument("--rows", type=int, default=1_000_000)
    ap.add_argument("--sim-steps", type=int, default=50_000)
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--no-compression", action="store_true",
                    help="write contiguous uncompressed datasets (default: shuffle+gzip)")
    args = ap.parse_args(argv)

    arrays, episodes, env = g.simulate("hopper", args.seed, min(args.sim_steps, args.rows))
    g.validate(arrays, "hopper")
    n_src = arrays["observations"].shape[0]
    reps = -(-args.rows // n_src)
    out = {}
    for k, v in arrays.items():
        out[k] = np.concatenate([v] * reps)[: args.rows]
    # shift rootx per copy so tiles do not restart at the same x (not observed)
    copy_idx = np.repeat(np.arange(reps), n_src)[: args.rows]
    out["infos/qpos"][:, 0] += copy_idx * 100.0
    # cut: the last row ends an episode (timeout unless it already ends one)
    if not (out["terminals"][-1] or out["timeouts"][-1]):
        out["timeouts"][-1] = True
    lengths = g.validate(out, "hopper")
    big_eps = []
    start = 0
    for i, L in enumerate(lengths):
        src = episodes[i % len(episodes)]
        big_eps.append({"episode": i, "start": start, "length": int(L), "policy": src["policy"],
                        "copy_of": src["episode"]})
        start += int(L)
    attrs = g.build_attrs("hopper", env, args.seed, "bench", args.rows, big_eps,
                          extra_note=f"BENCHMARK FILE: {n_src} simulated steps tiled to "
                                     f"{args.rows} rows (rootx shifted per copy). Do not commit.")
    attrs["tiled_from_steps"] = int(n_src)
    g.write_h5(args.out, out, attrs, big_eps, compression=not args.no_compression)
    print(json.dumps({"file": args.out, "rows": args.rows, "episodes": int(len(lengths)),
                      "simulated_steps": int(n_src), "bytes": os.path.getsize(args.out)}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
