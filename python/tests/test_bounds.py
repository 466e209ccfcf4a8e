"""Sizes and values beyond the package's bounds raise exceptions naming them; none aborts
the interpreter, panics, or comes back as NaN."""

import subprocess
import sys
import textwrap

import numpy as np
import pytest

import rlsysid
from conftest import DATA, MODELS

MODEL = MODELS / "hopper-mixed-rollout.safetensors"
HDF5 = DATA / "hopper-mixed-train-v2.hdf5"


def test_huge_sizes_raise_memory_error_instead_of_aborting():
    """In a child with 3 GiB of address space, so that an allocation the bounds miss fails
    (and aborts the child, which the test sees) instead of being lent by the kernel."""
    script = textwrap.dedent(
        f"""
        import resource, numpy as np, rlsysid
        from rlsysid.gym import LearnedVecEnv
        resource.setrlimit(resource.RLIMIT_AS, (3 << 30, 3 << 30))
        m = rlsysid.load({str(MODEL)!r})
        q = np.zeros(6, np.float32)
        cases = {{
            "stepper 1e8": lambda: rlsysid.ModelStepper(m, 10**8),
            "stepper 2**63": lambda: rlsysid.ModelStepper(m, 2**63),
            "stepper 2**64-1": lambda: rlsysid.ModelStepper(m, 2**64 - 1),
            "vec env 1e9": lambda: LearnedVecEnv(m, (q[None], q[None]), 10**9),
            "rollout 1e9 broadcast actions": lambda: m.rollout(q, q, np.broadcast_to(np.zeros(3, np.float32), (10**9, 3))),
            "rollout 1e8 starts": lambda: m.rollout(np.broadcast_to(q, (10**8, 6)), np.broadcast_to(q, (10**8, 6)),
                                                    np.broadcast_to(np.zeros(3, np.float32), (10**8, 1, 3))),
            "step 1e9 broadcast": lambda: m.step(np.broadcast_to(q, (10**9, 6)), np.broadcast_to(q, (10**9, 6)),
                                                 np.broadcast_to(np.zeros(3, np.float32), (10**9, 3))),
            "score 1e9 broadcast": lambda: rlsysid.Task("Hopper").score(*[np.broadcast_to(q, (10**9, 6))] * 3,
                                                                        np.broadcast_to(np.zeros(3), (10**9, 3))),
        }}
        for name, f in cases.items():
            try:
                f()
                print(name, "accepted")
            except MemoryError as e:
                assert "bytes" in str(e) and "\\n" not in str(e), e
                print(name, "MemoryError", e)
        """
    )
    r = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr
    lines = r.stdout.splitlines()
    assert len(lines) == 8 and all(" MemoryError " in l for l in lines), r.stdout
    assert "ModelStepper" not in r.stderr and "PanicException" not in r.stdout + r.stderr


def test_the_memory_error_names_the_bytes_and_sizes_within_it_work():
    m = rlsysid.load(MODEL)
    with pytest.raises(MemoryError, match=r"the states \[100000000, 12\] needs 4800000000 bytes"):
        rlsysid.ModelStepper(m, 10**8)
    s = rlsysid.ModelStepper(m, 4096)
    assert s.n == 4096
    assert rlsysid.MAX_CALL_BYTES == 1 << 30 and rlsysid.MAX_ABS_VALUE == 1e6


def test_integer_arguments_must_be_integers():
    m = rlsysid.load(MODEL)
    with pytest.raises(TypeError):
        rlsysid.ModelStepper(m, 2.7)
    with pytest.raises(OverflowError):
        rlsysid.ModelStepper(m, -1)
    eps = rlsysid.load(MODELS / "hopper-test-episodes.safetensors")
    with pytest.raises(TypeError):
        m.rollout_episode(eps, 0.5, 50)
    # a horizon beyond any episode is one segment, not an overflow
    assert m.rollout_episode(eps, 0, 2**64 - 1).resets == [0]


Q = np.zeros(6, np.float32)
A = np.zeros(3, np.float32)


def _with(x, i, value):
    x = np.array(x, np.float32)
    x.flat[i] = value
    return x


@pytest.mark.parametrize(
    "call, message",
    [
        (lambda m: m.rollout(_with(Q, 2, 1e37), Q, np.zeros((5, 3))), r"qpos0\[2\] is 1e\+?37, beyond the ±1e\+?6"),
        (lambda m: m.rollout(Q, Q, _with(np.zeros((5, 3)), 7, -2e6)), r"actions\[2, 1\] is -2000000, beyond"),
        (lambda m: m.step(Q, _with(Q, 4, 3e38), A), r"qvel\[4\] is 3e\+?38"),
        (lambda m: m.step(_with(np.zeros((4, 6)), 13, 1e30), np.zeros((4, 6)), np.zeros((4, 3))), r"qpos\[2, 1\] is 1e\+?30"),
        (lambda m: m.step(Q, Q, _with(A, 0, np.inf)), r"non-finite value: action\[0\]"),
        (lambda m: rlsysid.ModelStepper(m, 2).step(_with(np.zeros((2, 3)), 5, 1e7)), r"actions\[1, 2\] is 1e\+?7"),
        (lambda m: rlsysid.ModelStepper(m, 1).set_state(Q, _with(Q, 1, 3e38), 0), r"qvel\[1\] is 3e\+?38"),
        (
            lambda m: rlsysid.Episodes.from_arrays("Hopper", [(_with(np.zeros((3, 6)), 8, 1e37), np.zeros((3, 6)), np.zeros((3, 3)))]),
            r"episode 0 qpos\[1, 2\] is 1e\+?37",
        ),
    ],
)
def test_huge_states_and_actions_are_refused_naming_argument_and_index(call, message):
    m = rlsysid.load(MODEL)
    with pytest.raises(rlsysid.FormatError, match=message) as e:
        call(m)
    assert "\n" not in str(e.value)


def test_the_bound_itself_is_accepted():
    m = rlsysid.load(MODEL)
    q1, v1 = m.step(_with(Q, 0, 1e6), _with(Q, 0, -1e6), A)
    assert q1.shape == (6,)


def test_learned_env_refuses_huge_set_state_and_start_states():
    gym = pytest.importorskip("gymnasium")  # noqa: F841
    from rlsysid.gym import LearnedEnv, start_states

    env = LearnedEnv(MODEL, HDF5)
    env.reset(seed=0)
    with pytest.raises(rlsysid.FormatError, match=r"qpos\[3\] is 3e\+?38"):
        env.set_state(_with(Q, 3, 3e38), Q)
    starts = np.zeros((4, 6), np.float32)
    starts[:, 1] = 1.25
    with pytest.raises(rlsysid.FormatError, match=r"start qvel\[2, 5\] is 1e\+?30"):
        start_states((starts, _with(np.zeros((4, 6)), 17, 1e30)), "Hopper")
    with pytest.raises(rlsysid.FormatError, match=r"non-finite value: start qpos\[0, 0\]"):
        LearnedEnv(MODEL, (_with(starts, 0, np.nan), starts))


def test_task_score_refuses_nan_positions():
    task = rlsysid.Task("Hopper")
    q = np.zeros((2, 6), np.float32)
    q[:, 1] = 1.25
    with pytest.raises(rlsysid.FormatError, match=r"non-finite value: qpos_after\[1, 0\]"):
        task.score(q, _with(q, 6, np.nan), np.zeros((2, 6)), np.zeros((2, 3)))
    with pytest.raises(rlsysid.FormatError, match=r"non-finite value: qpos_before\[0, 1\]"):
        task.score(_with(q, 1, np.nan), q, np.zeros((2, 6)), np.zeros((2, 3)))
    r, t, o = task.score(q, q, np.zeros((2, 6)), np.zeros((2, 3)))
    assert np.isfinite(r).all() and np.isfinite(o).all()
