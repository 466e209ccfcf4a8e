#!/usr/bin/env bash
# The Python package's tests: builds the wheel (maturin, the dev profile: much quicker to
# compile than release, and fast enough for the tests), installs it into .venv-py and
# runs pytest on python/tests.
# The stable-baselines3 smoke test needs torch, which .venv-py does not hold (it is
# gigabytes): it runs with the PyTorch venv .venv-torch (lab/pytorch/setup.sh) where
# there is one, with the wheel and pytest installed into it, and is skipped otherwise,
# saying so.
#   bash scripts/python-test.sh            (after bash scripts/setup.sh python)
set -euo pipefail
cd "$(dirname "$0")/.."
export PATH="$HOME/.cargo/bin:$PATH"
py=.venv-py/bin/python
[ -x "$py" ] || bash scripts/setup.sh python
target="$(realpath -m "${CARGO_TARGET_DIR:-target}")"
wheels="$target/wheels-dev"
rm -rf "$wheels"
(cd python && ../.venv-py/bin/maturin build --quiet --profile dev -i ../.venv-py/bin/python --out "$wheels")
wheel="$(ls "$wheels"/rlsysid-*.whl | head -n 1)"
"$py" -m pip install --quiet --force-reinstall --no-deps "$wheel"
# the CLI the parity tests compare with: the one `cargo test --workspace` built, if any
if [ -z "${RLSYSID_BIN:-}" ] && [ -x "$target/debug/rlsysid" ]; then export RLSYSID_BIN="$target/debug/rlsysid"; fi
(cd python && "../$py" -m pytest -q -rs tests)
if [ -x .venv-torch/bin/python ]; then
  tpy=.venv-torch/bin/python
  "$tpy" -c 'import pytest' 2>/dev/null || "$tpy" -m pip install --quiet pytest
  "$tpy" -m pip install --quiet --force-reinstall --no-deps "$wheel"
  (cd python && OMP_NUM_THREADS=1 "../$tpy" -m pytest -q -rs tests/test_sb3.py)
else
  echo "python-test: the stable-baselines3 smoke test is skipped: no .venv-torch (bash lab/pytorch/setup.sh makes it; torch is too large for the test command's own venv)"
fi
