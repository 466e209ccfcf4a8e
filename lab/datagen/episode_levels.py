"""The behaviour level of every episode of the D4RL-like test files, for the playground.

The playground names the episode it shows ("episode 11 of 31, expert, 532 steps"); the
level (random, medium, expert, medium-replay) is recorded per episode in the data files
(`metadata/episode_policies`, data/README.md) but not in the browser's episode files that
`rlsysid export` writes, whose episodes are named `<file>#<index>`. This script reads the
levels, lengths and returns of every episode of the three `data/<env>-mixed-test-v2.hdf5`
files into `web/src/episode_levels.json`, which the playground embeds
(`rlsysid_web::bundled::episode_level`), and checks that the split of the file into episodes
(terminals and timeouts, as rlsysid reads it) gives the same lengths as the metadata.

    .venv-torch/bin/python lab/datagen/episode_levels.py           # writes web/src/episode_levels.json
    .venv-torch/bin/python lab/datagen/episode_levels.py --check   # exits 1 if the committed file differs

`.venv-datagen` works as well (h5py only).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import h5py
import numpy as np

ROOT = Path(__file__).resolve().parents[2]
OUT = ROOT / "web" / "src" / "episode_levels.json"
FILES = [f"data/{env}-mixed-test-v2.hdf5" for env in ("hopper", "walker2d", "halfcheetah")]


def lengths_from_ends(f: h5py.File) -> list[int]:
    ends = np.logical_or(f["terminals"][()], f["timeouts"][()])
    out, start = [], 0
    for i, e in enumerate(ends):
        if e:
            out.append(i + 1 - start)
            start = i + 1
    if start < len(ends):
        out.append(len(ends) - start)
    return out


def build() -> dict:
    files = {}
    for rel in FILES:
        with h5py.File(ROOT / rel, "r") as f:
            meta = json.loads(f["metadata/episode_policies"][()].decode())
            split = lengths_from_ends(f)
        assert [m["episode"] for m in meta] == list(range(len(meta))), rel
        assert [m["length"] for m in meta] == split, f"{rel}: the metadata's lengths are not the episodes'"
        files[Path(rel).name] = {
            "level": [m["level"] for m in meta],
            "length": [m["length"] for m in meta],
            "return": [m["return"] for m in meta],
        }
    return {
        "what": "per episode of each D4RL-like test file, in file order (the index of `<file>#<index>`): "
        "behaviour level, length in rows, return as recorded (metadata/episode_policies)",
        "made_by": "lab/datagen/episode_levels.py",
        "files": files,
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--check", action="store_true", help="compare with the committed file instead of writing it")
    args = ap.parse_args()
    text = json.dumps(build(), separators=(",", ":")) + "\n"
    if args.check:
        same = OUT.is_file() and OUT.read_text() == text
        print(f"{OUT}: {'up to date' if same else 'DIFFERS'}")
        return 0 if same else 1
    OUT.write_text(text)
    print(f"wrote {OUT} ({len(text)} bytes)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
