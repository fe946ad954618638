"""The Gymnasium environment rollwalk/WheeledBiped-v0 (skipped without gymnasium)."""

from __future__ import annotations

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")

import rollwalk.gym as rgym  # noqa: E402  (registers the id)
from rollwalk.errors import ConfigError  # noqa: E402


def make(**kwargs):
    return gym.make(rgym.ENV_ID, episode_duration_s=0.4, **kwargs)


def test_the_environment_passes_gymnasiums_checker():
    from gymnasium.utils.env_checker import check_env

    env = make(render_mode="rgb_array")
    try:
        check_env(env.unwrapped, skip_render_check=False)
    finally:
        env.close()


def test_the_same_seed_gives_the_same_trajectory_and_episodes_end_by_truncation():
    env = make()
    try:
        runs = []
        for seed in (5, 5, 6):
            obs, info = env.reset(seed=seed)
            rows, rewards = [obs], []
            truncated = terminated = False
            while not (truncated or terminated):
                obs, reward, terminated, truncated, info = env.step(np.array([0.3, 0.0, 0.0], np.float32))
                rows.append(obs)
                rewards.append(reward)
            runs.append((np.array(rows), np.array(rewards)))
            assert truncated and not terminated and len(rewards) == 20  # 0.4 s at 50 Hz
        np.testing.assert_array_equal(runs[0][0], runs[1][0])
        np.testing.assert_array_equal(runs[0][1], runs[1][1])
        assert not np.array_equal(runs[0][0], runs[2][0])
        layout = rgym.OBSERVATION_LAYOUT
        assert runs[0][0][-1, layout["last_action"]][0] == pytest.approx(0.3)
        assert np.all(runs[0][1] <= 1.0)
    finally:
        env.close()


def test_a_push_over_terminates_the_episode():
    env = make()
    try:
        env.reset(seed=0)
        env.unwrapped.session.push((0.0, 400.0, 0.0), duration_s=0.3)
        terminated = False
        for _ in range(100):
            _, _, terminated, truncated, info = env.step(np.zeros(3, np.float32))
            if terminated or truncated:
                break
        assert terminated and info["fall_reason"]
    finally:
        env.close()


def test_bad_settings_are_config_errors():
    with pytest.raises(ConfigError, match="agent_rate_hz"):
        rgym.WheeledBipedEnv(agent_rate_hz=300.0)
    with pytest.raises(ConfigError, match="render_mode"):
        rgym.WheeledBipedEnv(render_mode="human")
