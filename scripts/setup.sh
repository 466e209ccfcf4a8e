#!/usr/bin/env bash
# Installs what rlsysid's builds and tests need, each piece only where it is missing,
# saying what it installs. Idempotent: a second run installs nothing.
#
#   bash scripts/setup.sh native    # HDF5 (Debian libhdf5-dev), pkg-config, Python safetensors+numpy
#   bash scripts/setup.sh wasm      # + rustup wasm32 target, wasm-bindgen-cli (Cargo.lock's version; its
#                                   #   wasm-bindgen-test-runner runs the wasm tests), Node
#   bash scripts/setup.sh browser   # + Debian chromium, the browser test's npm packages
#   bash scripts/setup.sh python    # + the Python package's venv .venv-py: maturin, pytest, numpy, gymnasium, h5py
#   bash scripts/setup.sh sweep     # + Ray in .venv-py (scripts/sweep/: sweeps of seeds x systems x learners)
#   bash scripts/setup.sh all       # native + wasm + browser + python + sweep: what the test command uses
#   bash scripts/setup.sh tools     # + trunk 0.21.14 (`cd web && trunk serve`) and wasm-pack 0.15.1: for
#                                   #   users; no test or build script needs them (their cargo installs
#                                   #   take 12 to 45 min on a fresh 2-core machine: docs/toolchain.md)
set -euo pipefail
cd "$(dirname "$0")/.."
what="${1:-all}"
export PATH="$HOME/.cargo/bin:$PATH"

say() { printf 'setup: %s\n' "$*"; }

SUDO=""
if [ "$(id -u)" != 0 ] && command -v sudo >/dev/null; then SUDO="sudo"; fi
apt_updated=0
apt_install() { # apt_install PACKAGE... (only the missing ones)
  local missing=()
  for p in "$@"; do dpkg -s "$p" >/dev/null 2>&1 || missing+=("$p"); done
  [ ${#missing[@]} -eq 0 ] && return 0
  say "installing Debian packages: ${missing[*]}"
  if [ $apt_updated = 0 ]; then $SUDO apt-get update -qq >/dev/null || true; apt_updated=1; fi
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq "${missing[@]}" >/dev/null
}

lock_version() { # the version of crate $1 in Cargo.lock
  awk -v n="$1" '$0 == "name = \"" n "\"" { getline; gsub(/version = |"/, ""); print; exit }' Cargo.lock
}

cargo_tool() { # cargo_tool BINARY CRATE VERSION [install flags...]
  local bin="$1" crate="$2" version="$3"; shift 3
  if command -v "$bin" >/dev/null && "$bin" --version 2>/dev/null | grep -q "$version"; then return 0; fi
  say "installing $crate $version with cargo (several minutes on 2 cores)"
  cargo install -q "$crate" --version "$version" "$@"
}

native() {
  apt_install libhdf5-dev pkg-config
  if ! python3 -c 'import safetensors, numpy' 2>/dev/null; then
    say "installing Python packages safetensors numpy (pip)"
    python3 -m pip install -q safetensors numpy 2>/dev/null || python3 -m pip install -q --break-system-packages safetensors numpy
  fi
}

wasm() {
  if ! rustup target list --installed | grep -q wasm32-unknown-unknown; then
    say "adding the rustup target wasm32-unknown-unknown"
    rustup target add wasm32-unknown-unknown
  fi
  # the CLI must be the same version as the wasm-bindgen crate in Cargo.lock; not --locked
  # (the locked build asks for a webpki-roots version the registry mirror lacks)
  cargo_tool wasm-bindgen wasm-bindgen-cli "$(lock_version wasm-bindgen)"
  command -v node >/dev/null || apt_install nodejs npm
}

browser() {
  apt_install chromium chromium-driver
  if [ -f tests/browser/package.json ] && { [ ! -d tests/browser/node_modules/playwright-core ] || [ ! -d tests/browser/node_modules/pngjs ]; }; then
    say "installing the browser test's npm packages (playwright-core, pngjs; no browser download)"
    (cd tests/browser && PLAYWRIGHT_SKIP_BROWSER_DOWNLOAD=1 npm ci --no-audit --no-fund --loglevel=error)
  fi
}

tools() {
  # for users, not for the test command: trunk serves the playground while editing
  # (`cd web && trunk serve`; the tests build web/dist with scripts/build-web.sh), wasm-pack
  # for those who build or test the core crate with it (scripts/build-pkg.sh and test.sh
  # call cargo and wasm-bindgen directly). trunk 0.22 needs a newer rustc than this machine's.
  cargo_tool trunk trunk 0.21.14 --locked
  cargo_tool wasm-pack wasm-pack 0.15.1 --locked
}

python() {
  # the Python package's build and tests (scripts/python-test.sh) in a venv of their own
  if [ ! -x .venv-py/bin/python ]; then
    command -v python3 >/dev/null || apt_install python3 python3-venv
    say "creating the venv .venv-py"
    python3 -m venv .venv-py || { apt_install python3-venv; python3 -m venv .venv-py; }
  fi
  local missing=()
  for m in maturin pytest numpy gymnasium h5py; do
    .venv-py/bin/python -c "import $m" 2>/dev/null || missing+=("$m")
  done
  if [ ${#missing[@]} -gt 0 ]; then
    say "installing Python packages into .venv-py: ${missing[*]} (pip)"
    .venv-py/bin/python -m pip install -q "${missing[@]}"
  fi
}

sweep() {
  # Ray for scripts/sweep/sweep.py and its test; the plain package (no dashboard extras):
  # the sweep prints a line per finished run instead
  if ! .venv-py/bin/python -c "import ray" 2>/dev/null; then
    say "installing Ray into .venv-py (pip)"
    .venv-py/bin/python -m pip install -q ray
  fi
}

case "$what" in
  native) native ;;
  wasm) native; wasm ;;
  browser) wasm; browser ;;
  python) native; python ;;
  sweep) native; python; sweep ;;
  all) native; wasm; browser; python; sweep ;;
  tools) native; wasm; tools ;;
  *) echo "usage: $0 native|wasm|browser|python|sweep|all|tools" >&2; exit 2 ;;
esac
say "ready ($what)"
