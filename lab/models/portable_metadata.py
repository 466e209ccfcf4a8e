#!/usr/bin/env python3
"""Makes the training summaries of model and ensemble files portable, as `rlsysid train`
now writes them: the data, evaluation data and warm-start paths of `training.config`
relative to the repository, and `training.data_files` (each training file's path, SHA-256
and size), by which `rlsysid hedge` and `rlsysid ensemble --calibrate-on` check a model's
episodes. Only the safetensors header's metadata is rewritten: every tensor's bytes, and
so every prediction, stay as they are (checked: the data part of each file is compared
before it is replaced).

    python3 lab/models/portable_metadata.py data/models/*.safetensors

The files a model records must be the ones in data/ it was trained on (they are: the
D4RL-like files have not changed since the shipped models were trained). Standard library
only. Each file is written to a temporary file beside it and renamed over it.
"""
import json
import os
import struct
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, os.path.join(ROOT, "lab"))
from d4rl_like import sha256  # noqa: E402  (standard library)


def repo_path(p):
    """`p` relative to the repository: an absolute path of another machine's checkout is
    matched by its part from `data/` (or `runs/`) on."""
    if not os.path.isabs(p):
        return p
    for anchor in ("/data/", "/runs/"):
        i = p.rfind(anchor)
        if i >= 0:
            return p[i + 1:]
    return os.path.relpath(p, ROOT) if p.startswith(ROOT + os.sep) else p


def portable(meta):
    t = meta.get("training")
    if not isinstance(t, dict) or not isinstance(t.get("config"), dict):
        return False
    c = t["config"]
    for key in ("data", "eval_data"):
        c[key] = [repo_path(p) for p in c.get(key) or []]
    if isinstance(c.get("init"), dict) and "model" in c["init"]:
        c["init"]["model"] = repo_path(c["init"]["model"])
    files = []
    for p in c["data"]:
        full = os.path.join(ROOT, p)
        if not os.path.isfile(full):
            raise SystemExit(f"{p}: the recorded training file is not in the repository")
        files.append({"path": p, "sha256": sha256(full), "bytes": os.path.getsize(full)})
    t["data_files"] = files
    return True


def rewrite(path):
    with open(path, "rb") as f:
        raw = f.read()
    (n,) = struct.unpack("<Q", raw[:8])
    header = json.loads(raw[8:8 + n])
    body = raw[8 + n:]
    meta = json.loads(header["__metadata__"]["rlsysid"])
    kind = meta.get("kind")
    metas = meta["members"] if kind == "ensemble" else [meta] if kind == "model" else []
    changed = [portable(m) for m in metas]
    if not any(changed):
        print(f"{path}: {kind or 'no rlsysid metadata'}, nothing to rewrite")
        return
    header["__metadata__"]["rlsysid"] = json.dumps(meta, separators=(",", ":"), ensure_ascii=False)
    text = json.dumps(header, separators=(",", ":"), ensure_ascii=False).encode()
    text += b" " * (-len(text) % 8)  # the data part stays 8-byte aligned
    out = struct.pack("<Q", len(text)) + text + body
    assert out[8 + len(text):] == body
    tmp = f"{path}.tmp"
    with open(tmp, "wb") as f:
        f.write(out)
    os.replace(tmp, path)
    print(f"{path}: {len(metas)} training summar{'y' if len(metas) == 1 else 'ies'} made portable")


if __name__ == "__main__":
    if len(sys.argv) < 2:
        raise SystemExit(__doc__)
    for p in sys.argv[1:]:
        rewrite(p)
