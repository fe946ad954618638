"""What the whole-body controller asked for and what it got, task by task, at one tick.

A prioritized QP trades tasks against each other inside a level (eq. 14) and sacrifices lower
levels for higher ones; when a motion fails, the question is which task lost. For the last
tick of a controller, :func:`task_residuals` re-assembles every task's rows
(:meth:`WholeBodyController.build_levels_reference`) and evaluates them at the solution ``ξ``:
the requested task acceleration ``‖b‖`` against the residual ``‖A ξ − b‖`` (unweighted, in the
task's own units, m/s² or rad/s²). Level-0 inequalities report how many rows are active.

When a tick has *no* solution (the hard constraints are infeasible and the controller fell back),
:func:`hard_infeasibility` says which of them conflict: a linear programme (SciPy's HiGHS) finds
the ``ξ`` that keeps every hard equality and violates the hard inequalities by the least
largest amount, then repeats that with each constraint left out in turn. A constraint whose
removal makes the rest feasible is one side of the conflict.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from scipy.optimize import linprog

from rollwalk.references import TaskReferences
from rollwalk.wbc.hqp import Equality, WeightedTask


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


class HardConstraint(NamedTuple):
    name: str
    kind: str  # "equality" | "inequality"
    rows: int
    requested: float  # ‖b‖ of an equality (its demanded acceleration); nan for an inequality
    violation: float  # its largest violation at the least-violating ξ of all constraints (≥ 0)
    without: float  # least largest violation of the others when this one is left out (inf: none)


class Infeasibility(NamedTuple):
    violation: float  # least achievable largest violation of the hard inequalities (0: feasible; inf:
    # the equalities alone are inconsistent)
    constraints: list[HardConstraint]


def _least_violation(tasks: list[WeightedTask], n: int) -> tuple[float, np.ndarray | None]:
    """``min t`` s.t. every equality holds and ``C ξ − u ≤ t``, ``l − C ξ ≤ t``, ``t ≥ 0``
    (mixed units: N, N m and m/s² rows share one ``t``; a diagnostic, not a controller)."""
    eq_A, eq_b, ub_A, ub_b = [np.zeros((0, n))], [np.zeros(0)], [np.zeros((0, n))], [np.zeros(0)]
    for task in tasks:
        rows = task.rows
        if isinstance(rows, Equality):
            eq_A.append(rows.A)
            eq_b.append(rows.b)
            continue
        ub_A.append(rows.C)
        ub_b.append(rows.upper)
        if rows.lower is not None:
            finite = np.isfinite(rows.lower)
            ub_A.append(-rows.C[finite])
            ub_b.append(-rows.lower[finite])
    A_eq, b_eq, A_ub, b_ub = np.vstack(eq_A), np.concatenate(eq_b), np.vstack(ub_A), np.concatenate(ub_b)
    cost = np.zeros(n + 1)
    cost[-1] = 1.0
    result = linprog(
        cost,
        A_ub=np.hstack([A_ub, -np.ones((len(b_ub), 1))]),
        b_ub=b_ub,
        A_eq=np.hstack([A_eq, np.zeros((len(b_eq), 1))]) if len(b_eq) else None,
        b_eq=b_eq if len(b_eq) else None,
        bounds=[(None, None)] * n + [(0.0, None)],
        method="highs",
    )
    if result.status != 0:
        return math.inf, None
    return float(result.x[-1]), result.x[:n]


def hard_infeasibility(wbc, refs: TaskReferences) -> Infeasibility:
    """Which hard constraints (level 0) of ``wbc``'s last tick conflict, for references ``refs``.

    The rows are rebuilt at ``wbc.configuration``, which still holds that tick's state. The
    floating-base dynamics (15a) are never left out: without them nothing is physical.
    """
    hard = wbc.build_levels_reference(refs)[0].tasks
    first = hard[0].rows  # every hard row of a contact pattern has the same width n(ξ)
    n = (first.A if isinstance(first, Equality) else first.C).shape[1]
    violation, x = _least_violation(hard, n)
    out = []
    for i, task in enumerate(hard):
        rows = task.rows
        if isinstance(rows, Equality):
            kind, m, requested, own = "equality", len(rows.b), float(np.linalg.norm(rows.b)), 0.0
        else:
            kind, m, requested = "inequality", len(rows.upper), math.nan
            own = 0.0
            if x is not None:
                value = rows.C @ x
                gaps = value - rows.upper
                if rows.lower is not None:
                    gaps = np.maximum(gaps, rows.lower - value)
                own = max(0.0, float(np.max(gaps)))
        if task.name == "floating_base_dynamics":
            without = violation
        else:
            without, _ = _least_violation(hard[:i] + hard[i + 1 :], n)
        out.append(HardConstraint(task.name, kind, m, requested, own, without))
    return Infeasibility(violation, out)


def format_infeasibility(report: Infeasibility) -> str:
    """A table of the hard constraints: rows, equality request, violation, and the least largest
    violation left when each is dropped (``feasible`` when that makes the rest feasible)."""
    if math.isinf(report.violation):
        head = "the hard equalities alone are inconsistent"
    elif report.violation <= 1e-9:
        head = "the hard constraints are feasible here (the solver failed numerically)"
    else:
        head = f"the hard constraints are infeasible: least largest violation {report.violation:.3g}"
    columns = f"{'constraint':<28} {'kind':<10} {'rows':>4} {'requested':>10} {'violation':>10}"
    lines = [head, f"{columns}  without it"]
    for c in report.constraints:
        req = "" if math.isnan(c.requested) else f"{c.requested:.3g}"
        if c.name == "floating_base_dynamics":
            note = "(always kept)"
        elif c.without <= 1e-9:
            note = "feasible"
        else:
            note = f"{c.without:.3g}"
        lines.append(f"{c.name:<28} {c.kind:<10} {c.rows:>4} {req:>10} {c.violation:>10.3g}  {note}")
    return "\n".join(lines)
