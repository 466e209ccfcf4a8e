#!/usr/bin/env bash
# The playground (web/) in a real headless Chromium: installs what is missing (each only
# if missing, saying what), builds with `trunk build --release`, serves web/dist, waits for
# the rollouts, screenshots to target/browser/playground.png and checks the plots and the
# console (tests/browser/run.mjs). Exits non-zero on failure.
#
#   bash scripts/web-test.sh              # install what is missing, build, test
#   bash scripts/web-test.sh --no-build   # test the existing web/dist
set -euo pipefail
cd "$(dirname "$0")/.."
export PATH="$HOME/.cargo/bin:$PATH"
say() { printf 'web-test: %s\n' "$*"; }

SUDO=""
if [ "$(id -u)" != 0 ] && command -v sudo >/dev/null; then SUDO="sudo"; fi

lock_version() { # the version of crate $1 in Cargo.lock
  awk -v n="$1" '$0 == "name = \"" n "\"" { getline; gsub(/version = |"/, ""); print; exit }' Cargo.lock
}

if ! rustup target list --installed | grep -q wasm32-unknown-unknown; then
  say "installing the rustup target wasm32-unknown-unknown"
  rustup target add wasm32-unknown-unknown
fi
wbg="$(lock_version wasm-bindgen)"
if ! wasm-bindgen --version 2>/dev/null | grep -q "$wbg"; then
  # not --locked: the locked build asks for a webpki-roots version the mirror lacks
  say "installing wasm-bindgen-cli $wbg (cargo, ≈ 6.5 min on 2 cores)"
  cargo install -q wasm-bindgen-cli --version "$wbg"
fi
if ! trunk --version 2>/dev/null | grep -q '0.21.14'; then
  say "installing trunk 0.21.14 (cargo, ≈ 9 min on 2 cores; 0.22 needs a newer rustc)"
  cargo install -q --locked trunk --version 0.21.14
fi
if [ ! -x /usr/bin/chromium ]; then
  say "installing Debian chromium chromium-driver (≈ 45 s)"
  $SUDO apt-get update -qq >/dev/null || true
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq chromium chromium-driver >/dev/null
fi
command -v node >/dev/null || { say "Node is missing: install Node 20 (Debian nodejs npm)"; exit 1; }
if [ ! -d tests/browser/node_modules/playwright-core ] || [ ! -d tests/browser/node_modules/pngjs ]; then
  say "installing the browser test's npm packages (playwright-core, pngjs; no browser download)"
  (cd tests/browser && PLAYWRIGHT_SKIP_BROWSER_DOWNLOAD=1 npm ci --no-audit --no-fund --loglevel=error)
fi

# trunk builds offline (web/Trunk.toml): fetch the crates first.
cargo fetch --quiet
node tests/browser/run.mjs "$@"
