"""``rollwalk diagnose``: run a scenario up to one tick and report the whole-body controller
task by task there (:mod:`rollwalk.wbc.diagnosis`): what each task asked for, what it got, which
hard inequalities were active. The run is the same closed loop as ``rollwalk run``
(deterministic for a seed), stopped at the requested time."""

from __future__ import annotations

from dataclasses import replace
from typing import Any

from rollwalk.errors import ConfigError
from rollwalk.scenarios.scenario import ScenarioConfig
from rollwalk.wbc.diagnosis import format_infeasibility, format_residuals, hard_infeasibility, task_residuals


def diagnose(config: ScenarioConfig, time_s: float) -> dict[str, Any]:
    """Run ``config`` to ``time_s`` [s] and diagnose the WBC's tick there (the last tick before
    a fall, if the robot fell first). Returns a JSON-ready dict with ``residuals``."""
    from rollwalk.loop import ClosedLoop

    dt = config.timing.control_dt
    if not (0.0 <= time_s <= 3600.0):
        raise ConfigError(f"--time={time_s} is out of range; allowed: 0 … 3600 s")
    loop = ClosedLoop(replace(config, duration_s=time_s + dt))
    wbc = loop.wbc
    compute = wbc.compute
    captured: dict[str, Any] = {}

    def capturing(state, refs):
        tau = compute(state, refs)
        captured["state"], captured["refs"] = state, refs
        return tau

    wbc.compute = capturing
    try:
        loop.run()
    finally:
        loop.close()
    if "refs" not in captured:
        raise ConfigError("the run ended before its first control tick")
    refs = captured["refs"]
    sol = wbc.last_solution
    residuals, infeasibility = [], None
    if sol.fallback:  # no solution: which hard constraints conflict
        infeasibility = hard_infeasibility(wbc, refs)
        table = f"no solution at this tick ({sol.message})\n{format_infeasibility(infeasibility)}"
    else:
        residuals = task_residuals(wbc, refs)
        table = format_residuals(residuals)
    return {
        "scenario": config.scenario,
        "sim": config.sim,
        "time_s": float(captured["state"].time_s),
        "mode": refs.mode.name,
        "phase": refs.phase.name,
        "fall_reason": loop.fall_reason,
        "error": loop.error,
        "qp_fallback": bool(sol.fallback),
        "message": sol.message,
        "residuals": [r._asdict() for r in residuals],
        "infeasibility": None
        if infeasibility is None
        else {
            "violation": infeasibility.violation,
            "constraints": [c._asdict() for c in infeasibility.constraints],
        },
        "table": table,
    }
