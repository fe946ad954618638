"""Fixtures: the robot and synthetic ground-truth trajectories (see ``synthetic_motion``)."""

from __future__ import annotations

import pytest
from synthetic_motion import (
    Trajectory,
    make_trajectory,
    ramp_then_cruise,
    rolling_leg_velocity,
    swinging_leg_velocity,
    walking_leg_velocity,
    walking_stance,
)

from rollwalk.robot.model import RobotModel


@pytest.fixture(scope="session")
def robot() -> RobotModel:
    return RobotModel.default()


@pytest.fixture(scope="session")
def rolling_trajectory(robot: RobotModel) -> Trajectory:
    """Both wheels rolling: 0 → 1 m/s at 1 m/s², then cruising; legs flexing. 2.5 s."""
    return make_trajectory(robot, 2.5, rolling_leg_velocity(robot), ramp_then_cruise(1.0, 1.0))


@pytest.fixture(scope="session")
def turning_trajectory(robot: RobotModel) -> Trajectory:
    """Both wheels rolling at 0.8 m/s world-x while yawing at 0.4 rad/s. 2 s."""
    return make_trajectory(
        robot, 2.0, rolling_leg_velocity(robot), ramp_then_cruise(2.0, 0.8), yaw_rate=lambda t: 0.4
    )


@pytest.fixture(scope="session")
def walking_trajectory(robot: RobotModel) -> Trajectory:
    """Walking in place on locked wheels (point feet): DS 0.1 s, then 0.35 s steps. 2.2 s."""
    step, ds = 0.35, 0.1
    return make_trajectory(
        robot,
        2.2,
        walking_leg_velocity(robot, step, ds),
        forward_speed=None,
        stance=walking_stance(step, ds),
        locked_wheels=True,
    )


@pytest.fixture(scope="session")
def swing_trajectory(robot: RobotModel) -> Trajectory:
    """Left wheel rolling (0 → 0.6 m/s), right leg swinging in the air, its wheel spinning. 2 s."""
    return make_trajectory(
        robot,
        2.0,
        swinging_leg_velocity(robot),
        ramp_then_cruise(1.0, 0.6),
        stance=(True, False),
        swing_wheel_speed=5.0,
    )
