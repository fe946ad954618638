"""The robot: URDF asset and the Pinocchio-backed :class:`RobotModel`."""

from rollwalk.robot.model import DEFAULT_URDF, RobotModel

__all__ = ["DEFAULT_URDF", "RobotModel"]
