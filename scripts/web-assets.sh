#!/usr/bin/env bash
# The playground's module and the files it downloads: builds the page's wasm module with
# cargo (the call trunk makes for web/index.html's directive) and copies the bundled
# episodes and models the build chose (web/build.rs writes their list, assets.txt, beside
# its bundled.rs in the build script's OUT_DIR, which cargo names in its JSON messages)
# into DEST, each as the page's packed copy <file>.planes (below). The page fetches a
# system's files from assets/ when the system is opened, so they are not carried in the
# module.
#   bash scripts/web-assets.sh DEST [PROFILE]    # DEST/<file>.planes for each bundled file
# PROFILE is cargo's (default web, Cargo.toml's [profile.web]: the release build, made
# small). scripts/build-web.sh runs it (DEST = web/dist/assets); trunk runs it as a
# post-build hook (web/Trunk.toml) with DEST = its staging dir's assets/ and the profile
# trunk built (web for --release, else dev), so that its cargo call finds the build done.
# With WEB_ASSETS_FIRST=FILE it also writes there the names of the files of the system the
# page opens on (build.rs's assets-first.txt), which build-web.sh preloads.
set -euo pipefail
cd "$(dirname "$0")/.."
export PATH="$HOME/.cargo/bin:$PATH"
dest=${1:?usage: bash scripts/web-assets.sh DEST [PROFILE]}
profile=${2:-web}
say() { printf 'web-assets: %s\n' "$*"; }

messages=$(mktemp)
trap 'rm -f "$messages"' EXIT
cargo build --profile "$profile" --target wasm32-unknown-unknown -p rlsysid-web --bin rlsysid-web \
  --message-format=json-render-diagnostics >"$messages"
list=$(python3 - "$messages" <<'PY'
import json, os, sys
out = None
for line in open(sys.argv[1], encoding="utf-8"):
    try:
        m = json.loads(line)
    except ValueError:
        continue
    if m.get("reason") == "build-script-executed" and "#rlsysid-web@" in m.get("package_id", ""):
        out = m["out_dir"]
if out is None:
    sys.exit("web-assets: cargo named no build-script output of rlsysid-web")
print(os.path.join(out, "assets.txt"))
PY
)
mkdir -p "$dest"
# Each file as the page's packed copy DEST/<file>.planes (web/src/bundled.rs, `unpack`):
# the safetensors header without a model's (or an ensemble member's) `training` summary,
# then the data section with a model's log σ heads as zeros and an episodes file's tensors
# column by column as differences of bits, as four byte planes (gzip, as a server sends it,
# compresses them ≈ 8-14 % smaller than the float32 words). The page reads
# neither the summary nor log σ (its rollouts are deterministic: tanh of the μ head), so
# everything it draws is what the files give. Checked here: unpacked, every other tensor's
# bytes are the file's bit for bit, and the header is the file's but that summary.
n=$(python3 - "$list" "$dest" <<'PY'
import json, os, struct, sys

listing, dest = sys.argv[1:]

def split(b):
    (n,) = struct.unpack("<Q", b[:8])
    return json.loads(b[8 : 8 + n]), b[8 + n :]

def planes(data):
    w = len(data) // 4
    return b"".join(data[k : 4 * w : 4] for k in range(4)) + data[4 * w :]

def unplanes(packed):
    w = len(packed) // 4
    out = bytearray(len(packed))
    for k in range(4):
        out[k : 4 * w : 4] = packed[k * w : (k + 1) * w]
    out[4 * w :] = packed[4 * w :]
    return bytes(out)

def drop_training(meta):
    m = json.loads(meta)
    dropped = m.pop("training", None) is not None
    for member in m.get("members", []) if isinstance(m.get("members"), list) else []:
        dropped |= isinstance(member, dict) and member.pop("training", None) is not None
    return json.dumps(m, ensure_ascii=False, separators=(",", ":"), allow_nan=False) if dropped else meta

def is_episodes(meta):
    return isinstance(meta.get("rlsysid"), str) and json.loads(meta["rlsysid"]).get("kind") == "episodes"

def matrices(header):
    """(start, end, rows, columns) of each 2-D float32 tensor."""
    for k, v in header.items():
        if k != "__metadata__" and v["dtype"] == "F32" and len(v["shape"]) == 2:
            yield (*v["data_offsets"], *v["shape"])

n = 0
for path in open(listing, encoding="utf-8").read().split("\n"):
    if not path:
        continue
    b = open(path, "rb").read()
    header, data = split(b)
    (hlen,) = struct.unpack("<Q", b[:8])
    text = b[8 : 8 + hlen]
    meta = header.get("__metadata__", {})
    if isinstance(meta.get("rlsysid"), str):
        slim = drop_training(meta["rlsysid"])
        if slim != meta["rlsysid"]:
            meta["rlsysid"] = slim
            text = json.dumps(header, ensure_ascii=False, separators=(",", ":")).encode()
            text += b" " * (-len(text) % 8)  # padded to 8 bytes, as safetensors writers do
    # a model's log σ heads as zeros: the page's rollouts are deterministic (tanh of the μ
    # head), nothing in it evaluates log σ, and the core's loader still finds every tensor
    heads = []
    if isinstance(meta.get("rlsysid"), str) and json.loads(meta["rlsysid"]).get("kind") in ("model", "ensemble"):
        heads = [v["data_offsets"] for k, v in header.items() if k.endswith((".log_std.weight", ".log_std.bias"))]
    shipped = bytearray(data)
    for s, e in heads:
        shipped[s:e] = bytes(e - s)
    shipped = bytes(shipped)
    # an episodes file's tensors (time × variables) column by column, each value as the
    # difference of its bits from the row before's (u32, wrapping): ≈ 5 % smaller in gzip
    deltas = bytearray(shipped)
    if is_episodes(meta):
        for s, e, rows, cols in matrices(header):
            x = struct.unpack(f"<{rows * cols}I", shipped[s:e])
            col = [x[r * cols + c] for c in range(cols) for r in range(rows)]
            d = [(v - (col[i - 1] if i % rows else 0)) & 0xFFFFFFFF for i, v in enumerate(col)]
            deltas[s:e] = struct.pack(f"<{rows * cols}I", *d)
    out = struct.pack("<Q", len(text)) + text + planes(bytes(deltas))
    back_header, back = split(out[: 8 + len(text)] + unplanes(out[8 + len(text) :]))
    back_data = bytearray(back)
    if is_episodes(meta):
        for s, e, rows, cols in matrices(back_header):
            d = struct.unpack(f"<{rows * cols}I", back[s:e])
            x = [0] * (rows * cols)
            for c in range(cols):
                acc = 0
                for r in range(rows):
                    acc = (acc + d[c * rows + r]) & 0xFFFFFFFF
                    x[r * cols + c] = acc
            back_data[s:e] = struct.pack(f"<{rows * cols}I", *x)
    orig = json.loads(b[8 : 8 + hlen])
    if back_data != shipped or {k: v for k, v in back_header.items() if k != "__metadata__"} != {
        k: v for k, v in orig.items() if k != "__metadata__"
    }:
        sys.exit(f"web-assets: the packed copy of {path} does not unpack to its tensors")
    open(os.path.join(dest, os.path.basename(path) + ".planes"), "wb").write(out)
    n += 1
print(n)
PY
)
if [ -n "${WEB_ASSETS_FIRST:-}" ]; then cp "$(dirname "$list")/assets-first.txt" "$WEB_ASSETS_FIRST"; fi
say "$n bundled files packed into $dest ($(du -sh "$dest" | cut -f1))"
