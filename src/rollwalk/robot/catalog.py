"""The known robots as models, and their figures (``rollwalk robots``).

:func:`robot_model` builds a fresh :class:`RobotModel` from a known robot's name or a spec
path (the shipped robot: :meth:`RobotModel.default`); :func:`figures` gives its sizes at the
nominal pose.
"""

from __future__ import annotations

from typing import Any

from rollwalk.errors import ConfigError
from rollwalk.robot.model import RobotModel
from rollwalk.robot.spec import DEFAULT_ROBOT, known_robots, load_spec


def robot_model(name: str) -> RobotModel:
    """A fresh :class:`RobotModel` of the robot ``name`` (a known name or a spec path)."""
    if name == DEFAULT_ROBOT:
        return RobotModel.default()
    return RobotModel.from_spec(load_spec(name))


def figures(robot: RobotModel) -> dict[str, float]:
    """Sizes of a robot at its nominal pose: mass [kg], wheel radius [m], CoM and base heights
    [m], wheel track [m], wheel torque limit [N m]."""
    q = robot.nominal_configuration()
    wheels = robot.wheel_centre_positions_world(q)
    wheel_v = list(robot.wheel_joint_indices)
    return {
        "mass": robot.total_mass,
        "wheel_radius": robot.wheel_radius,
        "wheel_width": robot.wheel_width,
        "com_height": float(robot.com_position_world(q)[2]),
        "base_height": float(q[2]),
        "track": float(abs(wheels[0, 1] - wheels[1, 1])),
        "wheel_torque_limit": float(min(robot.effort_limit[wheel_v])),
        "actuated_joints": robot.num_actuated,
    }


def robot_figures_table() -> list[dict[str, Any]]:
    """One row per known robot: name, summary, modes and :func:`figures`; a robot whose URDF
    cannot be loaded (its package not installed) gets an ``error`` instead of figures."""
    rows = []
    for name in known_robots():
        spec = load_spec(name)
        row: dict[str, Any] = {"name": name, "summary": spec.summary, "modes": list(spec.modes)}
        try:
            row.update(figures(robot_model(name)))
        except ConfigError as exc:
            row["error"] = str(exc)
        rows.append(row)
    return rows
