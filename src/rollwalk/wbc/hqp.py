"""Hierarchical QP (eq. 14): strict priorities between levels, weights inside a level.

This module solves a problem that :mod:`rollwalk.wbc.assembly` assembled (it only stacks a
level's tasks when they come one by one, :func:`stack_level`). A problem is a list of
:class:`Level`; level 0 is *hard* (its equalities and inequalities hold exactly, at every level),
each later level ``k`` is solved as

    min_ξ  Σ_tasks ‖W (A ξ − b)‖² + Σ_ineq-tasks ‖W w‖²
    s.t.   level-0 equalities and inequalities,
           A_j ξ = A_j ξ*_j                        for every equality task of levels 0 < j < k,
           l_j + w*_j ≤ C_j ξ ≤ u_j + w*_j          for every inequality task of levels 0 < j < k,
           l ≤ C ξ − w ≤ u                           for this level's inequality tasks,

so a lower level can never degrade a higher one (Kanoun et al. 2011, Escande et al. 2014).
``ξ*_j, w*_j`` are the optimal values of the higher levels: since each level's cost is strictly
convex in ``(A ξ, w)``, these are unique and the constraints above describe the higher levels'
optimal sets exactly.

Two solvers implement the same cascade:

* :class:`CascadeSolver` (default): level-0 equalities eliminated once by a QR nullspace
  parametrisation ``ξ = ξ₀ + N z``; each level is a least-squares problem in ``z``, solved
  directly when its unconstrained optimum meets the inequalities (the common case: limits and
  friction inactive) and otherwise as a small dense DAQP QP (proximal mode: the level's
  Hessian is often singular); the level's optimal equality-task values are then eliminated too
  (pivoted QR of ``(A N)ᵀ``, rank-revealing, so redundant tasks are harmless). Only
  inequalities remain as constraints. If a level ≥ 2 still fails numerically (seen on
  degenerate, thin feasible sets) the higher levels' solution is kept and reported. The dense
  steps of a level (QR, products, the acceptance test) run as one compiled numba call each
  (:mod:`rollwalk.wbc.hqp_kernels`): as ~20 NumPy/LAPACK calls from Python they cost 2–3× more.
* :class:`~rollwalk.wbc.hqp_daqp.DaqpHierarchicalSolver` (:mod:`rollwalk.wbc.hqp_daqp`): one call to
  DAQP's hierarchical mode (``break_points``).
  DAQP normalises constraint rows, so weights cannot be expressed by scaling rows; each weighted
  task of levels ``1..K−1`` gets auxiliary variables ``t = W(Aξ − b)`` (hard) and the level is
  ``t = 0`` (unit rows). The last level enters as DAQP's final objective ``½ xᵀHx + fᵀx``.
  DAQP softens level 0 too (``rho_soft``), so the dynamics hold only to ~1e-5 relative there.

Both match independent lexicographic solves (SciPy + ProxQP) on random problems
(tests/wbc/test_hqp.py); the cascade is the faster in the controller (benchmarks/bench_wbc.py).
"""

from __future__ import annotations

import logging
from typing import NamedTuple

import daqp
import numpy as np

from rollwalk.interrupts import reraise_interrupt

logger = logging.getLogger(__name__)

_DAQP_OK = (1, 2)  # optimal, soft-optimal
_INF = 1e30


class Equality(NamedTuple):
    """``A ξ = b``; ``A`` (k, n), ``b`` (k,)."""

    A: np.ndarray
    b: np.ndarray


class Inequality(NamedTuple):
    """``lower ≤ C ξ ≤ upper``; ``C`` (k, n), ``upper`` (k,), ``lower`` (k,) or None (−∞)."""

    C: np.ndarray
    upper: np.ndarray
    lower: np.ndarray | None = None


class WeightedTask(NamedTuple):
    """A task of a soft level: its rows and a weight (scalar or (k,)), eq. (14) ``W``."""

    name: str
    rows: Equality | Inequality
    weight: float | np.ndarray = 1.0


class Level(NamedTuple):
    """One priority level: a list of weighted tasks. Weights are ignored at level 0 (hard)."""

    tasks: list[WeightedTask]


class HQPSolution(NamedTuple):
    """Result of a hierarchical solve."""

    x: np.ndarray  # (n,) the decision vector ξ
    level_costs: np.ndarray  # (K,) Σ‖W(Aξ−b)‖² + ‖W w‖² per level (level 0: equality residual²)
    success: bool
    message: str


class HQPError(RuntimeError):
    """A level could not be solved; carries the problem so that it can be replayed."""

    def __init__(self, message: str, levels: list[Level] | None = None) -> None:
        super().__init__(message)
        self.levels = levels


def _weighted(task: WeightedTask, hard: bool = False) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Rows of a task scaled by its weight: (A, upper_or_b, lower_or_None)."""
    w = task.weight
    rows = task.rows
    is_eq = type(rows) is Equality
    if hard or (type(w) in (float, int) and w == 1):
        return (rows.A, rows.b, None) if is_eq else (rows.C, rows.upper, rows.lower)
    if is_eq:
        if type(w) in (float, int):
            return w * rows.A, w * rows.b, None
        w = np.asarray(w, float)
        return w[:, None] * rows.A, w * rows.b, None
    w = np.broadcast_to(np.asarray(w, float), rows.upper.shape)
    lower = None if rows.lower is None else w * rows.lower
    return w[:, None] * rows.C, w * rows.upper, lower


_MINUS_INF: dict[int, np.ndarray] = {}


def _minus_inf(m: int) -> np.ndarray:
    """A shared, read-only (m,) array of −∞ (DAQP's −1e30) lower bounds."""
    lower = _MINUS_INF.get(m)
    if lower is None:
        lower = _MINUS_INF[m] = np.full(m, -_INF)
        lower.flags.writeable = False
    return lower


_ROW_WEIGHTS: dict[tuple, np.ndarray] = {}


def _row_weights(weights: tuple, sizes: tuple) -> np.ndarray:
    """A shared, read-only (m, 1) column of per-row weights: ``weights[j]`` repeated ``sizes[j]``
    times (scalar task weights only)."""
    key = (weights, sizes)
    column = _ROW_WEIGHTS.get(key)
    if column is None:
        if len(_ROW_WEIGHTS) > 256:  # weights are configuration: a few keys; never grow unbounded
            _ROW_WEIGHTS.clear()
        column = _ROW_WEIGHTS[key] = np.repeat(np.asarray(weights, float), sizes)[:, None]
        column.flags.writeable = False
    return column


_EMPTY_ROWS: dict[int, tuple[Equality, Inequality]] = {}


def _empty_rows(n: int) -> tuple[Equality, Inequality]:
    """Shared, read-only empty equality and inequality blocks over ``n`` variables."""
    empty = _EMPTY_ROWS.get(n)
    if empty is None:
        arrays = [np.zeros((0, n)), np.zeros(0), np.zeros(0), np.zeros((0, n)), np.zeros(0)]
        for a in arrays:
            a.flags.writeable = False
        empty = _EMPTY_ROWS[n] = (Equality(arrays[3], arrays[4]), Inequality(*arrays[:3]))
    return empty


def stack_level(level: Level, n: int, hard: bool = False) -> tuple[Equality, Inequality]:
    """Weighted equality rows and (weighted) inequality rows of a level, stacked
    (``hard``: level 0, weights ignored).

    Equalities with scalar weights are concatenated first and scaled row-wise after (the same
    products as scaling each task, in fewer NumPy calls); an unweighted single task's arrays are
    returned as they are, and so are the shared empty blocks of a level without equalities or
    inequalities (callers must not modify what they get).
    """
    tasks = level.tasks
    # pre-stacked levels (the controller's fixed layouts): returned as they are
    if len(tasks) == 1:
        task = tasks[0]
        w = task.weight
        if type(task.rows) is Equality and (hard or (type(w) in (float, int) and w == 1)):
            return task.rows, _empty_rows(n)[1]
    elif hard and len(tasks) == 2:
        eq, ineq = tasks[0].rows, tasks[1].rows
        if type(eq) is Equality and type(ineq) is Inequality and ineq.lower is not None:
            return eq, ineq
    eq_A: list[np.ndarray] = []
    eq_b: list[np.ndarray] = []
    eq_w: list = []
    in_tasks: list[WeightedTask] = []
    for task in level.tasks:
        rows = task.rows
        if type(rows) is Equality:
            eq_A.append(rows[0])
            eq_b.append(rows[1])
            eq_w.append(task.weight)
        else:
            in_tasks.append(task)
    cat = np.concatenate
    if not eq_A:
        eq = _empty_rows(n)[0]
    elif hard:
        eq = Equality(eq_A[0], eq_b[0]) if len(eq_A) == 1 else Equality(cat(eq_A), cat(eq_b))
    elif not all(type(w) is float or type(w) is int for w in eq_w):
        parts = [_weighted(task) for task in level.tasks if type(task.rows) is Equality]
        eq = Equality(cat([p[0] for p in parts]), cat([p[1] for p in parts]))
    elif eq_w.count(1) == len(eq_w):
        eq = Equality(eq_A[0], eq_b[0]) if len(eq_A) == 1 else Equality(cat(eq_A), cat(eq_b))
    elif len(eq_A) == 1:
        w = eq_w[0]
        eq = Equality(w * eq_A[0], w * eq_b[0])
    else:
        column = _row_weights(tuple(eq_w), tuple(map(len, eq_b)))
        A = cat(eq_A)
        A *= column
        b = cat(eq_b)
        b *= column[:, 0]
        eq = Equality(A, b)
    if not in_tasks:
        ineq = _empty_rows(n)[1]
    else:
        in_C, in_u, in_l = [], [], []
        for task in in_tasks:
            if hard:
                C, u, lo = task.rows
            else:
                C, u, lo = _weighted(task)
            in_C.append(C)
            in_u.append(u)
            in_l.append(_minus_inf(u.shape[0]) if lo is None else lo)
        if len(in_C) == 1:
            ineq = Inequality(in_C[0], in_u[0], in_l[0])
        else:
            ineq = Inequality(cat(in_C), cat(in_u), cat(in_l))
    return eq, ineq


def level_cost(level: Level, x: np.ndarray) -> float:
    """Σ ‖W(Aξ − b)‖² + ‖W · violation‖² of a level at ``x``."""
    cost = 0.0
    for task in level.tasks:
        A, u, lo = _weighted(task)
        y = A @ x
        if isinstance(task.rows, Equality):
            e = y - u
        else:
            e = np.maximum(y - u, 0.0)
            if lo is not None:
                e = e + np.minimum(y - lo, 0.0)
        cost += float(e @ e)
    return cost


def _stacked_cost(eq: Equality, ineq: Inequality, x: np.ndarray) -> float:
    """:func:`level_cost` from the level's stacked (weighted) rows."""
    e = eq.A @ x
    e -= eq.b
    cost = float(e @ e)
    if ineq.C.shape[0]:
        y = ineq.C @ x
        v = np.maximum(y - ineq.upper, 0.0) + np.minimum(y - ineq.lower, 0.0)
        cost += float(v @ v)
    return cost


def _daqp(H, f, C, upper, lower, sense, **settings):
    x, _, exitflag, info = daqp.solve(H, f, C, upper, lower, sense, **settings)
    return x, exitflag


class CascadeSolver:
    """Nullspace cascade of dense DAQP solves (see the module docstring).

    ``rank_tol`` decides the rank of ``A N`` (relative to its largest |R_ii|); ``hard_rank_tol``
    (default: ``rank_tol``) that of the level-0 equalities: rows whose pivot falls below it are
    taken as redundant, and their residual (the part of ``b₀`` the other rows cannot meet) is
    accepted and reported as level 0's cost instead of raising. A robot whose wheels' lateral
    separation the structure fixes (no lateral leg joint: Upkie, Cookie) has two lateral
    rolling rows that are nearly one (the hard equalities' smallest singular value 5.6e-4, the
    next 0.06); solved as
    independent, their small disagreement (from the estimated velocity's) came back amplified
    ~10³ times as knee accelerations and a lateral squeeze between the wheels, and the robots
    fell standing in PyBullet. Each level's
    Hessian in ``z`` is singular when the level does not use all remaining freedom: DAQP's
    proximal-point iterations (``eps_prox``) handle that exactly; ``regularization`` optionally
    adds ``ε I`` (relative to the mean diagonal) instead, which is inexact.
    """

    name = "cascade"

    def __init__(
        self,
        rank_tol: float = 1e-9,
        eps_prox: float = 1e-6,
        regularization: float = 0.0,
        eq_tol: float = 1e-6,
        hard_rank_tol: float | None = None,
    ) -> None:
        self.rank_tol = rank_tol
        self.hard_rank_tol = rank_tol if hard_rank_tol is None else hard_rank_tol
        self.eps_prox = eps_prox
        self.regularization = regularization
        self.retry_regularization = 1e-4
        self.eq_tol = eq_tol
        self._senses: dict[int, np.ndarray] = {}
        # compile or load the kernels now, not inside the first control tick
        self._kernels = _kernels()
        self._kernels.warm_up()

    def _sense(self, m: int) -> np.ndarray:
        sense = self._senses.get(m)
        if sense is None:
            sense = self._senses[m] = np.zeros(m, dtype=np.int32)
        else:
            sense.fill(0)  # DAQP may write the active set into it
        return sense

    def _solve_qp(self, AN, r, N, x, ineq, hard_C, hard_u, hard_l) -> tuple[np.ndarray, int]:
        """The level as a DAQP QP in ``[z, w]`` (w: slacks of this level's inequality tasks)."""
        nz = N.shape[1]
        mi = ineq.C.shape[0]
        mh = hard_C.shape[0]
        H = AN.T @ AN
        f = AN.T @ r
        np.negative(f, out=f)
        hx = hard_C @ x
        if mi:
            nvar = nz + mi
            Hf = np.zeros((nvar, nvar))
            Hf[:nz, :nz] = H
            Hf[nz:, nz:] = np.eye(mi)
            ff = np.zeros(nvar)
            ff[:nz] = f
            H, f = Hf, ff
            C = np.zeros((mh + mi, nvar))
            C[:mh, :nz] = hard_C @ N
            C[mh:, :nz] = ineq.C @ N
            C[mh:, nz:] = -np.eye(mi)
            upper = np.concatenate([hard_u - hx, ineq.upper - ineq.C @ x])
            lower = np.concatenate([hard_l - hx, ineq.lower - ineq.C @ x])
        else:
            nvar = nz
            C = hard_C @ N
            upper = hard_u - hx
            lower = hard_l - hx
        if self.regularization:
            H.flat[:: nvar + 1] += self.regularization * (1.0 + H.trace() / nvar)
        # H is only semidefinite when the level leaves freedom: DAQP's proximal-point mode
        # solves such QPs exactly (a tiny εI instead makes its LDP transform ill-conditioned)
        z, exitflag = _daqp(H, f, C, upper, lower, self._sense(mh + mi), eps_prox=self.eps_prox)
        if exitflag not in _DAQP_OK:
            # numerical trouble, seen with an (almost) singular H on a degenerate, thin feasible
            # set (friction rows active at z = 0, nearly parallel): retry with a Tikhonov term
            # (inexact by ~1e-4 of this level's curvature, only on these rare ticks); the caller
            # keeps the higher levels' solution if that fails too
            H.flat[:: nvar + 1] += self.retry_regularization * (1.0 + H.trace() / nvar)
            z, exitflag = _daqp(H, f, C, upper, lower, self._sense(mh + mi))
        return z, exitflag

    def solve(self, levels: list[Level], n: int, timer=None, stacked=None) -> HQPSolution:
        """Solve the hierarchy; raises :class:`HQPError` if level 0 is infeasible.

        ``stacked``: the levels' :func:`stack_level` blocks when the caller holds them already
        (C-ordered; a preallocated layout's views), one ``(Equality, Inequality)`` per level.

        The numerical steps of a level (factorisations, products, the acceptance test) are one
        compiled call each (:mod:`rollwalk.wbc.hqp_kernels`): as NumPy/LAPACK calls from Python
        their overhead was most of the solve's time. DAQP solves the levels that need a QP."""
        try:
            return self._solve(levels, n, timer, stacked)
        except SystemError as error:  # a Ctrl-C inside a kernel (rollwalk.interrupts)
            reraise_interrupt(error)

    def _solve(self, levels: list[Level], n: int, timer, stacked) -> HQPSolution:
        kernels = self._kernels
        eq0, ineq0 = stack_level(levels[0], n, hard=True) if stacked is None else stacked[0]
        costs = [0.0] * len(levels)
        # ---- level 0 equalities: ξ = ξ₀ + N z via a pivoted QR of A₀ᵀ
        A0, b0 = eq0
        m0 = A0.shape[0]
        if m0:
            x, N, rank, residual2 = kernels.equality_nullspace(_c(A0), _c(b0), self.hard_rank_tol)
            if rank < m0:  # redundant rows: they must be consistent (full row rank always is)
                costs[0] = residual2
                near_redundant = self.hard_rank_tol > self.rank_tol  # their residual is accepted
                if not near_redundant and np.sqrt(residual2) > self.eq_tol * (1.0 + np.abs(b0).max()):
                    raise HQPError(
                        f"level 0 equalities are inconsistent (residual {np.sqrt(residual2):.3g})",
                        _snapshot(levels),
                    )
        else:
            x = np.zeros(n)
            N = np.eye(n)
        hard_C, hard_u, hard_l = _c(ineq0.C), ineq0.upper, ineq0.lower
        messages: list[str] = []
        if timer is not None:
            timer("level_0")
        num_levels = len(levels)
        for k in range(1, num_levels):
            eq, ineq = stack_level(levels[k], n) if stacked is None else stacked[k]
            nz = N.shape[1]
            if nz == 0:
                costs[k] = _stacked_cost(eq, ineq, x)
                if timer is not None:
                    timer(_LEVEL_NAMES[k] if k < len(_LEVEL_NAMES) else f"level_{k}")
                continue
            A, b = _c(eq.A), _c(eq.b)
            mi = ineq.C.shape[0]
            last = k + 1 == num_levels
            if not mi:
                # Fast path: the unconstrained least-squares optimum, kept if it satisfies the
                # hard inequalities to 1e-9 (then it is a minimiser of the constrained level too).
                status, x_next, N_next, cost, AN, r = kernels.least_squares_level(
                    A, b, x, N, last, self.rank_tol, hard_C, hard_u, hard_l, 1e-9
                )
                if status == kernels.ACCEPTED:
                    x, N, costs[k] = x_next, N_next, cost
                    if timer is not None:
                        timer(_LEVEL_NAMES[k] if k < len(_LEVEL_NAMES) else f"level_{k}")
                    continue
            else:
                AN = A @ N  # (m, nz)
                r = b - A @ x
            z, exitflag = self._solve_qp(AN, r, N, x, ineq, hard_C, hard_u, hard_l)
            if exitflag not in _DAQP_OK:
                if k == 1:
                    raise HQPError(
                        f"level 1: DAQP exitflag {exitflag} (hard constraints infeasible?)",
                        _snapshot(levels),
                    )
                messages.append(f"level {k} skipped (DAQP exitflag {exitflag})")
                logger.debug("HQP level %d skipped: DAQP exitflag %d", k, exitflag)
                costs[k:] = [level_cost(lv, x) for lv in levels[k:]]
                break
            x = x + N @ z[:nz]
            e = A @ x
            e -= b
            if mi:
                w = z[nz:]
                slack_margin = 1e-9 * (1.0 + np.abs(w))
                hard_C = np.vstack([hard_C, ineq.C])
                hard_u = np.concatenate([hard_u, ineq.upper + w + slack_margin])
                hard_l = np.concatenate([hard_l, ineq.lower + w - slack_margin])
                costs[k] = float(e @ e + w @ w)
            else:
                costs[k] = float(e @ e)
            if not last and AN.shape[0]:
                # eliminate the optimal values of this level's equality tasks: z ∈ null(A N)
                N = kernels.eliminate(AN, N, self.rank_tol)
            if timer is not None:
                timer(_LEVEL_NAMES[k] if k < len(_LEVEL_NAMES) else f"level_{k}")
        return HQPSolution(x, np.array(costs), True, "; ".join(messages) or "ok")


_LEVEL_NAMES = tuple(f"level_{k}" for k in range(16))  # the timer's keys, made once
_c = np.ascontiguousarray  # the compiled kernels take C-ordered arrays (one compilation each)


def _kernels():
    """:mod:`rollwalk.wbc.hqp_kernels`, imported on first use (it pulls in numba)."""
    from rollwalk.wbc import hqp_kernels

    return hqp_kernels


def _snapshot(levels: list[Level]) -> list[Level]:
    """A copy of the problem for :class:`HQPError` (tasks may reuse their arrays next tick)."""

    def copy_rows(rows):
        return type(rows)(*(None if a is None else np.array(a) for a in rows))

    return [Level([WeightedTask(t.name, copy_rows(t.rows), t.weight) for t in lv.tasks]) for lv in levels]
