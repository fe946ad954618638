"""Hard (level-0) constraints of the whole-body QP, each returning its matrices over
``ξ = [q̈, λ_left, λ_right, μ_left, μ_right]`` (see :mod:`rollwalk.wbc.tasks`).

Equation of motion (13), ``M q̈ + h = Sᵀ τ + J_Cᵀ λ + J_μᵀ μ``, with ``J_C`` the Jacobians of
the wheel contact points ``C`` (forces act on the wheel body at ``C``, world-aligned) and
``J_μ`` the wheel-body angular Jacobians projected on the moment axes (heading ĥ, normal n):

* floating-base rows (15a): ``[M_λ, −J_C,λᵀ, −J_μ,λᵀ] ξ = −h_λ`` (6 rows);
* torques (15b): ``τ = M_τ q̈ + h_τ − J_C,τᵀ λ − J_μ,τᵀ μ = T ξ + t₀``, bounded by ``±τ_max``.

The paper's contact is a point (``μ = 0``, :class:`ZeroMoment`); :class:`LineContact` is the
contact of a cylindrical tyre of width ``w`` standing on flat ground, which both simulators
model as two contact points at the tyre's edges.
"""

from __future__ import annotations

import math

import numpy as np

from rollwalk.interrupts import reraise_interrupt
from rollwalk.wbc.configuration import Configuration, cross, skew
from rollwalk.wbc.hqp import Equality, Inequality
from rollwalk.wbc.tasks import NUM_FORCES, NUM_MOMENTS, force_slice, moment_slice, num_variables

NONHOLONOMIC_FORMS = ("exact", "paper")


class FloatingBaseDynamics:
    """Eq. (15a): the six unactuated rows of the equation of motion."""

    name = "floating_base_dynamics"

    def compute(self, config: Configuration) -> Equality:
        nv = config.nv
        A = np.empty((6, num_variables(nv)))
        A[:, :nv] = config.M[:6]
        # force columns: −J_C,λᵀ of both wheels, (6, 3·NUM_WHEELS); moment columns −J_μ,λᵀ
        np.negative(
            config.contact_jacobian[:, :, :6].reshape(NUM_FORCES, 6).T, out=A[:, nv : nv + NUM_FORCES]
        )
        np.negative(config.moment_jacobian[:, :, :6].reshape(NUM_MOMENTS, 6).T, out=A[:, nv + NUM_FORCES :])
        return Equality(A, -config.h[:6])

    _rows = np.arange(6)

    def __init__(self) -> None:
        from rollwalk.wbc.configuration_kernels import equation_of_motion_rows  # numba: imported late

        self._kernel = equation_of_motion_rows

    def fill(self, config: Configuration, A: np.ndarray, b: np.ndarray) -> None:
        """:meth:`compute` into the (6, n) and (6,) views ``A``, ``b`` of a preallocated level
        (one compiled call: as NumPy copies of the M, J_C and J_μ blocks it cost ~3× more)."""
        try:
            self._kernel(
                config.M, config.h, config.contact_jacobian, config.moment_jacobian, self._rows, -1.0, A, b
            )
        except SystemError as error:  # a Ctrl-C inside the kernel (rollwalk.interrupts)
            reraise_interrupt(error)


def _as_slice(idx: np.ndarray) -> slice | np.ndarray:
    """``idx`` as a slice when it is a contiguous increasing range (basic indexing is cheaper)."""
    idx = np.asarray(idx)
    if idx.size and np.array_equal(idx, np.arange(idx[0], idx[0] + idx.size)):
        return slice(int(idx[0]), int(idx[0]) + idx.size)
    return idx


def torque_map(config: Configuration, actuated_idx_v: np.ndarray | slice) -> tuple[np.ndarray, np.ndarray]:
    """``(T, t₀)`` of eq. (15b): actuated torques ``τ = T ξ + t₀`` (12,) [N m]."""
    nv = config.nv
    rows = config.M[actuated_idx_v]
    T = np.empty((rows.shape[0], num_variables(nv)))
    T[:, :nv] = rows
    # force columns: −J_C,τᵀ of both wheels, (12, 3·NUM_WHEELS); moment columns −J_μ,τᵀ
    np.negative(
        config.contact_jacobian.reshape(NUM_FORCES, nv)[:, actuated_idx_v].T, out=T[:, nv : nv + NUM_FORCES]
    )
    np.negative(
        config.moment_jacobian.reshape(NUM_MOMENTS, nv)[:, actuated_idx_v].T, out=T[:, nv + NUM_FORCES :]
    )
    return T, config.h[actuated_idx_v].copy()


class TorqueLimits:
    """``−τ_max ≤ T ξ + t₀ ≤ τ_max`` (eq. 15b), ``τ_max`` (12,) [N m]."""

    name = "torque_limits"

    def __init__(self, actuated_idx_v: np.ndarray, effort_limit: np.ndarray) -> None:
        self.actuated_idx_v = np.asarray(actuated_idx_v)
        self._actuated_index = _as_slice(self.actuated_idx_v)
        self.effort_limit = np.asarray(effort_limit, float)
        self._negative_limit = -self.effort_limit
        self._t0 = np.zeros(self.effort_limit.shape[0])  # [N m] t₀ of the last fill
        self._rows = self.actuated_idx_v.astype(np.int64)
        from rollwalk.wbc.configuration_kernels import torque_rows  # numba: imported late

        self._kernel = torque_rows

    def compute(self, config: Configuration) -> Inequality:
        T, t0 = torque_map(config, self._actuated_index)
        self.torque_map = (T, t0)  # reused to recover τ from the solution
        return Inequality(T, self.effort_limit - t0, self._negative_limit - t0)

    def fill(self, config: Configuration, C: np.ndarray, upper: np.ndarray, lower: np.ndarray) -> None:
        """:meth:`compute` into views (12, n), (12,), (12,) of a preallocated level (one
        compiled call: as NumPy copies and subtractions it cost ~3× more); ``torque_map`` is then
        ``(C, t₀)``, both overwritten by the next fill."""
        t0 = self._t0
        try:
            self._kernel(
                config.M,
                config.h,
                config.contact_jacobian,
                config.moment_jacobian,
                self._rows,
                self.effort_limit,
                C,
                t0,
                upper,
                lower,
            )
        except SystemError as error:  # a Ctrl-C inside the kernel (rollwalk.interrupts)
            reraise_interrupt(error)
        self.torque_map = (C, t0)


class FrictionPyramid:
    """Friction pyramid and unilateral contact of one wheel, in the world frame with flat-ground
    normal ẑ: ``|f_x|, |f_y| ≤ μ f_z``, ``f_min ≤ f_z ≤ f_max`` [N]."""

    def __init__(self, wheel: int, mu: float, f_min: float, f_max: float = 1e4) -> None:
        self.wheel = wheel
        self.mu = mu
        self.f_min = f_min
        self.f_max = f_max
        self.name = f"friction_{'left' if wheel == 0 else 'right'}"
        self._rows: Inequality | None = None

    def compute(self, config: Configuration) -> Inequality:
        """Constant rows, built once (callers must not modify them)."""
        if self._rows is None:
            self._rows = self._build(config.nv)
        return self._rows

    def _build(self, nv: int) -> Inequality:
        n = num_variables(nv)
        s = force_slice(nv, self.wheel).start
        C = np.zeros((5, n))
        mu = self.mu
        # rows: f_x − μ f_z, −f_x − μ f_z, f_y − μ f_z, −f_y − μ f_z ≤ 0; f_min ≤ f_z ≤ f_max
        C[0, s], C[0, s + 2] = 1.0, -mu
        C[1, s], C[1, s + 2] = -1.0, -mu
        C[2, s + 1], C[2, s + 2] = 1.0, -mu
        C[3, s + 1], C[3, s + 2] = -1.0, -mu
        C[4, s + 2] = 1.0
        upper = np.array([0.0, 0.0, 0.0, 0.0, self.f_max])
        lower = np.array([-1e30, -1e30, -1e30, -1e30, self.f_min])
        return Inequality(C, upper, lower)


class ZeroForce:
    """A wheel not in contact exerts no force: ``λ_i = 0``."""

    def __init__(self, wheel: int) -> None:
        self.wheel = wheel
        self.name = f"zero_force_{'left' if wheel == 0 else 'right'}"
        self._rows: Equality | None = None

    def compute(self, config: Configuration) -> Equality:
        if self._rows is None:  # constant
            A = np.zeros((3, num_variables(config.nv)))
            A[:, force_slice(config.nv, self.wheel)] = np.eye(3)
            self._rows = Equality(A, np.zeros(3))
        return self._rows

    constant_matrix = True
    constant_rows = True

    def fill(self, config: Configuration, A: np.ndarray, b: np.ndarray) -> None:
        b.fill(0.0)  # constant rows: A was set once by the caller


class ZeroMoment:
    """No contact moment at a wheel: ``μ_i = 0`` (a point contact, the paper's model, or a
    wheel in the air)."""

    def __init__(self, wheel: int) -> None:
        self.wheel = wheel
        self.name = f"zero_moment_{'left' if wheel == 0 else 'right'}"
        self._rows: Equality | None = None

    def compute(self, config: Configuration) -> Equality:
        if self._rows is None:  # constant
            A = np.zeros((2, num_variables(config.nv)))
            A[:, moment_slice(config.nv, self.wheel)] = np.eye(2)
            self._rows = Equality(A, np.zeros(2))
        return self._rows

    constant_matrix = True
    constant_rows = True

    def fill(self, config: Configuration, A: np.ndarray, b: np.ndarray) -> None:
        b.fill(0.0)


class LineContact:
    """Moments a tyre of width ``w`` can carry on flat ground, as a share of its normal force:
    about the wheel heading ``|μ_ĥ| ≤ c·(w/2)·f_z`` (centre of pressure within the central
    fraction ``c`` of the width) and about the normal ``|μ_n| ≤ μ_t·(w/2)·f_z`` (two edge points
    with friction ``μ f_z/2`` each can resist ``μ f_z w/2``; ``μ_t`` < μ keeps friction for the
    forces). Constant rows."""

    def __init__(self, wheel: int, width: float, cop_fraction: float, torsion_coefficient: float) -> None:
        if not (width > 0.0 and 0.0 <= cop_fraction <= 1.0 and torsion_coefficient >= 0.0):
            raise ValueError("line contact: width > 0, cop_fraction in [0, 1], torsion_coefficient ≥ 0")
        self.wheel = wheel
        self.roll_arm = cop_fraction * 0.5 * width  # [m]
        self.yaw_arm = torsion_coefficient * 0.5 * width  # [m]
        self.name = f"line_contact_{'left' if wheel == 0 else 'right'}"
        self._rows: Inequality | None = None

    def compute(self, config: Configuration) -> Inequality:
        if self._rows is None:
            nv = config.nv
            C = np.zeros((4, num_variables(nv)))
            fz = force_slice(nv, self.wheel).start + 2
            m = moment_slice(nv, self.wheel).start
            # ±μ_ĥ − a_roll f_z ≤ 0, ±μ_n − a_yaw f_z ≤ 0
            C[0, m], C[0, fz] = 1.0, -self.roll_arm
            C[1, m], C[1, fz] = -1.0, -self.roll_arm
            C[2, m + 1], C[2, fz] = 1.0, -self.yaw_arm
            C[3, m + 1], C[3, fz] = -1.0, -self.yaw_arm
            self._rows = Inequality(C, np.zeros(4), np.full(4, -1e30))
        return self._rows


class NonholonomicConstraint:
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

    def __init__(self, wheel: int, form: str = "exact", velocity_gain: float = 0.0) -> None:
        if form not in NONHOLONOMIC_FORMS:
            raise ValueError(f"nonholonomic form must be one of {NONHOLONOMIC_FORMS}, got {form!r}")
        self.wheel = wheel
        self.form = form
        self.velocity_gain = velocity_gain  # [1/s] Baumgarte term on the contact-point velocity
        self.name = f"nonholonomic_{'left' if wheel == 0 else 'right'}"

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

    def compute(self, config: Configuration) -> Equality:
        """``A q̈ = −drift − k v_C``: with ``k > 0`` (Baumgarte stabilisation) a wheel that does
        slip (``v_C = A q̇ ≠ 0``, the constraint only holds at acceleration level) is driven back
        to rolling instead of being ignored; ``k = 0`` is eq. (20) exactly."""
        J = self.jacobian(config)
        nv = config.nv
        A = np.empty((3, num_variables(nv)))
        A[:, :nv] = J
        A[:, nv:] = 0.0
        b = -self.drift(config)
        if self.velocity_gain:
            b -= self.velocity_gain * (J @ config.v)
        return Equality(A, b)

    def fill(self, config: Configuration, A: np.ndarray, b: np.ndarray) -> None:
        """:meth:`compute` into the (3, n), (3,) views ``A``, ``b`` (force columns already 0)."""
        J = self.jacobian(config)
        A[:, : config.nv] = J
        np.negative(self.drift(config), out=b)
        if self.velocity_gain:
            b -= self.velocity_gain * (J @ config.v)


class WheelLock:
    """Walking mode: the wheel must not spin, ``q̈_W = −k q̇_W − k_p (q_W − q_W,hold)`` [rad/s²].

    The position term (``position_gain`` > 0) holds the angle the wheel had when walking began
    (:meth:`hold`): with velocity damping alone every touchdown's small roll adds up (0.8 rad in
    23 steps of ``walking``, MuJoCo), with it the wheel returns (≈ 0.1 rad). ``q`` holds a
    continuous joint as ``(cos, sin)`` at ``wheel_idx_q``.
    """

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
        self.name = f"wheel_lock_{'left' if wheel == 0 else 'right'}"
        self._A: np.ndarray | None = None

    def angle(self, config: Configuration) -> float:
        """The wheel's joint angle [rad] in (−π, π]."""
        return math.atan2(config.q[self.idx_q + 1], config.q[self.idx_q])

    def hold(self, config: Configuration) -> None:
        """Hold the wheel's current angle from now on."""
        if self.idx_q is not None:
            self.hold_angle = self.angle(config)

    def _target(self, config: Configuration) -> float:
        b = -self.gain * config.v[self.idx_v]
        if self.position_gain and self.hold_angle is not None:
            error = (self.angle(config) - self.hold_angle + math.pi) % (2.0 * math.pi) - math.pi
            b -= self.position_gain * error
        return b

    def compute(self, config: Configuration) -> Equality:
        if self._A is None:
            self._A = np.zeros((1, num_variables(config.nv)))
            self._A[0, self.idx_v] = 1.0
        return Equality(self._A, np.array([self._target(config)]))

    constant_matrix = True

    def fill(self, config: Configuration, A: np.ndarray, b: np.ndarray) -> None:
        b[0] = self._target(config)
