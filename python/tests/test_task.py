"""Task: a system's facts (its widths, time step, observation size) come from the core,
and what is built on them (the learned env's spaces and start states) uses them."""

import numpy as np
import pytest

import rlsysid
from conftest import MODELS

FACTS = [
    # env, nq, nv, na, obs_dim, dt (Gymnasium v5)
    ("Hopper", 6, 6, 3, 11, 0.008),
    ("Walker2d", 9, 9, 6, 17, 0.008),
    ("HalfCheetah", 9, 9, 6, 17, 0.05),
]


@pytest.mark.parametrize("env, nq, nv, na, obs_dim, dt", FACTS)
def test_task_facts_are_the_systems(env, nq, nv, na, obs_dim, dt):
    t = rlsysid.Task(env)
    assert (t.nq, t.nv, t.na, t.obs_dim) == (nq, nv, na, obs_dim)
    assert t.obs_dim == t.nq - 1 + t.nv
    assert t.dt == pytest.approx(dt, abs=0)
    assert t.gym_id == f"{env}-v5"


@pytest.mark.parametrize("path", sorted(MODELS.glob("*-rollout.safetensors")), ids=lambda p: p.name)
def test_shipped_models_have_their_systems_widths(path):
    m = rlsysid.load(path)
    t = rlsysid.Task(m.env)
    assert (m.nq, m.nv, m.na) == (t.nq, t.nv, t.na)


def test_start_states_are_checked_against_nq_and_nv():
    gym = pytest.importorskip("rlsysid.gym", reason="rlsysid.gym needs gymnasium")
    q = np.zeros((4, 6), np.float32)
    q[:, 1] = 1.25
    got_q, got_v = gym.start_states((q, np.zeros((4, 6), np.float32)), "Hopper")
    assert got_q.shape == got_v.shape == (4, 6)
    with pytest.raises(rlsysid.FormatError, match=r"expected \(K, 6\) and \(K, 6\)"):
        gym.start_states((q, np.zeros((4, 5), np.float32)), "Hopper")
