"""The robot's layer of a scenario configuration: the values that follow from the robot's size.

A configuration names its robot (``robot = "upkie"``, ``--robot``, ``--set robot=…``). The
defaults of every scenario are the shipped robot's; for another robot :func:`apply_robot`
replaces each robot-dependent value that still has the shipped default by the robot's own:

* ``planner.com_height``, ``wheel_radius``, ``clearance``, ``mass``: measured on the model at
  the nominal pose (:meth:`PlannerConfig.from_robot_model`);
* ``planner.wheel_acceleration_max`` (the LQR's saturation): half of what the wheel torques can
  give the whole mass, ``0.5 Σ τ_max / (r m)``, at most the shipped 20 m/s²;
* ``planner.zmp_offset_max``: the shipped lean ratio (0.12 m at 0.542 m) times the CoM height;
* ``planner.mpc_dt``: the shipped Cart-LIPM MPC's sampling time (0.02 s) times
  ``sqrt(z_c / 0.542 m)``, so that ``ω·dt`` (and the horizon ``ω·N·dt``) is the shipped
  robot's: Upkie (z_c 0.306 m, ω 5.7 1/s) fell at 0.91 s rolling in MuJoCo with 0.02 s and
  passed with 0.015 s (and 0.01 s) in both simulators (its spec keeps the LQR: upkie.toml);
* ``planner.velocity_max``: the wheels' velocity limit times the radius, at most 6 m/s;
* ``terrain.max_height``: half the wheel radius;
* ``fall.min_base_height``: half the nominal base height (the shipped 0.45 m is 0.51 × 0.89 m);
* for a robot that cannot step (modes without ``"step"``: no lateral leg joint, no lateral
  wheel slip) the rows its kinematics cannot serve: ``wbc.stance_wheel_axes = 1`` (a wheel
  centre's y follows the base), no feedback on the CoM's y (``wbc.com_kp``/``com_kd`` y = 0),
  and ``wbc.hard_rank_tolerance = 1e-3``: the two wheels' lateral rolling rows are nearly one
  (the structure fixes the wheels' lateral separation), so the cascade treats them as one
  (:class:`rollwalk.wbc.hqp.CascadeSolver`);
* for a robot whose leg joints all turn about the wheels' axle direction (planar legs: no hip
  yaw, no lateral joint) the ``coaxial_wheels`` task at level 1 with the wheel heading's weight
  (its gains are the swing wheel's):
  both axles stay parallel to the base, so the robot turns only while its wheels share one
  axle line (:class:`rollwalk.wbc.wheel_tasks.CoaxialWheelsTask`);
* then the spec's own ``[planner]``, ``[wbc]`` and ``[fall]`` tables.

A value the user set (TOML file, ``--set``) differs from the default and is kept; a value set
to exactly the shipped default is taken for the default (the one case this cannot tell apart).
The shipped robot's layer is empty: its runs are unchanged.
"""

from __future__ import annotations

import copy
import math
from typing import Any

import numpy as np

from rollwalk.config import get_value, set_value
from rollwalk.errors import ConfigError
from rollwalk.robot.catalog import figures, robot_model
from rollwalk.robot.model import RobotModel
from rollwalk.robot.spec import RobotSpec, load_spec

SHIPPED_COM_HEIGHT = 0.542  # [m] docs/robot.md
SHIPPED_ZMP_OFFSET_MAX = 0.12  # [m] PlannerConfig.zmp_offset_max
SHIPPED_MPC_DT = 0.02  # [s] PlannerConfig.mpc_dt
MAX_WHEEL_ACCELERATION = 20.0  # [m/s²] the shipped default
MAX_SPEED = 6.0  # [m/s]
HARD_RANK_TOLERANCE_NO_LATERAL_JOINT = 1e-3  # [-] relative level-0 pivot (wbc.hard_rank_tolerance)


def robot_layer(spec: RobotSpec, robot: RobotModel) -> dict[str, Any]:
    """Dotted config key → value for ``robot`` (module docstring); {} for the shipped robot."""
    if spec.is_default:
        return {}
    f = figures(robot)
    wheel_v = list(robot.wheel_joint_indices)
    wheel_force = float(sum(robot.effort_limit[wheel_v])) / robot.wheel_radius  # [N]
    speed = float(min(robot.velocity_limit[wheel_v])) * robot.wheel_radius  # [m/s]
    layer: dict[str, Any] = {
        "planner.com_height": f["com_height"],
        "planner.wheel_radius": robot.wheel_radius,
        "planner.clearance": f["track"],
        "planner.mass": f["mass"],
        "planner.wheel_acceleration_max": min(MAX_WHEEL_ACCELERATION, 0.5 * wheel_force / f["mass"]),
        "planner.zmp_offset_max": SHIPPED_ZMP_OFFSET_MAX * f["com_height"] / SHIPPED_COM_HEIGHT,
        "planner.mpc_dt": SHIPPED_MPC_DT * math.sqrt(f["com_height"] / SHIPPED_COM_HEIGHT),
        "planner.velocity_max": min(MAX_SPEED, speed),
        "terrain.max_height": 0.5 * robot.wheel_radius,
        "fall.min_base_height": 0.5 * f["base_height"],
    }
    if not spec.supports("step"):
        # no lateral leg joint: a wheel centre's y is the base's y (and roll), so the stance
        # wheel-centre task keeps its x row only (its y rows would fight the CoM and base tasks)
        layer["wbc.stance_wheel_axes"] = 1
        # nor can it push its CoM sideways (the wheels do not slip sideways, the legs have no
        # lateral joint): the CoM task's y row gets no feedback, only the planned acceleration
        # (with feedback it shifted the weight from wheel to wheel: Upkie fell in PyBullet's
        # `rolling` at 3.5 s, and passed without it)
        kp, kd = reference_gains()
        layer["wbc.com_kp"] = (kp[0], 0.0, kp[2])
        layer["wbc.com_kd"] = (kd[0], 0.0, kd[2])
        # the structure fixes the wheels' lateral separation: their two lateral rolling rows are
        # nearly one (their relative pivot lies between 1e-5 and 1e-4: the tolerance's basin
        # is 1e-4 … 1e-2, docs/robots.md); solved as two, their small disagreement
        # came back amplified ~10³× (Upkie and Cookie fell standing in PyBullet at 1–2 s)
        layer["wbc.hard_rank_tolerance"] = HARD_RANK_TOLERANCE_NO_LATERAL_JOINT
    if planar_legs(robot):
        # the legs' scissor mode gates the turn (CoaxialWheelsTask docstring): held as firmly as
        # the wheel heading it serves (without it Upkie's wheels came 6.4 mm apart 0.16 s into a
        # 0.5 rad/s turn at 1.5 m/s and it fell, MuJoCo; 10 mm and a fall in PyBullet;
        # docs/robots.md "Steering")
        layer["wbc.levels"] = {"coaxial_wheels": 1}
        layer["wbc.weights"] = {"coaxial_wheels": reference_weight("wheel_heading")}
    for section in ("planner", "wbc", "fall"):
        for key, value in getattr(spec, section).items():
            layer[f"{section}.{key}"] = value
    return layer


def planar_legs(robot: RobotModel, tolerance: float = 1e-6) -> bool:
    """True when every actuated joint turns about the wheels' axle direction at the nominal
    pose (|cross product| ≤ ``tolerance``): the legs move in the base's sagittal plane only."""
    import pinocchio as pin

    model = robot.pin_model
    data = model.createData()
    q = robot.nominal_configuration()
    pin.computeJointJacobians(model, data, q)
    axes = []
    for name in robot.actuated_joint_names:
        joint = model.getJointId(name)
        J = pin.getJointJacobian(model, data, joint, pin.ReferenceFrame.WORLD)
        axes.append(J[3:6, model.joints[joint].idx_v])
    axle = axes[robot.wheel_joint_indices[0]]
    return all(float(np.linalg.norm(np.cross(axis, axle))) <= tolerance for axis in axes)


def reference_weight(task: str) -> float:
    """The shipped WBC's double-support weight of ``task``."""
    from rollwalk.wbc import WBCConfig

    return float(WBCConfig().weights[task])


def reference_gains() -> tuple[tuple[float, ...], tuple[float, ...]]:
    """The shipped WBC's CoM gains (kp [1/s²], kd [1/s]) per world axis."""
    from rollwalk.wbc import WBCConfig

    wbc = WBCConfig()
    return tuple(wbc.com_kp), tuple(wbc.com_kd)


def apply_robot(config: Any, reference: Any) -> Any:
    """``config`` with its robot's layer applied where it still holds the default: ``reference``'s
    value (the same scenario's defaults for the shipped robot), or the value a previous call put
    there for another robot (a sweep's ``--grid robot=…`` on a prepared config). Changes
    ``config`` in place and returns it; ConfigError for an unknown robot or a spec key that is
    not a config key. The layer applied is kept as ``config._robot_layer`` (not a config key)."""
    spec = load_spec(config.robot)
    previous: dict[str, Any] = getattr(config, "_robot_layer", {})
    layer = {} if spec.is_default else robot_layer(spec, robot_model(config.robot))
    for key in set(previous) - set(layer):  # back to the shipped default
        if get_value(config, key) == previous[key]:
            set_value(config, key, copy.deepcopy(get_value(reference, key)))
    for key, value in layer.items():
        try:
            default = previous[key] if key in previous else get_value(reference, key)
        except ConfigError:
            raise ConfigError(f"robot {spec.name!r}: spec key {key!r} is not a config key") from None
        if get_value(config, key) == default:
            if isinstance(value, dict):  # a map (wbc.weights): the spec's entries over the defaults
                value = {**get_value(reference, key), **value}
            try:
                set_value(config, key, value)
            except ConfigError as exc:
                raise ConfigError(f"robot {spec.name!r} spec: {exc}") from None
            layer[key] = get_value(config, key)
    object.__setattr__(config, "_robot_layer", layer)
    return config
