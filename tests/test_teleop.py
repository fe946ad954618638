"""rollwalk teleop: the key handling through a Session (no window), and no display → exit 2."""

from __future__ import annotations

import subprocess
import sys

import pytest

from rollwalk import Command, Session
from rollwalk import teleop as t


def test_keys_change_the_command_within_bounds():
    keys = t.TeleopKeys()
    for key in (t.KEY_UP, t.KEY_UP, t.KEY_UP, t.KEY_PAGE_UP, t.KEY_LEFT, 12345):
        keys.press(key)
    assert keys.command == Command(0.3, 0.05, 0.2)
    for _ in range(40):
        keys.press(t.KEY_DOWN)
        keys.press(t.KEY_PAGE_DOWN)
    assert keys.command.vx == -t.MAX_FORWARD and keys.command.vy == -t.MAX_LATERAL
    keys.press(t.KEY_6)
    assert keys.command == Command()
    keys.press(t.KEY_SPACE)
    assert keys.paused
    keys.press(t.KEY_7)  # no hybrid steps unless the scenario is set up for them
    assert keys._events == type(keys._events)()


def test_keys_drive_a_session_push_and_reset():
    keys = t.TeleopKeys()
    with Session("stand", duration_s=1.0, record=False) as session:
        session.reset()
        keys.press(t.KEY_UP)
        keys.press(t.KEY_UP)
        for _ in range(300):  # 0.3 s: the Cart-LIPM first rolls back (non-minimum phase)
            obs = session.step(keys.command)
        assert obs.command.vx == pytest.approx(0.2) and obs.com_velocity_world[0] > 0.02
        keys.press(t.KEY_8)
        assert keys.apply(session) == ["push"]
        keys.press(t.KEY_ENTER)
        assert keys.apply(session) == ["reset"]
        assert session.time_s == 0.0 and keys.command == Command()
        obs = session.step(keys.command)
        assert abs(obs.com_velocity_world[0]) < 0.02 and not obs.done


def test_overlay_shows_command_and_speed():
    keys = t.TeleopKeys(command=Command(0.5, 0.0, 0.2))
    labels, values = t.overlay(keys, (0.48, -0.01), "ROLL", "DS", "")
    assert "command" in labels and "+0.50, +0.00" in values and "+0.48, -0.01" in values


def test_teleop_without_a_display_exits_2_with_one_line():
    env = {"PATH": "/usr/bin:/bin", "PYTHONPATH": ":".join(sys.path)}
    done = subprocess.run(
        [sys.executable, "-m", "rollwalk.cli", "teleop"], capture_output=True, text=True, env=env, timeout=60
    )
    assert done.returncode == 2, done.stderr
    assert done.stderr.count("\n") == 1 and "display" in done.stderr
