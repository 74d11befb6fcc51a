"""Stable-Baselines3 as a user of the env: 4 envs in one process, an EvalCallback beside them, the env
unchanged and with the recovered reward (`irl.reward.WeightedReward`); and examples/sb3_ddpg.py."""

import subprocess
import sys
from functools import partial

import numpy as np
import pytest

from irl.reward import Reward
from irl.reward_features import PAPER_WEIGHTS
from sumo_net import ENV_ID
from tests.helpers import ROOT

sb3 = pytest.importorskip("stable_baselines3", reason="the sb3 extra is not installed")
from stable_baselines3.common.callbacks import EvalCallback  # noqa: E402
from stable_baselines3.common.env_util import make_vec_env  # noqa: E402

sys.path.insert(0, str(ROOT / "examples"))
from sb3_ddpg import rewarded_env  # noqa: E402


@pytest.fixture(autouse=True)
def sb3_logs_in_tmp_path(tmp_path, monkeypatch):
    """SB3's logger makes a folder in the system temp dir unless SB3_LOGDIR names one: keep it here."""
    monkeypatch.setenv("SB3_LOGDIR", str(tmp_path / "sb3_logs"))


pytestmark = pytest.mark.usefixtures("one_torch_thread")


def learn_briefly(env_id, out) -> tuple[np.ndarray, np.ndarray]:
    """DDPG for 200 steps on 4 envs, evaluated twice (1 episode) on an env of its own: the rewards the
    learner's replay buffer holds and the evaluation's returns."""
    envs = make_vec_env(env_id, n_envs=4, seed=0)
    eval_env = make_vec_env(env_id, n_envs=1, seed=100)
    callback = EvalCallback(eval_env, n_eval_episodes=1, eval_freq=25, log_path=str(out), verbose=0)
    model = sb3.DDPG("MlpPolicy", envs, learning_starts=100, seed=0, verbose=0)
    try:
        model.learn(total_timesteps=200, callback=callback)
    finally:
        envs.close()
        eval_env.close()
    buffer = model.replay_buffer
    assert buffer.pos == 50 and buffer.observations.shape[1:] == (4, 6)
    return buffer.rewards[: buffer.pos], np.load(out / "evaluations.npz")["results"]


def test_sb3_trains_on_the_env_unchanged(tmp_path):
    rewards, results = learn_briefly(ENV_ID, tmp_path)
    assert not rewards.any() and results.shape == (2, 1) and not results.any()


def test_sb3_trains_on_the_recovered_reward(tmp_path):
    reward = Reward(np.array(PAPER_WEIGHTS), "paper")
    rewards, results = learn_briefly(partial(rewarded_env, reward, 0.99), tmp_path)
    assert np.all(np.isfinite(rewards)) and np.ptp(rewards) > 0
    assert results.shape == (2, 1) and np.all(results != 0)


@pytest.mark.slow
def test_the_example_script_trains_and_saves(tmp_path):
    script = ROOT / "examples" / "sb3_ddpg.py"
    command = [sys.executable, str(script), "--steps", "400", "--out", str(tmp_path)]
    result = subprocess.run(command, env={"PYTHONPATH": str(ROOT)}, capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    for name in ("last.zip", "best_model.zip", "evaluations.npz"):
        assert (tmp_path / name).stat().st_size > 0
