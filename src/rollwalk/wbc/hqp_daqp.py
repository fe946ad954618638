"""The cascade of :mod:`rollwalk.wbc.hqp` through one call of DAQP's hierarchical mode."""

from __future__ import annotations

import daqp
import numpy as np

from rollwalk.wbc.hqp import _DAQP_OK, Equality, HQPError, HQPSolution, Level, level_cost, stack_level


class DaqpHierarchicalSolver:
    """The same cascade through one call of DAQP's hierarchical mode (``break_points``).

    Variables ``X = [ξ, t]``; ``t`` (one per weighted row of levels 1..K−1) are defined by hard
    equalities ``t = W(Aξ − b)`` (inequality tasks: ``Wl ≤ WCξ − t ≤ Wu``) in DAQP's first level,
    together with level 0; level ``k`` is ``t_k = 0``, whose least-squares violation DAQP
    minimises. The last level is the final objective ``½‖W(Aξ − b)‖²`` (its inequality tasks,
    if any, get a level of their own before it). ``t`` gets a unit weight in that objective: it
    is pinned by the levels, and a tiny one would make DAQP's LDP transform ill-conditioned.
    DAQP softens every level with ``rho_soft = 1e-8``, so priorities hold to ≈1e-8 relative.
    """

    name = "daqp_hierarchical"

    def __init__(self, regularization: float = 1e-10) -> None:
        self.regularization = regularization

    def solve(self, levels: list[Level], n: int, timer=None, stacked=None) -> HQPSolution:  # noqa: ARG002
        eq0, ineq0 = stack_level(levels[0], n, hard=True)
        mid = [stack_level(lv, n) for lv in levels[1:-1]]
        last_eq, last_ineq = stack_level(levels[-1], n) if len(levels) > 1 else (None, None)
        # auxiliary rows
        aux_rows = [e.A.shape[0] + i.C.shape[0] for e, i in mid]
        if last_ineq is not None:
            aux_rows.append(last_ineq.C.shape[0])
        na = int(sum(aux_rows))
        N = n + na
        blocks_C, blocks_u, blocks_l, senses = [], [], [], []

        def add(C, u, lo, sense):
            blocks_C.append(C)
            blocks_u.append(u)
            blocks_l.append(lo)
            senses.append(np.full(len(u), sense, dtype=np.int32))

        # DAQP level 1: level 0 + auxiliary definitions
        m0 = eq0.A.shape[0]
        if m0:
            add(np.hstack([eq0.A, np.zeros((m0, na))]), eq0.b, eq0.b, 5)
        mi0 = ineq0.C.shape[0]
        if mi0:
            add(np.hstack([ineq0.C, np.zeros((mi0, na))]), ineq0.upper, ineq0.lower, 0)
        off = n
        aux_slices = []
        groups = list(mid) + (
            [(Equality(np.zeros((0, n)), np.zeros(0)), last_ineq)] if last_ineq is not None else []
        )
        for e, i in groups:
            me, mi = e.A.shape[0], i.C.shape[0]
            if me:
                C = np.zeros((me, N))
                C[:, :n] = e.A
                C[:, off : off + me] = -np.eye(me)
                add(C, e.b, e.b, 5)
            if mi:  # t ≥ Cξ − u  and  t ≤ Cξ − l: t is 0 at its level iff l ≤ Cξ ≤ u
                C = np.zeros((mi, N))
                C[:, :n] = i.C
                C[:, off + me : off + me + mi] = -np.eye(mi)
                add(C, i.upper, i.lower, 0)
            aux_slices.append((off, me, mi))
            off += me + mi
        break_points = [sum(len(u) for u in blocks_u)]
        for start, me, mi in aux_slices:
            rows = me + mi
            if rows == 0:
                continue
            C = np.zeros((rows, N))
            C[:, start : start + rows] = np.eye(rows)
            add(C, np.zeros(rows), np.zeros(rows), 5)  # t = 0, softened by DAQP at this level
            break_points.append(break_points[-1] + rows)
        H = np.zeros((N, N))
        f = np.zeros(N)
        if last_eq is not None and last_eq.A.shape[0]:
            H[:n, :n] = last_eq.A.T @ last_eq.A
            f[:n] = -(last_eq.A.T @ last_eq.b)
        # t is pinned by the levels; its weight only conditions DAQP's LDP transform (ε here
        # would make it ill-conditioned, like a singular ξ-block)
        scale = 1.0 + np.trace(H) / n
        H.flat[:: N + 1] += self.regularization * scale
        H[n:, n:] += scale * np.eye(na)
        C = np.vstack(blocks_C)
        upper = np.concatenate(blocks_u)
        lower = np.concatenate(blocks_l)
        sense = np.concatenate(senses)
        X, _, exitflag, _ = daqp.solve(
            H, f, C, upper, lower, sense, break_points=np.asarray(break_points, dtype=np.int32)
        )
        if timer is not None:
            timer("level_0")
        if exitflag not in _DAQP_OK:
            raise HQPError(f"DAQP hierarchical exitflag {exitflag}", levels)
        x = X[:n].copy()
        costs = np.array([level_cost(lv, x) for lv in levels])
        res = eq0.A @ x - eq0.b
        costs[0] = float(res @ res)
        return HQPSolution(x, costs, True, "ok")
