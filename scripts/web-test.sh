#!/usr/bin/env bash
# The playground (web/) in a real headless Chromium: installs what is missing (each only
# if missing, saying what), builds web/dist as `trunk build --release` would, without trunk
# (scripts/build-web.sh: cargo and the wasm-bindgen CLI), serves web/dist, waits for the
# rollouts, screenshots to target/browser/playground.png and checks the plots and the
# console (tests/browser/run.mjs). Exits non-zero on failure.
#
#   bash scripts/web-test.sh              # install what is missing, build, test
#   bash scripts/web-test.sh --no-build   # test the existing web/dist
set -euo pipefail
cd "$(dirname "$0")/.."
export PATH="$HOME/.cargo/bin:$PATH"
say() { printf 'web-test: %s\n' "$*"; }

# wasm-bindgen-cli, the wasm32 target, Debian chromium and the test's npm packages, each
# only where missing (no trunk: bash scripts/setup.sh tools installs it for `trunk serve`)
bash scripts/setup.sh browser
command -v node >/dev/null || { say "Node is missing: install Node 20 (Debian nodejs npm)"; exit 1; }

node tests/browser/run.mjs "$@"
