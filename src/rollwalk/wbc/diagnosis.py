"""What the whole-body controller asked for and what it got, task by task, at one tick.

A prioritized QP trades tasks against each other inside a level (eq. 14) and sacrifices lower
levels for higher ones; when a motion fails, the question is which task lost. For the last
tick of a controller, :func:`task_residuals` re-assembles every task's rows
(:meth:`WholeBodyController.build_levels_reference`) and evaluates them at the solution ``ξ``:
the requested task acceleration ``‖b‖`` against the residual ``‖A ξ − b‖`` (unweighted, in the
task's own units, m/s² or rad/s²). Level-0 inequalities report how many rows are active.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from rollwalk.references import TaskReferences
from rollwalk.wbc.hqp import Equality


class TaskResidual(NamedTuple):
    level: int  # 0: hard constraints
    name: str
    kind: str  # "equality" | "inequality"
    weight: float  # the level's weight of the task (1.0 at level 0); the largest for per-row weights
    rows: int
    requested: float  # ‖b‖; for an inequality, the number of rows
    residual: float  # ‖A ξ − b‖; for an inequality, its largest violation (≤ 0 when it holds)
    active: int  # inequality rows at their bound (within 1e-6 relative); 0 for equalities


def task_residuals(wbc, refs: TaskReferences, active_tol: float = 1e-6) -> list[TaskResidual]:
    """Per-task residuals of ``wbc``'s last solution, whose references were ``refs``.

    The rows are rebuilt at ``wbc.configuration``, which still holds that tick's state.

    Raises:
        ValueError: no successful solve to evaluate.
    """
    sol = wbc.last_solution
    if sol is None or sol.fallback:
        raise ValueError("no successful WBC solve to diagnose (the last tick fell back or none ran)")
    x = np.concatenate((sol.qdd, sol.forces_world.ravel(), sol.moments.ravel()))
    out = []
    for level, tasks in enumerate(wbc.build_levels_reference(refs)):
        for task in tasks.tasks:
            rows = task.rows
            xr = x[: (rows.A if isinstance(rows, Equality) else rows.C).shape[1]]  # ξ of this pattern
            weight = float(np.max(task.weight)) if level else 1.0
            if isinstance(rows, Equality):
                r = rows.A @ xr - rows.b
                out.append(
                    TaskResidual(
                        level,
                        task.name,
                        "equality",
                        weight,
                        len(rows.b),
                        float(np.linalg.norm(rows.b)),
                        float(np.linalg.norm(r)),
                        0,
                    )
                )
                continue
            value = rows.C @ xr
            upper_gap = value - rows.upper
            lower = np.full_like(rows.upper, -np.inf) if rows.lower is None else rows.lower
            lower_gap = lower - value
            scale = active_tol * np.maximum(1.0, np.abs(value))
            active = int(np.sum((np.abs(upper_gap) <= scale) | (np.abs(lower_gap) <= scale)))
            violation = float(np.max(np.maximum(upper_gap, lower_gap)))
            n_rows = len(rows.upper)
            out.append(
                TaskResidual(level, task.name, "inequality", 1.0, n_rows, float(n_rows), violation, active)
            )
    return out


def format_residuals(residuals: list[TaskResidual]) -> str:
    """A table: level, task, weight, rows, ‖b‖ requested, ‖Aξ − b‖ residual, a note."""
    lines = [f"{'lvl':>3}  {'task':<28} {'weight':>8} {'rows':>4} {'requested':>10} {'residual':>10}  note"]
    for r in residuals:
        if r.kind == "inequality":
            note = f"inequality, {r.active} of {r.rows} rows active"
            lines.append(
                f"{r.level:>3}  {r.name:<28} {'hard':>8} {r.rows:>4} {'':>10} {r.residual:>10.2e}  {note}"
            )
            continue
        if r.level == 0:
            note = "holds" if r.residual <= 1e-6 * (1.0 + r.requested) else "VIOLATED"
        elif r.requested < 1e-9:
            note = ""
        else:
            note = f"residual {r.residual / r.requested:.0%} of the request"
        weight = "hard" if r.level == 0 else f"{r.weight:g}"
        lines.append(
            f"{r.level:>3}  {r.name:<28} {weight:>8} {r.rows:>4} "
            f"{r.requested:>10.3g} {r.residual:>10.3g}  {note}"
        )
    return "\n".join(lines)
