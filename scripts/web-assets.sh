#!/usr/bin/env bash
# The playground's module and the files it downloads: builds the page's wasm module with
# cargo (the call trunk makes for web/index.html's directive) and copies the bundled
# episodes and models the build chose (web/build.rs writes their list, assets.txt, beside
# its bundled.rs in the build script's OUT_DIR, which cargo names in its JSON messages)
# into DEST. The page fetches a system's files from assets/ when the system is opened,
# so they are not carried in the module.
#   bash scripts/web-assets.sh DEST [PROFILE]    # DEST/<file> for each bundled file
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
n=0
while IFS= read -r f; do
  [ -n "$f" ] || continue
  cp "$f" "$dest/"
  n=$((n + 1))
done <"$list"
if [ -n "${WEB_ASSETS_FIRST:-}" ]; then cp "$(dirname "$list")/assets-first.txt" "$WEB_ASSETS_FIRST"; fi
say "$n bundled files copied to $dest ($(du -sh "$dest" | cut -f1))"
