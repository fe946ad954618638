"""The hierarchical QP against independent solves (SciPy + ProxQP) on random problems.

Reference: level ``k`` solved alone (SciPy nullspace of the equalities, then ProxQP) over
``(ξ, w)`` with level 0 hard and the higher levels' optimal sets as constraints (``A_j ξ =
A_j ξ_ref``; inequality rows with a positive optimal slack as equalities, the others with their
bounds), using the reference's own optima of the higher levels. Each level's optimal cost must
match.
"""

from __future__ import annotations

import numpy as np
import proxsuite
import pytest
import scipy.linalg

from rollwalk.wbc.hqp import (
    CascadeSolver,
    Equality,
    Inequality,
    Level,
    WeightedTask,
    level_cost,
    stack_level,
)
from rollwalk.wbc.hqp_daqp import DaqpHierarchicalSolver

N = 10


def random_problem(rng: np.random.Generator, conflicting: bool = True) -> list[Level]:
    """Level 0: 3 equalities + 8 two-sided inequalities (feasible by construction); levels 1–3
    weighted equality and inequality tasks that conflict with each other."""
    x_feasible = rng.normal(size=N)
    A0 = rng.normal(size=(3, N))
    C0 = rng.normal(size=(8, N))
    c0 = C0 @ x_feasible
    level0 = Level(
        [
            WeightedTask("eq0", Equality(A0, A0 @ x_feasible)),
            WeightedTask(
                "box0", Inequality(C0, c0 + rng.uniform(0.1, 1.0, 8), c0 - rng.uniform(0.1, 1.0, 8))
            ),
        ]
    )
    levels = [level0]
    for k, (m_eq, m_in) in enumerate([(2, 2), (2, 2), (N, 0)], start=1):
        tasks = [
            WeightedTask(
                f"eq{k}",
                Equality(rng.normal(size=(m_eq, N)), 3 * rng.normal(size=m_eq)),
                rng.uniform(0.5, 3.0, m_eq),
            )
        ]
        if m_in:
            C = rng.normal(size=(m_in, N))
            upper = (C @ x_feasible - 2.0) if conflicting else (C @ x_feasible + 1.0)
            tasks.append(WeightedTask(f"in{k}", Inequality(C, upper), rng.uniform(0.5, 2.0)))
        tasks.append(WeightedTask(f"eq{k}b", Equality(rng.normal(size=(1, N)), rng.normal(size=1)), 0.7))
        levels.append(Level(tasks))
    return levels


def _weighted_ineq(level: Level):
    _, ineq = stack_level(level, N)
    return ineq


def reference_cascade(levels: list[Level]) -> tuple[np.ndarray, list[float]]:
    """Lexicographic solve by SciPy + ProxQP, one level at a time (independent of hqp's algorithms)."""
    eq0, in0 = stack_level(levels[0], N, hard=True)
    eq_rows, eq_rhs = [eq0.A], [eq0.b]
    in_rows, in_u, in_l = [in0.C], [in0.upper], [in0.lower]
    costs = [0.0]
    x = None
    for level in levels[1:]:
        eq, ineq = stack_level(level, N)
        mi = ineq.C.shape[0]
        nvar = N + mi
        H = np.zeros((nvar, nvar))
        H[:N, :N] = eq.A.T @ eq.A
        H[N:, N:] = np.eye(mi)
        H += 1e-12 * np.eye(nvar)
        g = np.zeros(nvar)
        g[:N] = -eq.A.T @ eq.b
        A = np.hstack([np.vstack(eq_rows), np.zeros((sum(r.shape[0] for r in eq_rows), mi))])
        b = np.concatenate(eq_rhs)
        C = np.vstack(
            [
                np.hstack([np.vstack(in_rows), np.zeros((sum(r.shape[0] for r in in_rows), mi))]),
                np.hstack([ineq.C, -np.eye(mi)]),
            ]
        )
        u = np.concatenate(in_u + [ineq.upper])
        lo = np.concatenate(in_l + [ineq.lower])
        # equalities eliminated by SciPy (SVD nullspace), inequalities left to ProxQP
        Z = scipy.linalg.null_space(A)
        z_p = np.linalg.lstsq(A, b, rcond=None)[0]
        if Z.shape[1] == 0:  # no freedom left
            x = z_p[:N]
            e = eq.A @ x - eq.b
            costs.append(float(e @ e))
            continue
        lo = np.maximum(lo, -1e6)  # ProxQP misreads huge bounds as infeasibility
        qp = proxsuite.proxqp.dense.QP(Z.shape[1], 0, C.shape[0])
        qp.settings.eps_abs = 1e-9
        qp.settings.eps_rel = 0.0
        qp.settings.eps_primal_inf = 1e-15  # its infeasibility test trips on thin feasible sets
        qp.settings.max_iter = 100000
        qp.init(Z.T @ H @ Z, Z.T @ (H @ z_p + g), None, None, C @ Z, lo - C @ z_p, u - C @ z_p)
        qp.solve()
        assert qp.results.info.pri_res < 1e-7, qp.results.info.status
        result = qp.results
        sol = z_p + Z @ result.x
        x, w = sol[:N], sol[N:]
        e = eq.A @ x - eq.b
        costs.append(float(e @ e + w @ w))
        eq_rows.append(eq.A)
        eq_rhs.append(eq.A @ x)
        if mi:
            # optimal set of the level: rows with a positive optimal slack hold with equality
            # (a smaller violation would lower the cost), the others keep their bounds
            violated = w > 1e-8
            eq_rows.append(ineq.C[violated])
            eq_rhs.append(ineq.upper[violated] + w[violated])
            in_rows.append(ineq.C[~violated])
            in_u.append(ineq.upper[~violated] + 1e-9)
            in_l.append(ineq.lower[~violated])
    return x, costs


@pytest.mark.parametrize("seed", range(8))
@pytest.mark.parametrize("solver", [CascadeSolver(), DaqpHierarchicalSolver()], ids=lambda s: s.name)
def test_each_level_matches_an_independent_lexicographic_solve(seed, solver):
    levels = random_problem(np.random.default_rng(seed))
    x_ref, costs_ref = reference_cascade(levels)
    solution = solver.solve(levels, N)
    assert solution.success
    eq0, in0 = stack_level(levels[0], N, hard=True)
    np.testing.assert_allclose(eq0.A @ solution.x, eq0.b, atol=1e-7)
    assert np.all(in0.C @ solution.x <= in0.upper + 1e-7)
    assert np.all(in0.C @ solution.x >= in0.lower - 1e-7)
    for k in range(1, len(levels)):
        cost = level_cost(levels[k], solution.x)
        assert cost == pytest.approx(costs_ref[k], rel=1e-5, abs=1e-7), f"level {k}"
        assert solution.level_costs[k] == pytest.approx(cost, rel=1e-6, abs=1e-8)
    # the last level is strictly convex: the optimum itself is unique
    np.testing.assert_allclose(solution.x, x_ref, atol=1e-5 * (1 + np.abs(x_ref).max()))


@pytest.mark.parametrize("seed", range(4))
def test_an_infeasible_lower_level_never_degrades_a_higher_one(seed):
    rng = np.random.default_rng(100 + seed)
    levels = random_problem(rng)
    base = CascadeSolver().solve(levels, N)
    # a lower level that contradicts everything above it (and itself)
    A = rng.normal(size=(2 * N, N))
    extra = Level(
        [
            WeightedTask("wild", Equality(A, 1e3 * rng.normal(size=2 * N)), 10.0),
            WeightedTask("wild_in", Inequality(A[:3], -1e4 * np.ones(3)), 10.0),
        ]
    )
    for solver in (CascadeSolver(), DaqpHierarchicalSolver()):
        worse = solver.solve(levels[:-1] + [extra, levels[-1]], N)
        for k in range(1, len(levels) - 1):
            assert level_cost(levels[k], worse.x) == pytest.approx(base.level_costs[k], rel=1e-5, abs=1e-7)


def test_redundant_tasks_are_harmless():
    """Duplicated rows (rank-deficient A N) in a level, and an equality repeated from level 0."""
    rng = np.random.default_rng(7)
    levels = random_problem(rng, conflicting=False)
    eq1 = levels[1].tasks[0].rows
    A_dup = np.vstack([eq1.A, eq1.A[:2]])
    b_dup = np.concatenate([eq1.b, eq1.b[:2]])
    A0 = levels[0].tasks[0].rows.A
    levels[1].tasks.append(WeightedTask("dup", Equality(A_dup, b_dup), 1.0))
    levels[2].tasks.append(WeightedTask("level0_again", levels[0].tasks[0].rows, 1.0))
    x_ref, costs_ref = reference_cascade(levels)
    solution = CascadeSolver().solve(levels, N)
    for k in range(1, len(levels)):
        assert level_cost(levels[k], solution.x) == pytest.approx(costs_ref[k], rel=1e-5, abs=1e-7)
    assert A0.shape == (3, N)


def test_near_redundant_hard_rows_are_merged_with_a_hard_rank_tolerance():
    """Two hard rows that are nearly one (a second row = the first + 1e-5 of another
    direction) and disagree by 1e-3: solved as independent they need a solution of norm
    ~1e-3 / 1e-5 = 100; with ``hard_rank_tol`` above their pivot one row is dropped, the
    solution stays O(1) and the disagreement is reported as level 0's cost."""
    rng = np.random.default_rng(3)
    a, d = rng.normal(size=N), rng.normal(size=N)
    a /= np.linalg.norm(a)
    d -= (d @ a) * a
    d /= np.linalg.norm(d)
    A0 = np.vstack([a, a + 1e-5 * d])
    b0 = np.array([1.0, 1.0 + 1e-3])
    target = rng.normal(size=N)
    levels = [
        Level([WeightedTask("pair", Equality(A0, b0))]),
        Level([WeightedTask("reg", Equality(np.eye(N), target), 1.0)]),
    ]
    strict = CascadeSolver().solve(levels, N)
    merged = CascadeSolver(hard_rank_tol=1e-3).solve(levels, N)
    np.testing.assert_allclose(A0 @ strict.x, b0, atol=1e-9)  # both rows held exactly
    assert abs(strict.x @ d) == pytest.approx(100.0, rel=0.01)
    assert abs(merged.x @ d - target @ d) < 1e-3  # the weak direction left to the next level
    assert min(abs(A0[0] @ merged.x - 1.0), abs(A0[1] @ merged.x - 1.001)) < 1e-12  # one row held
    assert merged.level_costs[0] == pytest.approx(1e-6, rel=0.01)  # (1e-3)², the accepted disagreement
