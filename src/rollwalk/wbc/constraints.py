"""Hard (level-0) constraints of the whole-body QP, one :class:`~rollwalk.wbc.stack.StackTask`
class each, writing their rows over ``ξ = [q̈, λ, μ]`` (see :mod:`rollwalk.wbc.stack`).

Equation of motion (13), ``M q̈ + h = Sᵀ τ + J_Cᵀ λ + J_μᵀ μ``, with ``J_C`` the Jacobians of
the wheel contact points ``C`` (forces act on the wheel body at ``C``, world-aligned) and
``J_μ`` the wheel-body angular Jacobians projected on the moment axes (heading ĥ, normal n):

* floating-base rows (15a): ``[M_λ, −J_C,λᵀ, −J_μ,λᵀ] ξ = −h_λ`` (6 rows);
* torques (15b): ``τ = M_τ q̈ + h_τ − J_C,τᵀ λ − J_μ,τᵀ μ = T ξ + t₀``, bounded by ``±τ_max``.

The paper's contact is a point (``μ = 0``, :class:`ZeroMoment`); :class:`LineContact` is the
contact of a cylindrical tyre of width ``w`` standing on flat ground, which both simulators
model as two contact points at the tyre's edges. A stance tyre that pivots (steering) meets a
scrub moment from those edges; with ``WBCConfig.pivot_scrub_coefficient`` it rides on the
normal force (``Configuration.force_jacobian``, :meth:`Configuration.set_pivot_scrub`).
"""

from __future__ import annotations

import numpy as np

from rollwalk.interrupts import reraise_interrupt
from rollwalk.wbc.configuration import Configuration, cross, skew
from rollwalk.wbc.stack import ContactPattern, StackTask, force_slice, moment_slice

NONHOLONOMIC_FORMS = ("exact", "paper")


def _kernels():  # noqa: ANN202
    from rollwalk.wbc import configuration_kernels  # numba: imported late

    return configuration_kernels


class FloatingBaseDynamics(StackTask):
    """Eq. (15a): the six unactuated rows of the equation of motion (one compiled call: as
    NumPy copies of the M, J_C and J_μ blocks it cost ~3× more)."""

    name = "floating_base_dynamics"
    size = 6
    hard = True
    _rows = np.arange(6)

    def __init__(self) -> None:
        self._kernel = _kernels().equation_of_motion_rows

    def rows(self, config, refs, A, b) -> None:  # noqa: ANN001
        try:
            self._kernel(
                config.M, config.h, config.force_jacobian, config.moment_jacobian, self._rows, -1.0, A, b
            )
        except SystemError as error:  # a Ctrl-C inside the kernel (rollwalk.interrupts)
            reraise_interrupt(error)


class TorqueLimits(StackTask):
    """``−τ_max ≤ T ξ + t₀ ≤ τ_max`` (eq. 15b), ``τ_max`` (12,) [N m]: ``T`` the actuated rows
    ``[M_τ, −J_C,τᵀ, −J_μ,τᵀ]``, ``t₀ = h_τ``. After :meth:`rows`, ``torque_map`` is ``(T, t₀)``
    (the arrays just written, overwritten by the next call), which recovers τ from ξ."""

    name = "torque_limits"
    hard = True
    inequality = True

    def __init__(self, actuated_idx_v: np.ndarray, effort_limit: np.ndarray) -> None:
        self.actuated_idx_v = np.asarray(actuated_idx_v)
        self.effort_limit = np.asarray(effort_limit, float)
        self.size = self.effort_limit.shape[0]
        self._t0 = np.zeros(self.size)  # [N m] t₀ of the last call
        self._rows = self.actuated_idx_v.astype(np.int64)
        self._kernel = _kernels().torque_rows
        self.torque_map: tuple[np.ndarray, np.ndarray] | None = None

    @classmethod
    def build(cls, robot, config) -> list[StackTask]:  # noqa: ANN001
        return [cls(robot.actuated_idx_v, robot.effort_limit * config.torque_limit_fraction)]

    def rows(self, config, refs, A, b) -> None:  # noqa: ANN001
        t0 = self._t0
        try:
            self._kernel(
                config.M,
                config.h,
                config.force_jacobian,
                config.moment_jacobian,
                self._rows,
                self.effort_limit,
                A,
                t0,
                b[0],  # upper
                b[1],  # lower
            )
        except SystemError as error:  # a Ctrl-C inside the kernel (rollwalk.interrupts)
            reraise_interrupt(error)
        self.torque_map = (A, t0)


class FrictionPyramid(StackTask):
    """Friction pyramid and unilateral contact of a stance wheel, in the world frame with
    flat-ground normal ẑ: ``|f_x|, |f_y| ≤ μ f_z``, ``f_min ≤ f_z ≤ f_max`` [N]."""

    name = "friction"
    size = 5
    hard = True
    inequality = True
    constant = True

    def __init__(self, wheel: int, mu: float, f_min: float, f_max: float = 1e4) -> None:
        self.wheel = wheel
        self.mu = mu
        self.f_min = f_min
        self.f_max = f_max

    @classmethod
    def build(cls, robot, config) -> list[StackTask]:  # noqa: ANN001
        c = config
        return [
            cls(i, c.friction_coefficient, c.min_normal_force, c.max_normal_force)
            for i in range(robot.num_wheels)
        ]

    def active(self, pattern: ContactPattern) -> bool:
        return pattern.contact[self.wheel]

    def rows(self, config, refs, A, b) -> None:  # noqa: ANN001
        s = force_slice(config.nv, self.wheel).start
        mu = self.mu
        # rows: f_x − μ f_z, −f_x − μ f_z, f_y − μ f_z, −f_y − μ f_z ≤ 0; f_min ≤ f_z ≤ f_max
        A[0, s], A[0, s + 2] = 1.0, -mu
        A[1, s], A[1, s + 2] = -1.0, -mu
        A[2, s + 1], A[2, s + 2] = 1.0, -mu
        A[3, s + 1], A[3, s + 2] = -1.0, -mu
        A[4, s + 2] = 1.0
        upper, lower = b
        upper[:] = (0.0, 0.0, 0.0, 0.0, self.f_max)
        lower[:] = (-1e30, -1e30, -1e30, -1e30, self.f_min)


class ZeroForce(StackTask):
    """A wheel not in contact exerts no force: ``λ_i = 0``."""

    name = "zero_force"
    size = 3
    hard = True
    constant = True

    def __init__(self, wheel: int) -> None:
        self.wheel = wheel

    @classmethod
    def build(cls, robot, config) -> list[StackTask]:  # noqa: ANN001
        return [cls(i) for i in range(robot.num_wheels)]

    def active(self, pattern: ContactPattern) -> bool:
        return not pattern.contact[self.wheel]

    def rows(self, config, refs, A, b) -> None:  # noqa: ANN001
        A[:, force_slice(config.nv, self.wheel)] = np.eye(3)
        b.fill(0.0)


class ZeroMoment(ZeroForce):
    """No contact moment at a wheel in the air: ``μ_i = 0`` (line-contact patterns only: the
    others have no moment variables; the paper's point contact has none anywhere)."""

    name = "zero_moment"
    size = 2

    def active(self, pattern: ContactPattern) -> bool:
        return pattern.line_contact and not pattern.contact[self.wheel]

    def rows(self, config, refs, A, b) -> None:  # noqa: ANN001
        A[:, moment_slice(config.nv, config.num_wheels, self.wheel)] = np.eye(2)
        b.fill(0.0)


class LineContact(StackTask):
    """Moments a tyre of width ``w`` (``RobotModel.wheel_width``) can carry on flat ground, as a
    share of its normal force: about the wheel heading ``|μ_ĥ| ≤ c·(w/2)·f_z`` (centre of
    pressure within the central fraction ``c`` of the width) and about the normal
    ``|μ_n| ≤ μ_t·(w/2)·f_z`` (two edge points with friction ``μ f_z/2`` each can resist
    ``μ f_z w/2``; ``μ_t`` < μ keeps friction for the forces). Constant rows."""

    name = "line_contact"
    size = 4
    hard = True
    inequality = True
    constant = True

    def __init__(self, wheel: int, width: float, cop_fraction: float, torsion_coefficient: float) -> None:
        if not (width > 0.0 and 0.0 <= cop_fraction <= 1.0 and torsion_coefficient >= 0.0):
            raise ValueError("line contact: width > 0, cop_fraction in [0, 1], torsion_coefficient ≥ 0")
        self.wheel = wheel
        self.roll_arm = cop_fraction * 0.5 * width  # [m]
        self.yaw_arm = torsion_coefficient * 0.5 * width  # [m]

    @classmethod
    def build(cls, robot, config) -> list[StackTask]:  # noqa: ANN001
        c = config
        return [
            cls(i, robot.wheel_width, c.cop_fraction, c.torsion_coefficient) for i in range(robot.num_wheels)
        ]

    def active(self, pattern: ContactPattern) -> bool:
        return pattern.line_contact and pattern.contact[self.wheel]

    def rows(self, config, refs, A, b) -> None:  # noqa: ANN001
        fz = force_slice(config.nv, self.wheel).start + 2
        m = moment_slice(config.nv, config.num_wheels, self.wheel).start
        # ±μ_ĥ − a_roll f_z ≤ 0, ±μ_n − a_yaw f_z ≤ 0
        A[0, m], A[0, fz] = 1.0, -self.roll_arm
        A[1, m], A[1, fz] = -1.0, -self.roll_arm
        A[2, m + 1], A[2, fz] = 1.0, -self.yaw_arm
        A[3, m + 1], A[3, fz] = -1.0, -self.yaw_arm
        upper, lower = b
        upper.fill(0.0)
        lower.fill(-1e30)


class NonholonomicConstraint(StackTask):
    """Pure rolling of a stance wheel (eq. 16–20), at the wheel centre ``W``.

    ``form="exact"`` (default): ``J_C q̈ = −(a_W,drift + α_drift × r_WC + ω_W × ṙ_WC)`` with
    ``J_C = J_W,lin − [r_WC]ₓ J_W,ang`` — the time derivative of the velocity-level constraint
    (17) ``v_W + ω_W × r_WC = 0`` with the *full* wheel angular velocity ``ω_W`` and the
    geometric contact point (``r_WC`` stays at the bottom of the wheel).

    ``form="paper"``: eq. (20) as written,
    ``(J_W + [ŷ_W]ₓ r_WC S_W) q̈ = −J̇_W q̇ − [ŷ_W]ₓ² r_WC (S_W q̇)²``.
    It takes ``ω_W = ŷ_W q̇_W`` (wheel spin only) and differentiates ``r_WC`` as if it were fixed
    in the wheel body, so it equals the acceleration of the wheel-body *material* point at ``C``
    when the wheel's parent link does not rotate (tests/wbc/test_nonholonomic.py). It differs
    from the exact form by ``ω_parent × r_WC`` at velocity level and by the centripetal
    ``q̇_W² r_WC`` (= v²/r, 12.5 m/s² at 1 m/s) at acceleration level: the material point at
    ``C`` accelerates towards ``W`` while the wheel rolls without slipping.
    """

    name = "nonholonomic"
    size = 3
    hard = True

    def __init__(self, wheel: int, form: str = "exact", velocity_gain: float = 0.0) -> None:
        if form not in NONHOLONOMIC_FORMS:
            raise ValueError(f"nonholonomic form must be one of {NONHOLONOMIC_FORMS}, got {form!r}")
        self.wheel = wheel
        self.form = form
        self.velocity_gain = velocity_gain  # [1/s] Baumgarte term on the contact-point velocity

    @classmethod
    def build(cls, robot, config) -> list[StackTask]:  # noqa: ANN001
        c = config
        return [cls(i, c.nonholonomic_form, c.rolling_velocity_gain) for i in range(robot.num_wheels)]

    def active(self, pattern: ContactPattern) -> bool:
        return pattern.contact[self.wheel]

    def jacobian(self, config: Configuration) -> np.ndarray:
        i = self.wheel
        if self.form == "exact":
            return config.contact_jacobian[i]
        J = config.wheel_jacobian[i, 0:3].copy()
        J[:, config.wheel_idx_v[i]] += cross(config.wheel_axis[i], config.contact_offset[i])
        return J

    def drift(self, config: Configuration) -> np.ndarray:
        i = self.wheel
        if self.form == "exact":
            return config.contact_drift[i]
        y_cross = skew(config.wheel_axis[i])
        qd_w = config.wheel_joint_velocity[i]
        return config.wheel_drift[i, 0:3] + y_cross @ y_cross @ config.contact_offset[i] * qd_w**2

    def rows(self, config, refs, A, b) -> None:  # noqa: ANN001
        """``A q̈ = −drift − k v_C``: with ``k > 0`` (Baumgarte stabilisation) a wheel that does
        slip (``v_C = A q̇ ≠ 0``, the constraint only holds at acceleration level) is driven back
        to rolling instead of being ignored; ``k = 0`` is eq. (20) exactly."""
        J = self.jacobian(config)
        A[:, : config.nv] = J
        np.negative(self.drift(config), out=b)
        if self.velocity_gain:
            b -= self.velocity_gain * (J @ config.v)
