#!/usr/bin/env bash
# The sweep's tests (scripts/sweep/test_sweep.py): a local Ray instance of 2 CPUs runs 4 tiny
# runs while one Ray worker is killed mid-run; the sweep must still finish with every run
# complete, the killed one continued from its checkpoint, none started twice, and the seed
# table written. Uses the rlsysid binary `cargo test --workspace` built (target/debug).
#   bash scripts/sweep-test.sh            (after bash scripts/setup.sh sweep)
set -euo pipefail
cd "$(dirname "$0")/.."
py=.venv-py/bin/python
"$py" -c "import ray, pytest" 2>/dev/null || bash scripts/setup.sh sweep
target="$(realpath -m "${CARGO_TARGET_DIR:-target}")"
if [ -z "${RLSYSID_BIN:-}" ]; then
  [ -x "$target/debug/rlsysid" ] || cargo build --quiet -p rlsysid
  export RLSYSID_BIN="$target/debug/rlsysid"
fi
# no usage report to a server this machine cannot reach
RAY_DISABLE_USAGE_STATS=1 "$py" -m pytest -q -rs scripts/sweep/test_sweep.py
