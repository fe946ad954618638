"""Line contact of a cylindrical tyre: moment Jacobians, their equivalence with two edge
contact points (how MuJoCo and PyBullet model the 4 cm cylinder), the bounds, and which contact
patterns use it."""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest
from test_controller import _check_equation_of_motion, _standing
from wbc_helpers import random_state

from rollwalk.references import ContactPhase, LocomotionMode, TaskReferences
from rollwalk.robot.model import RobotModel
from rollwalk.wbc import WBCConfig, WholeBodyController
from rollwalk.wbc.assembly import task_rows
from rollwalk.wbc.configuration import Configuration
from rollwalk.wbc.constraints import LineContact
from rollwalk.wbc.stack import force_slice, moment_slice, num_variables

ROBOT = RobotModel.default()
LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


@pytest.mark.parametrize("seed", range(4))
def test_moment_jacobian_is_the_wheel_angular_jacobian_on_heading_and_normal(seed):
    q, v = random_state(ROBOT, np.random.default_rng(seed))
    config = Configuration.from_state(ROBOT, q, v)
    data = ROBOT.pin_model.createData()
    pin.computeJointJacobians(ROBOT.pin_model, data, q)
    pin.updateFramePlacements(ROBOT.pin_model, data)
    for i, frame in enumerate(ROBOT.wheel_frame_ids):
        J_ang = pin.getFrameJacobian(ROBOT.pin_model, data, frame, LWA)[3:6]
        axle = data.oMf[frame].rotation[:, 1]
        heading = np.cross(axle, [0.0, 0.0, 1.0])
        heading /= np.linalg.norm(heading)
        np.testing.assert_allclose(config.moment_jacobian[i, 0], heading @ J_ang, atol=1e-12)
        np.testing.assert_allclose(config.moment_jacobian[i, 1], J_ang[2], atol=1e-12)


@pytest.mark.parametrize("seed", range(3))
def test_moments_are_a_pair_of_edge_forces(seed):
    """A moment M about ĥ (roll) is ±M/w vertical forces at the tyre edges C ± (w/2) ŷ_⊥; a moment
    about n (pivot) is ±M/w forces along ĥ there. Generalized forces compared through Pinocchio's
    point Jacobians of the two edge points (virtual work)."""
    q, v = random_state(ROBOT, np.random.default_rng(10 + seed), speed=0.0)
    config = Configuration.from_state(ROBOT, q, v)
    data = ROBOT.pin_model.createData()
    pin.computeJointJacobians(ROBOT.pin_model, data, q)
    pin.updateFramePlacements(ROBOT.pin_model, data)
    w, M = 0.04, 3.0
    n = np.array([0.0, 0.0, 1.0])
    for i, frame in enumerate(ROBOT.wheel_frame_ids):
        J = pin.getFrameJacobian(ROBOT.pin_model, data, frame, LWA)
        axle = data.oMf[frame].rotation[:, 1]
        heading = np.cross(axle, n) / np.linalg.norm(np.cross(axle, n))
        lateral = np.cross(n, heading)  # in the ground plane, across the tyre
        contact = config.contact_position[i] - data.oMf[frame].translation

        J_plus, J_minus = (J[0:3] - pin.skew(contact + s * 0.5 * w * lateral) @ J[3:6] for s in (1.0, -1.0))
        roll = J_plus.T @ (M / w * n) - J_minus.T @ (M / w * n)  # moment (w/2)·l × (M/w)n·2 = M (l × n)
        np.testing.assert_allclose(
            config.moment_jacobian[i, 0] * M * (np.cross(lateral, n) @ heading), roll, atol=1e-9
        )
        pivot = J_plus.T @ (M / w * heading) - J_minus.T @ (M / w * heading)  # moment M (l × ĥ)
        np.testing.assert_allclose(
            config.moment_jacobian[i, 1] * M * (np.cross(lateral, heading) @ n), pivot, atol=1e-9
        )


def test_line_contact_rows_bound_the_moments_by_the_normal_force():
    nv = ROBOT.nv
    config = Configuration(ROBOT)
    n = num_variables(nv, ROBOT.num_wheels)
    task = LineContact(1, width=0.04, cop_fraction=0.8, torsion_coefficient=0.3)
    rows = task_rows(task, config, TaskReferences(), n)
    x = np.zeros(n)
    x[force_slice(nv, 1).start + 2] = 100.0  # f_z [N]
    roll_max, yaw_max = 0.8 * 0.02 * 100.0, 0.3 * 0.02 * 100.0
    for roll, yaw, ok in [
        (roll_max, yaw_max, True),
        (-roll_max, -yaw_max, True),
        (1.01 * roll_max, 0, False),
        (0, -1.01 * yaw_max, False),
    ]:
        x[moment_slice(nv, ROBOT.num_wheels, 1)] = roll, yaw
        assert bool(np.all(rows.C @ x <= rows.upper + 1e-12)) is ok
    with pytest.raises(ValueError):
        LineContact(0, width=0.0, cop_fraction=0.8, torsion_coefficient=0.3)


def test_walking_uses_the_line_contact_and_rolling_the_point_contact():
    state, refs = _standing()
    wbc = WholeBodyController(ROBOT, WBCConfig())
    tau = wbc.compute(state, refs)  # rolling DS: point contacts
    assert not wbc.uses_line_contact(refs)
    np.testing.assert_allclose(wbc.last_solution.moments, 0.0, atol=1e-12)
    walk = dataclasses.replace(refs, mode=LocomotionMode.WALK, phase=ContactPhase.LS, wheels_locked=True)
    walk.wheel_centre_position_world[1, 2] += 0.02  # the right wheel in the air
    assert wbc.uses_line_contact(walk)
    tau = wbc.compute(state, walk)
    sol = wbc.last_solution
    assert sol.success
    _check_equation_of_motion(wbc, tau)
    np.testing.assert_allclose(sol.moments[1], 0.0, atol=1e-12)  # the swing wheel carries nothing
    f_z = sol.forces_world[0, 2]
    assert abs(sol.moments[0, 0]) <= 0.8 * 0.02 * f_z + 1e-9
    assert abs(sol.moments[0, 1]) <= 0.3 * 0.02 * f_z + 1e-9
    point = WholeBodyController(ROBOT, WBCConfig(contact_model="point"))
    point.compute(state, walk)
    np.testing.assert_allclose(point.last_solution.moments, 0.0, atol=1e-12)
    with pytest.raises(ValueError, match="contact_model"):
        WBCConfig(contact_model="plane")
