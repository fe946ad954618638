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
def wheel_contact_slip(geom1, geom2, wheel_of_geom, position, frame, twist, origin):
    """(2,) [m/s] mean tangential speed of each wheel's material point at its contacts (NaN: no
    contact), the arithmetic of :meth:`MujocoBackend.wheel_contact_slip`, which documents it.

    ``geom1``, ``geom2`` (ncon,) the contacts' geoms, ``wheel_of_geom`` (ngeom,) their wheel
    (−1: none), ``position`` (ncon, 3) and ``frame`` (ncon, 9) the contact points and frames
    (normal first), ``twist`` (2, 6) each wheel body's [ω, v] at its origin ``origin`` (2, 3).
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
    out = np.empty(2)
    for k in range(2):
        out[k] = total[k] / count[k] if count[k] else math.nan
    return out
