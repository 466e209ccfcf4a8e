"""Bad files and arguments raise Python exceptions with the CLI's one-line reasons."""

import numpy as np
import pytest

import rlsysid
from conftest import MODELS, run_cli

MODEL = MODELS / "hopper-mixed-rollout.safetensors"
EPISODES = MODELS / "hopper-test-episodes.safetensors"


def _cli_error(cli, path, tmp_path) -> str:
    """What `rlsysid eval` says of the model file `path`."""
    out = tmp_path / "eval-out"
    r = run_cli(cli, "eval", "--model", str(path), "--data", str(EPISODES), "--horizons", "50", "--out", str(out))
    assert r.returncode != 0
    return r.stderr


def test_missing_file_and_directory_are_file_errors(tmp_path, cli):
    missing = tmp_path / "nope.safetensors"
    with pytest.raises(rlsysid.FileError, match="nope.safetensors cannot be read") as e:
        rlsysid.load(missing)
    assert isinstance(e.value, OSError)
    assert str(e.value) in _cli_error(cli, missing, tmp_path)
    with pytest.raises(OSError, match="is a directory, not a regular file"):
        rlsysid.load(tmp_path)


@pytest.mark.parametrize(
    "content, reason",
    [
        (b"", "fewer than the 8-byte header length"),
        (b"\x10\x00\x00\x00\x00\x00\x00\x00{not json at all", "not a safetensors file"),
        (b"\xff" * 64, "header length"),
    ],
)
def test_garbage_is_a_format_error_with_the_cli_message(tmp_path, cli, content, reason):
    p = tmp_path / "bad.safetensors"
    p.write_bytes(content)
    with pytest.raises(rlsysid.FormatError, match=reason) as e:
        rlsysid.load(p)
    assert isinstance(e.value, ValueError)
    msg = str(e.value)
    assert "\n" not in msg
    # the CLI names the same reason (after its own prefix)
    assert msg.split(": ", 1)[1] in _cli_error(cli, p, tmp_path)


def test_truncated_and_corrupted_models(tmp_path):
    data = MODEL.read_bytes()
    p = tmp_path / "cut.safetensors"
    p.write_bytes(data[: len(data) // 2])
    with pytest.raises(rlsysid.FormatError, match="not a safetensors file"):
        rlsysid.load(p)
    # a NaN in a weight: flip the last 4 bytes of the body to a NaN
    bad = bytearray(data)
    bad[-4:] = np.array([np.nan], dtype="<f4").tobytes()
    p.write_bytes(bytes(bad))
    with pytest.raises(rlsysid.FormatError, match="NaN or infinity"):
        rlsysid.load(p)
    with pytest.raises(rlsysid.FormatError, match="not a safetensors file"):
        rlsysid.Model.from_bytes(b"123456789")
    with pytest.raises(rlsysid.FormatError, match="not a model"):
        rlsysid.Model.from_bytes(EPISODES.read_bytes())


def test_bad_arguments():
    m = rlsysid.load(MODEL)
    eps = rlsysid.load(EPISODES)
    with pytest.raises(IndexError, match="no episode 7"):
        m.rollout_episode(eps, 7, 50)
    with pytest.raises(rlsysid.FormatError, match="at least 1"):
        m.rollout_episode(eps, 0, 0)
    walker = rlsysid.load(MODELS / "walker2d-rollout.safetensors")
    with pytest.raises(rlsysid.FormatError, match="mismatch: the model is for Walker2d but the episodes are Hopper"):
        walker.rollout_episode(eps, 0, 50)
    q = np.zeros(6, np.float32)
    with pytest.raises(rlsysid.FormatError, match="must be one state"):
        m.step(np.zeros(5), q, np.zeros(3))
    with pytest.raises(rlsysid.FormatError, match="action has shape"):
        m.step(q, q, np.zeros(4))
    with pytest.raises(rlsysid.FormatError, match="actions has shape"):
        m.rollout(q, q, np.zeros((10, 2)))
    bad = q.copy()
    bad[2] = np.nan
    with pytest.raises(rlsysid.FormatError, match=r"non-finite value: qpos\[2\]"):
        m.step(bad, q, np.zeros(3, np.float32))
    # numpy's own conversion error, as an exception, not a crash
    with pytest.raises((TypeError, ValueError)):
        m.step("not an array", q, np.zeros(3))
