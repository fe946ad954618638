"""Configuration.update's compiled copies out of pin.Data (configuration_kernels.configuration_terms)
against its Python branch (Pinocchio's frame calls): every attribute bitwise, on random
configurations and velocities, with and without the line-contact moment Jacobians."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from rollwalk.robot.model import RobotModel
from rollwalk.wbc.configuration import Configuration

ROBOT = RobotModel.default()
ATTRIBUTES = (
    "M", "h", "com_state", "com_jacobian", "base_rotation", "base_angular_velocity",
    "base_angular_jacobian", "base_angular_drift", "wheel_pose", "wheel_jacobian", "wheel_drift",
    "wheel_twist", "contact_jacobian", "moment_jacobian", "_contact_buffer", "wheel_joint_velocity",
)  # fmt: skip


def test_compiled_configuration_terms_are_pinocchios_floats():
    model = ROBOT.pin_model
    compiled, python = Configuration(ROBOT), Configuration(ROBOT)
    assert compiled._pin_views is not None  # the shipped robot takes the compiled path
    python._pin_views = None
    rng = np.random.default_rng(1)
    for k in range(200):
        q = pin.randomConfiguration(model, -3.0 * np.ones(model.nq), 3.0 * np.ones(model.nq))
        v = rng.normal(size=model.nv) * 3.0
        for config in (compiled, python):
            config.update(q, v, moments=bool(k % 2))
        for name in ATTRIBUTES:
            np.testing.assert_array_equal(getattr(compiled, name), getattr(python, name), err_msg=name)
