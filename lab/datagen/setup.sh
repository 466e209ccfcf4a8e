#!/usr/bin/env bash
# Idempotently create the dataset generator's virtual environment at
# <repo root>/.venv-datagen and install lab/datagen/requirements.txt into it.
# Re-running it does nothing when everything pinned is already installed.
set -euo pipefail
HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
ROOT="$(cd "$HERE/../.." && pwd)"
VENV="$ROOT/.venv-datagen"
REQ="$HERE/requirements.txt"
PY="${PYTHON:-python3}"

if [ ! -x "$VENV/bin/python" ]; then
    echo "setup.sh: creating virtual environment $VENV (with $($PY --version 2>&1))"
    "$PY" -m venv "$VENV"
else
    echo "setup.sh: virtual environment $VENV exists"
fi

# Which pinned requirements are missing (name==version not installed)?
missing="$("$VENV/bin/python" - "$REQ" <<'PYEOF'
import sys, re
from importlib import metadata
out = []
for line in open(sys.argv[1]):
    line = line.split("#", 1)[0].strip()
    if not line:
        continue
    m = re.match(r"^([A-Za-z0-9_.-]+)(\[[^\]]*\])?==(\S+)$", line)
    if not m:
        out.append(line); continue
    name, extra, ver = m.groups()
    try:
        have = metadata.version(name)
    except metadata.PackageNotFoundError:
        have = None
    if have != ver:
        out.append(line)
    elif extra:
        # check the extra's dependencies too (gymnasium[mujoco] needs mujoco, imageio)
        req = metadata.requires(name) or []
        for r in req:
            if "extra ==" in r and extra.strip("[]") in r:
                dep = re.match(r"^([A-Za-z0-9_.-]+)", r).group(1)
                try:
                    metadata.version(dep)
                except metadata.PackageNotFoundError:
                    out.append(line); break
print("\n".join(out))
PYEOF
)"

if [ -z "$missing" ]; then
    echo "setup.sh: all pinned packages already installed:"
    sed -e 's/#.*//' -e '/^\s*$/d' -e 's/^/  /' "$REQ"
else
    echo "setup.sh: installing missing/mismatched packages:"
    echo "$missing" | sed 's/^/  /'
    "$VENV/bin/python" -m pip install --disable-pip-version-check -q -r "$REQ"
    echo "setup.sh: done; installed versions:"
    "$VENV/bin/python" -m pip freeze --disable-pip-version-check | grep -Ei '^(mujoco|gymnasium|h5py|numpy)==' | sed 's/^/  /'
fi
echo "setup.sh: use $VENV/bin/python lab/datagen/generate.py --help"
