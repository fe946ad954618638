"""The wheeled-biped robot model: one URDF, loaded by Pinocchio with a floating base
(the shipped robot, or any robot spec: :mod:`rollwalk.robot.spec`, docs/robots.md).

Conventions (docs/architecture.md, "Conventions"):

* Pinocchio configuration ``q`` (nq = 21 for the shipped robot, 15 for Upkie and Cookie):
  ``[x, y, z, qx, qy, qz, qw]`` of the base in the world frame, then the actuated joints in
  :attr:`RobotModel.actuated_joint_names` order, each revolute joint as one angle and each
  continuous wheel joint as ``(cos θ, sin θ)``.
* Pinocchio velocity ``v`` (nv = 18 for the shipped robot, 12 for Upkie and Cookie): base
  linear and angular velocity **in the base frame**, then the joint velocities.
* "Joint vectors" (shape (n_a,), 12 for the shipped robot) always follow
  :attr:`RobotModel.actuated_joint_names`; wheel angles in joint vectors are plain (unwrapped)
  angles [rad].
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from rollwalk.constants import SIDES
from rollwalk.errors import ConfigError
from rollwalk.robot.spec import RobotSpec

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

    Build it with :meth:`from_spec` (a :class:`~rollwalk.robot.spec.RobotSpec`, or a known
    robot's name), :meth:`default` (the shipped robot) or :meth:`from_urdf`.
    """

    urdf_path: Path  # the URDF every loader reads (a patched copy for third-party URDFs)
    pin_model: pin.Model
    wheel_radius: float  # [m]
    actuated_joint_names: tuple[str, ...]
    joints: tuple[JointIndex, ...]
    effort_limit: np.ndarray  # (n_a,) [N m]
    velocity_limit: np.ndarray  # (n_a,) [rad/s]
    position_lower: np.ndarray  # (n_a,) [rad], -inf for wheels
    position_upper: np.ndarray  # (n_a,) [rad], +inf for wheels
    base_frame_name: str = "pelvis"
    imu_frame_name: str = "pelvis"  # the IMU sits at the base origin, axes aligned with it
    # Pinocchio frames at the wheel centres with the wheel axis along local y (the joint's
    # positive axis); the shipped URDF's wheel links are such frames, others get added ones
    wheel_frame_names: tuple[str, str] = ("left_wheel_link", "right_wheel_link")
    wheel_joint_names: tuple[str, str] = ("left_wheel", "right_wheel")
    wheel_width: float = 0.04  # [m] tyre width: the collision cylinder's length (MuJoCo puts
    # its contact on the two rims; PyBullet's manifold carried the load at one point of it,
    # Upkie in a turn; the WBC's line contact spans it)
    # [m] a flat tyre's contact patch ([wheels] contact = "patch", rollwalk.robot.spec): the
    # pivot moment about the contact normal is bounded by tyre_pivot_arm·μ·f_n (w/4: a uniformly
    # loaded line of width w); 0: the simulators' own contact (no torsional friction)
    tyre_pivot_arm: float = 0.0
    # the links (simulator bodies) whose collision shape is the tyre
    wheel_body_names: tuple[str, str] = ("left_wheel_link", "right_wheel_link")
    nominal_posture: dict[str, float] = field(default_factory=dict)  # [rad] joint → angle; others 0
    name: str = "wheeled-biped"
    modes: tuple[str, ...] = ("roll", "step")
    source_urdf_path: Path | None = None  # the URDF as shipped by its package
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
        names = tuple(f"{leg}_{j}" for leg in LEGS for j in LEG_JOINTS)
        nominal = {n: NOMINAL_LEG_POSTURE[n.split("_", 1)[1]] for n in names}
        return cls._build(urdf_path, names, wheel_radius, nominal_posture=nominal)

    @classmethod
    def from_spec(cls, spec: RobotSpec | str | Path) -> RobotModel:
        """A robot from its spec (or a known robot's name, or a spec file's path)."""
        from rollwalk.robot.spec import load_spec
        from rollwalk.robot.urdf_prep import prepared_urdf

        if not isinstance(spec, RobotSpec):
            spec = load_spec(spec)
        source = spec.urdf_path()
        patch = spec.tyre_contact == "patch"  # one point at the tread's centre: the sphere
        round_tyres = spec.wheel_links if spec.tyre_profile == "round" or patch else ()
        urdf = prepared_urdf(source, spec.wheel_joint_names, spec.payloads, round_tyres)
        try:
            return cls._build(
                urdf,
                spec.actuated_joint_names,
                spec.wheel_radius,
                nominal_posture=spec.nominal,
                base_frame_name=spec.base_link,
                imu_frame_name=spec.base_link,
                wheel_joint_names=spec.wheel_joint_names,
                wheel_body_names=spec.wheel_links,
                wheel_width=spec.wheel_width,
                tyre_pivot_arm=0.25 * spec.wheel_width if patch else 0.0,
                name=spec.name,
                modes=spec.modes,
                source_urdf_path=source,
            )
        except ValueError as exc:  # a name the URDF does not have
            raise ConfigError(f"robot {spec.name!r}: {exc}") from None

    @classmethod
    def _build(
        cls, urdf_path: Path, names: tuple[str, ...], wheel_radius: float, **kwargs: Any
    ) -> RobotModel:
        try:
            model = pin.buildModelFromUrdf(str(urdf_path), pin.JointModelFreeFlyer())
        except (RuntimeError, ValueError) as exc:
            raise ConfigError(f"Pinocchio cannot load {urdf_path}: {exc}") from None
        joints = []
        for name in names:
            if not model.existJointName(name):
                raise ValueError(f"URDF {urdf_path} has no joint named {name!r}")
            jid = model.getJointId(name)
            joints.append(JointIndex(name, model.idx_qs[jid], model.nqs[jid], model.idx_vs[jid]))
        n = len(names)
        idx_v = np.array([j.idx_v for j in joints])
        continuous = np.array([j.nq == 2 for j in joints])
        lower = np.full(n, -np.inf)
        upper = np.full(n, np.inf)
        for k, j in enumerate(joints):
            if j.nq == 1:
                lower[k] = model.lowerPositionLimit[j.idx_q]
                upper[k] = model.upperPositionLimit[j.idx_q]
        assert not np.any(np.isinf(lower[~continuous]))
        base = kwargs.get("base_frame_name", "pelvis")
        if not model.existBodyName(base):
            raise ValueError(f"URDF {urdf_path} has no link named {base!r}")
        bodies = kwargs.get("wheel_body_names", ("left_wheel_link", "right_wheel_link"))
        wheel_joints = kwargs.get("wheel_joint_names", ("left_wheel", "right_wheel"))
        kwargs["wheel_frame_names"] = tuple(
            _wheel_axle_frame(model, body, joint) for body, joint in zip(bodies, wheel_joints, strict=True)
        )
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
            **kwargs,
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
    def has_fixed_links(self) -> bool:
        """Whether the URDF has links welded to others by fixed joints (Pinocchio keeps them as
        frames; the simulators need telling: MuJoCo not to fuse them, PyBullet to merge them)."""
        return any(f.type == pin.FrameType.FIXED_JOINT for f in self.pin_model.frames)

    @cached_property
    def total_mass(self) -> float:
        """Total mass [kg]."""
        return float(sum(inertia.mass for inertia in self.pin_model.inertias))

    @cached_property
    def actuated_idx_v(self) -> np.ndarray:
        """(n_a,) indices of the actuated joints in ``v``."""
        return np.array([j.idx_v for j in self.joints])

    @cached_property
    def wheel_joint_indices(self) -> tuple[int, int]:
        """Positions of the two wheel joints in joint vectors (n_a,)."""
        return tuple(self.actuated_joint_names.index(n) for n in self.wheel_joint_names)  # type: ignore[return-value]

    @cached_property
    def wheel_frame_ids(self) -> tuple[int, int]:
        return tuple(self.pin_model.getFrameId(n) for n in self.wheel_frame_names)  # type: ignore[return-value]

    @cached_property
    def base_frame_id(self) -> int:
        return self.pin_model.getFrameId(self.base_frame_name)

    def joint_index(self, name: str) -> int:
        """Position of joint ``name`` in joint vectors (n_a,)."""
        return self.actuated_joint_names.index(name)

    # ------------------------------------------------------------------ q <-> joint vectors
    def configuration(
        self,
        base_position_world: np.ndarray,
        base_quaternion_xyzw: np.ndarray,
        joint_positions: np.ndarray,
    ) -> np.ndarray:
        """Pinocchio ``q`` (nq,) from a base pose and joint angles (n_a,) [rad]."""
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
        """Joint angles (n_a,) [rad] from Pinocchio ``q``; wheel angles wrapped to (-π, π]."""
        out = np.empty(self.num_actuated)
        for k, j in enumerate(self.joints):
            out[k] = np.arctan2(q[j.idx_q + 1], q[j.idx_q]) if j.nq == 2 else q[j.idx_q]
        return out

    # ------------------------------------------------------------------ nominal pose
    def nominal_joint_positions(self) -> np.ndarray:
        """The nominal rolling posture (n_a,) [rad]."""
        return np.array([self.nominal_posture.get(n, 0.0) for n in self.actuated_joint_names])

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


def _wheel_axle_frame(model: pin.Model, body: str, joint: str) -> str:
    """The Pinocchio frame at the wheel centre (the tyre link's origin) with local y along the
    wheel joint's positive axis: the tyre link itself when it is one (the shipped URDF), else a
    frame ``<body>_axle`` added to the model."""
    if not model.existBodyName(body):
        raise ValueError(f"URDF has no link named {body!r}")
    frame = model.frames[model.getFrameId(body)]
    jid = model.getJointId(joint)
    if frame.parentJoint != jid:
        raise ValueError(f"link {body!r} does not turn with wheel joint {joint!r}")
    axis = _joint_axis(model, jid)
    rotation = frame.placement.rotation
    if np.allclose(rotation[:, 1], axis, atol=1e-9):
        return body
    # x: the link's x axis made orthogonal to the axle; z completes the right-handed frame
    x = rotation[:, 0] - axis * float(axis @ rotation[:, 0])
    if np.linalg.norm(x) < 1e-6:
        x = rotation[:, 2] - axis * float(axis @ rotation[:, 2])
    x /= np.linalg.norm(x)
    placement = pin.SE3(np.column_stack([x, axis, np.cross(x, axis)]), frame.placement.translation)
    name = f"{body}_axle"
    model.addFrame(pin.Frame(name, jid, frame.parentFrame, placement, pin.FrameType.OP_FRAME))
    return name


def _joint_axis(model: pin.Model, jid: int) -> np.ndarray:
    """Unit rotation axis (3,) of a 1-DoF joint, in its joint frame."""
    joint = model.joints[jid]
    q = pin.neutral(model)
    v = np.zeros(model.nv)
    v[joint.idx_v] = 1.0
    data = model.createData()
    pin.forwardKinematics(model, data, q, v)
    omega = data.v[jid].angular  # in the joint frame
    return omega / np.linalg.norm(omega)
