"""What ``rollwalk bench`` reports beyond the raw timings: the figures in MuJoCo steps measured
in the same run (:func:`step_ratios`, which hold across machines where the absolute figures do
not) and two reports side by side (:func:`format_comparison`)."""

from __future__ import annotations

import math
from typing import Any

from rollwalk.robot.spec import DEFAULT_ROBOT

#: the single-number timing figures of ``rollwalk bench`` (each ``{median, p99, n}`` [µs])
TIMING_KEYS = (
    "wbc_tick_us",
    "footstep_qp_us",
    "lqr_step_us",
    "rolling_mpc_us",
    "planner_tick_us",
    "estimator_tick_us",
)


def is_finite_number(x: Any) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def median_of(stats: Any) -> float:
    value = stats.get("median") if isinstance(stats, dict) else None
    return float(value) if is_finite_number(value) and value > 0 else float("nan")


def step_ratios(results: dict[str, Any]) -> dict[str, Any]:
    """The report's figures in MuJoCo steps measured in the same run (``nan``: not measured).

    ``wbc_tick`` and ``estimator_tick`` divide the replayed medians by the MuJoCo step median of
    the ``rolling`` run (``sim_step_us["mujoco"]``); ``loop_tick[scenario]`` is a MuJoCo run's mean
    wall time per control tick over that run's own step median, ``loop_tick_cpu[scenario]`` the
    same with the loop thread's CPU time per tick (on a shared machine the wall time also counts
    the time other processes held the core), ``wbc_in_loop[scenario]`` its WBC stage median over
    the step.
    """
    step = median_of(results.get("sim_step_us", {}).get("mujoco"))
    wbc = results.get("wbc_tick_us", {})
    out: dict[str, Any] = {
        "mujoco_step_us": step,
        "wbc_tick": median_of(wbc) / step,
        "wbc_tick_p99_over_median": (wbc.get("p99", float("nan")) / median_of(wbc))
        if isinstance(wbc, dict) and is_finite_number(wbc.get("p99"))
        else float("nan"),
        "estimator_tick": median_of(results.get("estimator_tick_us")) / step,
        "loop_tick": {},
        "loop_tick_cpu": {},
        "wbc_in_loop": {},
    }
    for name, by_sim in results.get("real_time_factor", {}).items():
        run = by_sim.get("mujoco") if isinstance(by_sim, dict) else None
        if not isinstance(run, dict) or "stage_us" not in run:
            continue
        own_step = median_of(run["stage_us"].get("sim"))
        out["loop_tick"][name] = run.get("tick_mean_us", float("nan")) / own_step
        out["loop_tick_cpu"][name] = run.get("tick_cpu_mean_us", float("nan")) / own_step
        out["wbc_in_loop"][name] = median_of(run["stage_us"].get("wbc")) / own_step
    return out


def fmt(x: Any, digits: int = 1) -> str:
    return f"{x:.{digits}f}" if is_finite_number(x) else "-"


def _comparison_rows(report: dict[str, Any]) -> dict[str, float]:
    """The figures :func:`format_comparison` lines up: timing medians [µs], ratios, RTFs."""
    rows: dict[str, float] = {}
    for key in TIMING_KEYS:
        rows[f"{key} (median)"] = median_of(report.get(key))
        p99 = report.get(key, {}).get("p99") if isinstance(report.get(key), dict) else None
        rows[f"{key} (p99)"] = float(p99) if is_finite_number(p99) else float("nan")
    for sim, stats in report.get("sim_step_us", {}).items():
        rows[f"sim_step_us[{sim}] (median)"] = median_of(stats)
    ratios = report.get("ratios_to_mujoco_step") or step_ratios(report)
    for key in ("wbc_tick", "wbc_tick_p99_over_median", "estimator_tick"):
        rows[f"ratio {key}"] = ratios.get(key, float("nan"))
    for name, value in ratios.get("loop_tick", {}).items():
        rows[f"ratio loop_tick[{name}]"] = value
    for name, value in ratios.get("loop_tick_cpu", {}).items():
        rows[f"ratio loop_tick_cpu[{name}]"] = value
    for name, value in ratios.get("wbc_in_loop", {}).items():
        rows[f"ratio wbc_in_loop[{name}]"] = value
    for name, by_sim in report.get("real_time_factor", {}).items():
        for sim, run in by_sim.items() if isinstance(by_sim, dict) else ():
            if isinstance(run, dict) and "real_time_factor" in run:
                rows[f"real_time_factor[{name}/{sim}]"] = run["real_time_factor"]
    return rows


def format_comparison(old: dict[str, Any], new: dict[str, Any]) -> str:
    """Two reports side by side: each figure old, new and new/old (the ratios are the ones to
    read across machines; absolute figures compare only on one machine under the same load)."""
    a, b = _comparison_rows(old), _comparison_rows(new)
    keys = list(a) + [k for k in b if k not in a]
    width = max(len(k) for k in keys) + 2
    lines = []
    for label, report in (("old", old), ("new", new)):
        m = report.get("machine", {})
        robot = report.get("robot", DEFAULT_ROBOT)  # reports from before `--robot`: the shipped robot
        lines.append(
            f"{label}: robot {robot}, {m.get('date', '?')}, {m.get('cpu', '?')}, {m.get('cores', '?')} cores"
        )
    lines += ["", f"{'figure':<{width}}{'old':>11}{'new':>11}{'new/old':>10}"]
    for key in keys:
        x, y = a.get(key, float("nan")), b.get(key, float("nan"))
        change = y / x if is_finite_number(x) and is_finite_number(y) and x != 0 else float("nan")
        lines.append(f"{key:<{width}}{fmt(x, 2):>11}{fmt(y, 2):>11}{fmt(change, 3):>10}")
    return "\n".join(lines)
