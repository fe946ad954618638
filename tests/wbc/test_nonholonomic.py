"""The rolling constraint (eq. 16–20) against Pinocchio's point kinematics.

A frame fixed in the wheel body at the current contact point C gives the *material* point's
velocity and acceleration. Rolling without slipping means that velocity is zero (eq. 17).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from wbc_helpers import random_state

from rollwalk.robot.model import RobotModel
from rollwalk.wbc.configuration import Configuration
from rollwalk.wbc.constraints import NonholonomicConstraint

ROBOT = RobotModel.default()
LWA = pin.LOCAL_WORLD_ALIGNED


def _material_point_model(config: Configuration, wheel: int) -> tuple[pin.Model, int]:
    """A copy of the model with a frame on the wheel body at the current contact point C."""
    model = pin.Model(ROBOT.pin_model)
    fid = config.wheel_frame_ids[wheel]
    frame = model.frames[fid]
    oMw = config.data.oMf[fid]
    offset_local = oMw.rotation.T @ config.contact_offset[wheel]
    placement = frame.placement * pin.SE3(np.eye(3), offset_local)
    new = model.addFrame(
        pin.Frame("contact_point", frame.parentJoint, fid, placement, pin.FrameType.OP_FRAME)
    )
    return model, new


def _parent_still_velocity(rng, wheel: int) -> np.ndarray:
    """v with only base translation and the wheel's spin: the wheel's parent link does not rotate."""
    v = np.zeros(ROBOT.nv)
    v[0:3] = rng.normal(size=3)
    v[ROBOT.actuated_idx_v[ROBOT.wheel_joint_indices[wheel]]] = rng.normal() * 10.0
    return v


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_paper_eq20_is_the_material_point_acceleration_when_the_parent_does_not_rotate(seed):
    """Eq. (20) = J_C q̈ + J̇_C q̇ of the wheel-body point C, when ω_parent = ω̇_parent = 0."""
    rng = np.random.default_rng(seed)
    q, _ = random_state(ROBOT, rng)
    for wheel in (0, 1):
        v = _parent_still_velocity(rng, wheel)
        a = _parent_still_velocity(rng, wheel)  # nor does it accelerate angularly
        config = Configuration.from_state(ROBOT, q, v)
        paper = NonholonomicConstraint(wheel, "paper")
        model, fid = _material_point_model(config, wheel)
        data = model.createData()
        pin.forwardKinematics(model, data, q, v, a)
        pin.updateFramePlacements(model, data)
        material = pin.getFrameClassicalAcceleration(model, data, fid, LWA).linear
        np.testing.assert_allclose(paper.jacobian(config) @ a + paper.drift(config), material, atol=1e-9)
        # on such motions the Jacobians agree: (J_W + [ŷ]ₓ r S_W) a = J_C a
        exact = NonholonomicConstraint(wheel, "exact")
        np.testing.assert_allclose(paper.jacobian(config) @ a, exact.jacobian(config) @ a, atol=1e-9)
        # ... but not the drift: the geometric contact point does not spin with the wheel, the
        # material point accelerates towards W by q̇_W² r (centripetal)
        qd_w = config.wheel_joint_velocity[wheel]
        np.testing.assert_allclose(
            exact.drift(config) - paper.drift(config), qd_w**2 * config.contact_offset[wheel], atol=1e-9
        )


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_contact_point_velocity_is_zero_when_the_velocity_constraint_holds(seed):
    """Project a random v onto ``J_C v = 0`` for both wheels (eq. 17); the wheel-body point at C
    then has zero velocity in Pinocchio, for any base and leg motion."""
    rng = np.random.default_rng(seed)
    q, v = random_state(ROBOT, rng)
    config = Configuration.from_state(ROBOT, q, v)
    J = np.vstack([config.contact_jacobian[0], config.contact_jacobian[1]])
    v = v - np.linalg.pinv(J) @ (J @ v)
    config.update(q, v)
    for wheel in (0, 1):
        model, fid = _material_point_model(config, wheel)
        data = model.createData()
        pin.forwardKinematics(model, data, q, v)
        pin.updateFramePlacements(model, data)
        np.testing.assert_allclose(pin.getFrameVelocity(model, data, fid, LWA).linear, 0.0, atol=1e-10)
        np.testing.assert_allclose(config.contact_point_velocity[wheel], 0.0, atol=1e-10)


def test_paper_velocity_form_ignores_the_parent_rotation():
    """With ω_W = ŷ_W q̇_W (eq. 16–17 as written), a leg that rotates about the wheel axis
    while the joint spin is zero is taken for a non-rolling wheel: the paper's Jacobian differs
    from J_C by the parent's angular velocity column terms."""
    rng = np.random.default_rng(5)
    q, v = random_state(ROBOT, rng)
    config = Configuration.from_state(ROBOT, q, v)
    paper = NonholonomicConstraint(0, "paper").jacobian(config)
    exact = NonholonomicConstraint(0, "exact").jacobian(config)
    assert np.abs(paper - exact).max() > 1e-3
