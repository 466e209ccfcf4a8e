"""One ModelStepper shared by threads: concurrent steps run one after another, each on the
state the previous one left, as if one thread had made them all."""

import threading

import numpy as np
import pytest

import rlsysid
from conftest import MODELS

MODEL = MODELS / "hopper-mixed-rollout.safetensors"


@pytest.mark.parametrize("n", [1, 256])  # below and above the batch that releases the GIL
def test_four_threads_stepping_one_stepper_serialise(n):
    m = rlsysid.load(MODEL)
    q = np.tile(np.array([0, 1.25, 0, 0, 0, 0], np.float32), (n, 1))
    v = np.zeros((n, 6), np.float32)
    a = np.full((n, 3), 0.1, np.float32)  # the same action every step: the order of the steps cannot matter
    threads, steps = 4, 25
    shared = rlsysid.ModelStepper(m, n)
    shared.set_state(q, v)
    errors, start = [], threading.Barrier(threads)

    def work():
        try:
            start.wait()
            for _ in range(steps):
                shared.step(a)
                shared.state()
        except Exception as e:  # noqa: BLE001 - the test reports whatever a thread raised
            errors.append(e)

    ts = [threading.Thread(target=work) for _ in range(threads)]
    for t in ts:
        t.start()
    for t in ts:
        t.join()
    assert not errors, errors
    alone = rlsysid.ModelStepper(m, n)
    alone.set_state(q, v)
    for _ in range(threads * steps):
        alone.step(a)
    for got, want in zip(shared.state(), alone.state()):
        np.testing.assert_array_equal(got, want)
