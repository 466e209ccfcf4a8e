#!/usr/bin/env python3
"""Sweeps of seeds x systems x learners on Ray: one Ray task per `rlsysid train` run.

The trainer stays a single-run command line; this script only schedules it. A sweep file
(TOML, see `quick.toml`) names the systems with their training and test files, the
learners, the seeds, the preset and any extra flags. Every combination becomes one Ray
task that, in its own run folder `OUT/<system>/<learner>-s<seed>/`:

1. trains (`rlsysid train L --seed S --threads 1 ...`), or, when the folder already
   holds a checkpoint, continues with `rlsysid train --resume DIR` -- so a task that Ray
   retries after its worker or node died loses only the work since the run's last
   checkpoint (`--checkpoint-every`), and a run is never started twice from scratch;
2. evaluates the model on the system's test files (`rlsysid eval`, into `DIR/eval/`).

A run whose `DIR/eval/eval.json` exists is complete and is not run again, so running the
same sweep twice is free, and a sweep cut short continues where it stopped. Each attempt
of a task is one line in `DIR/attempts.jsonl` (how it started: fresh, from a checkpoint, or
with a trained model), so that a retry can be seen and checked.

A run folder belongs to whoever holds its lock (`DIR/lock`, the `flock` that `rlsysid train`
holds for its whole life): the task takes that lock, without waiting, before it looks at,
empties or writes anything in the folder, and releases it just before the trainer takes it.
A folder another process holds -- a trainer of a second sweep pointed at the same output,
even before its first checkpoint -- is refused: that run is reported failed with the
holder's PID, and the other process's run goes on intact.

The trainer is started with the kernel's parent-death signal set, so that when Ray's
worker process dies (killed, out of memory, its node lost) the training process dies with
it instead of going on as an orphan that holds the run folder's lock.

At the end `rlsysid report` turns the run folders into one table and plot per system
(mean +- std and min / max over seeds of RMSE and skill per h and learner, with hold and
constvel): `OUT/report/`.

    # on this machine: a local Ray instance with its CPUs (one run per CPU); --out is
    # relative to the current directory, the sweep file's paths to the repository
    .venv-py/bin/python scripts/sweep/sweep.py scripts/sweep/quick.toml
    # on a cluster: the same command on a node of it, with the run folders on storage
    # every node mounts at the same path (docs/scaling.md)
    python scripts/sweep/sweep.py scripts/sweep/quick.toml --address auto --out /shared/sweeps/q

Exit status: 0 when every run is complete, 1 when a run failed (its error is printed; the
other runs still finish), 2 for a bad sweep file or command line (one line, nothing
written).
"""

from __future__ import annotations

import argparse
import contextlib
import ctypes
import errno
import fcntl
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
LEARNERS = ("sac", "sl", "rollout")
PRESETS = ("quick", "paper")
# flags the sweep sets for every run itself: given in a sweep file they would fight it
RESERVED = {"--algo", "--seed", "--data", "--eval-data", "--out", "--resume", "--threads",
            "--no-progress", "--preset", "--force-threads"}
TOP_KEYS = {"out", "preset", "seeds", "learners", "horizons", "min_len", "flags",
            "learner_flags", "systems", "retries"}
SYSTEM_KEYS = {"train", "test", "flags"}
# a sweep file is a few lines; anything larger is not one
MAX_SWEEP_BYTES = 1 << 20
MAX_RUNS = 10_000


class SweepError(Exception):
    """A bad sweep file or command line: one line for the user, exit status 2."""


class RunInUse(RuntimeError):
    """A run folder another process holds (its `lock`): the run is refused, the folder untouched."""


@dataclass(frozen=True)
class RunSpec:
    """One `rlsysid train` run of the sweep, with everything its task needs."""

    system: str
    learner: str
    seed: int
    train: tuple[str, ...]
    test: tuple[str, ...]
    flags: tuple[str, ...]
    preset: str
    horizons: str
    min_len: int

    @property
    def name(self) -> str:
        return f"{self.system}/{self.learner}-s{self.seed}"


@dataclass
class Sweep:
    out: Path
    runs: list[RunSpec] = field(default_factory=list)
    retries: int = 3


def _strings(value, where: str) -> list[str]:
    if isinstance(value, str):
        value = [value]
    if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
        raise SweepError(f"{where} must be a string or a list of strings")
    return value


def _flags(value, where: str) -> list[str]:
    flags = _strings(value, where)
    for f in flags:
        name = f.split("=", 1)[0]
        if name in RESERVED:
            raise SweepError(f"{where}: {name} is set by the sweep for every run; remove it")
    return flags


def _file(path: str, base: Path, where: str) -> str:
    p = Path(path)
    if not p.is_absolute():
        p = base / p
    if not p.is_file():
        raise SweepError(f"{where}: {path} is not a file")
    return str(p.resolve())


def load_sweep(path: Path, out: Path | None = None) -> Sweep:
    """Reads and checks a sweep file; every problem is one line naming the key.

    `out` (the command line's --out) is relative to the current directory, as any path
    on a command line; the file's own paths, its `out` among them, to the repository."""
    try:
        raw = path.read_bytes()
    except OSError as e:
        raise SweepError(f"{path}: cannot read the sweep file ({e.strerror})") from None
    if len(raw) > MAX_SWEEP_BYTES:
        raise SweepError(f"{path}: {len(raw)} bytes is too large for a sweep file")
    try:
        doc = tomllib.loads(raw.decode("utf-8"))
    except (UnicodeDecodeError, tomllib.TOMLDecodeError) as e:
        raise SweepError(f"{path}: not a TOML sweep file ({e})") from None
    unknown = sorted(set(doc) - TOP_KEYS)
    if unknown:
        raise SweepError(f"{path}: unknown key {unknown[0]!r} (known: {', '.join(sorted(TOP_KEYS))})")
    # paths in the file are relative to the repository root (where data/ is)
    base = REPO
    if out is None:
        if not isinstance(doc.get("out"), str):
            raise SweepError(f"{path}: `out` (the sweep's folder) must be a string, or give --out")
        out = base / doc["out"]
    out = Path.cwd() / out
    preset = doc.get("preset", "quick")
    if preset not in PRESETS:
        raise SweepError(f"{path}: preset {preset!r} is not one of {', '.join(PRESETS)}")
    seeds = doc.get("seeds", [0])
    if (not isinstance(seeds, list) or not seeds
            or not all(isinstance(s, int) and not isinstance(s, bool) and 0 <= s < 2**63 for s in seeds)):
        raise SweepError(f"{path}: seeds must be a non-empty list of integers >= 0")
    if len(set(seeds)) != len(seeds):
        raise SweepError(f"{path}: seeds repeat a seed ({seeds})")
    learners = _strings(doc.get("learners", ["rollout"]), f"{path}: learners")
    for l in learners:
        if l not in LEARNERS:
            raise SweepError(f"{path}: learner {l!r} is not one of {', '.join(LEARNERS)}")
    if len(set(learners)) != len(learners):
        raise SweepError(f"{path}: learners repeat a learner")
    horizons = doc.get("horizons", [10, 50, 100, 200, 500])
    if (not isinstance(horizons, list) or not horizons
            or not all(isinstance(h, int) and not isinstance(h, bool) and 1 <= h <= 100_000 for h in horizons)):
        raise SweepError(f"{path}: horizons must be a non-empty list of integers in 1..100000")
    min_len = doc.get("min_len", 100)
    if not isinstance(min_len, int) or isinstance(min_len, bool) or min_len < 2:
        raise SweepError(f"{path}: min_len must be an integer >= 2")
    retries = doc.get("retries", 3)
    if not isinstance(retries, int) or isinstance(retries, bool) or not 0 <= retries <= 100:
        raise SweepError(f"{path}: retries must be an integer in 0..100")
    common = _flags(doc.get("flags", []), f"{path}: flags")
    per_learner = doc.get("learner_flags", {})
    if not isinstance(per_learner, dict):
        raise SweepError(f"{path}: learner_flags must be a table of learner = [flags]")
    for l in per_learner:
        if l not in LEARNERS:
            raise SweepError(f"{path}: learner_flags.{l}: not a learner ({', '.join(LEARNERS)})")
    systems = doc.get("systems")
    if not isinstance(systems, dict) or not systems:
        raise SweepError(f"{path}: [systems.NAME] tables with train = [...] and test = [...] are required")
    sweep = Sweep(out=out.resolve(), retries=retries)
    systems_checked = []
    for name, sys_doc in systems.items():
        where = f"{path}: systems.{name}"
        if not name.replace("-", "").replace("_", "").isalnum():
            raise SweepError(f"{where}: a system's name must be letters, digits, - and _ (it names a folder)")
        if not isinstance(sys_doc, dict):
            raise SweepError(f"{where} must be a table")
        unknown = sorted(set(sys_doc) - SYSTEM_KEYS)
        if unknown:
            raise SweepError(f"{where}: unknown key {unknown[0]!r} (known: {', '.join(sorted(SYSTEM_KEYS))})")
        if "train" not in sys_doc or "test" not in sys_doc:
            raise SweepError(f"{where}: needs train = [...] and test = [...]")
        train = tuple(_file(p, base, f"{where}.train") for p in _strings(sys_doc["train"], f"{where}.train"))
        test = tuple(_file(p, base, f"{where}.test") for p in _strings(sys_doc["test"], f"{where}.test"))
        if not train or not test:
            raise SweepError(f"{where}: train and test need at least one file each")
        systems_checked.append((name, train, test, _flags(sys_doc.get("flags", []), f"{where}.flags")))
    # seeds outer: a sweep cut short (or still running) has whole tables over its first
    # seeds, not every seed of the first system only
    for seed in seeds:
        for name, train, test, sys_flags in systems_checked:
            for learner in learners:
                lflags = _flags(per_learner.get(learner, []), f"{path}: learner_flags.{learner}")
                sweep.runs.append(RunSpec(
                    system=name, learner=learner, seed=seed, train=train, test=test,
                    flags=tuple(common + lflags + sys_flags), preset=preset,
                    horizons=",".join(str(h) for h in horizons), min_len=min_len))
    if len(sweep.runs) > MAX_RUNS:
        raise SweepError(f"{path}: {len(sweep.runs)} runs is more than {MAX_RUNS}")
    return sweep


def _die_with_parent() -> None:
    """In the child, before exec: SIGKILL when the parent (Ray's worker) dies."""
    PR_SET_PDEATHSIG = 1
    libc = ctypes.CDLL("libc.so.6", use_errno=True)
    libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    # the worker may already be gone between fork and prctl
    if os.getppid() == 1:
        os._exit(1)


def _run(cmd: list[str], log: Path) -> None:
    with open(log, "ab") as f:
        f.write(("$ " + " ".join(cmd) + "\n").encode())
        f.flush()
        p = subprocess.run(cmd, stdout=f, stderr=subprocess.STDOUT,
                           preexec_fn=_die_with_parent if sys.platform == "linux" else None)
    if p.returncode != 0:
        tail = log.read_text(errors="replace").strip().splitlines()[-1:] or ["(no output)"]
        raise RuntimeError(f"{cmd[1]} exited with {p.returncode}: {tail[0]}")


def _completed_iterations(run_dir: Path) -> int:
    """Lines of metrics.jsonl: how far the run got before this attempt (for the log)."""
    try:
        with open(run_dir / "metrics.jsonl", "rb") as f:
            return sum(1 for _ in f)
    except OSError:
        return 0


LOCK_FILE = "lock"


@contextlib.contextmanager
def holding(d: Path):
    """Holds run folder `d` while the body runs, by the lock `rlsysid train` holds it with
    for its whole life: an exclusive `flock` of `d/lock`, taken without waiting (Rust's
    `File::try_lock`). A folder another process holds -- a trainer of another sweep over
    the same output before its first checkpoint -- raises RunInUse and is never emptied
    or written. The lock file itself is never removed: a process that opened it before
    a removal would lock a file nobody else sees."""
    lock = d / LOCK_FILE
    try:
        fd = os.open(lock, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_NONBLOCK, 0o644)
    except OSError as e:  # a symlink, FIFO or folder put there is not a lock
        raise RunInUse(f"{d}: cannot open its lock {lock} ({e.strerror}); the run is left as it is") from None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as e:
            if e.errno not in (errno.EWOULDBLOCK, errno.EAGAIN):
                raise
            pid = os.pread(fd, 32, 0).decode(errors="replace").strip() or "unknown"
            raise RunInUse(f"{d} is in use by another process (PID {pid}): this run is not started "
                           "and its folder not touched; run the sweep again when that process is done") from None
        yield
    finally:
        os.close(fd)


def _empty(d: Path) -> None:
    """Removes everything in `d` but its lock (held by the caller)."""
    for p in d.iterdir():
        if p.name == LOCK_FILE:
            continue
        if p.is_dir() and not p.is_symlink():
            shutil.rmtree(p)
        else:
            p.unlink()


def _start(d: Path) -> str:
    """How the run in `d` goes on, with `d` prepared for it and the attempt logged; under
    `d`'s lock, which is released before the trainer takes it."""
    d.mkdir(parents=True, exist_ok=True)
    with holding(d):
        if (d / "model.safetensors").is_file():
            start = "trained"
        elif (d / "checkpoint.safetensors").is_file():
            start = "checkpoint"
        else:
            start = "fresh"
            # killed before its first checkpoint: nothing worth keeping, and a new run
            # refuses a folder that holds parts of another
            _empty(d)
        with open(d / "attempts.jsonl", "a") as f:
            f.write(json.dumps({"start": start, "pid": os.getpid(), "host": socket.gethostname(),
                                "metrics_lines": _completed_iterations(d), "time": time.time()}) + "\n")
    return start


def run_task(spec: RunSpec, root: str, binary: str) -> dict:
    """One run, start to finish or from its checkpoint; the body of a Ray task. A run
    folder another process holds is refused (RunInUse), not emptied: between this
    task's check and its trainer's start another process can still take it, and then the
    trainer refuses it the same way."""
    d = Path(root) / spec.system / f"{spec.learner}-s{spec.seed}"
    result = d / "eval" / "eval.json"
    if result.is_file():
        return {"run": spec.name, "status": "complete", "eval": str(result)}
    log = d.parent / f"{spec.learner}-s{spec.seed}.log"
    start = _start(d)
    t0 = time.time()
    if start == "checkpoint":
        _run([binary, "train", "--resume", str(d), "--threads", "1", "--no-progress"], log)
    elif start == "fresh":
        _run([binary, "train", spec.learner, "--preset", spec.preset, "--seed", str(spec.seed),
              "--data", *spec.train, "--eval-data", *spec.test, "--out", str(d),
              "--threads", "1", "--no-progress", *spec.flags], log)
    train_s = time.time() - t0
    # the eval's folder is its own: a killed eval is simply run again (eval clears it)
    _run([binary, "eval", "--model", str(d / "model.safetensors"), "--data", *spec.test,
          "--horizons", spec.horizons, "--min-len", str(spec.min_len), "--out", str(d / "eval"),
          "--no-progress"], log)
    return {"run": spec.name, "status": start, "eval": str(result), "seconds": round(train_s, 1)}


def _h50(eval_json: str) -> str:
    try:
        doc = json.loads(Path(eval_json).read_text())
        es = [e for e in doc["entries"] if e["horizon"] == 50] or doc["entries"][:1]
        e = es[0]
        skill = e.get("skill")
        return f"h = {e['horizon']} RMSE {e['rmse']['mean']:.4f}" + (f", skill {skill:.3f}" if skill is not None else "")
    except (OSError, KeyError, IndexError, ValueError):
        return "(no eval.json)"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter,
                                 epilog="Sweep file keys: see scripts/sweep/quick.toml.")
    ap.add_argument("sweep", type=Path, help="the sweep file (TOML)")
    ap.add_argument("--out", type=Path, help="the sweep's folder (default: the file's `out`)")
    ap.add_argument("--rlsysid", type=Path, default=REPO / "target" / "release" / "rlsysid",
                    help="the trainer binary, at this path on every node (default: target/release/rlsysid)")
    ap.add_argument("--address", help="a running Ray cluster (`auto`, or HOST:PORT); default: a local instance")
    ap.add_argument("--cpus", type=int, help="local instance: CPUs, one run each (default: all)")
    ap.add_argument("--dry-run", action="store_true", help="list the runs and exit")
    args = ap.parse_args(argv)
    try:
        sweep = load_sweep(args.sweep, args.out)
        binary = args.rlsysid.resolve()
        if not (binary.is_file() and os.access(binary, os.X_OK)):
            raise SweepError(f"--rlsysid {args.rlsysid}: no executable there (cargo build --release -p rlsysid)")
        if args.cpus is not None and not 1 <= args.cpus <= 4096:
            raise SweepError(f"--cpus {args.cpus}: must be in 1..4096")
        if args.address and args.cpus:
            raise SweepError("--cpus is for a local instance; a cluster given with --address has its own")
        if sweep.out.exists() and not sweep.out.is_dir():
            raise SweepError(f"--out {sweep.out}: exists and is not a folder")
    except SweepError as e:
        print(f"sweep: error: {e}", file=sys.stderr)
        return 2
    if args.dry_run:
        for r in sweep.runs:
            print(r.name, " ".join(r.flags))
        print(f"{len(sweep.runs)} runs into {sweep.out}")
        return 0

    import ray  # only here: --dry-run and the checks work without Ray installed

    sweep.out.mkdir(parents=True, exist_ok=True)
    if args.address:
        ray.init(address=args.address, log_to_driver=False)
    else:
        ray.init(num_cpus=args.cpus, include_dashboard=False, log_to_driver=False)
    # one CPU per run: the trainer runs on one thread (bit-reproducible for a given build)
    task = ray.remote(num_cpus=1, max_retries=sweep.retries, retry_exceptions=False)(run_task)
    t0 = time.time()
    pending = {task.remote(r, str(sweep.out), str(binary)): r for r in sweep.runs}
    total, done, failed = len(pending), 0, []
    print(f"sweep: {total} runs on {int(ray.cluster_resources().get('CPU', 0))} CPUs into {sweep.out}", flush=True)
    while pending:
        ready, _ = ray.wait(list(pending), num_returns=1)
        spec = pending.pop(ready[0])
        done += 1
        try:
            res = ray.get(ready[0])
            line = f"{res['status']}, {_h50(res['eval'])}"
        except Exception as e:  # a run's failure is reported; the others go on
            msg = str(e).strip().splitlines()
            failed.append(spec.name)
            line = f"FAILED: {msg[-1] if msg else type(e).__name__}"
        print(f"[{done}/{total} {time.time() - t0:7.0f} s] {spec.name}: {line}", flush=True)
    ray.shutdown()
    if failed:
        print(f"sweep: {len(failed)} of {total} runs failed: {', '.join(failed)} (logs beside their folders)", file=sys.stderr)
    report = sweep.out / "report"
    cmd = [str(binary), "report", "--out", str(report), str(sweep.out)]
    p = subprocess.run(cmd)
    if p.returncode != 0:
        print(f"sweep: rlsysid report failed ({p.returncode})", file=sys.stderr)
        return 1
    print(f"sweep: {total - len(failed)} of {total} runs complete in {time.time() - t0:.0f} s; tables and plots in {report}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
