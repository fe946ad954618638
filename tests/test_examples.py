"""The example scripts run and show what their docstrings say."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def run(name: str, *args: str) -> str:
    command = [sys.executable, str(EXAMPLES / name), *args]
    out = subprocess.run(command, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    return out.stdout


def test_cart_lipm_example_converges_to_the_command_after_a_backwards_wheel_motion():
    text = run("cart_lipm_lqr.py")
    speeds = [float(v) for v in re.findall(r"ẋ_c = +(-?[0-9.]+)", text)]
    offsets = [float(v) for v in re.findall(r"x_p − x_c = ([+-][0-9.]+)", text)]
    assert abs(speeds[-1] - 1.0) < 0.01
    assert min(offsets) < -0.05  # the wheel gets behind the CoM to accelerate it


def test_footstep_example_walks_sideways_at_the_commanded_velocity():
    text = run("footstep_mpc.py")
    supports = [float(v) for v in re.findall(r"at ([+-][0-9.]+) m", text)]
    # every two steps (one gait cycle, 2 × 0.35 s) the footholds advance by v* · 0.7 s = 0.14 m
    assert abs((supports[-1] - supports[-3]) - 0.14) < 0.01


def test_custom_scenario_example_registers_and_runs_a_scenario_through_the_cli():
    """The shuttle scenario (defined in the example file, not the package) runs through
    ``rollwalk.cli.main(["run", "shuttle", ...])`` and is judged by its own criteria."""
    text = run("custom_scenario.py")
    assert "shuttle: PASSED" in text, text
    figures = {k: float(v) for k, v in re.findall(r"(\w+) = (-?[0-9.]+)", text)}
    assert figures["max_forward_speed"] >= 0.72 and figures["max_backward_speed"] >= 0.72
    assert figures["final_x"] < figures["max_x"] - 0.3  # it rolled back


def test_custom_task_example_stands_with_the_task_in_its_level(tmp_path):
    text = run("custom_task.py", str(tmp_path))
    level_2 = next(line for line in text.splitlines() if line.startswith("level 2:"))
    assert "angular_momentum" in level_2 and "force_regularization" in level_2
    assert "stand [mujoco] PASSED" in text
    assert (tmp_path / "angular_momentum.png").stat().st_size > 0


def test_gym_random_policy_example_runs_an_episode():
    import pytest

    pytest.importorskip("gymnasium")
    text = run("gym_random_policy.py", "--seconds", "1")
    steps = int(re.search(r"; (\d+) steps, return", text).group(1))
    assert steps == 50 or "fell" in text, text
    assert float(re.search(r"([0-9.]+) env steps/s", text).group(1)) > 0
