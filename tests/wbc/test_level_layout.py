"""The controller's preallocated level layout (``build_levels``) against the per-task assembly
(``build_levels_reference``, each task's ``compute``): the same stacked, weighted rows, in the
same order, for every contact pattern (double/left/right support, rolling or walking)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from rollwalk.benchmarks.wbc import default_states
from rollwalk.references import ContactPhase
from rollwalk.robot import RobotModel
from rollwalk.wbc import WBCConfig, WholeBodyController
from rollwalk.wbc.hqp import stack_level
from rollwalk.wbc.stack import num_variables

ROBOT = RobotModel.default()


@pytest.mark.parametrize(
    "settings",
    [
        {},
        {"camber_stance_wheels": True},
        {"nonholonomic_form": "paper", "rolling_velocity_gain": 5.0, "acceleration_damping": 2.0},
        {"stance_wheel_axes": 1, "weights": {"com": 1.0}},
        {"single_support_levels": {"com": 1, "base_yaw": 1, "base_orientation": 2, "posture": 2}},
    ],
)
def test_preallocated_levels_equal_the_per_task_assembly(settings):
    wbc = WholeBodyController(ROBOT, WBCConfig(**settings))
    phases = [ContactPhase.DS, ContactPhase.LS, ContactPhase.RS]
    for k, (state, refs) in enumerate(default_states(ROBOT, 24, seed=7)):
        refs = dataclasses.replace(refs, phase=phases[k % 3], wheels_locked=bool((k // 3) % 2))
        wbc.configuration.update(state.q, state.v)
        n = wbc.num_variables(refs)  # the moment block exists only in line-contact patterns
        assert n == (num_variables(ROBOT.nv, ROBOT.num_wheels) if refs.wheels_locked else ROBOT.nv + 6)
        reference = wbc.build_levels_reference(refs)
        T_ref, t0_ref = (np.array(a) for a in wbc.torque_limits.torque_map)
        rolling_ref = [np.array(r.A) for r in wbc._rolling_rows]
        fast = wbc.build_levels(refs)
        assert len(fast) == len(reference)
        for level, (a, b) in enumerate(zip(fast, reference, strict=True)):
            (ea, ia), (eb, ib) = stack_level(a, n, hard=level == 0), stack_level(b, n, hard=level == 0)
            np.testing.assert_array_equal(ea.A, eb.A)
            np.testing.assert_array_equal(ea.b, eb.b)
            np.testing.assert_array_equal(ia.C, ib.C)
            np.testing.assert_array_equal(ia.upper, ib.upper)
            np.testing.assert_array_equal(ia.lower, ib.lower)
        T, t0 = wbc.torque_limits.torque_map
        np.testing.assert_array_equal(T, T_ref[:, :n])  # the reference keeps the moment columns
        np.testing.assert_array_equal(t0, t0_ref)
        assert len(wbc._rolling_rows) == len(rolling_ref)
        for rows, A in zip(wbc._rolling_rows, rolling_ref, strict=True):
            np.testing.assert_array_equal(rows.A, A[:, :n])
