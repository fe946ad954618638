"""Per-task residuals of a WBC tick (rollwalk.wbc.diagnosis), against the solution directly."""

from __future__ import annotations

import numpy as np
import pytest
from test_controller import _hard_lock_config, _standing

from rollwalk.robot.model import RobotModel
from rollwalk.wbc import WBCConfig, WholeBodyController
from rollwalk.wbc.diagnosis import (
    format_infeasibility,
    format_residuals,
    hard_infeasibility,
    task_residuals,
)

ROBOT = RobotModel.default()


def test_residuals_of_a_standing_tick():
    state, refs = _standing()
    wbc = WholeBodyController(ROBOT, WBCConfig())
    with pytest.raises(ValueError, match="no successful"):
        task_residuals(wbc, refs)
    refs.com_position_world[0] += 0.01  # a CoM error: the CoM task asks for kp·0.01 m/s²
    wbc.compute(state, refs)
    residuals = {r.name: r for r in task_residuals(wbc, refs)}
    assert residuals["floating_base_dynamics"].residual < 1e-8
    assert residuals["torque_limits"].kind == "inequality" and residuals["torque_limits"].residual < 0
    com = residuals["com"]
    assert com.level == 1 and com.rows == 3
    c = wbc.configuration
    sol = wbc.last_solution
    achieved = c.com_jacobian @ sol.qdd + c.com_drift
    rows = wbc.build_levels_reference(refs)[1]
    b = next(t.rows.b for t in rows.tasks if t.name == "com")
    assert com.requested == pytest.approx(np.linalg.norm(b))
    assert com.residual == pytest.approx(np.linalg.norm(achieved - c.com_drift - b), abs=1e-9)
    table = format_residuals(list(residuals.values()))
    assert "floating_base_dynamics" in table and "holds" in table


def test_infeasible_tick_names_the_conflicting_constraints():
    """Standing with the wheels locked (walking, the lock as a hard constraint) while the left
    wheel spins at 40 rad/s: the lock asks q̈_W = −k q̇_W = −2000 rad/s², which needs far more
    than the wheel's 60 N m. The
    tick falls back; the least-violation LP finds the torque limits and the left lock in
    conflict (dropping either makes the rest feasible), not the right wheel's lock."""
    state, refs = _standing()
    refs.wheels_locked = True
    wheel_v = ROBOT.actuated_idx_v[list(ROBOT.wheel_joint_indices)]
    state.v[wheel_v[0]] = 40.0
    wbc = WholeBodyController(ROBOT, _hard_lock_config())
    wbc.compute(state, refs)
    assert wbc.last_solution.fallback
    report = hard_infeasibility(wbc, refs)
    by_name = {c.name: c for c in report.constraints}
    assert report.violation > 1.0
    lock = by_name["wheel_lock_left"]
    assert lock.kind == "equality" and lock.requested == pytest.approx(40.0 * wbc.config.wheel_lock_gain)
    assert lock.without <= 1e-9 and by_name["torque_limits"].without <= 1e-9
    assert by_name["wheel_lock_right"].without > 1.0
    assert by_name["torque_limits"].violation == pytest.approx(report.violation, rel=1e-6)
    table = format_infeasibility(report)
    assert "infeasible" in table and "wheel_lock_left" in table and "feasible" in table
    # the same tick with the wheel at rest is feasible, and the LP agrees
    state.v[wheel_v[0]] = 0.0
    wbc.compute(state, refs)
    assert not wbc.last_solution.fallback
    assert hard_infeasibility(wbc, refs).violation <= 1e-9
