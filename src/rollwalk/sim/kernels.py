"""Compiled (numba) read paths of the simulator backends.

Why this module exists: :meth:`MujocoBackend.ground_truth` is index shuffles, a quaternion
normalisation and a rotation of the base velocity, ~40 Python operations and a few small NumPy
calls a tick (~10 µs inside the closed loop); as one compiled call it is a few µs. The
arithmetic is the backend's, operation for operation (``math.cos``/``math.sin`` are the C
library's, as NumPy's on these arrays), so the states are the same floats.

Compiled on first use and cached on disk (``cache=True``); the backend loads it when it is made.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def mujoco_ground_truth(
    qpos, qvel, nq, nv, direct_src, direct_dst, continuous_src, continuous_cos, vadr, idx_v
):
    """Pinocchio's ``(q (nq,), v (nv,))`` from MuJoCo's ``qpos``, ``qvel`` (new arrays).

    ``q``: the entries ``direct_dst`` ← ``qpos[direct_src]`` (base position, revolute joints),
    the normalised base quaternion as xyzw (MuJoCo's is wxyz), and (cos, sin) of the continuous
    joints' angles ``qpos[continuous_src]`` at ``continuous_cos``, ``+ 1``. ``v``: the base
    linear velocity in the base frame (``Rᵀ v_world``; MuJoCo's is in the world), ω as it is
    (base frame in both), then ``v[idx_v]`` ← ``qvel[vadr]``.
    """
    q = np.empty(nq)
    for k in range(direct_src.shape[0]):
        q[direct_dst[k]] = qpos[direct_src[k]]
    qw, qx, qy, qz = qpos[3], qpos[4], qpos[5], qpos[6]
    s = 1.0 / math.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
    x, y, z, w = qx * s, qy * s, qz * s, qw * s
    q[3], q[4], q[5], q[6] = x, y, z, w
    for k in range(continuous_src.shape[0]):
        angle = qpos[continuous_src[k]]
        q[continuous_cos[k]] = math.cos(angle)
        q[continuous_cos[k] + 1] = math.sin(angle)
    v = np.empty(nv)
    v0, v1, v2 = qvel[0], qvel[1], qvel[2]
    xx, yy, zz, xy, xz, yz, wx, wy, wz = x * x, y * y, z * z, x * y, x * z, y * z, w * x, w * y, w * z
    v[0] = (1.0 - 2.0 * (yy + zz)) * v0 + 2.0 * (xy + wz) * v1 + 2.0 * (xz - wy) * v2
    v[1] = 2.0 * (xy - wz) * v0 + (1.0 - 2.0 * (xx + zz)) * v1 + 2.0 * (yz + wx) * v2
    v[2] = 2.0 * (xz + wy) * v0 + 2.0 * (yz - wx) * v1 + (1.0 - 2.0 * (xx + yy)) * v2
    v[3], v[4], v[5] = qvel[3], qvel[4], qvel[5]
    for k in range(vadr.shape[0]):
        v[idx_v[k]] = qvel[vadr[k]]
    return q, v


@njit(cache=True)
def referee_contacts(
    geom1, geom2, wheel_of_geom, position, frame, twist, origin,
    classify, efc_address, efc_force, geom_body, world_is_ground, force_min, wheels, slip,
):  # fmt: skip
    """What the referee reads of MuJoCo's contacts, in one call: into ``slip`` (2,) [m/s] the
    mean tangential speed of each wheel's material point at its contacts (NaN: no contact), the
    arithmetic of :meth:`MujocoBackend.wheel_contact_slip`, which documents it; and, with
    ``classify``, into ``wheels`` (2,) bool whether a wheel touches the ground with more than
    ``force_min`` [N], returning ``(non_wheel, obstacle)`` (a non-wheel robot body on the
    ground; a robot body on anything that is not ground): the classification of
    :meth:`rollwalk.referee.Referee.classify_contacts` (which documents it) of
    :meth:`MujocoBackend.contacts`, without building the list (robot–robot and world–world
    pairs skipped as there). Without ``classify``: ``(False, False)``, ``wheels`` untouched.

    ``geom1``, ``geom2`` (ncon,) the contacts' geoms, ``wheel_of_geom`` (ngeom,) their wheel
    (−1: none), ``position`` (ncon, 3) and ``frame`` (ncon, 9) the contact points and frames
    (normal first), ``twist`` (2, 6) each wheel body's [ω, v] at its origin ``origin`` (2, 3);
    ``efc_address`` (ncon,) each contact's first constraint row (its normal force with
    elliptic cones) in ``efc_force``, ``geom_body`` (ngeom,) each geom's body (0: the world),
    ``world_is_ground`` (ngeom,) whether a world geom's label is a ground name.
    """
    total = np.zeros(2)
    count = np.zeros(2, dtype=np.int64)
    for i in range(geom1.shape[0]):
        k1, k2 = wheel_of_geom[geom1[i]], wheel_of_geom[geom2[i]]
        for side in range(2 if k1 != k2 else 1):
            k = k1 if side == 0 else k2
            if k < 0:
                continue
            w0, w1, w2 = twist[k, 0], twist[k, 1], twist[k, 2]
            l0, l1, l2 = twist[k, 3], twist[k, 4], twist[k, 5]
            r0, r1, r2 = (
                position[i, 0] - origin[k, 0],
                position[i, 1] - origin[k, 1],
                position[i, 2] - origin[k, 2],
            )
            v0, v1, v2 = l0 + w1 * r2 - w2 * r1, l1 + w2 * r0 - w0 * r2, l2 + w0 * r1 - w1 * r0
            n0, n1, n2 = frame[i, 0], frame[i, 1], frame[i, 2]  # contact normal
            vn = n0 * v0 + n1 * v1 + n2 * v2
            t0, t1, t2 = v0 - n0 * vn, v1 - n1 * vn, v2 - n2 * vn
            total[k] += math.sqrt(t0 * t0 + t1 * t1 + t2 * t2)
            count[k] += 1
    for k in range(2):
        slip[k] = total[k] / count[k] if count[k] else math.nan
    non_wheel = False
    obstacle = False
    if not classify:
        return non_wheel, obstacle
    wheels[:] = False
    for i in range(geom1.shape[0]):
        g1, g2 = geom1[i], geom2[i]
        b1, b2 = geom_body[g1], geom_body[g2]
        if (b1 == 0) == (b2 == 0):
            continue
        robot_geom, world_geom = (g2, g1) if b1 == 0 else (g1, g2)
        a = efc_address[i]
        normal = efc_force[a] if a >= 0 else 0.0
        on_ground = world_is_ground[world_geom]
        k = wheel_of_geom[robot_geom]
        if k >= 0:
            if on_ground and normal > force_min:
                wheels[k] = True
        elif on_ground:
            non_wheel = True
        if not on_ground:
            obstacle = True
    return non_wheel, obstacle


@njit(cache=True)
def noisy_readings(
    qx, qy, qz, qw, gyro, acc, joint_position, joint_velocity, joint_torque, raw, scales, orientation, out
):
    """:meth:`rollwalk.sim.SensorNoiseModel.readings`' arithmetic (its Python branch, which
    documents it) when every group after the orientation is noisy, or none is: into ``out``
    (10 + 3 n,) the IMU quaternion (xyzw, perturbed by the small base-frame rotation
    ``draws[0:3]`` when ``orientation``), gyro, accelerometer, joint positions, velocities (each
    plus its draws) and torques (clean). ``draws = raw · scales`` (one tick's standard normals
    times each element's σ, in the readings' order); the clean quaternion is ``qx, qy, qz, qw``.
    The same operations in the same order, so the same floats."""
    o = 0
    if orientation:  # quat ⊗ exp(δ/2), δ [rad] a small rotation in the base frame
        d0, d1, d2 = raw[0] * scales[0], raw[1] * scales[1], raw[2] * scales[2]
        angle = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        k = math.sin(0.5 * angle) / angle if angle > 0 else 0.0
        bx, by, bz, bw = d0 * k, d1 * k, d2 * k, math.cos(0.5 * angle)
        x = qw * bx + qx * bw + qy * bz - qz * by
        y = qw * by - qx * bz + qy * bw + qz * bx
        z = qw * bz + qx * by - qy * bx + qz * bw
        w = qw * bw - qx * bx - qy * by - qz * bz
        norm = math.sqrt(x * x + y * y + z * z + w * w)
        out[0], out[1], out[2], out[3] = x / norm, y / norm, z / norm, w / norm
        o = 3
    else:
        out[0], out[1], out[2], out[3] = qx, qy, qz, qw
    n = joint_position.shape[0]
    for i in range(3):
        out[4 + i] = gyro[i]
        out[7 + i] = acc[i]
    for i in range(n):
        out[10 + i] = joint_position[i]
        out[10 + n + i] = joint_velocity[i]
        out[10 + 2 * n + i] = joint_torque[i]
    for i in range(raw.shape[0] - o):  # the noisy block: gyro, accelerometer, joints
        out[4 + i] += raw[o + i] * scales[o + i]
