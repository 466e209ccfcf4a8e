"""Shared fixtures: the repository's paths and the `rlsysid` CLI the parity tests compare with."""

import os
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
DATA = ROOT / "data"
MODELS = DATA / "models"


def _target() -> Path:
    return Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))


@pytest.fixture(scope="session")
def cli() -> Path:
    """The `rlsysid` binary: $RLSYSID_BIN, else one built in target/ (release or debug),
    else built now with cargo (debug)."""
    env = os.environ.get("RLSYSID_BIN")
    if env:
        return Path(env)
    for profile in ("release", "debug"):
        p = _target() / profile / "rlsysid"
        if p.is_file():
            return p
    cargo = shutil.which("cargo") or str(Path.home() / ".cargo/bin/cargo")
    subprocess.run([cargo, "build", "-q", "-p", "rlsysid"], cwd=ROOT, check=True)
    return _target() / "debug" / "rlsysid"


def run_cli(cli: Path, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([str(cli), *args], cwd=ROOT, capture_output=True, text=True)
