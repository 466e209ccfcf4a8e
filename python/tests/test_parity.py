"""The Python rollouts against the native ones: `rlsysid eval`'s per-episode numbers for
every shipped model (and the ensemble) on episode files, the native predictions of the
wasm/Node fixtures, and the open-loop, batched and one-step forms against the engine."""

import json

import numpy as np
import pytest

import rlsysid
from conftest import DATA, MODELS, ROOT, run_cli

HORIZONS = (50, 200)
SHIPPED = sorted(p for p in MODELS.glob("*.safetensors") if not p.name.endswith("-episodes.safetensors"))


@pytest.fixture(scope="session")
def episode_files(cli, tmp_path_factory):
    """An episode file per system: the shipped Hopper one, and two test episodes of the
    Walker2d and HalfCheetah files exported by the CLI."""
    d = tmp_path_factory.mktemp("episodes")
    files = {"Hopper": MODELS / "hopper-test-episodes.safetensors"}
    for env, name in (("Walker2d", "walker2d"), ("HalfCheetah", "halfcheetah")):
        out = d / f"{name}.safetensors"
        r = run_cli(cli, "export", "--data", str(DATA / f"{name}-test-v2.hdf5"), "--episodes", "first:2", "--out", str(out))
        assert r.returncode == 0, r.stderr
        files[env] = out
    return files


def test_every_shipped_model_is_found():
    names = {p.name for p in SHIPPED}
    assert "hopper-mixed-rollout.safetensors" in names and "hopper-mixed-ensemble.safetensors" in names
    assert len(SHIPPED) >= 10


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.stem)
def test_rollout_equals_rlsysid_eval(path, cli, episode_files, tmp_path):
    m = rlsysid.load(path)
    env = m.env
    eps_path = episode_files[env]
    out = tmp_path / "eval"
    r = run_cli(
        cli, "eval", "--model", str(path), "--label", "M", "--data", str(eps_path),
        "--horizons", ",".join(map(str, HORIZONS)), "--min-len", "2", "--out", str(out), "--no-progress",
    )
    assert r.returncode == 0, r.stderr
    report = json.loads((out / "eval.json").read_text())
    eps = rlsysid.load(eps_path)
    assert isinstance(eps, rlsysid.Episodes)
    checked = 0
    for entry in report["entries"]:
        if entry["model"] != "M":
            continue
        for i, want in enumerate(entry["per_episode"]):
            assert want["episode"] == eps.names[i]
            got = m.rollout_episode(eps, i, entry["horizon"])
            if isinstance(m, rlsysid.Ensemble):
                got = got.mean
            assert abs(got.rmse - want["rmse"]) <= 1e-6
            assert abs(got.mean_rollout_reward - want["mean_rollout_reward"]) <= 1e-6
            assert abs(got.mean_sparse_similarity - want["mean_sparse_similarity"]) <= 1e-6
            np.testing.assert_allclose(got.rmse_per_var, want["rmse_per_var"], rtol=0, atol=1e-6)
            assert len(got.resets) == want["rollouts"]
            checked += 1
    assert checked == len(HORIZONS) * len(eps)


def test_rollouts_equal_the_native_fixture_predictions():
    """The predictions the wasm and Node tests compare with (tests/fixtures, written natively)."""
    fx = ROOT / "tests" / "fixtures"
    model = rlsysid.load(fx / "fixture-model.safetensors")
    eps = rlsysid.load(fx / "fixture-episodes.safetensors")
    expected = json.loads((fx / "fixture-expected.json").read_text())
    assert len(expected) == 4
    for e in expected:
        r = model.rollout_episode(eps, e["episode"], e["horizon"])
        q = r.qpos.reshape(-1)
        assert q.shape == (len(e["qpos"]),)
        np.testing.assert_allclose(q, np.asarray(e["qpos"], dtype=np.float32), rtol=0, atol=1e-6)
        assert abs(r.rmse - e["rmse"]) <= 1e-6
        assert r.resets[1] == e["horizon"]
        assert json.loads(r.to_json())["resets"] == r.resets


@pytest.mark.parametrize("name", ["hopper-mixed-rollout", "hopper-sac"])
def test_open_loop_rollout_is_the_engine_bit_for_bit(name):
    """From an episode's first state under its actions, the open-loop rollout is the engine's
    one-segment rollout (h = T - 1) of that episode, bit for bit."""
    m = rlsysid.load(MODELS / f"{name}.safetensors")
    eps = rlsysid.load(MODELS / "hopper-test-episodes.safetensors")
    q, v, a = eps.episode(0)
    t = len(q)
    engine = m.rollout_episode(eps, 0, t - 1)
    qp, qv = m.rollout(q[0], v[0], a[: t - 1])
    assert qp.shape == (t, m.nq) and qv.shape == (t, m.nv)
    np.testing.assert_array_equal(qp, engine.qpos)
    np.testing.assert_array_equal(qv, engine.qvel)
    # not the truth: the model really predicted
    assert np.abs(qp[1:] - q[1:]).max() > 1e-3


def test_batched_rollout_and_step():
    m = rlsysid.load(MODELS / "hopper-mixed-rollout.safetensors")
    assert m.window == 1 and m.env == "Hopper"
    eps = rlsysid.load(MODELS / "hopper-test-episodes.safetensors")
    q, v, a = eps.episode(0)
    n, h = 8, 30
    starts = np.arange(n) * 50
    q0, v0 = q[starts], v[starts]
    acts = np.stack([a[s : s + h] for s in starts])
    bq, bv = m.rollout(q0, v0, acts)
    assert bq.shape == (n, h + 1, 6) and bv.shape == (n, h + 1, 6)
    for i in range(n):
        sq, sv = m.rollout(q0[i], v0[i], acts[i])
        np.testing.assert_allclose(bq[i], sq, rtol=1e-5, atol=1e-5)
        np.testing.assert_allclose(bv[i], sv, rtol=1e-5, atol=1e-5)
    # a step from N states is the model's own state after one step: the rollout's
    # velocities (never hedged) and, where the model has no hedge, its positions
    q1, v1 = m.step(q0, v0, acts[:, 0])
    assert q1.shape == (n, 6) and v1.shape == (n, 6)
    np.testing.assert_allclose(v1, bv[:, 1], rtol=1e-6, atol=1e-6)
    assert m.has_hedge
    assert np.abs(q1 - bq[:, 1]).max() > 0  # the hedge changes what the rollout reports
    plain = rlsysid.load(MODELS / "hopper-rollout.safetensors")
    if not plain.has_hedge:
        pq, _ = plain.rollout(q0, v0, acts[:, :1])
        np.testing.assert_allclose(plain.step(q0, v0, acts[:, 0])[0], pq[:, 1], rtol=1e-6, atol=1e-6)
    one_q, one_v = m.step(q0[0], v0[0], acts[0, 0])
    assert one_q.shape == (6,)
    np.testing.assert_allclose(one_q, q1[0], rtol=1e-6, atol=1e-6)
    # lists and float64 convert
    lq, _ = m.step(q0[0].tolist(), v0[0].astype(np.float64), list(acts[0, 0]))
    np.testing.assert_array_equal(lq, one_q)
    # a window-10 model cannot step from a state
    sac = rlsysid.load(MODELS / "hopper-sac.safetensors")
    with pytest.raises(rlsysid.FormatError, match="window is 10"):
        sac.step(q0, v0, acts[:, 0])


def test_ensemble_members_and_band():
    ens = rlsysid.load(MODELS / "hopper-mixed-ensemble.safetensors")
    assert isinstance(ens, rlsysid.Ensemble)
    assert len(ens) == 5 and len(ens.members) == 5
    # the scale the file's header holds, read without rlsysid (8-byte length, JSON header)
    raw = (MODELS / "hopper-mixed-ensemble.safetensors").read_bytes()
    n = int.from_bytes(raw[:8], "little")
    want = json.loads(json.loads(raw[8 : 8 + n])["__metadata__"]["rlsysid"])["spread_scale"]
    assert want > 1.0 and abs(ens.spread_scale - want) < 1e-6
    eps = rlsysid.load(MODELS / "hopper-test-episodes.safetensors")
    r = ens.rollout_episode(eps, 0, 50)
    members = np.stack([mr.qpos for mr in r.members])
    np.testing.assert_allclose(r.mean.qpos, members.astype(np.float64).mean(0), rtol=0, atol=1e-5)
    np.testing.assert_allclose(r.spread, members.astype(np.float64).std(0) * r.spread_scale, rtol=1e-4, atol=1e-5)
    assert r.spread[1:].max() > 0
    # each member's rollout is that member alone
    m0 = ens.members[0].rollout_episode(eps, 0, 50)
    np.testing.assert_array_equal(m0.qpos, r.members[0].qpos)
