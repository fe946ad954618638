"""The robot state every layer above the estimator consumes."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class RobotState:
    """Estimated (or, when explicitly asked for, ground-truth) state of the robot.

    ``q`` and ``v`` follow Pinocchio's conventions (``rollwalk.robot.model``): base
    quaternion xyzw, base twist in the **base** frame, wheels as (cos, sin) in ``q``.
    The world-frame fields are derived from ``q, v`` by the estimator, once per tick.
    """

    time_s: float  # [s]
    q: np.ndarray  # (nq,)
    v: np.ndarray  # (nv,)
    com_position_world: np.ndarray  # (3,) [m]
    com_velocity_world: np.ndarray  # (3,) [m/s]
    base_linear_velocity_world: np.ndarray  # (3,) [m/s]
    base_angular_velocity_world: np.ndarray  # (3,) [rad/s]
    wheel_centre_position_world: np.ndarray  # (2, 3) [m], rows (left, right)
    wheel_contact: np.ndarray  # (2,) bool, wheels believed to be on the ground (left, right)
    # k_G (3,) [kg m²/s]: the centroidal angular momentum, world axes (Pinocchio's hg.angular);
    # the footstep planner's ALIP state uses it (rollwalk.planning.planner)
    centroidal_angular_momentum_world: np.ndarray = field(default_factory=lambda: np.zeros(3))

    @property
    def base_position_world(self) -> np.ndarray:
        return self.q[0:3]

    @property
    def base_quaternion_xyzw(self) -> np.ndarray:
        return self.q[3:7]


def state_from_qv(
    robot,
    time_s: float,
    q: np.ndarray,
    v: np.ndarray,
    wheel_contact: tuple[bool, bool] | np.ndarray = (True, True),
    data=None,
) -> RobotState:
    """A :class:`RobotState` with the world-frame fields derived from ``(q, v)`` by Pinocchio.

    Used for ground-truth states (``use_ground_truth``) and by the estimator once its base
    pose and twist are known. ``robot`` is a :class:`rollwalk.robot.RobotModel`.
    """
    import pinocchio as pin

    model = robot.pin_model
    data = robot.data if data is None else data
    com = pin.centerOfMass(model, data, q, v)
    com_velocity = data.vcom[0].copy()
    angular_momentum = pin.computeCentroidalMomentum(model, data).angular.copy()
    pin.updateFramePlacements(model, data)
    rotation = pin.Quaternion(q[3:7]).toRotationMatrix()
    return RobotState(
        time_s=float(time_s),
        q=np.array(q, dtype=float),
        v=np.array(v, dtype=float),
        com_position_world=com.copy(),
        com_velocity_world=com_velocity,
        base_linear_velocity_world=rotation @ v[0:3],
        base_angular_velocity_world=rotation @ v[3:6],
        wheel_centre_position_world=np.array([data.oMf[f].translation for f in robot.wheel_frame_ids]),
        wheel_contact=np.asarray(wheel_contact, dtype=bool),
        centroidal_angular_momentum_world=angular_momentum,
    )
