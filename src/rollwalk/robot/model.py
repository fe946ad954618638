"""The wheeled-biped robot model: one URDF, loaded by Pinocchio with a floating base.

Conventions (docs/architecture.md, "Conventions"):

* Pinocchio configuration ``q`` (nq = 21): ``[x, y, z, qx, qy, qz, qw]`` of the base in the
  world frame, then the actuated joints in :attr:`RobotModel.actuated_joint_names` order, each
  revolute joint as one angle and each continuous wheel joint as ``(cos θ, sin θ)``.
* Pinocchio velocity ``v`` (nv = 18): base linear and angular velocity **in the base frame**,
  then the 12 joint velocities.
* "Joint vectors" (shape (12,)) always follow :attr:`RobotModel.actuated_joint_names`; wheel
  angles in joint vectors are plain (unwrapped) angles [rad].
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import numpy as np
import pinocchio as pin

from rollwalk.constants import SIDES

ASSETS_DIR = Path(__file__).resolve().parent / "assets"
DEFAULT_URDF = ASSETS_DIR / "wheeled_biped.urdf"

LEGS = SIDES  # leg order of every (2, …) array
LEG_JOINTS = ("hip_roll", "hip_pitch", "hip_yaw", "knee", "ankle_roll", "wheel")

#: Nominal "rolling" posture per leg [rad]: knees bent so the legs act as suspension.
NOMINAL_LEG_POSTURE = {
    "hip_roll": 0.0,
    "hip_pitch": -0.65,
    "hip_yaw": 0.0,
    "knee": 0.9,
    "ankle_roll": 0.0,
    "wheel": 0.0,
}


@dataclass(frozen=True)
class JointIndex:
    """Where one actuated joint lives in Pinocchio's ``q`` and ``v`` vectors."""

    name: str
    idx_q: int  # first index in q
    nq: int  # 1 for revolute, 2 (cos, sin) for continuous
    idx_v: int  # index in v


@dataclass
class RobotModel:
    """The robot: Pinocchio model, joint/frame names, limits and wheel geometry.

    Build it with :meth:`default` (the shipped URDF) or :meth:`from_urdf`.
    """

    urdf_path: Path
    pin_model: pin.Model
    wheel_radius: float  # [m]
    actuated_joint_names: tuple[str, ...]
    joints: tuple[JointIndex, ...]
    effort_limit: np.ndarray  # (12,) [N m]
    velocity_limit: np.ndarray  # (12,) [rad/s]
    position_lower: np.ndarray  # (12,) [rad], -inf for wheels
    position_upper: np.ndarray  # (12,) [rad], +inf for wheels
    base_frame_name: str = "pelvis"
    imu_frame_name: str = "pelvis"  # the IMU sits at the pelvis origin, axes aligned with it
    wheel_frame_names: tuple[str, str] = ("left_wheel_link", "right_wheel_link")
    wheel_joint_names: tuple[str, str] = ("left_wheel", "right_wheel")
    wheel_width: float = 0.04  # [m] tyre width: the collision cylinder's length (both simulators
    # model its contact as two points at the tyre's edges; the WBC's line contact spans it)
    _data: pin.Data | None = field(default=None, repr=False)

    # ------------------------------------------------------------------ construction
    @classmethod
    def default(cls) -> RobotModel:
        """The shipped COMAN+-like wheeled biped (``assets/wheeled_biped.urdf``)."""
        return cls.from_urdf(DEFAULT_URDF, wheel_radius=0.08)

    @classmethod
    def from_urdf(cls, urdf_path: str | Path, wheel_radius: float) -> RobotModel:
        """Load a wheeled biped whose joints are named ``{left,right}_{hip_roll,...,wheel}``."""
        urdf_path = Path(urdf_path)
        if not urdf_path.is_file():
            raise FileNotFoundError(f"URDF not found: {urdf_path}")
        model = pin.buildModelFromUrdf(str(urdf_path), pin.JointModelFreeFlyer())
        names = tuple(f"{leg}_{j}" for leg in LEGS for j in LEG_JOINTS)
        joints = []
        for name in names:
            if not model.existJointName(name):
                raise ValueError(f"URDF {urdf_path} has no joint named {name!r}")
            jid = model.getJointId(name)
            joints.append(JointIndex(name, model.idx_qs[jid], model.nqs[jid], model.idx_vs[jid]))
        idx_v = np.array([j.idx_v for j in joints])
        continuous = np.array([j.nq == 2 for j in joints])
        lower = np.full(12, -np.inf)
        upper = np.full(12, np.inf)
        for k, j in enumerate(joints):
            if j.nq == 1:
                lower[k] = model.lowerPositionLimit[j.idx_q]
                upper[k] = model.upperPositionLimit[j.idx_q]
        assert not np.any(np.isinf(lower[~continuous]))
        return cls(
            urdf_path=urdf_path,
            pin_model=model,
            wheel_radius=wheel_radius,
            actuated_joint_names=names,
            joints=tuple(joints),
            effort_limit=np.array(model.effortLimit[idx_v]),
            velocity_limit=np.array(model.velocityLimit[idx_v]),
            position_lower=lower,
            position_upper=upper,
        )

    # ------------------------------------------------------------------ sizes and indices
    @property
    def nq(self) -> int:
        return self.pin_model.nq

    @property
    def nv(self) -> int:
        return self.pin_model.nv

    @property
    def num_wheels(self) -> int:
        """Wheels (one per leg; ``wheel_frame_names`` order)."""
        return len(self.wheel_frame_names)

    @property
    def num_actuated(self) -> int:
        return len(self.actuated_joint_names)

    @cached_property
    def total_mass(self) -> float:
        """Total mass [kg]."""
        return float(sum(inertia.mass for inertia in self.pin_model.inertias))

    @cached_property
    def actuated_idx_v(self) -> np.ndarray:
        """(12,) indices of the actuated joints in ``v``."""
        return np.array([j.idx_v for j in self.joints])

    @cached_property
    def wheel_joint_indices(self) -> tuple[int, int]:
        """Positions of the two wheel joints in joint vectors (12,)."""
        return tuple(self.actuated_joint_names.index(n) for n in self.wheel_joint_names)  # type: ignore[return-value]

    @cached_property
    def wheel_frame_ids(self) -> tuple[int, int]:
        return tuple(self.pin_model.getFrameId(n) for n in self.wheel_frame_names)  # type: ignore[return-value]

    @cached_property
    def base_frame_id(self) -> int:
        return self.pin_model.getFrameId(self.base_frame_name)

    def joint_index(self, name: str) -> int:
        """Position of joint ``name`` in joint vectors (12,)."""
        return self.actuated_joint_names.index(name)

    # ------------------------------------------------------------------ q <-> joint vectors
    def configuration(
        self,
        base_position_world: np.ndarray,
        base_quaternion_xyzw: np.ndarray,
        joint_positions: np.ndarray,
    ) -> np.ndarray:
        """Pinocchio ``q`` (nq,) from a base pose and joint angles (12,) [rad]."""
        q = np.empty(self.nq)
        q[0:3] = base_position_world
        q[3:7] = np.asarray(base_quaternion_xyzw) / np.linalg.norm(base_quaternion_xyzw)
        for j, angle in zip(self.joints, joint_positions, strict=True):
            if j.nq == 2:
                q[j.idx_q] = np.cos(angle)
                q[j.idx_q + 1] = np.sin(angle)
            else:
                q[j.idx_q] = angle
        return q

    def joint_positions(self, q: np.ndarray) -> np.ndarray:
        """Joint angles (12,) [rad] from Pinocchio ``q``; wheel angles wrapped to (-π, π]."""
        out = np.empty(self.num_actuated)
        for k, j in enumerate(self.joints):
            out[k] = np.arctan2(q[j.idx_q + 1], q[j.idx_q]) if j.nq == 2 else q[j.idx_q]
        return out

    # ------------------------------------------------------------------ nominal pose
    def nominal_joint_positions(self) -> np.ndarray:
        """The nominal rolling posture (12,) [rad]."""
        return np.array([NOMINAL_LEG_POSTURE[n.split("_", 1)[1]] for n in self.actuated_joint_names])

    def nominal_configuration(
        self, joint_positions: np.ndarray | None = None, x: float = 0.0, y: float = 0.0
    ) -> np.ndarray:
        """Standing configuration ``q``: wheels touching z = 0, CoM above the wheel axles.

        The base pitch is the free variable that puts the CoM over the mid-point of the two
        wheel centres in x (a balanced wheeled inverted pendulum at rest).
        """
        joints = self.nominal_joint_positions() if joint_positions is None else np.asarray(joint_positions)
        data = self.pin_model.createData()

        def offsets(pitch: float) -> tuple[float, float, float]:
            quat = pin.Quaternion(pin.rpy.rpyToMatrix(0.0, pitch, 0.0)).coeffs()  # xyzw
            q = self.configuration(np.zeros(3), quat, joints)
            com = pin.centerOfMass(self.pin_model, data, q)
            pin.updateFramePlacements(self.pin_model, data)
            wheels = [data.oMf[f].translation for f in self.wheel_frame_ids]
            wx = 0.5 * (wheels[0][0] + wheels[1][0])
            wz = min(w[2] for w in wheels)
            return com[0] - wx, wx, wz

        lo, hi = -0.8, 0.8
        for _ in range(60):  # bisection: the CoM-to-axle offset is monotonic in the base pitch
            mid = 0.5 * (lo + hi)
            if offsets(lo)[0] * offsets(mid)[0] <= 0:
                hi = mid
            else:
                lo = mid
        pitch = 0.5 * (lo + hi)
        _, wx, wz = offsets(pitch)
        quat = pin.Quaternion(pin.rpy.rpyToMatrix(0.0, pitch, 0.0)).coeffs()
        base = np.array([x - wx, y, self.wheel_radius - wz])
        return self.configuration(base, quat, joints)

    # ------------------------------------------------------------------ helpers
    @property
    def data(self) -> pin.Data:
        """A scratch ``pin.Data`` owned by this model (not thread-safe)."""
        if self._data is None:
            self._data = self.pin_model.createData()
        return self._data

    def com_position_world(self, q: np.ndarray) -> np.ndarray:
        """CoM position (3,) [m] in the world frame."""
        return pin.centerOfMass(self.pin_model, self.data, q).copy()

    def wheel_centre_positions_world(self, q: np.ndarray) -> np.ndarray:
        """(2, 3) [m] wheel-centre positions, rows (left, right)."""
        pin.framesForwardKinematics(self.pin_model, self.data, q)
        return np.array([self.data.oMf[f].translation for f in self.wheel_frame_ids])
