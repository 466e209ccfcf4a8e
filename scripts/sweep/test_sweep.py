"""The sweep on a local Ray instance of 2 CPUs: 4 tiny runs, one worker killed mid-run.

What must hold: the sweep still finishes with every run complete; the killed run is
retried by Ray and continues from its checkpoint (its second attempt starts from
`checkpoint`, with the rounds it had done kept); no run is started from scratch twice;
the seed table is written; a second sweep over the same folder runs nothing again; and a
bad sweep file is refused in one line with nothing written.

    .venv-py/bin/python -m pytest -q scripts/sweep/test_sweep.py
    (RLSYSID_BIN=path/to/rlsysid; default: target/debug/rlsysid, then target/release)
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
REPO = HERE.parents[1]
SWEEP = HERE / "sweep.py"


def _binary() -> Path:
    env = os.environ.get("RLSYSID_BIN")
    target = Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target"))
    for p in ([Path(env)] if env else []) + [target / "debug" / "rlsysid", target / "release" / "rlsysid"]:
        if p.is_file():
            return p
    pytest.skip("no rlsysid binary (cargo build -p rlsysid)")


# tiny runs that still take a few seconds, with a checkpoint after every round, so that a
# kill lands in the middle of one
TINY = """
out = "{out}"
preset = "quick"
seeds = [0, 1]
learners = ["rollout", "sl"]
horizons = [10, 50]
min_len = 100
retries = 2
flags = ["--rounds", "{rounds}", "--batches-per-round", "4", "--hidden", "16,16",
         "--checkpoint-every", "1", "--eval-every", "1", "--eval-episodes", "1",
         "--batch-size", "64"]

[systems.hopper]
train = ["data/hopper-train-v2.hdf5"]
test = ["data/hopper-test-v2.hdf5"]
"""


def _attempts(run: Path) -> list[dict]:
    try:
        return [json.loads(l) for l in (run / "attempts.jsonl").read_text().splitlines() if l.strip()]
    except OSError:
        return []


def _runs(out: Path) -> list[Path]:
    return sorted(p for p in (out / "hopper").glob("*-s*") if p.is_dir())


def test_a_killed_worker_costs_one_checkpoint_interval(tmp_path: Path):
    binary = _binary()
    out = tmp_path / "sweep"
    sweep_file = tmp_path / "tiny.toml"
    sweep_file.write_text(TINY.format(out=out, rounds=40))
    log = open(tmp_path / "sweep.log", "wb")
    p = subprocess.Popen([sys.executable, str(SWEEP), str(sweep_file), "--cpus", "2", "--rlsysid", str(binary)],
                         stdout=log, stderr=subprocess.STDOUT, cwd=REPO)
    killed = None
    deadline = time.time() + 240
    try:
        # wait for a run that has checkpointed at least twice and is still training, then
        # kill the Ray worker running it (SIGKILL: no clean-up of any kind)
        while killed is None and time.time() < deadline and p.poll() is None:
            for run in _runs(out):
                att = _attempts(run)
                lines = (run / "metrics.jsonl").read_text().count("\n") if (run / "metrics.jsonl").is_file() else 0
                if (len(att) == 1 and lines >= 2 and (run / "checkpoint.safetensors").is_file()
                        and not (run / "model.safetensors").exists()):
                    os.kill(att[0]["pid"], signal.SIGKILL)
                    killed = (run, lines)
                    break
            time.sleep(0.05)
        assert killed is not None, "no run was caught mid-training (too fast or too slow?)"
        rc = p.wait(timeout=max(10, deadline - time.time()))
    finally:
        if p.poll() is None:
            p.kill()
        log.close()
    text = (tmp_path / "sweep.log").read_text(errors="replace")
    assert rc == 0, text
    runs = _runs(out)
    assert len(runs) == 4, runs
    for run in runs:
        assert (run / "model.safetensors").is_file(), run
        assert (run / "eval" / "eval.json").is_file(), run
        starts = [a["start"] for a in _attempts(run)]
        # never started from scratch twice
        assert starts.count("fresh") == 1, (run, starts)
        if run == killed[0]:
            assert starts == ["fresh", "checkpoint"], starts
            # the retry kept the rounds done before the kill (at most the one in flight lost)
            assert _attempts(run)[1]["metrics_lines"] >= killed[1] - 1
            metrics = [json.loads(l) for l in (run / "metrics.jsonl").read_text().splitlines()]
            rounds = [m.get("round", m.get("iteration")) for m in metrics if "round" in m or "iteration" in m]
            assert len(rounds) == len(set(rounds)), "a round was logged twice"
        else:
            assert starts == ["fresh"], (run, starts)
    # the seed table: both learners, two seeds each, hold and constvel beside them
    md = (out / "report" / "report.md").read_text()
    assert "| rollout | 2 |" in md and "| sl | 2 |" in md, md
    assert "hold (trivial)" in md and "constvel (trivial)" in md
    assert (out / "report" / "hopper.png").stat().st_size > 1000
    rep = json.loads((out / "report" / "report.json").read_text())
    (hopper,) = rep["systems"]
    assert hopper["env"] == "Hopper" and len(hopper["runs"]) == 4
    # a second sweep over the same folder runs nothing again
    again = subprocess.run([sys.executable, str(SWEEP), str(sweep_file), "--cpus", "2", "--rlsysid", str(binary)],
                           capture_output=True, text=True, cwd=REPO, timeout=120)
    assert again.returncode == 0, again.stdout + again.stderr
    assert again.stdout.count(": complete,") == 4, again.stdout
    for run in runs:
        assert len(_attempts(run)) == (2 if run == killed[0] else 1)


@pytest.mark.parametrize("body,message", [
    ("seeds = [0, 0]\n[systems.h]\ntrain = ['data/hopper-train-v2.hdf5']\ntest = ['data/hopper-test-v2.hdf5']",
     "seeds repeat a seed"),
    ("learners = ['ppo']\n[systems.h]\ntrain = ['data/hopper-train-v2.hdf5']\ntest = ['data/hopper-test-v2.hdf5']",
     "learner 'ppo' is not one of"),
    ("flags = ['--seed', '3']\n[systems.h]\ntrain = ['data/hopper-train-v2.hdf5']\ntest = ['data/hopper-test-v2.hdf5']",
     "--seed is set by the sweep"),
    ("[systems.h]\ntrain = ['data/no-such-file.hdf5']\ntest = ['data/hopper-test-v2.hdf5']",
     "data/no-such-file.hdf5 is not a file"),
    ("sedes = [1]\n[systems.h]\ntrain = ['data/hopper-train-v2.hdf5']\ntest = ['data/hopper-test-v2.hdf5']",
     "unknown key 'sedes'"),
    ("seeds = [\n", "not a TOML sweep file"),
])
def test_bad_sweep_files_are_refused_in_one_line(tmp_path: Path, body: str, message: str):
    binary = _binary()
    f = tmp_path / "bad.toml"
    out = tmp_path / "out"
    f.write_text(f'out = "{out}"\n' + body)
    r = subprocess.run([sys.executable, str(SWEEP), str(f), "--rlsysid", str(binary)],
                       capture_output=True, text=True, cwd=REPO, timeout=60)
    assert r.returncode == 2, r.stdout + r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], r.stderr
    assert not out.exists()


# holds a run folder's lock as `rlsysid train` does for its whole life (an exclusive flock
# of DIR/lock with its PID in it) until its stdin closes
HOLD = """
import fcntl, os, sys
fd = os.open(sys.argv[1], os.O_RDWR | os.O_CREAT, 0o644)
fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
os.ftruncate(fd, 0)
os.write(fd, f"{os.getpid()}\\n".encode())
print("held", flush=True)
sys.stdin.read()
"""

ONE_RUN = """
seeds = [0]
learners = ["rollout"]
[systems.hopper]
train = ["data/hopper-train-v2.hdf5"]
test = ["data/hopper-test-v2.hdf5"]
"""


def _sweep_module():
    import importlib.util
    spec = importlib.util.spec_from_file_location("sweep_under_test", SWEEP)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod  # its dataclasses look their module up there
    spec.loader.exec_module(mod)
    return mod


def test_a_run_folder_another_process_holds_is_refused_not_removed(tmp_path: Path):
    """Another sweep's trainer over the same output, before its first checkpoint: no
    checkpoint and no model in the folder, but its lock held. The sweep must report the
    run failed and leave every file of the folder as it is."""
    out = tmp_path / "sweep"
    run = out / "hopper" / "rollout-s0"
    run.mkdir(parents=True)
    (run / "config.json").write_text("{}")
    (run / "metrics.jsonl").write_text('{"round": 0}\n')
    holder = subprocess.Popen([sys.executable, "-c", HOLD, str(run / "lock")], stdin=subprocess.PIPE,
                              stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        before = {p.name: p.read_bytes() for p in run.iterdir()}
        f = tmp_path / "one.toml"
        f.write_text(ONE_RUN)
        # the trainer is never started: any executable stands in for it and for `report`
        r = subprocess.run([sys.executable, str(SWEEP), str(f), "--out", str(out), "--cpus", "1",
                            "--rlsysid", "/bin/true"], capture_output=True, text=True, cwd=REPO, timeout=180,
                           env={**os.environ, "RAY_DISABLE_USAGE_STATS": "1"})
        assert r.returncode == 1, r.stdout + r.stderr
        assert "hopper/rollout-s0: FAILED" in r.stdout, r.stdout
        assert f"is in use by another process (PID {holder.pid})" in r.stdout, r.stdout
        assert {p.name: p.read_bytes() for p in run.iterdir()} == before
    finally:
        holder.stdin.close()
        holder.wait(timeout=10)
    # released, the same folder is the sweep's again (emptied but for its lock)
    mod = _sweep_module()
    assert mod._start(run) == "fresh"
    assert sorted(p.name for p in run.iterdir()) == ["attempts.jsonl", "lock"]


def test_the_sweep_takes_the_trainers_lock(tmp_path: Path):
    """The lock the sweep tests is the one `rlsysid train` holds: held by the sweep, the
    trainer refuses the folder."""
    binary = _binary()
    mod = _sweep_module()
    run = tmp_path / "run"
    run.mkdir()
    with mod.holding(run):
        r = subprocess.run([str(binary), "train", "rollout", "--preset", "quick", "--out", str(run),
                            "--data", str(REPO / "data" / "hopper-train-v2.hdf5"), "--threads", "1", "--no-progress"],
                           capture_output=True, text=True, timeout=120)
    assert r.returncode != 0 and "is in use by another rlsysid process" in r.stderr, r.stderr
    assert sorted(p.name for p in run.iterdir()) == ["lock"]


def test_a_relative_out_is_the_callers_directory(tmp_path: Path):
    f = tmp_path / "one.toml"
    f.write_text(ONE_RUN)
    r = subprocess.run([sys.executable, str(SWEEP), str(f), "--out", "rel/sweep", "--dry-run",
                        "--rlsysid", "/bin/true"], capture_output=True, text=True, cwd=tmp_path, timeout=60)
    assert r.returncode == 0, r.stderr
    assert r.stdout.splitlines()[-1] == f"1 runs into {(tmp_path / 'rel' / 'sweep').resolve()}", r.stdout
