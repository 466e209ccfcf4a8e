#!/usr/bin/env bash
# Every test of the project: native (all crates), the Python package (wheel + pytest), the core crate in wasm under Node, the
# npm package (pkg/, both of its wasm modules) from Node, and the playground in a real
# headless Chromium. Installs what is missing first (scripts/setup.sh), so it runs on a
# fresh clone. Needs no wasm-pack or trunk: the wasm tests run under wasm-bindgen-cli's
# test runner, and build-pkg.sh and the browser test's build (build-web.sh) call cargo and
# the wasm-bindgen CLI themselves (docs/toolchain.md).
#   bash scripts/test.sh
set -euo pipefail
cd "$(dirname "$0")/.."
export PATH="$HOME/.cargo/bin:$PATH"
start=$(date +%s)
# each stage's wall time, printed in a table at the end (where a fresh machine spends it)
stages=() stage="" stage_t0=$start
step() {
  local now; now=$(date +%s)
  [ -n "$stage" ] && stages+=("$(printf '%6d s  %s' $((now - stage_t0)) "$stage")")
  stage="$*" stage_t0=$now
  printf '\n=== %s\n' "$*"
}

step "setup (installs only what is missing)"
bash scripts/setup.sh all

step "format"
cargo fmt --all -- --check

step "native tests (cargo test --workspace)"
cargo test --workspace --quiet
# the browser test's ensemble maker, built just now with the workspace's features
bin="${CARGO_TARGET_DIR:-$PWD/target}/debug/examples/test_ensemble"
if [ -x "$bin" ]; then export RLSYSID_TEST_ENSEMBLE_BIN="$bin"; fi

step "Python package: the wheel (maturin), pytest (scripts/python-test.sh)"
bash scripts/python-test.sh

step "sweeps on Ray: 4 tiny runs on a local 2-CPU instance, one worker killed mid-run (scripts/sweep/test_sweep.py)"
bash scripts/sweep-test.sh

# the core crate's wasm tests run by wasm-bindgen-cli's test runner (what `wasm-pack test
# --node` ran: the same cargo test, this runner, Node only); no wasm-pack needed. Not
# `cargo test --quiet`: cargo passes --quiet on to the runner, which refuses it.
export CARGO_TARGET_WASM32_UNKNOWN_UNKNOWN_RUNNER=wasm-bindgen-test-runner WASM_BINDGEN_TEST_ONLY_NODE=1

step "core crate in wasm32 under Node (cargo test --target wasm32-unknown-unknown, wasm-bindgen-test-runner)"
cargo test -p rlsysid-core --target wasm32-unknown-unknown

step "npm package: both wasm modules into pkg/ (scripts/build-pkg.sh), then Node tests of each"
bash scripts/build-pkg.sh
# Node 20 runs relaxed SIMD only behind this flag (later versions by default)
relaxed=()
if node --experimental-wasm-relaxed-simd -e 0 2>/dev/null; then relaxed=(--experimental-wasm-relaxed-simd); fi
(cd tests/node && RLSYSID_WASM=simd128 node --test rollout.test.mjs)
(cd tests/node && RLSYSID_WASM=relaxed node "${relaxed[@]}" --test rollout.test.mjs)

step "core crate's unit tests in the relaxed-SIMD build (its own panel kernels), under Node"
# the flags and target dir of build-pkg.sh's relaxed build, and its release profile, so
# that only the tests are compiled on top of it (RUSTFLAGS replaces .cargo/config.toml's
# wasm flags, so getrandom's is repeated); the runner passes NODE_ARGS to node
NODE_ARGS="${relaxed[*]}" \
  RUSTFLAGS='--cfg getrandom_backend="wasm_js" -C target-feature=+simd128,+relaxed-simd' \
  CARGO_TARGET_DIR="$(realpath -m "${CARGO_TARGET_DIR:-target}")/wasm-relaxed" \
  cargo test --release -p rlsysid-core --target wasm32-unknown-unknown --lib

if [ -f tests/browser/run.mjs ]; then
  step "playground in headless Chromium"
  bash scripts/web-test.sh
fi

step "target/ holds $(du -sh "${CARGO_TARGET_DIR:-target}" 2>/dev/null | cut -f1); $(df -h . | awk 'NR==2 {print $4}') left on the disk"
printf '%s\n' "${stages[@]}"
step "all tests passed in $(( $(date +%s) - start )) s"
