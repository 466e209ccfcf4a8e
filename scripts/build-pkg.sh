#!/usr/bin/env bash
# The npm package pkg/: the core crate built twice, as plain simd128 (every engine with
# wasm SIMD: rlsysid_core_bg.wasm) and with relaxed SIMD (fused multiply-adds in the
# rollout's inner loop: rlsysid_core_relaxed_bg.wasm), with one JavaScript glue and
# pkg/simd.js, which picks the module the engine runs (shared/js/simd.js).
#
# Each build is what `wasm-pack build shared --release --target web --out-name rlsysid_core`
# did, without wasm-pack: `cargo build --release --lib` for wasm32, then the wasm-bindgen
# CLI (`--target web --typescript`, no wasm-opt, as shared/Cargo.toml's
# [package.metadata.wasm-pack] asks), then the files wasm-pack wrote beside them
# (package.json from the crate's Cargo.toml, its README.md, .gitignore). The package is the
# same file for file (docs/toolchain.md); wasm-pack itself is not needed.
#   bash scripts/build-pkg.sh
set -euo pipefail
cd "$(dirname "$0")/.."
export PATH="$HOME/.cargo/bin:$PATH"
target=$(realpath -m "${CARGO_TARGET_DIR:-target}")
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
command -v wasm-bindgen >/dev/null || { echo "error: build-pkg: wasm-bindgen is missing: bash scripts/setup.sh wasm" >&2; exit 1; }

bindgen() { # bindgen WASM OUT_DIR
  wasm-bindgen "$1" --out-dir "$2" --typescript --target web --out-name rlsysid_core
}
cargo build --quiet --release --lib --target wasm32-unknown-unknown -p rlsysid-core
bindgen "$target/wasm32-unknown-unknown/release/rlsysid_core.wasm" "$tmp/simd128"
# RUSTFLAGS replaces .cargo/config.toml's wasm flags, so it repeats getrandom's; its own
# target dir keeps the plain build's artefacts from being rebuilt each time
RUSTFLAGS='--cfg getrandom_backend="wasm_js" -C target-feature=+simd128,+relaxed-simd' \
  CARGO_TARGET_DIR="$target/wasm-relaxed" \
  cargo build --quiet --release --lib --target wasm32-unknown-unknown -p rlsysid-core
bindgen "$target/wasm-relaxed/wasm32-unknown-unknown/release/rlsysid_core.wasm" "$tmp/relaxed"
if ! cmp -s "$tmp/simd128/rlsysid_core.js" "$tmp/relaxed/rlsysid_core.js"; then
  echo "error: build-pkg: the relaxed-SIMD build's JavaScript glue differs from the simd128 build's, so one glue cannot load both" >&2
  exit 1
fi
cp "$tmp/relaxed/rlsysid_core_bg.wasm" "$tmp/simd128/rlsysid_core_relaxed_bg.wasm"
cp shared/js/simd.js "$tmp/simd128/simd.js"

# what wasm-pack wrote beside the modules: .gitignore, the crate's README and LICENSE
# files, and package.json (its fields in wasm-pack's order, from the crate's metadata)
printf '*' > "$tmp/simd128/.gitignore"
[ -f shared/README.md ] && cp shared/README.md "$tmp/simd128/README.md"
for f in shared/LICENSE*; do [ -f "$f" ] && cp "$f" "$tmp/simd128/"; done
cargo metadata --quiet --no-deps --format-version 1 >"$tmp/metadata.json"
python3 - "$tmp/metadata.json" "$tmp/simd128" <<'PY'
import json, os, sys
meta, out = sys.argv[1], sys.argv[2]
crate = next(p for p in json.load(open(meta))["packages"] if p["name"] == "rlsysid-core")
files = ["rlsysid_core_bg.wasm", "rlsysid_core.js", "rlsysid_core.d.ts"]
files += [f for f in sorted(os.listdir(out)) if f.startswith("LICENSE") and f != "LICENSE"]
if os.path.isdir(os.path.join(out, "snippets")):
    files.append("snippets")
files = sorted(set(files) | {"rlsysid_core_relaxed_bg.wasm", "simd.js"})
pkg = {"name": crate["name"], "type": "module"}
if crate.get("authors"):
    pkg["collaborators"] = crate["authors"]
if crate.get("description"):
    pkg["description"] = crate["description"]
pkg["version"] = crate["version"]
if crate.get("license"):
    pkg["license"] = crate["license"]
elif crate.get("license_file"):
    pkg["license"] = "SEE LICENSE IN " + os.path.basename(crate["license_file"])
if crate.get("repository"):
    pkg["repository"] = {"type": "git", "url": crate["repository"]}
pkg["files"] = files
pkg["main"] = "rlsysid_core.js"
if crate.get("homepage"):
    pkg["homepage"] = crate["homepage"]
pkg["types"] = "rlsysid_core.d.ts"
pkg["sideEffects"] = ["./snippets/*"]
if crate.get("keywords"):
    pkg["keywords"] = crate["keywords"]
with open(os.path.join(out, "package.json"), "w") as f:
    json.dump(pkg, f, indent=2)
    f.write("\n")
PY
# replace pkg/ only once both builds are done
rm -rf pkg.old
if [ -d pkg ]; then mv pkg pkg.old; fi
mv "$tmp/simd128" pkg
rm -rf pkg.old
echo "pkg/: rlsysid_core_bg.wasm (simd128), rlsysid_core_relaxed_bg.wasm (relaxed SIMD), simd.js"
