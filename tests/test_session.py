"""rollwalk.Session: the runner's tick, stepped by the caller."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rollwalk import Command, Session
from rollwalk.errors import ConfigError
from rollwalk.loop import ClosedLoop
from rollwalk.scenarios import get_scenario

TIMING = ("estimator_us", "planner_us", "wbc_us", "sim_us")


def test_a_session_driven_by_the_supervisor_writes_the_runners_log_bitwise():
    config = get_scenario("rolling").defaults()
    config.duration_s = 0.8  # through the command step at 0.5 s
    loop = ClosedLoop(config)
    try:
        expected = loop.run()
    finally:
        loop.close()
    with Session(config) as session:
        obs = session.reset()
        steps = 0
        while not obs.done:
            obs = session.step()
            steps += 1
        log = session.log
        assert steps == expected.size == log.size
        for name in log.names:
            if name not in TIMING:
                np.testing.assert_array_equal(log[name], expected[name], err_msg=name)
        assert obs.command == Command(*expected["command"][-1]) and 0.5 < obs.command.vx < 1.0  # the ramp
        assert obs.mode == "ROLL"
        assert obs.time_s == pytest.approx(0.799) and session.truncated and not obs.fall_reason


def test_an_override_command_is_what_the_planner_tracks():
    with Session("stand", duration_s=1.0) as session:
        session.reset()
        for _ in range(300):
            obs = session.step(Command(vx=0.4, yaw_rate=0.2))
        assert obs.command == Command(0.4, 0.0, 0.2)
        np.testing.assert_array_equal(session.log["command"][-1], [0.4, 0.0, 0.2])  # [v_x*, v_y*, ω*]
        assert obs.com_velocity_world[0] > 0.05  # stand's own supervisor commands 0 m/s
        obs = session.step()  # None: the supervisor's command again
        assert obs.command == Command(0.0, 0.0)


def test_reset_with_a_seed_reproduces_the_trajectory():
    def trajectory(session, seed):
        session.reset(seed=seed)
        return np.array([session.step([0.3, 0.0]).q for _ in range(150)])

    with Session("stand", duration_s=1.0, record=False) as session:
        a, b, c = trajectory(session, 3), trajectory(session, 3), trajectory(session, 4)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)  # another seed: other sensor noise


def test_a_push_moves_the_robot():
    with Session("stand", duration_s=1.0, record=False) as session:
        session.reset()
        for _ in range(50):
            session.step()
        session.push(force_world=(80.0, 0.0, 0.0), duration_s=0.1)
        for _ in range(100):
            obs = session.step()
        assert obs.com_velocity_world[0] > 0.05
        with pytest.raises(ConfigError, match="force_world"):
            session.push(force_world=(math.nan, 0.0, 0.0))
        with pytest.raises(ConfigError, match="unknown robot body"):
            session.push(force_world=(1.0, 0.0, 0.0), body="no_such_link")


@pytest.mark.parametrize(
    "command, message",
    [
        ([math.nan, 0.0], "finite"),
        ([0.1, 0.2, 0.3, 0.4], "shape"),
        ([[0.1, 0.2]], "shape"),
        ("fast", "a command is"),
        ([9.0, 0.0], "≤ 6"),
        ([0.0, 0.0, 1e9], "yaw_rate"),
    ],
)
def test_a_bad_command_is_a_config_error_and_changes_nothing(command, message):
    with Session("stand", duration_s=1.0, record=False) as session:
        session.reset()
        session.step()
        with pytest.raises(ConfigError, match=message):
            session.step(command)
        obs = session.step()
        assert np.isfinite(obs.tau).all() and obs.time_s == pytest.approx(0.001)


def test_bad_construction_and_use_are_config_errors():
    with pytest.raises(ConfigError, match="unknown scenario"):
        Session("no-such-scenario")
    with pytest.raises(ConfigError, match="unknown config key"):
        Session("stand", overrides={"wbc.no_such_key": 1})
    with pytest.raises(ConfigError):
        Session("stand", sim="gazebo")
    session = Session("stand", duration_s=1.0)
    with pytest.raises(ConfigError, match="reset"):
        session.step()
    with pytest.raises(ConfigError, match="seed"):
        session.reset(seed=1.5)
    session.close()


def test_a_hybrid_step_swings_the_chosen_wheel_then_rolls_on():
    with Session("hybrid-obstacle", duration_s=3.0, record=False) as session:
        session.reset()
        for _ in range(200):
            session.step([0.3, 0.0])
        assert session.hybrid_step("left")
        assert not session.hybrid_step("right")  # already shifting: refused
        phases = []
        for _ in range(1400):
            obs = session.step([0.3, 0.0])
            phases.append(obs.phase)
            assert not obs.done, obs.fall_reason or obs.error
        assert "RS" in phases and "LS" not in phases  # the left wheel swung, on the right one
        assert phases[-1] == "DS" and obs.mode == "ROLL"
        with pytest.raises(ConfigError, match="side"):
            session.hybrid_step("up")
