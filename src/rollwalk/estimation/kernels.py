"""Compiled (numba) Kalman step of :class:`rollwalk.estimation.estimator.StateEstimator`.

Why this module exists: the filter's prediction, its robustly weighted velocity measurements
and the contact-height pseudo-measurement are ~150 scalar operations a tick; as Python floats
they were a third of the estimator's tick (its median went from 33–36 µs to 24 µs with them in
one compiled call, on the sensor streams of real runs). The arithmetic is the estimator's,
operation for operation and in the same order (no fast-math), so the estimates are the same
floats; the powers of the noise parameters are taken by the caller, in Python, for the same
reason. The derivation is in the estimator's module docstring.

The rest of a tick's arithmetic is here too, so that a tick is two compiled calls around the
Pinocchio calls: :func:`orientation_step` (the validity of the readings, the complementary
orientation filter, the world acceleration and the kinematics' ``(q, v)``) before them,
:func:`correct` (the wheels' contact measurements, :func:`kalman_step`, the state's arrays)
after them. As Python floats and NumPy calls those cost ~20 µs a tick; the arithmetic is the
Python's it replaced, in the same order (the rotation helpers are
:mod:`rollwalk.rotations`' own functions, compiled), so the state is the same floats.

Compiled on first use and cached on disk (``cache=True``); the estimator loads it when it is made.
"""

from __future__ import annotations

import math

from numba import njit

from rollwalk.constants import GRAVITY
from rollwalk.rotations import quaternion_after_rotation, rotated_as_pinocchio, rotation_rows_from_quaternion

_after_rotation = njit(cache=True)(quaternion_after_rotation)
_rotated = njit(cache=True)(rotated_as_pinocchio)
_rotation_rows = njit(cache=True)(rotation_rows_from_quaternion)
GRAVITY_Z = -GRAVITY  # [m/s^2] world z component of gravity


@njit(cache=True)
def _weighted_mean(meas, use, weight, out):
    """``out`` (3,) = the weighted mean of the rows ``k`` of ``meas`` (2, 3) with ``use[k]``
    (one or two), normalised weights; one row is returned as it is."""
    if use[0] and use[1]:
        wa, wb = weight[0], weight[1]
        s = 1.0 / (wa + wb)
        wa, wb = wa * s, wb * s
        for i in range(3):
            out[i] = wa * meas[0, i] + wb * meas[1, i]
    else:
        k = 0 if use[0] else 1
        for i in range(3):
            out[i] = meas[k, i]


@njit(cache=True)
def kalman_step(
    x,
    a,
    dt,
    q00,
    q01,
    q11,
    contact,
    meas,
    has_meas,
    dz,
    rv,
    g2,
    c2,
    flat,
    contact_height,
    contact_prev,
    height_noise2,
    settle_s,
    settle_left_s,
    max_rejected_ticks,
    rejected_ticks,
    scratch,
):
    """One tick of the per-axis Kalman filter, in place.

    ``x`` (5, 3): rows p, v [world], and the covariance entries P00, P01, P11 of each axis;
    ``a`` (3,) the world acceleration R f + g [m/s²]; ``q00, q01, q11`` the process noise of this
    ``dt``; ``contact`` (2,) the gait's stance flags; ``meas`` (2, 3) the base-velocity
    measurement of each wheel and ``dz`` (2,) its contact-point height relative to the base
    (both valid where ``has_meas``); ``rv`` the velocity measurement variance, ``g2``, ``c2`` the
    squared gate and robust σ; ``flat``: no touchdown heights; ``contact_height`` (2,) and
    ``contact_prev`` (2,) are updated; ``height_noise2`` the height variance; ``settle_s`` [s]
    the window after a touchdown in which a held height can only go down (``settle_left_s`` (2,)
    what is left of it per wheel, updated).

    Returns (consecutive ticks with every stance wheel rejected, measurements rejected this
    tick, whether the filter state is finite). ``scratch`` (3, 3): work rows.
    """
    p, v, P00, P01, P11 = x[0], x[1], x[2], x[3], x[4]
    half_dt2 = 0.5 * dt * dt
    for i in range(3):
        p[i] += v[i] * dt + a[i] * half_dt2
        v[i] += a[i] * dt
        P00[i] += dt * (2.0 * P01[i] + dt * P11[i]) + q00
        P01[i] += dt * P11[i] + q01
        P11[i] += q11

    ix, iy, iz = 1.0 / (P11[0] + rv), 1.0 / (P11[1] + rv), 1.0 / (P11[2] + rv)
    n_stance = 0
    n_accepted = 0
    accepted = scratch[0]  # as flags (0/1) per wheel
    weights = scratch[1]  # the weight each wheel's measurement gets this tick (0: none)
    mean = scratch[2]
    accepted[0] = accepted[1] = 0.0
    weights[0] = weights[1] = 0.0
    for k in range(2):
        if not contact[k] or not has_meas[k]:
            continue
        n_stance += 1
        ex, ey, ez = meas[k, 0] - v[0], meas[k, 1] - v[1], meas[k, 2] - v[2]
        d2 = max(ex * ex * ix, ey * ey * iy, ez * ez * iz)
        if d2 <= g2:
            accepted[k] = 1.0
            n_accepted += 1
            weights[k] = 1.0 if d2 <= c2 else c2 / d2
    rejected = 0
    if n_stance and not n_accepted:
        rejected_ticks += 1
        rejected = n_stance
        if rejected_ticks > max_rejected_ticks:
            for k in range(2):
                if contact[k] and has_meas[k]:
                    accepted[k] = 1.0
                    weights[k] = 1.0
                    n_accepted += 1
            _weighted_mean(meas, accepted > 0.0, weights, mean)
            for i in range(3):
                P11[i] = max(P11[i], (mean[i] - v[i]) ** 2)
    else:
        rejected = n_stance - n_accepted
    if n_accepted:
        rejected_ticks = 0
        total = 0.0
        for k in range(2):
            if accepted[k] > 0.0:
                total += weights[k]
        _weighted_mean(meas, accepted > 0.0, weights, mean)
        rm = rv / total
        for i in range(3):
            innov = mean[i] - v[i]
            S = P11[i] + rm
            k0, k1 = P01[i] / S, P11[i] / S
            p[i] += k0 * innov
            v[i] += k1 * innov
            P00[i] -= k0 * P01[i]
            P01[i] -= k0 * P11[i]
            P11[i] -= k1 * P11[i]

    zsum_h = 0.0
    total = 0.0
    for k in range(2):
        if not has_meas[k]:
            continue
        if contact[k] and not contact_prev[k] and not flat:
            contact_height[k] = p[2] + dz[k]  # touchdown: hold this height
            settle_left_s[k] = settle_s
        elif contact[k] and settle_left_s[k] > 0.0:
            # a scheduled touchdown can come before the wheel reaches the ground, never after
            # it: the lowest height seen while it settles is the ground's
            settle_left_s[k] -= dt
            if p[2] + dz[k] < contact_height[k]:
                contact_height[k] = p[2] + dz[k]
        w = weights[k] if accepted[k] > 0.0 else 0.0
        if w > 0.0:
            zsum_h += w * (contact_height[k] - dz[k])
            total += w
    if total > 0.0:
        S = P00[2] + height_noise2 / total
        innov = zsum_h / total - p[2]
        k0, k1 = P00[2] / S, P01[2] / S
        p[2] += k0 * innov
        v[2] += k1 * innov
        P11[2] -= k1 * P01[2]
        P01[2] -= k0 * P01[2]
        P00[2] -= k0 * P00[2]
    contact_prev[0], contact_prev[1] = contact[0], contact[1]

    finite = True
    for r in range(5):
        for i in range(3):
            if not math.isfinite(x[r, i]):
                finite = False
    return rejected_ticks, rejected, finite


@njit(cache=True)
def _finite(values):
    for i in range(values.shape[0]):
        if not math.isfinite(values[i]):
            return False
    return True


@njit(cache=True)
def load_kinematics(
    quat, gyro, joint_position, joint_velocity, q, v, revolute_q, revolute_sel, continuous, actuated_v
):
    """The kinematics' configuration relative to the base, in place: ``q`` (nq,) the unit
    quaternion ``quat`` (4,) and the joint angles (a continuous joint ``k`` at ``q[iq]``,
    ``q[iq + 1]`` = cos, sin of ``joint_position[k]``; ``continuous`` rows ``(k, iq)``), ``v``
    (nv,) the gyro (base frame) and the joint velocities; base position and linear velocity
    stay zero."""
    for i in range(4):
        q[3 + i] = quat[i]
    for k in range(revolute_q.shape[0]):
        q[revolute_q[k]] = joint_position[revolute_sel[k]]
    for k in range(continuous.shape[0]):
        angle = joint_position[continuous[k, 0]]
        q[continuous[k, 1]] = math.cos(angle)
        q[continuous[k, 1] + 1] = math.sin(angle)
    for i in range(3):
        v[3 + i] = gyro[i]
    for k in range(actuated_v.shape[0]):
        v[actuated_v[k]] = joint_velocity[k]


@njit(cache=True)
def orientation_step(
    quat,
    gyro,
    acc,
    joint_position,
    joint_velocity,
    dt,
    time_s,
    check,
    alpha,
    state_quat,
    gyro_prev,
    last_position,
    last_velocity,
    q,
    v,
    revolute_q,
    revolute_sel,
    continuous,
    actuated_v,
    a,
    r,
):
    """The first half of a tick, in place; returns whether the readings were valid.

    ``check``: first test the readings (every entry finite, ``dt ≥ 0``, a quaternion of squared
    norm in (0.25, 4)); invalid: return False with nothing changed (the caller substitutes its
    fallbacks and calls again with ``check`` False); valid: ``last_position``,
    ``last_velocity`` take the joint readings. Then: the IMU quaternion ``quat`` (4,) normalised,
    blended with weight ``1 − alpha`` with the previous orientation ``state_quat`` (4,) advanced
    by the mean of the last two gyro readings (``gyro_prev``, ``gyro`` (3,) [rad/s], base) over
    ``dt`` [s], into ``state_quat``; ``gyro_prev`` takes ``gyro``; ``r`` (9,) the rows of its
    rotation; ``a`` (3,) [m/s²] the world acceleration ``R f + g`` from the accelerometer
    ``acc``; and :func:`load_kinematics` into ``q``, ``v``."""
    if check:
        valid = quat.shape[0] == 4 and gyro.shape[0] == 3 and acc.shape[0] == 3
        valid = valid and _finite(quat) and _finite(gyro) and _finite(acc)
        valid = valid and _finite(joint_position) and _finite(joint_velocity)
        valid = valid and math.isfinite(dt) and dt >= 0.0 and math.isfinite(time_s)
        if valid:
            qn = quat[0] * quat[0] + quat[1] * quat[1] + quat[2] * quat[2] + quat[3] * quat[3]
            valid = 0.25 < qn < 4.0
        if not valid:
            return False
        for k in range(joint_position.shape[0]):
            last_position[k] = joint_position[k]
            last_velocity[k] = joint_velocity[k]
    qn = quat[0] * quat[0] + quat[1] * quat[1] + quat[2] * quat[2] + quat[3] * quat[3]
    s = 1.0 / math.sqrt(qn)
    mx, my, mz, mw = quat[0] * s, quat[1] * s, quat[2] * s, quat[3] * s
    if alpha < 1.0:
        # the mean of the last two gyro readings: right to first order whether the
        # simulator integrates the rotation with the velocity before or after the step
        g0, g1, g2 = (
            0.5 * (gyro_prev[0] + gyro[0]),
            0.5 * (gyro_prev[1] + gyro[1]),
            0.5 * (gyro_prev[2] + gyro[2]),
        )
        px, py, pz, pw = _after_rotation(
            state_quat[0], state_quat[1], state_quat[2], state_quat[3], g0, g1, g2, dt
        )
        if px * mx + py * my + pz * mz + pw * mw < 0.0:  # same hemisphere
            mx, my, mz, mw = -mx, -my, -mz, -mw
        b = 1.0 - alpha
        mx, my, mz, mw = b * px + alpha * mx, b * py + alpha * my, b * pz + alpha * mz, b * pw + alpha * mw
        s = 1.0 / math.sqrt(mx * mx + my * my + mz * mz + mw * mw)
        mx, my, mz, mw = mx * s, my * s, mz * s, mw * s
    state_quat[0], state_quat[1], state_quat[2], state_quat[3] = mx, my, mz, mw
    for i in range(3):
        gyro_prev[i] = gyro[i]
    rows = _rotation_rows(mx, my, mz, mw)
    for i in range(9):
        r[i] = rows[i]
    a[0] = r[0] * acc[0] + r[1] * acc[1] + r[2] * acc[2]
    a[1] = r[3] * acc[0] + r[4] * acc[1] + r[5] * acc[2]
    a[2] = r[6] * acc[0] + r[7] * acc[1] + r[8] * acc[2] + GRAVITY_Z
    load_kinematics(
        state_quat,
        gyro,
        joint_position,
        joint_velocity,
        q,
        v,
        revolute_q,
        revolute_sel,
        continuous,
        actuated_v,
    )
    return True


@njit(cache=True)
def contact_measurements(
    rotation_left,
    position_left,
    rotation_right,
    position_right,
    twist_left,
    twist_right,
    local,
    radius,
    meas,
    has_meas,
    dz,
    centres,
):
    """Per wheel (rows left, right), from its frame's world rotation ``rotation_*`` (3, 3) and
    position ``position_*`` (3,) and its twist ``twist_*`` (6,) [linear; angular]
    (LOCAL_WORLD_ALIGNED; ``local``: in the frame's own axes, rotated here as Pinocchio's
    ``getFrameVelocity`` does for a frame at its joint's origin) in the kinematics relative
    to the base: ``centres`` (2, 3) [m] the wheel centre relative to the base (world axes),
    ``has_meas`` False where the wheel axis is vertical (no contact point); elsewhere ``meas``
    (2, 3) [m/s] the base-velocity measurement and ``dz`` (2,) [m] the contact point's height
    relative to the base (left as they were where ``has_meas`` is False)."""
    for k in range(2):
        R = rotation_left if k == 0 else rotation_right
        p = position_left if k == 0 else position_right
        tw = twist_left if k == 0 else twist_right
        centres[k, 0], centres[k, 1], centres[k, 2] = p[0], p[1], p[2]
        yx, yy, yz = R[0, 1], R[1, 1], R[2, 1]  # wheel axis ŷ_W, world axes
        horiz = 1.0 - yz * yz
        has_meas[k] = horiz >= 1e-6
        if not has_meas[k]:
            continue
        # r̂_WC = ŷ × (ŷ × ẑ) = ŷ (ŷ·ẑ) − ẑ, of norm sqrt(1 − ŷz²)          # eq. (16)-(17)
        s = radius / math.sqrt(horiz)
        rx, ry, rz = yx * yz * s, yy * yz * s, (yz * yz - 1.0) * s  # r_WC [m], world axes
        if local:
            lx, ly, lz = _rotated(R, tw[0], tw[1], tw[2])
            ax, ay, az = _rotated(R, tw[3], tw[4], tw[5])
        else:
            lx, ly, lz, ax, ay, az = tw[0], tw[1], tw[2], tw[3], tw[4], tw[5]
        # v_C = v_W + ω_W × r_WC (base linear velocity excluded); v_C = 0 ⇒ v_base = −v_C
        meas[k, 0] = -(lx + ay * rz - az * ry)
        meas[k, 1] = -(ly + az * rx - ax * rz)
        meas[k, 2] = -(lz + ax * ry - ay * rx)
        dz[k] = p[2] + rz


@njit(cache=True)
def state_output(x, r, gyro, q_kin, v_kin, com, vcom, momentum, centres, out):
    """The state's arrays, one after the other in ``out`` (nq + nv + 21,): ``q`` (nq,) (the
    kinematics' with the filter's base position), ``v`` (nv,) (base linear velocity ``Rᵀ v``,
    base frame), CoM position and velocity (world: the kinematics' ``com``, ``vcom`` (3,) plus
    the filter's ``p``, ``v``), base linear velocity (world), base angular velocity ``R ω``
    (world), the wheel centres (2 × 3, world: ``centres`` (2, 3) plus ``p``) and the centroidal
    angular momentum ``momentum`` (3,) [kg m²/s]. ``x`` (5, 3) the filter state (rows p, v, …),
    ``r`` (9,) the rows of R, ``gyro`` (3,) [rad/s] base frame."""
    nq, nv = q_kin.shape[0], v_kin.shape[0]
    p, v = x[0], x[1]
    for i in range(nq):
        out[i] = q_kin[i]
    for i in range(3):
        out[i] = p[i]
    o = nq
    for i in range(nv):
        out[o + i] = v_kin[i]
    out[o] = r[0] * v[0] + r[3] * v[1] + r[6] * v[2]  # base frame: Rᵀ v_world
    out[o + 1] = r[1] * v[0] + r[4] * v[1] + r[7] * v[2]
    out[o + 2] = r[2] * v[0] + r[5] * v[1] + r[8] * v[2]
    o += nv
    for i in range(3):
        out[o + i] = com[i] + p[i]
        out[o + 3 + i] = vcom[i] + v[i]
        out[o + 6 + i] = v[i]
    o += 9
    out[o] = r[0] * gyro[0] + r[1] * gyro[1] + r[2] * gyro[2]
    out[o + 1] = r[3] * gyro[0] + r[4] * gyro[1] + r[5] * gyro[2]
    out[o + 2] = r[6] * gyro[0] + r[7] * gyro[1] + r[8] * gyro[2]
    o += 3
    for k in range(2):
        for i in range(3):
            out[o + 3 * k + i] = centres[k, i] + p[i]
    o += 6
    for i in range(3):
        out[o + i] = momentum[i]


@njit(cache=True)
def correct(
    rotation_left,
    position_left,
    rotation_right,
    position_right,
    twist_left,
    twist_right,
    local,
    radius,
    meas,
    has_meas,
    dz,
    centres,
    filter_step,
    x,
    a,
    dt,
    q00,
    q01,
    q11,
    contact,
    rv,
    g2,
    c2,
    flat,
    contact_height,
    contact_prev,
    height_noise2,
    settle_s,
    settle_left_s,
    max_rejected_ticks,
    rejected_ticks,
    scratch,
    r,
    gyro,
    q_kin,
    v_kin,
    com,
    vcom,
    momentum,
    out,
):
    """The second half of a tick: :func:`contact_measurements`, then (``filter_step``)
    :func:`kalman_step` (its arguments and returns), then, if the filter state is finite,
    :func:`state_output` into ``out``. ``filter_step`` False (the reset): no filter step,
    returns ``(rejected_ticks, 0, True)``."""
    contact_measurements(
        rotation_left, position_left, rotation_right, position_right, twist_left, twist_right, local, radius,
        meas, has_meas, dz, centres,
    )  # fmt: skip
    rejected, finite = 0, True
    if filter_step:
        rejected_ticks, rejected, finite = kalman_step(
            x, a, dt, q00, q01, q11, contact, meas, has_meas, dz, rv, g2, c2, flat, contact_height,
            contact_prev, height_noise2, settle_s, settle_left_s, max_rejected_ticks, rejected_ticks, scratch,
        )  # fmt: skip
    if finite:
        state_output(x, r, gyro, q_kin, v_kin, com, vcom, momentum, centres, out)
    return rejected_ticks, rejected, finite
