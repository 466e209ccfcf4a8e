"""A short stable-baselines3 run inside the learned env (a few hundred steps): the env is
usable as SB3 expects (its own env checker, a vectorised wrapper, learn and predict).

Skipped, with the reason, where stable-baselines3 is not importable: it needs torch, which
is too large for the test command's own venv; scripts/test.sh runs this file with the
PyTorch venv (.venv-torch, lab/pytorch/setup.sh) where there is one."""

import numpy as np
import pytest

sb3 = pytest.importorskip(
    "stable_baselines3",
    reason="stable-baselines3 is not importable here (it needs torch: bash lab/pytorch/setup.sh makes .venv-torch)",
)

from conftest import DATA, MODELS  # noqa: E402


def test_sb3_ppo_learns_a_few_hundred_steps_in_the_learned_env():
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_checker import check_env

    from rlsysid.gym import LearnedEnv

    torch.set_num_threads(1)
    env = LearnedEnv(MODELS / "hopper-mixed-rollout.safetensors", DATA / "hopper-mixed-train-v2.hdf5")
    check_env(env, warn=True)
    model = PPO("MlpPolicy", env, n_steps=128, batch_size=64, n_epochs=2, seed=0, device="cpu", verbose=0)
    model.learn(total_timesteps=384)
    assert model.num_timesteps >= 384
    obs, _ = env.reset(seed=0)
    total, steps = 0.0, 0
    for _ in range(200):
        action, _ = model.predict(obs, deterministic=True)
        assert env.action_space.contains(action.astype(np.float32))
        obs, r, term, trunc, _ = env.step(action)
        total += r
        steps += 1
        if term or trunc:
            break
    assert np.isfinite(total) and steps >= 1
