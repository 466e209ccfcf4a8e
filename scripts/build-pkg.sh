#!/usr/bin/env bash
# The npm package pkg/: the core crate built by wasm-pack twice, as plain simd128 (every
# engine with wasm SIMD: rlsysid_core_bg.wasm) and with relaxed SIMD (fused multiply-adds
# in the rollout's inner loop: rlsysid_core_relaxed_bg.wasm), with one JavaScript glue
# and pkg/simd.js, which picks the module the engine runs (shared/js/simd.js).
#   bash scripts/build-pkg.sh
set -euo pipefail
cd "$(dirname "$0")/.."
export PATH="$HOME/.cargo/bin:$PATH"
target=$(realpath -m "${CARGO_TARGET_DIR:-target}")
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
wasm-pack build shared --release --target web --out-dir "$tmp/simd128" --out-name rlsysid_core
# RUSTFLAGS replaces .cargo/config.toml's wasm flags, so it repeats getrandom's; its own
# target dir keeps the plain build's artefacts from being rebuilt each time
RUSTFLAGS='--cfg getrandom_backend="wasm_js" -C target-feature=+simd128,+relaxed-simd' \
  CARGO_TARGET_DIR="$target/wasm-relaxed" \
  wasm-pack build shared --release --target web --out-dir "$tmp/relaxed" --out-name rlsysid_core
if ! cmp -s "$tmp/simd128/rlsysid_core.js" "$tmp/relaxed/rlsysid_core.js"; then
  echo "error: build-pkg: the relaxed-SIMD build's JavaScript glue differs from the simd128 build's, so one glue cannot load both" >&2
  exit 1
fi
cp "$tmp/relaxed/rlsysid_core_bg.wasm" "$tmp/simd128/rlsysid_core_relaxed_bg.wasm"
cp shared/js/simd.js "$tmp/simd128/simd.js"
python3 - "$tmp/simd128/package.json" <<'PY'
import json, sys
p = sys.argv[1]
pkg = json.load(open(p))
pkg["files"] = sorted(set(pkg.get("files", [])) | {"rlsysid_core_relaxed_bg.wasm", "simd.js"})
json.dump(pkg, open(p, "w"), indent=2)
open(p, "a").write("\n")
PY
# replace pkg/ only once both builds are done
rm -rf pkg.old
if [ -d pkg ]; then mv pkg pkg.old; fi
mv "$tmp/simd128" pkg
rm -rf pkg.old
echo "pkg/: rlsysid_core_bg.wasm (simd128), rlsysid_core_relaxed_bg.wasm (relaxed SIMD), simd.js"
