"""rlsysid.gym's API is used as Gymnasium's: stepping before a reset, a seed that is not
one, and counts that are not integers are refused with a clear error, not run on
a zero state or rounded."""

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium", reason="rlsysid.gym needs gymnasium (scripts/setup.sh installs it into .venv-py)")
pytest.importorskip("h5py", reason="start states from HDF5 need h5py (scripts/setup.sh installs it into .venv-py)")

from rlsysid.gym import LearnedEnv, LearnedVecEnv  # noqa: E402
from conftest import DATA, MODELS  # noqa: E402

MODEL = MODELS / "hopper-mixed-rollout.safetensors"
HDF5 = DATA / "hopper-mixed-train-v2.hdf5"


def test_step_before_reset_is_refused():
    env = LearnedEnv(MODEL, HDF5)
    with pytest.raises(gym.error.ResetNeeded, match=r"call reset\(\) before step\(\)"):
        env.step(np.zeros(3, np.float32))
    env.reset(seed=0)
    env.step(np.zeros(3, np.float32))
    venv = LearnedVecEnv(MODEL, HDF5, 3)
    with pytest.raises(gym.error.ResetNeeded, match=r"call reset\(\) before step\(\)"):
        venv.step(np.zeros((3, 3), np.float32))
    venv.reset(seed=0)
    venv.step(np.zeros((3, 3), np.float32))


@pytest.mark.parametrize("seed", [[], "1", 2.5, -1, True, [1, 2]])
def test_bad_seeds_are_refused(seed):
    env = LearnedEnv(MODEL, HDF5)
    venv = LearnedVecEnv(MODEL, HDF5, 3)
    with pytest.raises((TypeError, ValueError), match="seed"):
        env.reset(seed=seed)
    with pytest.raises((TypeError, ValueError), match="seed"):
        venv.reset(seed=seed)


def test_good_seeds_are_taken():
    env = LearnedEnv(MODEL, HDF5)
    a = env.reset(seed=np.int64(4))[0]
    b = env.reset(seed=4)[0]
    np.testing.assert_array_equal(a, b)
    venv = LearnedVecEnv(MODEL, HDF5, 3)
    a = venv.reset(seed=[7, None, 9])[0]
    b = venv.reset(seed=7)[0]
    np.testing.assert_array_equal(a, b)
    venv.reset(seed=(1, 2, 3))


@pytest.mark.parametrize("n", [2.7, "2", True, 0, -3])
def test_num_envs_must_be_a_positive_integer(n):
    with pytest.raises((TypeError, ValueError), match="num_envs"):
        LearnedVecEnv(MODEL, HDF5, n)


def test_max_episode_steps_must_be_an_integer():
    with pytest.raises(TypeError, match="max_episode_steps"):
        LearnedEnv(MODEL, HDF5, max_episode_steps=2.7)
    with pytest.raises(ValueError, match="max_episode_steps"):
        LearnedVecEnv(MODEL, HDF5, 2, max_episode_steps=0)
    assert LearnedVecEnv(MODEL, HDF5, np.int32(2), max_episode_steps=None).num_envs == 2
