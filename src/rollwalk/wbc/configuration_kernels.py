"""Compiled (numba) per-tick terms built from a :class:`rollwalk.wbc.configuration.Configuration`.

Why this module exists: these are many scalar operations and small copies, which as Python
floats and NumPy calls cost several times their arithmetic in call overhead:

* :func:`configuration_terms` — the wheel placements and Jacobians, the CoM rows, the base
  rotation and its angular Jacobian, then :func:`contact_terms`: what
  :meth:`Configuration.update` copies out of ``pin.Data`` after its Pinocchio passes, as one
  call on views of ``pin.Data``'s memory (the same floats as Pinocchio's frame calls);
* :func:`contact_terms` — the wheel-contact geometry of both wheels (~100 operations on 3-vectors
  and two small products: ~8 µs a tick before, ~1 µs as one call); the formulas are those of
  :meth:`Configuration._update_contacts`, whose docstring derives them;
* :func:`equation_of_motion_rows`, :func:`torque_rows` — rows of eq. (13) over ξ for the
  floating-base dynamics and the torque limits (:mod:`rollwalk.wbc.constraints`);
* :func:`joint_limit_bounds` — the joint-position-limit bounds (:mod:`rollwalk.wbc.joint_limits`);
* :func:`motion_task_rows` — the rows of the motion tasks with a kernel and the weighting of
  every soft row, :func:`hard_rows` — the refreshed level-0 rows (the accelerators of
  :mod:`rollwalk.wbc.assembly`);
* :func:`torque_outputs` — the controller's checks of its torques after the solve (finite,
  ratio to the limits, the safety clip) and the rolling constraints' residual
  (:func:`rollwalk.wbc.controller.torque_outputs_python`, its Python implementation).

Compiled on first use and cached on disk (``cache=True``); :mod:`rollwalk.wbc.configuration`
imports this module, and compiles it, when a ``Configuration`` is made.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from rollwalk.rotations import rotated_as_pinocchio

_rotated = njit(cache=True)(rotated_as_pinocchio)


@njit(cache=True)
def contact_terms(
    pose, jacobian, drift, v, normal, radius, moments, twist, contact, contact_jacobian, moment_jacobian
):
    """Write the contact terms of both wheels (rows left, right) into the preallocated outputs.

    Inputs: ``pose`` (2, 4, 4) wheel placements (world), ``jacobian`` (2, 6, nv) [lin; ang]
    (LOCAL_WORLD_ALIGNED), ``drift`` (2, 6) classical drift accelerations, ``v`` (nv,), the ground
    ``normal`` (3,), the wheel ``radius`` [m]; ``moments``: also fill ``moment_jacobian``.

    ``pose`` etc. have one row per wheel (N).

    Outputs: ``twist`` (N, 6) = J v; ``contact`` (4, 2, 3): offset r_WC, its rate ṙ_WC, the
    drift a_W + α × r_WC + ω × ṙ_WC and the contact point W + r_WC; ``contact_jacobian`` (2, 3, nv)
    J_C = J_lin − [r_WC]ₓ J_ang; ``moment_jacobian`` (2, 2, nv), rows (ĥ · J_ang, n · J_ang) with
    the heading ĥ = ŷ × n / |ŷ × n|.
    """
    nv = v.shape[0]
    n0, n1, n2 = normal[0], normal[1], normal[2]
    for i in range(pose.shape[0]):
        for row in range(6):
            s = 0.0
            for c in range(nv):
                s += jacobian[i, row, c] * v[c]
            twist[i, row] = s
        y0, y1, y2 = pose[i, 0, 1], pose[i, 1, 1], pose[i, 2, 1]  # wheel axis ŷ_W
        w0, w1, w2 = twist[i, 3], twist[i, 4], twist[i, 5]
        yd0, yd1, yd2 = w1 * y2 - w2 * y1, w2 * y0 - w0 * y2, w0 * y1 - w1 * y0  # ŷ̇ = ω × ŷ
        yn = y0 * n0 + y1 * n1 + y2 * n2
        u0, u1, u2 = y0 * yn - n0, y1 * yn - n1, y2 * yn - n2  # u = ŷ × (ŷ × n)
        ydn = yd0 * n0 + yd1 * n1 + yd2 * n2
        ud0, ud1, ud2 = yd0 * yn + y0 * ydn, yd1 * yn + y1 * ydn, yd2 * yn + y2 * ydn
        norm_u = (u0 * u0 + u1 * u1 + u2 * u2) ** 0.5
        h0, h1, h2 = u0 / norm_u, u1 / norm_u, u2 / norm_u  # r̂_WC
        hu = h0 * ud0 + h1 * ud1 + h2 * ud2
        k = radius / norm_u
        rd0, rd1, rd2 = k * (ud0 - h0 * hu), k * (ud1 - h1 * hu), k * (ud2 - h2 * hu)  # ṙ_WC
        r0, r1, r2 = radius * h0, radius * h1, radius * h2  # r_WC
        a0, a1, a2 = drift[i, 0], drift[i, 1], drift[i, 2]  # a_W at q̈ = 0
        al0, al1, al2 = drift[i, 3], drift[i, 4], drift[i, 5]  # α at q̈ = 0
        contact[0, i, 0], contact[0, i, 1], contact[0, i, 2] = r0, r1, r2
        contact[1, i, 0], contact[1, i, 1], contact[1, i, 2] = rd0, rd1, rd2
        contact[2, i, 0] = a0 + al1 * r2 - al2 * r1 + w1 * rd2 - w2 * rd1
        contact[2, i, 1] = a1 + al2 * r0 - al0 * r2 + w2 * rd0 - w0 * rd2
        contact[2, i, 2] = a2 + al0 * r1 - al1 * r0 + w0 * rd1 - w1 * rd0
        contact[3, i, 0] = pose[i, 0, 3] + r0
        contact[3, i, 1] = pose[i, 1, 3] + r1
        contact[3, i, 2] = pose[i, 2, 3] + r2
        for c in range(nv):  # J_C = J_lin − r × J_ang (column by column)
            j0, j1, j2 = jacobian[i, 3, c], jacobian[i, 4, c], jacobian[i, 5, c]
            contact_jacobian[i, 0, c] = jacobian[i, 0, c] + (r2 * j1 - r1 * j2)
            contact_jacobian[i, 1, c] = jacobian[i, 1, c] + (r0 * j2 - r2 * j0)
            contact_jacobian[i, 2, c] = jacobian[i, 2, c] + (r1 * j0 - r0 * j1)
        if moments:
            c0, c1, c2 = y1 * n2 - y2 * n1, y2 * n0 - y0 * n2, y0 * n1 - y1 * n0  # ŷ × n
            norm_c = (c0 * c0 + c1 * c1 + c2 * c2) ** 0.5
            c0, c1, c2 = c0 / norm_c, c1 / norm_c, c2 / norm_c
            for c in range(nv):
                j0, j1, j2 = jacobian[i, 3, c], jacobian[i, 4, c], jacobian[i, 5, c]
                moment_jacobian[i, 0, c] = c0 * j0 + c1 * j1 + c2 * j2
                moment_jacobian[i, 1, c] = n0 * j0 + n1 * j1 + n2 * j2


@njit(cache=True)
def equation_of_motion_rows(M, h, contact_jacobian, moment_jacobian, rows, h_sign, A, h_rows):
    """Rows ``rows`` of eq. (13) over ξ: ``A[:, :nv] = M[rows]``, the force columns
    ``−J_C[:, :, rows]ᵀ`` (3 per wheel), the moment columns ``−J_μ[:, :, rows]ᵀ`` when ``A`` has
    them (line-contact patterns), and ``h_rows = h_sign · h[rows]``."""
    nv = M.shape[1]
    num_wheels = contact_jacobian.shape[0]
    forces = 3 * num_wheels
    moments = A.shape[1] > nv + forces
    for k in range(rows.shape[0]):
        r = rows[k]
        for c in range(nv):
            A[k, c] = M[r, c]
        for i in range(num_wheels):
            for c in range(3):
                A[k, nv + 3 * i + c] = -contact_jacobian[i, c, r]
            if moments:
                for c in range(2):
                    A[k, nv + forces + 2 * i + c] = -moment_jacobian[i, c, r]
        h_rows[k] = h_sign * h[r]


@njit(cache=True)
def torque_rows(M, h, contact_jacobian, moment_jacobian, rows, effort_limit, C, t0, upper, lower):
    """Eq. (15b) ``τ = C ξ + t₀`` on the actuated rows ``rows`` and its bounds
    ``−τ_max − t₀ ≤ C ξ ≤ τ_max − t₀``, into the preallocated ``C``, ``t0``, ``upper``, ``lower``."""
    equation_of_motion_rows(M, h, contact_jacobian, moment_jacobian, rows, 1.0, C, t0)
    for k in range(rows.shape[0]):
        upper[k] = effort_limit[k] - t0[k]
        lower[k] = -effort_limit[k] - t0[k]


@njit(cache=True)
def joint_limit_bounds(
    q, v, idx_q, idx_v, upper_position, lower_position, horizon, gain, max_recovery, upper, lower
):
    """The ``q̈`` bounds of :meth:`rollwalk.wbc.joint_limits.JointPositionLimits.bounds` (its
    Python implementation, which documents them) into ``upper``, ``lower`` (k,): the same
    operations in the same order, and NumPy's ``maximum``/``minimum`` (a NaN propagates). Ten
    small NumPy calls, ~5 µs a tick, as one call."""
    for k in range(idx_q.shape[0]):
        drift = q[idx_q[k]] + v[idx_v[k]] * horizon
        u = (upper_position[k] - drift) * gain
        lo = (lower_position[k] - drift) * gain
        if not (u >= -max_recovery or u != u):  # np.maximum(u, −max_recovery)
            u = -max_recovery
        if not (lo <= max_recovery or lo != lo):  # np.minimum(lo, max_recovery)
            lo = max_recovery
        if u != u or (lo == lo and u < lo):  # np.minimum(lo, u)
            lo = u
        upper[k] = u
        lower[k] = lo


def warm_up(M, h, contact_jacobian, moment_jacobian) -> None:
    """Compile the row kernels, or load them from the cache, for these arrays of a
    ``Configuration`` (their memory layouts decide the compiled variant: M is Fortran-ordered
    when it is a view of ``pin.Data``)."""
    nv, num_wheels = M.shape[1], contact_jacobian.shape[0]
    rows = np.arange(1)
    out = np.zeros(1)
    A = np.zeros((1, nv + 5 * num_wheels))
    equation_of_motion_rows(M, h, contact_jacobian, moment_jacobian, rows, -1.0, A, out)
    C = np.zeros((1, nv + 3 * num_wheels))
    torque_rows(M, h, contact_jacobian, moment_jacobian, rows, out, C, out, out.copy(), out.copy())
    q = np.zeros(nv + 1)
    bounds = np.zeros((2, 1))
    joint_limit_bounds(q, q[:nv], rows, rows, out, out, 0.1, 1.0, 1.0, bounds[0, 0:1], bounds[1, 0:1])
    torque_outputs(np.zeros(2), np.ones(2), np.zeros(nv), A, out, rows)


@njit(cache=True)
def _copy_rows(J, m, U, r):
    """``U[r : r + m, :nv] = J[:m]`` (nv = J's columns)."""
    for j in range(m):
        for c in range(J.shape[1]):
            U[r + j, c] = J[j, c]


# kinds of the motion-task rows :func:`motion_task_rows` writes (column 0 of its ``ops``)
WHEEL_CENTRE, WHEEL_HEADING, WHEEL_CAMBER, COM, POSTURE, BASE_ORIENTATION = range(6)
BASE_AXIS, RIM_SPEED, SWING_TORQUE, POINT_FOOT = range(6, 10)


@njit(cache=True)
def motion_task_rows(
    ops,
    gains,
    wheel_pose,
    wheel_jacobian,
    wheel_twist,
    wheel_drift,
    wheel_refs,
    wheel_heading,
    com_jacobian,
    com,
    com_refs,
    base_jacobian,
    base_angular_velocity,
    base_drift,
    base_refs,
    q,
    v,
    posture_target,
    posture_index,
    M,
    h,
    contact_jacobian,
    moment_jacobian,
    contact_drift,
    wheel_idx_v,
    U,
    u,
    weights,
    A,
    b,
):
    """The rows of the motion tasks listed in ``ops`` into the unweighted ``U``, ``u``, then the
    weighted copies ``A = w U``, ``b = w u`` of *all* rows (those the tasks' Python ``rows``
    wrote too).

    ``ops`` (k, 4) int: (kind, wheel, first row, number of rows); ``gains`` (k, 6): kp (3), kd (3)
    per axis. An optional accelerator of :mod:`rollwalk.wbc.assembly` (keyed by task class):
    the arithmetic is that of those classes' ``rows`` (:mod:`rollwalk.wbc.tasks`), operation
    for operation, so the rows are the same floats (tests/wbc/test_level_layout.py):

    * ``WHEEL_CENTRE``: ``U = J_W`` on the first (number of rows) world axes,
      ``u = kp (p* − p) + kd (ṗ* − ṗ) + p̈* − J̇q̇``;
    * ``WHEEL_HEADING`` / ``WHEEL_CAMBER``: one row ``ŷ_z J_ω,y − ŷ_y J_ω,z`` / ``ŷ_y J_ω,x −
      ŷ_x J_ω,y`` and ``u = kp (0 − ŷ_x) − kd (row · q̇) − drift`` (``ŷ_z`` for the camber);
      for a heading reference ψ* ≠ 0 (or a rate ψ̇* ≠ 0) the heading row, drift and value are
      ``cos ψ*`` times those plus ``sin ψ*`` times the axle y-component's, with the turning
      target's terms (:class:`rollwalk.wbc.wheel_tasks.WheelHeadingTask`);
    * ``COM``: ``U = J_com``, ``u`` as the wheel centre with ``com`` (3, 3) rows position,
      velocity, drift and ``com_refs`` rows position, velocity, acceleration;
    * ``POSTURE``: ``u = kp (q*_j − q_j) − kd q̇_j`` with ``posture_index`` (m, 3) rows (entry of
      ``posture_target``, of q, of v); its constant ``U`` rows are left as they are;
    * ``BASE_ORIENTATION``: ``U = J_ω`` (``base_jacobian``), ``u = kp E + kd (ω* − ω) − drift``
      with ``base_refs`` rows (E = log₃(R* Rᵀ), computed by the caller, ω*); ``BASE_AXIS``: its
      row of world axis ``axis`` (the op's wheel column) alone (roll, pitch, yaw tasks);
    * ``RIM_SPEED``: ``U = J_C,x`` (the contact Jacobian's first row), ``u = −kd (J_C,x q̇) −
      drift_C,x`` (:class:`rollwalk.wbc.wheel_tasks.WheelRimSpeedTask`);
    * ``SWING_TORQUE``: the wheel joint's row of eq. (15b), ``[M_τ, −J_C,τᵀ, −J_μ,τᵀ] ξ = −h_τ``
      (:func:`equation_of_motion_rows` on row ``wheel_idx_v[wheel]``;
      :class:`~rollwalk.wbc.wheel_tasks.SwingWheelTorqueTask`);
    * ``POINT_FOOT``: ``WHEEL_CENTRE`` with zero references
      (:class:`~rollwalk.wbc.wheel_tasks.PointFootTask`).

    ``wheel_refs`` (3, N, 3): the wheel-centre position, velocity, acceleration references;
    ``wheel_heading`` (2, N): the wheel-heading references [rad] and their rates [rad/s].
    """
    nv = v.shape[0]
    for k in range(ops.shape[0]):
        kind, i, r, m = ops[k, 0], ops[k, 1], ops[k, 2], ops[k, 3]
        if kind == WHEEL_CENTRE or kind == POINT_FOOT:
            kp, kd = gains[k, 0], gains[k, 3]
            _copy_rows(wheel_jacobian[i], m, U, r)
            zero = kind == POINT_FOOT
            for j in range(m):
                p, pd, d = wheel_pose[i, j, 3], wheel_twist[i, j], wheel_drift[i, j]
                rp = 0.0 if zero else wheel_refs[0, i, j]
                rv = 0.0 if zero else wheel_refs[1, i, j]
                ra = 0.0 if zero else wheel_refs[2, i, j]
                u[r + j] = (kp * (rp - p) + kd * (rv - pd) + ra) - d
        elif kind == BASE_AXIS:
            j = i  # the world axis
            kp, kd = gains[k, j], gains[k, 3 + j]
            for c in range(nv):
                U[r, c] = base_jacobian[j, c]
            u[r] = (kp * base_refs[0, j] + kd * (base_refs[1, j] - base_angular_velocity[j])) - base_drift[j]
        elif kind == RIM_SPEED:
            kd = gains[k, 3]
            for c in range(nv):
                U[r, c] = contact_jacobian[i, 0, c]
            u[r] = -kd * np.dot(contact_jacobian[i, 0], v) - contact_drift[i, 0]  # BLAS ddot, as the Python
        elif kind == SWING_TORQUE:
            equation_of_motion_rows(
                M,
                h,
                contact_jacobian,
                moment_jacobian,
                wheel_idx_v[i : i + 1],
                -1.0,
                U[r : r + 1],
                u[r : r + 1],
            )
        elif kind == WHEEL_HEADING or kind == WHEEL_CAMBER:
            kp, kd = gains[k, 0], gains[k, 3]
            y0, y1, y2 = wheel_pose[i, 0, 1], wheel_pose[i, 1, 1], wheel_pose[i, 2, 1]
            w0, w1, w2 = wheel_twist[i, 3], wheel_twist[i, 4], wheel_twist[i, 5]
            a0, a1, a2 = wheel_drift[i, 3], wheel_drift[i, 4], wheel_drift[i, 5]
            row = U[r, :nv]
            if kind == WHEEL_HEADING:
                for c in range(nv):
                    row[c] = wheel_jacobian[i, 4, c] * y2 - y1 * wheel_jacobian[i, 5, c]
                c0, c1, c2 = w1 * y2 - w2 * y1, w2 * y0 - w0 * y2, w0 * y1 - w1 * y0
                drift = (a1 * y2 - a2 * y1) + (w1 * c2 - w2 * c1)
                error = 0.0 - y0
                heading, heading_rate = wheel_heading[0, i], wheel_heading[1, i]
                rate = np.dot(row, v)  # BLAS ddot, as the Python rows' ``row @ v``
                if heading != 0.0 or heading_rate != 0.0:
                    ch, sh = np.cos(heading), np.sin(heading)
                    for c in range(nv):
                        row_y = wheel_jacobian[i, 5, c] * y0 - y2 * wheel_jacobian[i, 3, c]
                        row[c] = ch * row[c] + sh * row_y
                    drift = ch * drift + sh * ((a2 * y0 - a0 * y2) + (w2 * c0 - w0 * c2))
                    value = ch * y0 + sh * y1
                    error = 0.0 - value
                    rate = np.dot(row, v)
                    if heading_rate != 0.0:  # the target f̂ turns at ψ̇* (WheelHeadingTask)
                        rate += heading_rate * (ch * y1 - sh * y0)
                        turn = 2.0 * heading_rate * (ch * c1 - sh * c0)
                        drift += turn - heading_rate * heading_rate * value
                u[r] = (kp * error - kd * rate) - drift
                continue
            else:
                for c in range(nv):
                    row[c] = wheel_jacobian[i, 3, c] * y1 - y0 * wheel_jacobian[i, 4, c]
                c0, c1 = w1 * y2 - w2 * y1, w2 * y0 - w0 * y2
                drift = (a0 * y1 - a1 * y0) + (w0 * c1 - w1 * c0)
                error = 0.0 - y2
            rate = np.dot(row, v)  # BLAS ddot, as the Python rows' ``row @ v``
            u[r] = (kp * error - kd * rate) - drift
        elif kind == COM:
            _copy_rows(com_jacobian, 3, U, r)
            for j in range(3):
                kp, kd = gains[k, j], gains[k, 3 + j]
                u[r + j] = (
                    kp * (com_refs[0, j] - com[0, j]) + kd * (com_refs[1, j] - com[1, j]) + com_refs[2, j]
                ) - com[2, j]
        elif kind == BASE_ORIENTATION:
            _copy_rows(base_jacobian, 3, U, r)
            for j in range(3):
                kp, kd = gains[k, j], gains[k, 3 + j]
                u[r + j] = (
                    kp * base_refs[0, j] + kd * (base_refs[1, j] - base_angular_velocity[j])
                ) - base_drift[j]
        else:  # POSTURE
            kp, kd = gains[k, 0], gains[k, 3]
            for j in range(m):
                t, iq, iv = posture_index[j, 0], posture_index[j, 1], posture_index[j, 2]
                u[r + j] = kp * (posture_target[t] - q[iq]) - kd * v[iv]
    for r in range(U.shape[0]):
        w = weights[r]
        for c in range(U.shape[1]):
            A[r, c] = U[r, c] * w
        b[r] = u[r] * w


def warm_up_motion_task_rows(config) -> None:  # noqa: ANN001
    """Compile :func:`motion_task_rows`, or load it from the cache, for the arrays of ``config``
    (a ``Configuration``; ``com_jacobian`` is Fortran-ordered when it is a view of ``pin.Data``),
    with no rows to write."""
    nv = config.nv
    rows = np.zeros((1, nv + 5 * config.num_wheels))
    motion_task_rows(
        np.zeros((0, 4), dtype=np.int64),
        np.zeros((0, 6)),
        config.wheel_pose,
        config.wheel_jacobian,
        config.wheel_twist,
        config.wheel_drift,
        np.zeros((3, config.num_wheels, 3)),
        np.zeros((2, config.num_wheels)),
        config.com_jacobian,
        config.com_state,
        np.zeros((3, 3)),
        config.base_angular_jacobian,
        config.base_angular_velocity,
        config.base_angular_drift,
        np.zeros((2, 3)),
        config.q,
        config.v,
        np.zeros(1),
        np.zeros((0, 3), dtype=np.int64),
        config.M,
        config.h,
        config.contact_jacobian,
        config.moment_jacobian,
        config.contact_drift,
        config.wheel_idx_v,
        rows,
        np.zeros(1),
        np.ones(1),
        rows.copy(),
        np.zeros(1),
    )


@njit(cache=True)
def torque_outputs(tau, effort_limit, x, A, b, rows):
    """:func:`rollwalk.wbc.controller.torque_outputs_python` (which documents it) as one call:
    ``(finite, torque_ratio, residual)``, ``tau`` (k,) clipped in place to ``±effort_limit``
    when finite (left as it is otherwise). The ratio and the clip are the same floats as the
    NumPy version; the residual ``max |A[rows] x − b[rows]|`` sums its products in order, where
    NumPy's BLAS may not: it agrees to round-off (~1e-15 m/s²; a logged diagnostic only)."""
    for i in range(tau.shape[0]):
        if not math.isfinite(tau[i]):
            return False, math.nan, math.nan
    ratio = -math.inf
    for i in range(tau.shape[0]):
        r = abs(tau[i]) / effort_limit[i]
        if r > ratio or r != r:  # np.maximum.reduce: a NaN propagates
            ratio = r
        if ratio != ratio:
            break
    for i in range(tau.shape[0]):  # np.minimum(np.maximum(τ, −τ_max), τ_max)
        t = tau[i]
        lower = -effort_limit[i]
        if t < lower:
            t = lower
        if t > effort_limit[i]:
            t = effort_limit[i]
        tau[i] = t
    residual = 0.0
    for k in range(rows.shape[0]):
        r = rows[k]
        s = 0.0
        for c in range(x.shape[0]):
            s += A[r, c] * x[c]
        e = abs(s - b[r])
        if e > residual:  # Python's max(residual, e): a NaN is skipped
            residual = e
    return True, ratio, residual


@njit(cache=True)
def _wheel_frame(J, R, p, support, pose, jacobian):
    """A wheel frame at its joint's origin with the joint's axes: ``pose`` (4, 4) its world
    placement ``[R p; 0 1]``, ``jacobian`` (6, nv) its LOCAL_WORLD_ALIGNED Jacobian from the
    world-frame joint Jacobians ``J`` (6, nv): on the columns of the joint's ``support`` (nv,)
    ``[J_lin − p × J_ang; J_ang]``, zero elsewhere (Pinocchio's ``getFrameJacobian``, the same
    operations)."""
    for i in range(3):
        for k in range(3):
            pose[i, k] = R[i, k]
        pose[i, 3] = p[i]
        pose[3, i] = 0.0
    pose[3, 3] = 1.0
    for c in range(J.shape[1]):
        if support[c]:
            w0, w1, w2 = J[3, c], J[4, c], J[5, c]
            jacobian[0, c] = J[0, c] - (p[1] * w2 - p[2] * w1)
            jacobian[1, c] = J[1, c] - (p[2] * w0 - p[0] * w2)
            jacobian[2, c] = J[2, c] - (p[0] * w1 - p[1] * w0)
            jacobian[3, c], jacobian[4, c], jacobian[5, c] = w0, w1, w2
        else:
            for r in range(6):
                jacobian[r, c] = 0.0


@njit(cache=True)
def _classical_acceleration(R, velocity, acceleration, drift):
    """A frame at its joint's origin with the joint's axes: its classical acceleration
    (LOCAL_WORLD_ALIGNED) ``drift`` (6,) [lin; ang] from the joint's world rotation ``R`` and
    its spatial velocity and acceleration in the joint frame (``velocity``, ``acceleration``
    (6,) [lin; ang]): ``[R a_lin + ω × v; R a_ang]`` with ``v = R v_lin``, ``ω = R v_ang``,
    Pinocchio's ``getFrameClassicalAcceleration`` operation for operation."""
    v0, v1, v2 = _rotated(R, velocity[0], velocity[1], velocity[2])
    w0, w1, w2 = _rotated(R, velocity[3], velocity[4], velocity[5])
    a0, a1, a2 = _rotated(R, acceleration[0], acceleration[1], acceleration[2])
    drift[3], drift[4], drift[5] = _rotated(R, acceleration[3], acceleration[4], acceleration[5])
    drift[0] = a0 + (w1 * v2 - w2 * v1)
    drift[1] = a1 + (w2 * v0 - w0 * v2)
    drift[2] = a2 + (w0 * v1 - w1 * v0)


@njit(cache=True)
def configuration_terms(
    J,
    rotation_left,
    position_left,
    velocity_left,
    acceleration_left,
    rotation_right,
    position_right,
    velocity_right,
    acceleration_right,
    support,
    base_R,
    com,
    vcom,
    acom,
    pose,
    jacobian,
    com_state,
    base_rotation,
    base_angular_jacobian,
    drift,
    v,
    normal,
    radius,
    moments,
    twist,
    contact,
    contact_jacobian,
    moment_jacobian,
):
    """The copies of :meth:`rollwalk.wbc.configuration.Configuration.update` out of ``pin.Data``
    (its Python branch, which documents them) for two wheels, then :func:`contact_terms`.

    Inputs are views of ``pin.Data`` after ``computeAllTerms`` and ``centerOfMass``: ``J``
    (6, nv), each wheel joint's world rotation and position (``oMi``) and its spatial velocity
    and acceleration (``v``, ``a``, joint frame), the root joint's rotation ``base_R``, ``com``,
    ``vcom``, ``acom`` (3,); ``support`` (2, nv) the wheel joints' supports. Outputs: ``pose``
    (2, 4, 4), ``jacobian`` (2, 6, nv) (:func:`_wheel_frame`), ``drift`` (2, 6) the wheels'
    classical accelerations (:func:`_classical_acceleration`),
    ``com_state`` (3, 3) rows com, vcom, acom, ``base_rotation`` (3, 3), the base angular
    Jacobian's ``[0, R, 0]`` columns 3–5, and :func:`contact_terms`' outputs."""
    _wheel_frame(J, rotation_left, position_left, support[0], pose[0], jacobian[0])
    _wheel_frame(J, rotation_right, position_right, support[1], pose[1], jacobian[1])
    _classical_acceleration(rotation_left, velocity_left, acceleration_left, drift[0])
    _classical_acceleration(rotation_right, velocity_right, acceleration_right, drift[1])
    for i in range(3):
        com_state[0, i] = com[i]
        com_state[1, i] = vcom[i]
        com_state[2, i] = acom[i]
        for k in range(3):
            base_rotation[i, k] = base_R[i, k]
            base_angular_jacobian[i, 3 + k] = base_R[i, k]
    contact_terms(
        pose, jacobian, drift, v, normal, radius, moments, twist, contact, contact_jacobian, moment_jacobian
    )


@njit(cache=True)
def hard_rows(
    M,
    h,
    force_jacobian,
    moment_jacobian,
    contact_jacobian,
    contact_drift,
    q,
    v,
    dynamics_row,
    dynamics_index,
    rolling_ops,
    torque_row,
    torque_index,
    effort_limit,
    t0,
    limit_row,
    limit_idx_q,
    limit_idx_v,
    limit_upper,
    limit_lower,
    horizon,
    gain,
    max_recovery,
    U0,
    u0,
    C0,
    bounds,
):
    """Level 0's refreshed rows in one call (the accelerator of :mod:`rollwalk.wbc.assembly`
    for the constraint classes in ``assembly.HARD_KERNEL_CLASSES``; each part is the kernel, or
    the copies, that class's Python ``rows`` runs): from row ``dynamics_row`` of ``U0``, ``u0``
    the floating-base rows (:func:`equation_of_motion_rows`, ``dynamics_index`` (6,)); per row
    ``(wheel, row)`` of ``rolling_ops`` (k, 2) the exact rolling constraint ``J_C q̈ =
    −drift`` (``contact_jacobian``, ``contact_drift``); from row ``torque_row`` of ``C0``,
    ``bounds`` (2, m) the torque limits (:func:`torque_rows`, ``t0`` written); from row
    ``limit_row`` of ``bounds`` the joint-limit bounds (:func:`joint_limit_bounds`). A row
    index of −1: that part is absent."""
    nv = M.shape[1]
    if dynamics_row >= 0:
        r, k = dynamics_row, dynamics_index.shape[0]
        equation_of_motion_rows(
            M, h, force_jacobian, moment_jacobian, dynamics_index, -1.0, U0[r : r + k], u0[r : r + k]
        )
    for j in range(rolling_ops.shape[0]):
        i, r = rolling_ops[j, 0], rolling_ops[j, 1]
        for a in range(3):
            for c in range(nv):
                U0[r + a, c] = contact_jacobian[i, a, c]
            u0[r + a] = -contact_drift[i, a]
    if torque_row >= 0:
        r, k = torque_row, torque_index.shape[0]
        torque_rows(
            M, h, force_jacobian, moment_jacobian, torque_index, effort_limit, C0[r : r + k], t0,
            bounds[0, r : r + k], bounds[1, r : r + k],
        )  # fmt: skip
    if limit_row >= 0:
        r, k = limit_row, limit_idx_q.shape[0]
        joint_limit_bounds(
            q, v, limit_idx_q, limit_idx_v, limit_upper, limit_lower, horizon, gain, max_recovery,
            bounds[0, r : r + k], bounds[1, r : r + k],
        )  # fmt: skip


def warm_up_hard_rows(config) -> None:  # noqa: ANN001
    """Compile :func:`hard_rows`, or load it from the cache, for the arrays of ``config`` (a
    ``Configuration``), with no rows to write."""
    none_i, none_f = np.zeros(0, dtype=np.int64), np.zeros(0)
    rows = np.zeros((1, config.nv + 5 * config.num_wheels))
    hard_rows(
        config.M, config.h, config.force_jacobian, config.moment_jacobian, config.contact_jacobian,
        config.contact_drift, config.q, config.v, -1, none_i, np.zeros((0, 2), dtype=np.int64), -1,
        none_i, none_f, none_f, -1, none_i, none_i, none_f, none_f, 0.1, 1.0, 1.0, rows, np.zeros(1),
        rows.copy(), np.zeros((2, 1)),
    )  # fmt: skip
