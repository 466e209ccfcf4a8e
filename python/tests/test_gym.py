"""rlsysid.gym: the learned env passes Gymnasium's checker, scores transitions with the
core's v5 reward (which matches the rewards the real simulator recorded), and its
vectorised form agrees with the single env."""

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium", reason="rlsysid.gym needs gymnasium (scripts/setup.sh installs it into .venv-py)")
h5py = pytest.importorskip("h5py", reason="start states from HDF5 need h5py (scripts/setup.sh installs it into .venv-py)")
from gymnasium.utils.env_checker import check_env  # noqa: E402

import rlsysid  # noqa: E402
from rlsysid.gym import LearnedEnv, LearnedVecEnv, start_states  # noqa: E402
from conftest import DATA, MODELS  # noqa: E402

MODEL = MODELS / "hopper-mixed-rollout.safetensors"
HDF5 = DATA / "hopper-mixed-train-v2.hdf5"


def test_check_env_passes():
    env = LearnedEnv(MODEL, HDF5)
    check_env(env, skip_render_check=True)
    env2 = LearnedEnv(rlsysid.load(MODEL), MODELS / "hopper-test-episodes.safetensors", starts="any")
    check_env(env2, skip_render_check=True)


def test_spaces_and_reset_match_the_real_layout():
    env = LearnedEnv(MODEL, HDF5)
    assert env.observation_space.shape == (11,) and env.observation_space.dtype == np.float64
    assert env.action_space.shape == (3,) and env.action_space.dtype == np.float32
    assert env.spec_id == "Hopper-v5"
    obs, info = env.reset(seed=3)
    with h5py.File(HDF5, "r") as f:
        ends = f["terminals"][...] | f["timeouts"][...]
        first = np.concatenate([[0], np.nonzero(ends[:-1])[0] + 1])
        want = f["observations"][int(first[info["start_index"]])]
    # the file's observation is float32 of the same state: qpos[1:] ++ clip(qvel, ±10)
    np.testing.assert_allclose(obs, want, rtol=0, atol=1e-6)
    q, v = start_states(HDF5, "Hopper")
    assert len(q) == len(first) and (np.abs(q[:, 1] - 1.25) < 0.01).all()


def test_reward_is_the_core_task_on_the_model_transition():
    env = LearnedEnv(MODEL, HDF5)
    env.reset(seed=0)
    task = rlsysid.Task("Hopper")
    rng = np.random.default_rng(1)
    for _ in range(20):
        q0, v0 = env.state()
        a = rng.uniform(-1, 1, 3).astype(np.float32)
        obs, r, term, trunc, _ = env.step(a)
        q1, v1 = env.state()
        mq, mv = env.model.step(q0, v0, a)
        np.testing.assert_array_equal(q1, mq)
        rr, tt, oo = task.score(q0[None], q1[None], v1[None], a[None])
        assert r == rr[0] and term == tt[0]
        np.testing.assert_array_equal(obs, oo[0])
        if term:
            break


def test_task_matches_the_recorded_rewards():
    """The same definitions the Rust test checks on every row, here through Python."""
    task = rlsysid.Task("Hopper-v5")
    with h5py.File(HDF5, "r") as f:
        q = f["infos/qpos"][:5000].astype(np.float32)
        v = f["infos/qvel"][:5000].astype(np.float32)
        a = f["actions"][:5000]
        r = f["rewards"][:5000]
        ends = (f["terminals"][:5000] | f["timeouts"][:5000]).astype(bool)
    inside = ~ends[:-1]
    rr, tt, _ = task.score(q[:-1][inside], q[1:][inside], v[1:][inside], a[:-1][inside])
    # float32 states: rootx is up to ~10 m, its rounding over dt = 0.008 s gives ~1e-4
    np.testing.assert_allclose(rr, r[:-1][inside], rtol=0, atol=5e-4)
    assert not tt.any()


def test_unhealthy_state_terminates_and_time_limit_truncates():
    env = LearnedEnv(MODEL, HDF5, max_episode_steps=5)
    env.reset(seed=0)
    q, v = env.state()
    q = q.copy()
    q[1] = 0.3  # fallen: z below 0.7
    env.set_state(q, v)
    _, r, term, trunc, _ = env.step(np.zeros(3, np.float32))
    assert term and not trunc
    env.reset(seed=0)
    for k in range(5):
        _, _, term, trunc, _ = env.step(np.zeros(3, np.float32))
        if term:
            break
    assert term or trunc


def test_vector_env_agrees_with_single_envs():
    n = 16
    venv = LearnedVecEnv(MODEL, HDF5, n, max_episode_steps=1000)
    obs, _ = venv.reset(seed=5)
    assert obs.shape == (n, 11)
    q0, v0 = venv._stepper.state()
    singles = []
    for i in range(n):
        e = LearnedEnv(MODEL, (q0[i : i + 1], v0[i : i + 1]))
        e.reset(seed=0)
        singles.append(e)
    rng = np.random.default_rng(0)
    for t in range(10):
        a = rng.uniform(-1, 1, (n, 3)).astype(np.float32)
        obs, r, term, trunc, info = venv.step(a)
        for i, e in enumerate(singles):
            if e is None:
                continue
            o, ri, ti, _, _ = e.step(a[i])
            final = info["final_obs"][i] if term[i] else obs[i]
            np.testing.assert_allclose(final, o, rtol=1e-4, atol=1e-4)
            assert abs(ri - r[i]) < 1e-3 and ti == term[i]
            if ti:
                singles[i] = None
    assert obs.shape == (n, 11) and np.isfinite(obs).all()


def test_vector_env_autoresets():
    venv = LearnedVecEnv(MODEL, HDF5, 4, max_episode_steps=3)
    venv.reset(seed=1)
    for t in range(3):
        obs, r, term, trunc, info = venv.step(np.zeros((4, 3), np.float32))
    assert (term | trunc).all()
    assert info["_final_obs"].all()
    # the returned observations are new episodes' first ones: heights near the start's 1.25
    assert (np.abs(obs[:, 0] - 1.25) < 0.01).all()
