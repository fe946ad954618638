"""The controller's optimised tick against a straightforward reference cascade.

The reference stacks each level's weighted rows itself and solves the lexicographic
least-squares problem with SVD nullspaces (``scipy.linalg.null_space``) and minimum-norm
``lstsq``: no preallocation, no fast paths, no QR tricks. On every tick where its solution
satisfies the hard inequalities (torque limits, friction: then it is the cascade's solution),
the controller's torques must match it. The states are those of a short closed-loop rolling run
in MuJoCo and the benchmark's balancing states (10 % single support).
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg

from rollwalk.benchmarks.wbc import default_states
from rollwalk.robot import RobotModel
from rollwalk.wbc import WBCConfig, WholeBodyController
from rollwalk.wbc.hqp import Equality, Level

ROBOT = RobotModel.default()
RANK_TOL = 1e-9


def _rows(level: Level, hard: bool) -> tuple[np.ndarray, np.ndarray, list]:
    """Weighted equality rows (A, b) of a level and its inequality tasks."""
    A_rows, b_rows, inequalities = [], [], []
    for task in level.tasks:
        if not isinstance(task.rows, Equality):
            inequalities.append(task)
            continue
        w = (
            np.ones_like(task.rows.b)
            if hard
            else np.broadcast_to(np.asarray(task.weight, float), task.rows.b.shape)
        )
        A_rows.append(w[:, None] * task.rows.A)
        b_rows.append(w * task.rows.b)
    n = level.tasks[0].rows[0].shape[1]
    if not A_rows:
        return np.zeros((0, n)), np.zeros(0), inequalities
    return np.vstack(A_rows), np.concatenate(b_rows), inequalities


def reference_cascade(levels: list[Level]) -> tuple[np.ndarray, bool]:
    """The lexicographic least-squares solution ξ, and whether it meets level 0's inequalities."""
    A0, b0, hard_ineq = _rows(levels[0], hard=True)
    x = np.linalg.lstsq(A0, b0, rcond=None)[0]
    N = scipy.linalg.null_space(A0, rcond=RANK_TOL)
    for level in levels[1:]:
        A, b, ineq = _rows(level, hard=False)
        assert not ineq, "the reference handles equality tasks only"
        if N.shape[1] == 0 or A.shape[0] == 0:
            continue
        AN = A @ N
        z = np.linalg.lstsq(AN, b - A @ x, rcond=None)[0]
        x = x + N @ z
        N = N @ scipy.linalg.null_space(AN, rcond=RANK_TOL)
    feasible = True
    for task in hard_ineq:
        y = task.rows.C @ x
        lower = -np.inf if task.rows.lower is None else task.rows.lower
        feasible &= bool(np.all(y <= task.rows.upper + 1e-7) and np.all(y >= lower - 1e-7))
    return x, feasible


def _recorded_rolling_states():
    from rollwalk.benchmarks.closed_loop import record_wbc_inputs, scenario_config

    states, _ = record_wbc_inputs("rolling", "mujoco", 0.15)
    return scenario_config("rolling", "mujoco", 0.15).wbc, states


@pytest.mark.parametrize("source", ["recorded_rolling", "balancing"])
def test_controller_torques_match_the_reference_cascade(source):
    if source == "recorded_rolling":
        pytest.importorskip("mujoco")
        config, states = _recorded_rolling_states()
    else:
        config, states = WBCConfig(), default_states(ROBOT, 60, seed=3)
    wbc = WholeBodyController(ROBOT, config)
    checked = 0
    for state, refs in states:
        tau = wbc.compute(state, refs)
        assert wbc.last_solution.success
        x_ref, feasible = reference_cascade(wbc.last_levels)
        if not feasible:
            continue  # an inequality is active: the reference does not apply
        T, t0 = wbc.torque_limits.torque_map
        tau_ref = T @ x_ref + t0
        np.testing.assert_allclose(tau, tau_ref, rtol=1e-7, atol=1e-7 * (1.0 + np.abs(tau_ref).max()))
        np.testing.assert_allclose(wbc.last_solution.qdd, x_ref[: ROBOT.nv], rtol=1e-6, atol=1e-6)
        checked += 1
    # the recorded rolling run never saturates; the random balancing states sometimes do
    assert checked >= (len(states) if source == "recorded_rolling" else len(states) // 4)
