"""A scenario defined outside the package: roll forward, stop, roll back ("shuttle").

One class in one file, as the built-in scenarios (docs/scenarios.md): it sets its defaults, its
supervisor (the command over time), its own figures from the log and its pass criteria. Once
registered it runs through the same runner and CLI as the built-in ones::

    python examples/custom_scenario.py            # registers "shuttle", runs `rollwalk run shuttle`

prints the scenario's figures and PASSED or FAILED (the exit code is the CLI's: 0 passed).
"""

from __future__ import annotations

import json
import math
import sys
import tempfile
from pathlib import Path

import numpy as np

import rollwalk.cli
from rollwalk.scenarios import Scenario, register
from rollwalk.scenarios.parts import StepCommand


class ShuttleCommand(StepCommand):
    """Forward at ``command.speed`` from ``command.start_s`` (ramped), then, from ``reverse_s``,
    the same ramp down through zero to ``−command.speed``."""

    def __init__(self, config, reverse_s: float) -> None:
        super().__init__(config)
        self.reverse_s = reverse_s

    def command(self, t, state, gait):
        cmd = super().command(t, state, gait)
        if t < self.reverse_s:
            return cmd
        c = self.config.command
        v = c.speed - c.ramp_acceleration * (t - self.reverse_s)
        return np.array([max(v, -c.speed), 0.0, 0.0])  # [v_x*, v_y*, ω*]


class Shuttle(Scenario):
    name = "shuttle"
    summary = "roll forward at 0.8 m/s, stop and roll back (examples/custom_scenario.py)"
    duration_s = 5.0
    reverse_s = 2.5  # [s] when the command turns round

    def configure(self, config) -> None:
        config.command.speed = 0.8
        config.command.start_s = 0.5
        config.command.ramp_acceleration = 2.0

    def required_duration(self, config):
        c = config.command
        back = self.reverse_s + 2.0 * c.speed / c.ramp_acceleration + 0.5
        return back, f"the command reaches −{c.speed:g} m/s at ≈ {back - 0.5:.2f} s"

    def supervisor(self, config):
        return ShuttleCommand(config, self.reverse_s)

    def figures(self, config, log):
        v = log["com_velocity_true"][:, 0]
        x = log["com_position_true"][:, 0]
        return {
            "max_forward_speed": float(v.max()),
            "max_backward_speed": float(-v.min()),
            "max_x": float(x.max()),
        }

    def judge(self, metrics, config):
        reasons = super().judge(metrics, config)
        need = 0.9 * config.command.speed
        for key, what in (("max_forward_speed", "forward"), ("max_backward_speed", "backward")):
            if not metrics[key] >= need:
                reasons.append(f"{what} speed reached {metrics[key]:.2f} m/s < {need:.2f} m/s")
        if not metrics["final_x"] < metrics["max_x"] - 0.3:
            reasons.append(
                f"did not roll back (max x {metrics['max_x']:.2f} m, final {metrics['final_x']:.2f} m)"
            )
        return reasons


def main() -> int:
    register(Shuttle())
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "shuttle"
        code = rollwalk.cli.main(["run", "shuttle", "--out", str(out), "--quiet"])
        if code not in (0, 1):
            return code
        m = json.loads((out / "metrics.json").read_text())
    for key in ("max_forward_speed", "max_backward_speed", "max_x", "final_x"):
        value = m[key]
        shown = f"{value:.3f}" if isinstance(value, float) and math.isfinite(value) else value
        print(f"  {key} = {shown}")
    print("shuttle:", "PASSED" if m["success"] else "FAILED: " + "; ".join(m["failure_reasons"]))
    return code


if __name__ == "__main__":
    sys.exit(main())
