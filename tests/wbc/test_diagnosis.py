"""Per-task residuals of a WBC tick (rollwalk.wbc.diagnosis), against the solution directly."""

from __future__ import annotations

import numpy as np
import pytest
from test_controller import _standing

from rollwalk.robot.model import RobotModel
from rollwalk.wbc import WBCConfig, WholeBodyController
from rollwalk.wbc.diagnosis import format_residuals, task_residuals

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
