#!/usr/bin/env bash
# Builds the Python wheel of the core crate (python/, maturin, release profile) into
# target/wheels/: `pip install target/wheels/rlsysid-*.whl`. Installs maturin into the
# venv .venv-py first where it is missing (scripts/setup.sh python).
set -euo pipefail
cd "$(dirname "$0")/.."
export PATH="$HOME/.cargo/bin:$PATH"
[ -x .venv-py/bin/maturin ] || bash scripts/setup.sh python
out="$(realpath -m "${CARGO_TARGET_DIR:-target}")/wheels"
(cd python && ../.venv-py/bin/maturin build --release -i ../.venv-py/bin/python --out "$out")
ls -1 "$out"/rlsysid-*.whl
