"""The referee of a closed-loop run: what the simulator's ground truth says happened.

Contact classification (wheels on the ground, other bodies on the ground, anything on an
obstacle), fall detection, and — after the run — the ground-truth channels derived from the
logged true ``(q, v)``. The controller never sees any of this (docs/architecture.md, "The
runner").
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from rollwalk.log import TickLog
from rollwalk.robot import RobotModel
from rollwalk.robot.state import state_from_qv
from rollwalk.scenarios.scenario import FallConfig
from rollwalk.sim.terrain import GROUND_NAMES, Terrain

WHEEL_CONTACT_FORCE_MIN = 1.0  # [N] a wheel "touches" the ground above this normal force


class Referee:
    """Judges each tick from the simulator's truth (``classify_contacts``, ``fall_reason``) and
    fills the derived truth channels after the run (``derive_truth``)."""

    def __init__(self, robot: RobotModel, terrain: Terrain, fall: FallConfig) -> None:
        self.robot = robot
        self.terrain = terrain
        self.fall = fall
        self.flat_ground = terrain.heightfield is None and terrain.trench is None
        self._data = robot.pin_model.createData()

    def ground_height(self, x: float, y: float) -> float:
        """[m] the ground under (x, y)."""
        return 0.0 if self.flat_ground else float(self.terrain.height_at(x, y))

    def classify_contacts(self, contacts) -> tuple[np.ndarray, bool, bool]:
        """(wheel touches ground (2,), any non-wheel body touches ground, anything touches an obstacle)."""
        wheels = np.zeros(2, dtype=bool)
        non_wheel = False
        obstacle = False
        wheel_links = self.robot.wheel_body_names
        for contact in contacts:
            on_ground = contact.other in GROUND_NAMES
            if contact.robot_body in wheel_links:
                if on_ground and contact.normal_force > WHEEL_CONTACT_FORCE_MIN:
                    wheels[wheel_links.index(contact.robot_body)] = True
            elif on_ground:
                non_wheel = True
            if not on_ground:
                obstacle = True
        return wheels, non_wheel, obstacle

    def fall_reason(self, q: np.ndarray, ground: float, non_wheel: bool) -> str:
        """Why the run counts as a fall ("" if it does not): base height above the ground under
        it, tilt of the base z axis from the vertical, or a non-wheel body on the ground."""
        f = self.fall
        # q·q is finite only if every entry is (it overflows for |q| > 1e154: then ask each)
        if not math.isfinite(q.dot(q)) and not np.isfinite(q).all():
            return "simulation state is not finite"
        z, qx, qy = q[2:5].tolist()  # Python floats: the same arithmetic as on NumPy scalars
        if z - ground < f.min_base_height:
            return f"base height {z - ground:.3f} m < {f.min_base_height} m"
        # xyzw: the base z axis' world z component is 1 − 2(qx² + qy²)
        tilt = math.acos(max(-1.0, min(1.0, 1.0 - 2.0 * (qx * qx + qy * qy))))
        if tilt > f.max_tilt_rad:
            return f"tilt {tilt:.2f} rad > {f.max_tilt_rad} rad"
        if non_wheel:
            return "a body other than a wheel touched the ground"
        return ""

    def derive_truth(self, log: TickLog) -> None:
        """Fill the ground-truth channels derived from the logged true ``(q, v)`` — CoM, base
        orientation and world velocity, wheel centres, ground height under the wheels — after
        the run, so that the control loop does not pay for them."""
        robot, data = self.robot, self._data
        q_all, v_all = log["q_true"], log["v_true"]
        ch = {
            name: log.channel(name)
            for name in (
                "com_position_true",
                "com_velocity_true",
                "base_rpy_true",
                "base_velocity_true",
                "wheel_centre_true",
                "ground_height",
            )
        }
        for row in range(log.size):
            truth = state_from_qv(robot, 0.0, q_all[row], v_all[row], data=data)
            ch["com_position_true"][row] = truth.com_position_world
            ch["com_velocity_true"][row] = truth.com_velocity_world
            ch["base_velocity_true"][row] = truth.base_linear_velocity_world
            ch["wheel_centre_true"][row] = truth.wheel_centre_position_world
            ch["base_rpy_true"][row] = pin.rpy.matrixToRpy(pin.Quaternion(q_all[row, 3:7]).toRotationMatrix())
        wheels = ch["wheel_centre_true"][: log.size]
        ch["ground_height"][: log.size, 0] = (
            0.0
            if self.flat_ground
            else np.mean(self.terrain.height_at(wheels[:, :, 0], wheels[:, :, 1]), axis=1)
        )
