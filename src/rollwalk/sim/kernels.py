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
