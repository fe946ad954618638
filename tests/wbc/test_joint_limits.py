"""Joint position limits as q̈ bounds (rollwalk.wbc.joint_limits), alone and inside the WBC."""

from __future__ import annotations

import numpy as np
import pytest
from test_controller import _standing

from rollwalk.planning.gait import ContactPhase
from rollwalk.references import TaskReferences
from rollwalk.robot.model import RobotModel
from rollwalk.wbc import WBCConfig, WholeBodyController
from rollwalk.wbc.assembly import task_rows
from rollwalk.wbc.configuration import Configuration
from rollwalk.wbc.joint_limits import JointPositionLimits
from rollwalk.wbc.stack import num_variables

ROBOT = RobotModel.default()


def _configuration(q: np.ndarray, v: np.ndarray) -> Configuration:
    config = Configuration(ROBOT)
    config.update(q, v)
    return config


def _rows(limits, config):
    return task_rows(limits, config, TaskReferences(), num_variables(ROBOT.nv, ROBOT.num_wheels))


def test_rows_cover_the_limited_joints_only():
    limits = JointPositionLimits(ROBOT)
    model = ROBOT.pin_model
    names = [n for n in ROBOT.actuated_joint_names if model.joints[model.getJointId(n)].nq == 1]
    assert limits.size == len(names) == 10  # the two continuous wheels have no limit
    C = _rows(limits, Configuration(ROBOT)).C
    assert np.all(C.sum(axis=1) == 1.0) and set(np.flatnonzero(C.any(axis=0))) == set(limits.idx_v)


def test_bound_stops_the_joint_at_its_limit_within_the_horizon():
    """Constant q̈ at the upper bound from (q, q̇) reaches q_max − margin after exactly h."""
    limits = JointPositionLimits(ROBOT, horizon_s=0.1, max_recovery=1e9, margin=0.01)
    state, _ = _standing()
    rng = np.random.default_rng(3)
    v = state.v.copy()
    v[limits.idx_v] = rng.uniform(-2.0, 2.0, limits.size)
    rows = _rows(limits, _configuration(state.q, v))
    h = limits.horizon_s
    q = state.q[limits.idx_q]
    reached_up = q + v[limits.idx_v] * h + 0.5 * rows.upper * h**2
    reached_down = q + v[limits.idx_v] * h + 0.5 * rows.lower * h**2
    np.testing.assert_allclose(reached_up, limits.upper_position, atol=1e-12)
    np.testing.assert_allclose(reached_down, limits.lower_position, atol=1e-12)
    assert np.all(rows.lower <= rows.upper)


def test_a_joint_beyond_its_limit_asks_at_most_the_recovery_acceleration():
    limits = JointPositionLimits(ROBOT, horizon_s=0.1, max_recovery=50.0)
    state, _ = _standing()
    q = state.q.copy()
    k = 0
    q[limits.idx_q[k]] = limits.upper_position[k] + 0.5  # 0.5 rad past the limit
    rows = _rows(limits, _configuration(q, state.v))
    assert rows.upper[k] == pytest.approx(-50.0)  # must move back, but no faster than 50 rad/s²
    assert rows.lower[k] <= rows.upper[k]


def test_wbc_solution_obeys_the_bounds_it_breaks_without_them():
    """Single support with the swing hip roll at 0.45 rad (limit 0.52) opening at 3 rad/s:
    without the rows the WBC asks the stance ankle roll (±0.26 rad) for −865 rad/s², far past
    what stops it inside its range within the horizon; with them every limited joint's q̈
    is inside its bounds."""
    state, refs = _standing()
    refs.phase = ContactPhase.LS
    model = ROBOT.pin_model
    hip = model.joints[model.getJointId("right_hip_roll")]
    state.q[hip.idx_q], state.v[hip.idx_v] = 0.45, 3.0
    limited = WholeBodyController(ROBOT, WBCConfig(joint_limits=True))
    free = WholeBodyController(ROBOT, WBCConfig(joint_limits=False))
    assert not [t for t in free.stack if isinstance(t, JointPositionLimits)]
    for wbc in (limited, free):
        wbc.compute(state, refs)
        assert not wbc.last_solution.fallback
    limits = limited.task("joint_limits")
    upper, lower = np.empty(limits.size), np.empty(limits.size)
    limits.bounds(limited.configuration, upper, lower)
    qdd = limited.last_solution.qdd[limits.idx_v]
    assert np.all(qdd <= upper + 1e-6) and np.all(qdd >= lower - 1e-6)
    qdd_free = free.last_solution.qdd[limits.idx_v]
    assert np.any((qdd_free > upper + 1.0) | (qdd_free < lower - 1.0))


def test_invalid_settings_are_rejected():
    with pytest.raises(ValueError, match="horizon"):
        JointPositionLimits(ROBOT, horizon_s=0.0)
    with pytest.raises(ValueError, match="joint_limit"):
        WBCConfig(joint_limit_horizon=-1.0)
    with pytest.raises(ValueError, match="joint_limit_margin"):
        WBCConfig(joint_limit_margin=-0.1)


def test_the_kernel_gives_the_bounds_of_the_python_implementation():
    """rows() writes its bounds with one compiled call: bit for bit JointPositionLimits.bounds,
    within the limits, beyond them (clipped at max_recovery) and with a NaN state."""
    limits = JointPositionLimits(ROBOT, horizon_s=0.05, max_recovery=40.0)
    rng = np.random.default_rng(3)
    clipped = 0
    for trial in range(60):
        q = ROBOT.nominal_configuration().copy()
        q[limits.idx_q] += rng.normal(0.0, 0.4 if trial % 2 else 0.05, limits.size)
        v = rng.normal(0.0, 3.0, ROBOT.nv)
        config = Configuration(ROBOT)
        config.update(q, v)
        if trial == 59:
            config.v[limits.idx_v[3]] = np.nan
        expected = np.empty((2, limits.size))
        limits.bounds(config, expected[0], expected[1])
        got = np.full((2, limits.size), -7.0)
        limits.rows(config, TaskReferences(), None, (got[0], got[1]))
        np.testing.assert_array_equal(got, expected)
        clipped += int(np.any(np.abs(expected) == 40.0))
    assert clipped > 5  # the clipping branches ran
