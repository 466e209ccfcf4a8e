"""Policies and the model as a simulator from Python: every behaviour policy gives the numpy
runner's deterministic actions (the fixture the core's test also reads) to 1e-9, and
`simulate` steps as the stepper and the task say, an ensemble of the shipped members
reports their disagreement, bad inputs raise."""

import json
import os

import numpy as np
import pytest

import rlsysid

ROOT = os.path.join(os.path.dirname(__file__), "..", "..")


def data(*p):
    return os.path.join(ROOT, "data", *p)


def test_every_policy_acts_as_the_numpy_runner():
    with open(os.path.join(ROOT, "tests", "fixtures", "policy-actions.json")) as f:
        cases = json.load(f)["cases"]
    policies = {}
    worst = 0.0
    for c in cases:
        p = policies.setdefault(c["policy"], rlsysid.Policy.read(data("policies", c["policy"])))
        a = p.act(np.asarray(c["obs"], dtype=np.float64))
        worst = max(worst, float(np.max(np.abs(a - np.asarray(c["action"])))))
    assert worst < 1e-9
    p = policies["hopper-expert.safetensors"]
    assert (p.env, p.algo, p.level, p.obs_dim, p.act_dim) == ("Hopper", "ppo", "expert", 11, 3)


def test_simulate_steps_as_the_stepper_and_the_task():
    model = rlsysid.load(data("models", "hopper-mixed-rollout.safetensors"))
    eps = rlsysid.load(data("models", "hopper-mixed-test-episodes.safetensors"))
    q, v, _ = eps.episode(0)
    policy = rlsysid.Policy.read(data("policies", "hopper-medium.safetensors"))
    s = rlsysid.simulate(model, policy, q[0], v[0], max_steps=100)
    t = len(s["rewards"])
    assert s["qpos"].shape == (t + 1, 6) and s["actions"].shape == (t, 3) and len(s["disagreement"]) == 0
    assert s["terminated"] == (t < 100)
    task = rlsysid.Task("Hopper")
    qs, vs = q[0].copy(), v[0].copy()
    for k in range(t):
        obs = np.concatenate([qs[1:], np.clip(vs, -10, 10)]).astype(np.float64)
        a = policy.act(obs).astype(np.float32)
        assert np.array_equal(a, s["actions"][k])
        q1, v1 = model.step(qs, vs, a)
        r, _, _ = task.score(qs[None], q1[None], v1[None], a[None])
        assert r[0] == s["rewards"][k] and np.array_equal(q1, s["qpos"][k + 1])
        qs, vs = q1, v1
    assert s["return"] == pytest.approx(float(np.sum(s["rewards"])), abs=1e-9)
    ens = rlsysid.load(data("models", "hopper-mixed-ensemble.safetensors"))
    e = rlsysid.simulate(ens, policy, q[0], v[0], max_steps=50)
    assert len(e["disagreement"]) == len(e["rewards"]) and np.all(e["disagreement"] > 0)


def test_bad_simulations_raise():
    model = rlsysid.load(data("models", "hopper-mixed-rollout.safetensors"))
    cheetah = rlsysid.Policy.read(data("policies", "halfcheetah-medium.safetensors"))
    with pytest.raises(rlsysid.FormatError, match="HalfCheetah"):
        rlsysid.simulate(model, cheetah, np.zeros(6), np.zeros(6))
    hopper = rlsysid.Policy.read(data("policies", "hopper-medium.safetensors"))
    with pytest.raises(rlsysid.FormatError, match="expected"):
        rlsysid.simulate(model, hopper, np.zeros(5), np.zeros(6))
    with pytest.raises(rlsysid.FormatError):
        rlsysid.simulate("not a model", hopper, np.zeros(6), np.zeros(6))
    with pytest.raises(rlsysid.FormatError, match="observation"):
        hopper.act(np.zeros(10))
    with pytest.raises(rlsysid.FileError):
        rlsysid.Policy.read(data("policies", "missing.safetensors"))
    with pytest.raises(MemoryError):
        rlsysid.simulate(model, hopper, np.zeros(6), np.zeros(6), max_steps=2**62)


def test_the_shipped_offline_policies_are_sac_actors_of_their_systems():
    """data/policies/<env>-offline.safetensors (`rlsysid offline`'s, seed 0) read as the SB3
    SAC actor layout of their system, with the metadata of how they were made."""
    for env, name, dims in (("hopper", "Hopper", (11, 3)), ("walker2d", "Walker2d", (17, 6)),
                            ("halfcheetah", "HalfCheetah", (17, 6))):
        p = rlsysid.Policy.read(data("policies", f"{env}-offline.safetensors"))
        assert (p.env, p.algo, p.level, (p.obs_dim, p.act_dim)) == (name, "sac", "offline", dims)
        a = p.act(np.zeros(dims[0]))
        assert a.shape == (dims[1],) and np.all(np.abs(a) <= 1.0)
