"""Per-wheel tasks of the whole-body QP (eq. 21–22): wheel centres, heading, camber, rim speed,
the swing wheel's torque and the wheel lock, one :class:`~rollwalk.wbc.stack.StackTask` class
each (``build`` makes one instance per wheel of the robot)."""

from __future__ import annotations

import math

import numpy as np

from rollwalk.references import TaskReferences
from rollwalk.wbc.configuration import Configuration
from rollwalk.wbc.stack import ContactPattern, MotionTask, StackTask, side_name


class _PerWheel:
    """``build``: one instance per wheel, ``cls(wheel, *args(config))``."""

    @classmethod
    def build(cls, robot, config) -> list[StackTask]:  # noqa: ANN001
        return [cls(i, *cls.arguments(robot, config)) for i in range(robot.num_wheels)]


class WheelCentreTask(_PerWheel, MotionTask):
    """Wheel-centre W position tracking on the first ``num_axes`` world axes: 3 (x, y, z) for a
    swing wheel (:class:`SwingWheelTask`), 2 (x, y) for a stance wheel (:class:`StanceWheelTask`),
    whose height the ground fixes."""

    def __init__(self, wheel: int, kp: float, kd: float, num_axes: int = 3) -> None:
        self.wheel = wheel
        self.size = num_axes
        self.axes = slice(0, num_axes)  # (x, y, z) or (x, y)
        self.kp = float(kp)
        self.kd = float(kd)

    @property
    def label(self) -> str:
        return f"wheel_centre_{side_name(self.wheel)}"

    def position(self, config: Configuration) -> np.ndarray:
        return config.wheel_position[self.wheel, self.axes]

    def jacobian(self, config: Configuration) -> np.ndarray:
        return config.wheel_jacobian[self.wheel, self.axes]

    def drift(self, config: Configuration) -> np.ndarray:
        return config.wheel_drift[self.wheel, self.axes]

    def desired_acceleration(self, config: Configuration, refs: TaskReferences) -> np.ndarray:
        i, ax = self.wheel, self.axes
        return (
            self.kp * (refs.wheel_centre_position_world[i, ax] - config.wheel_position[i, ax])
            + self.kd * (refs.wheel_centre_velocity_world[i, ax] - config.wheel_velocity[i, ax])
            + refs.wheel_centre_acceleration_world[i, ax]
        )


class StanceWheelTask(WheelCentreTask):
    """A stance wheel's centre, horizontally (``stance_wheel_axes`` world axes), soft: shares
    level 1 with the CoM as in the paper (Section IV; the planner's Cart-LIPM gives it)."""

    name = "stance_wheel"

    @classmethod
    def arguments(cls, robot, config) -> tuple:  # noqa: ANN001
        return config.stance_wheel_kp, config.stance_wheel_kd, config.stance_wheel_axes

    def active(self, pattern: ContactPattern) -> bool:
        return pattern.contact[self.wheel]


class SwingWheelTask(WheelCentreTask):
    """A swing wheel's centre along the swing trajectory (x, y, z)."""

    name = "swing_wheel"

    @classmethod
    def arguments(cls, robot, config) -> tuple:  # noqa: ANN001
        return config.swing_wheel_kp, config.swing_wheel_kd

    def active(self, pattern: ContactPattern) -> bool:
        return not pattern.contact[self.wheel]


class _ZeroWheelRefs:
    """Wheel-centre references that are all zero (the point-foot rows only damp velocity)."""

    def __init__(self, num_wheels: int) -> None:
        zeros = np.zeros((num_wheels, 3))
        self.wheel_centre_position_world = self.wheel_centre_velocity_world = zeros
        self.wheel_centre_acceleration_world = zeros


class PointFootTask(WheelCentreTask):
    """Walking: a locked wheel still rolls on the ground when the shank pitches; holding the
    stance wheel centre's forward velocity at 0 (``ẍ_W = −k ẋ_W``, no slip) makes the contact
    a point. A level-0 constraint when ``point_foot`` is not in the level map."""

    name = "point_foot"
    hard_when_unlisted = True

    def __init__(self, wheel: int, kd: float, num_wheels: int) -> None:
        super().__init__(wheel, 0.0, kd, num_axes=1)
        self._zero_refs = _ZeroWheelRefs(num_wheels)

    @classmethod
    def arguments(cls, robot, config) -> tuple:  # noqa: ANN001
        return config.point_foot_gain, robot.num_wheels

    @property
    def label(self) -> str:
        return f"point_foot_{side_name(self.wheel)}"

    def active(self, pattern: ContactPattern) -> bool:
        return pattern.contact[self.wheel] and pattern.wheels_locked

    def desired_acceleration(self, config: Configuration, refs: TaskReferences) -> np.ndarray:
        return super().desired_acceleration(config, self._zero_refs)


class _AxleComponentTask(_PerWheel, MotionTask):
    """A component of the wheel axle ``ŷ_W`` toward 0, with ``ŷ̇ = ω × ŷ`` (the spin about ŷ
    drops out): Jacobian rows from the wheel's angular Jacobian, drift
    ``(α_drift × ŷ + ω × (ω × ŷ))`` (plain floats: three np.cross calls cost ~40 µs)."""

    size = 1

    def __init__(self, wheel: int, kp: float, kd: float) -> None:
        self.wheel = wheel
        self.kp = float(kp)
        self.kd = float(kd)

    def terms(self, config: Configuration, refs: TaskReferences | None = None):  # noqa: ANN201
        """(Jacobian row (nv,), drift, the component's value) for ``refs`` (None: the
        default references)."""
        raise NotImplementedError

    def position(self, config: Configuration) -> np.ndarray:
        return np.array([self.terms(config)[2]])

    def jacobian(self, config: Configuration) -> np.ndarray:
        return self.terms(config)[0][None, :]

    def drift(self, config: Configuration) -> np.ndarray:
        return np.array([self.terms(config)[1]])

    def rows(self, config, refs, A, b) -> None:  # noqa: ANN001
        row, drift, value = self.terms(config, refs)
        A[0, : config.nv] = row
        rate = float(row @ config.v)  # BLAS ddot, as the kernel's np.dot
        b[0] = (self.kp * (0.0 - value) - self.kd * rate) - drift

    def desired_acceleration(self, config: Configuration, refs: TaskReferences) -> np.ndarray:
        row, _, value = self.terms(config, refs)
        return np.array([self.kp * (0.0 - value) - self.kd * float(row @ config.v)])


class WheelHeadingTask(_AxleComponentTask):
    """Wheel heading toward ``ψ* = refs.wheel_heading_world[wheel]`` [rad] (yaw of the wheel's
    rolling direction in the world): the axle's component along that direction,
    ``f̂ · ŷ_W`` with ``f̂ = (cos ψ*, sin ψ*, 0)``, toward 0. At ψ* = 0 (the paper's no-steering
    assumption, Section III-A) it is ``ŷ_x``: ``d(ŷ_x)/dt = ŷ_z ω_y − ŷ_y ω_z``, Jacobian
    ``ŷ_z J_ω,y − ŷ_y J_ω,z`` (1, nv), drift ``(α_drift × ŷ + ω × (ω × ŷ))_x``; otherwise
    ``cos ψ*`` times that plus ``sin ψ*`` times the y-component's terms (computed only when
    ψ* ≠ 0, which keeps the ψ* = 0 floats, signed zeros included, those of ŷ_x alone).

    Steering (``refs.wheel_heading_rate_world`` ψ̇* ≠ 0): the target direction turns,
    ``d(f̂)/dt = ψ̇* ĝ`` with ``ĝ = (−sin ψ*, cos ψ*, 0)``, so ``e = f̂·ŷ`` has
    ``ė = f̂·(ω × ŷ) + ψ̇* ĝ·ŷ`` and, at a constant rate, ``ë = f̂·ÿ + 2 ψ̇* ĝ·(ω × ŷ) − ψ̇*² e``:
    the rate term and the known part of ë join the damping and the drift. Without them the
    damping pulls the heading rate toward zero and the wheels lag ``k_d ψ̇*/k_p`` behind.

    A rolling wheel goes where it heads: at 4.5 m/s a 0.05 rad heading error is 0.22 m/s
    sideways.
    """

    name = "wheel_heading"

    @classmethod
    def arguments(cls, robot, config) -> tuple:  # noqa: ANN001
        return config.base_kp[2], config.base_kd[2]

    def terms(self, config: Configuration, refs: TaskReferences | None = None):  # noqa: ANN201
        return self._terms(config, refs)[:3]

    def _terms(self, config: Configuration, refs: TaskReferences | None = None):  # noqa: ANN202
        """(row, drift, value, rate offset): the turning target's terms in the last one and in
        the drift (see :meth:`rows`)."""
        i = self.wheel
        J = config.wheel_jacobian[i]
        y0, y1, y2 = config.wheel_axis[i].tolist()
        w0, w1, w2 = config.wheel_angular_velocity[i].tolist()
        _, _, _, a0, a1, a2 = config.wheel_drift[i].tolist()
        c0, c1, c2 = w1 * y2 - w2 * y1, w2 * y0 - w0 * y2, w0 * y1 - w1 * y0  # ω × ŷ
        row = J[4] * y2 - y1 * J[5]
        drift = (a1 * y2 - a2 * y1) + (w1 * c2 - w2 * c1)
        heading = 0.0 if refs is None else float(refs.wheel_heading_world[i])
        rate = 0.0 if refs is None else float(refs.wheel_heading_rate_world[i])
        if heading == 0.0 and rate == 0.0:
            return row, drift, y0, None
        c, s = math.cos(heading), math.sin(heading)
        row_y = J[5] * y0 - y2 * J[3]
        drift_y = (a2 * y0 - a0 * y2) + (w2 * c0 - w0 * c2)
        row, drift, value = c * row + s * row_y, c * drift + s * drift_y, c * y0 + s * y1
        if rate == 0.0:
            return row, drift, value, None
        # f̂ turns: d(f̂)/dt = ψ̇ ĝ, ĝ = (−sin ψ, cos ψ, 0), d(ĝ)/dt = −ψ̇ f̂ (ψ̇ constant)
        drift += 2.0 * rate * (c * c1 - s * c0) - rate * rate * value
        return row, drift, value, rate * (c * y1 - s * y0)

    def rows(self, config, refs, A, b) -> None:  # noqa: ANN001
        row, drift, value, offset = self._terms(config, refs)
        A[0, : config.nv] = row
        rate = float(row @ config.v)  # BLAS ddot, as the kernel's np.dot
        if offset is not None:
            rate += offset
        b[0] = (self.kp * (0.0 - value) - self.kd * rate) - drift

    def desired_acceleration(self, config: Configuration, refs: TaskReferences) -> np.ndarray:
        row, _, value, offset = self._terms(config, refs)
        rate = float(row @ config.v) + (0.0 if offset is None else offset)
        return np.array([self.kp * (0.0 - value) - self.kd * rate])


class WheelCamberTask(_AxleComponentTask):
    """Wheel camber: the world-z component of the wheel axle ``ŷ_W`` toward 0 (the wheel plane
    vertical). ``d(ŷ_z)/dt = ω_x ŷ_y − ω_y ŷ_x``: Jacobian ``ŷ_y J_ω,x − ŷ_x J_ω,y`` (1, nv),
    drift ``(α_drift × ŷ + ω × (ω × ŷ))_z``. On swing wheels only unless
    ``camber_stance_wheels``.

    Nothing else fixes the camber in single support (the ankle roll is the leg's fifth joint
    for four wheel-centre and heading rows): the swing wheels tilted 0.3–0.47 (axle z) in the
    air and landed on their rims, and the ±0.26 rad ankle rolls ran into their limits.
    """

    name = "wheel_camber"

    def __init__(self, wheel: int, kp: float, kd: float, stance_too: bool = False) -> None:
        super().__init__(wheel, kp, kd)
        self.stance_too = stance_too

    @classmethod
    def arguments(cls, robot, config) -> tuple:  # noqa: ANN001
        return config.base_kp[0], config.base_kd[0], config.camber_stance_wheels

    def active(self, pattern: ContactPattern) -> bool:
        return self.stance_too or not pattern.contact[self.wheel]

    def terms(self, config: Configuration, refs: TaskReferences | None = None):  # noqa: ANN201
        i = self.wheel
        J = config.wheel_jacobian[i]
        y0, y1, y2 = config.wheel_axis[i].tolist()
        w0, w1, w2 = config.wheel_angular_velocity[i].tolist()
        _, _, _, a0, a1, a2 = config.wheel_drift[i].tolist()
        c0, c1 = w1 * y2 - w2 * y1, w2 * y0 - w0 * y2  # (ω × ŷ)_x, (ω × ŷ)_y
        return J[3] * y1 - y0 * J[4], (a0 * y1 - a1 * y0) + (w0 * c1 - w1 * c0), y2


class WheelRimSpeedTask(_PerWheel, MotionTask):
    """Swing wheel spin matched to its travel: the forward velocity of the wheel-body point at
    the bottom of the rim (``C``, eq. 16) toward 0, ``ẍ_C = −k ẋ_C``. A wheel that lands with
    that velocity rolls on at once instead of skidding (at 4.5 m/s an unspun wheel slips
    ≈ 1 m/s in PyBullet on landing). The leg's motion enters through ``J_C`` too, but only the
    wheel joint is free once the centre is tracked, so it is what this task sets. Hybrid
    swing only (the wheels are not locked)."""

    name = "swing_wheel_spin"
    size = 1

    def __init__(self, wheel: int, kd: float) -> None:
        self.wheel = wheel
        self.kd = float(kd)

    @classmethod
    def arguments(cls, robot, config) -> tuple:  # noqa: ANN001
        return (config.swing_wheel_spin_gain,)

    def active(self, pattern: ContactPattern) -> bool:
        return not pattern.contact[self.wheel] and not pattern.wheels_locked

    def jacobian(self, config: Configuration) -> np.ndarray:  # (1, nv)
        return config.contact_jacobian[self.wheel, 0:1]

    def drift(self, config: Configuration) -> np.ndarray:
        return config.contact_drift[self.wheel, 0:1]

    def desired_acceleration(self, config: Configuration, refs: TaskReferences) -> np.ndarray:
        return -self.kd * (config.contact_jacobian[self.wheel, 0:1] @ config.v)


class SwingWheelTorqueTask(_PerWheel, StackTask):
    """Minimum torque of a swing wheel's joint (the paper's choice for its spin; hybrid swing
    only), through eq. (15b): ``τ = M_τ q̈ + h_τ − J_C,τᵀ λ − J_μ,τᵀ μ``, i.e.
    ``[M_τ, −J_C,τᵀ, −J_μ,τᵀ] ξ = −h_τ``."""

    name = "swing_wheel_torque"
    size = 1

    def __init__(self, wheel: int, wheel_idx_v: int) -> None:
        self.wheel = wheel
        self.idx_v = np.array([int(wheel_idx_v)])

    @classmethod
    def build(cls, robot, config) -> list[StackTask]:  # noqa: ANN001
        idx = robot.wheel_joint_indices
        return [cls(i, robot.actuated_idx_v[idx[i]]) for i in range(robot.num_wheels)]

    def active(self, pattern: ContactPattern) -> bool:
        return not pattern.contact[self.wheel] and not pattern.wheels_locked

    def rows(self, config, refs, A, b) -> None:  # noqa: ANN001
        nv, idx = config.nv, self.idx_v
        forces = 3 * config.num_wheels
        A[:, :nv] = config.M[idx]
        np.negative(config.contact_jacobian[:, :, idx].reshape(forces, -1).T, out=A[:, nv : nv + forces])
        if A.shape[1] > nv + forces:  # the moment block (line-contact patterns only)
            np.negative(
                config.moment_jacobian[:, :, idx].reshape(A.shape[1] - nv - forces, -1).T,
                out=A[:, nv + forces :],
            )
        np.negative(config.h[idx], out=b)


class WheelLock(_PerWheel, StackTask):
    """Walking mode: the wheel must not spin, ``q̈_W = −k q̇_W − k_p (q_W − q_W,hold)`` [rad/s²].
    A level-0 constraint when ``wheel_lock`` is not in the level map.

    The position term (``position_gain`` > 0) holds the angle the wheel had when walking began
    (:meth:`hold`): with velocity damping alone every touchdown's small roll adds up (0.8 rad in
    23 steps of ``walking``, MuJoCo), with it the wheel returns (≈ 0.1 rad). ``q`` holds a
    continuous joint as ``(cos, sin)`` at ``wheel_idx_q``.
    """

    name = "wheel_lock"
    size = 1
    hard_when_unlisted = True
    constant_matrix = True

    def __init__(
        self,
        wheel: int,
        wheel_idx_v: int,
        gain: float,
        wheel_idx_q: int | None = None,
        position_gain: float = 0.0,
    ) -> None:
        if position_gain and wheel_idx_q is None:
            raise ValueError("a position-holding wheel lock needs the wheel's index in q")
        self.wheel = wheel
        self.idx_v = int(wheel_idx_v)
        self.idx_q = None if wheel_idx_q is None else int(wheel_idx_q)
        self.gain = gain
        self.position_gain = float(position_gain)
        self.hold_angle: float | None = None  # [rad]

    @classmethod
    def build(cls, robot, config) -> list[StackTask]:  # noqa: ANN001
        idx = robot.wheel_joint_indices
        return [
            cls(
                i,
                robot.actuated_idx_v[idx[i]],
                config.wheel_lock_gain,
                robot.joints[idx[i]].idx_q,
                config.wheel_lock_position_gain,
            )
            for i in range(robot.num_wheels)
        ]

    def active(self, pattern: ContactPattern) -> bool:
        return pattern.wheels_locked

    def angle(self, config: Configuration) -> float:
        """The wheel's joint angle [rad] in (−π, π]."""
        return math.atan2(config.q[self.idx_q + 1], config.q[self.idx_q])

    def hold(self, config: Configuration) -> None:
        """Hold the wheel's current angle from now on."""
        if self.idx_q is not None:
            self.hold_angle = self.angle(config)

    def rows(self, config, refs, A, b) -> None:  # noqa: ANN001
        if A is not None:
            A[0, self.idx_v] = 1.0
        target = -self.gain * config.v[self.idx_v]
        if self.position_gain and self.hold_angle is not None:
            error = (self.angle(config) - self.hold_angle + math.pi) % (2.0 * math.pi) - math.pi
            target -= self.position_gain * error
        b[0] = target


class CoaxialWheelsTask(MotionTask):
    """Two stance wheels on one axle line: their centres' offset along the base's forward axis,
    ``e = x̂_B · (p_W,0 − p_W,1)``, toward 0 (``ë = −k_p e − k_d ė``).

    For a robot whose legs move in the base's sagittal plane only (no hip yaw, no lateral joint:
    Upkie, Cookie), both axles stay parallel to the base's y axis, and two parallel axle lines
    meet in a turning centre only if they are one line: wheels a distance ``e`` apart along x can
    turn only by slipping sideways at ``ω e``. Such a robot turns by rolling its wheels at
    different speeds; the differential force that does it pushes the legs apart in x, and with
    only the stance wheels' soft horizontal task holding them (``stance_wheel_kp`` 10 1/s²) the
    legs gave way: in a 0.5 rad/s turn at 1.5 m/s Upkie's wheels came 6.4 mm apart in 0.16 s
    (MuJoCo; 10 mm after 0.85 s in PyBullet), the no-slip rows then forbade the turn and the
    QP's solution jumped to unloading one wheel (docs/robots.md, "Steering"). ``e`` is a function of the leg
    joints alone (a base-frame coordinate), so the row holds the legs' scissor mode and leaves
    the wheels' mean position, the Cart-LIPM's cart, to the stance-wheel task. Gains: the swing
    wheel's (``swing_wheel_kp``, ``swing_wheel_kd``, 400 1/s², 40 1/s): like a swing wheel's
    centre, the offset is where the legs put a wheel relative to the body. Where the tyre's
    scrub holds the yaw the QP does not know it, and the differential wheel torque goes into
    this mode until the tyre breaks loose: with the base yaw's gains (100, 20) Upkie's wheels
    came 5–73 mm apart turning in place from rest and it fell in 2 of 5 PyBullet `steering`
    runs; with 400/40 the offset stayed within 3.5 mm and all 6 passed (0.5–2 m/s, seeds 0–2),
    with 1600/80 within 0.6 mm (one run).

    With ``ω`` the base's angular velocity, ``Δp, Δv, Δa`` the centres' relative position,
    velocity and acceleration (world): ``ė = x̂·Δv + (ω × x̂)·Δp`` and
    ``ë = x̂·Δa + 2 (ω × x̂)·Δv + (ω̇ × x̂)·Δp + (ω × (ω × x̂))·Δp``; with ``Δa = ΔJ q̈ + Δa_drift``,
    ``ω̇ = J_ω q̈ + α_drift``: Jacobian ``x̂ᵀ ΔJ + (x̂ × Δp)ᵀ J_ω`` (1, nv). In no stack by
    default; the robot layer of a robot that cannot step puts it at level 1
    (:mod:`rollwalk.scenarios.robot_layer`)."""

    name = "coaxial_wheels"
    size = 1

    def __init__(self, kp: float, kd: float) -> None:
        self.wheel = None
        self.kp = float(kp)  # [1/s²]
        self.kd = float(kd)  # [1/s]

    @classmethod
    def build(cls, robot, config) -> list[StackTask]:  # noqa: ANN001
        return [cls(config.swing_wheel_kp, config.swing_wheel_kd)] if robot.num_wheels == 2 else []

    def active(self, pattern: ContactPattern) -> bool:
        return all(pattern.contact)

    def _terms(self, config: Configuration):  # noqa: ANN202
        """(x̂, Δp, Δv, ω × x̂) [-, m, m/s, 1/s], world."""
        forward = config.base_rotation[:, 0]
        offset = config.wheel_position[0] - config.wheel_position[1]
        rate = config.wheel_velocity[0] - config.wheel_velocity[1]
        return forward, offset, rate, np.cross(config.base_angular_velocity, forward)

    def position(self, config: Configuration) -> np.ndarray:
        forward, offset, _, _ = self._terms(config)
        return np.array([forward @ offset])

    def jacobian(self, config: Configuration) -> np.ndarray:  # (1, nv)
        forward, offset, _, _ = self._terms(config)
        linear = config.wheel_jacobian[0, 0:3] - config.wheel_jacobian[1, 0:3]
        return (forward @ linear + np.cross(forward, offset) @ config.base_angular_jacobian)[None, :]

    def drift(self, config: Configuration) -> np.ndarray:  # (1,) [m/s²]
        forward, offset, rate, spin = self._terms(config)
        linear = config.wheel_drift[0, 0:3] - config.wheel_drift[1, 0:3]
        omega = config.base_angular_velocity
        return np.array(
            [
                forward @ linear
                + np.cross(forward, offset) @ config.base_angular_drift
                + 2.0 * (spin @ rate)
                + np.cross(omega, spin) @ offset
            ]
        )

    def desired_acceleration(self, config: Configuration, refs: TaskReferences) -> np.ndarray:
        forward, offset, rate, spin = self._terms(config)
        value, velocity = forward @ offset, forward @ rate + spin @ offset
        return np.array([-self.kp * value - self.kd * velocity])
