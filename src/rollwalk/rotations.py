"""Quaternion and rotation helpers (xyzw order, body → world), the one home of this math.

Both simulators and Pinocchio's free-flyer store the base orientation as an ``(x, y, z, w)``
unit quaternion; MuJoCo's own ``qpos`` is ``(w, x, y, z)`` and its backend converts before
calling these. Scalar versions (Python floats in, tuples out) exist because the estimator and
the PyBullet sensors call them every tick, where a (3, 3) array costs more than the math.
"""

from __future__ import annotations

import math

import numpy as np


def rotation_rows_from_quaternion(x: float, y: float, z: float, w: float) -> tuple[float, ...]:
    """Row-major rotation matrix (9 floats) of the unit quaternion ``(x, y, z, w)`` (not normalised)."""
    xx, yy, zz = x * x, y * y, z * z
    xy, xz, yz = x * y, x * z, y * z
    wx, wy, wz = w * x, w * y, w * z
    return (
        1.0 - 2.0 * (yy + zz), 2.0 * (xy - wz), 2.0 * (xz + wy),
        2.0 * (xy + wz), 1.0 - 2.0 * (xx + zz), 2.0 * (yz - wx),
        2.0 * (xz - wy), 2.0 * (yz + wx), 1.0 - 2.0 * (xx + yy),
    )  # fmt: skip


def quaternion_after_rotation(
    x: float, y: float, z: float, w: float, rate_x: float, rate_y: float, rate_z: float, dt: float
) -> tuple[float, float, float, float]:
    """The unit quaternion ``(x, y, z, w)`` advanced by the body-frame rotation ``rate · dt``
    (``rate`` [rad/s] in the body frame, ``dt`` [s]): ``q ⊗ exp(rate dt / 2)``; returned as it
    is below a 1e-12 rad rotation. Plain float math: the estimator's compiled kernels
    (:mod:`rollwalk.estimation.kernels`) compile this very function."""
    wx, wy, wz = rate_x * dt, rate_y * dt, rate_z * dt
    angle = math.sqrt(wx * wx + wy * wy + wz * wz)
    if angle < 1e-12:
        return x, y, z, w
    sh = math.sin(0.5 * angle) / angle
    dx, dy, dz, dw = wx * sh, wy * sh, wz * sh, math.cos(0.5 * angle)
    return (  # q ⊗ dq (rotation in the body frame)
        w * dx + x * dw + y * dz - z * dy,
        w * dy - x * dz + y * dw + z * dx,
        w * dz + x * dy - y * dx + z * dw,
        w * dw - x * dx - y * dy - z * dz,
    )


def rotated_as_pinocchio(R, x0: float, x1: float, x2: float) -> tuple[float, float, float]:  # noqa: ANN001
    """``R x`` for a (3, 3) ``R`` with each row's products summed in the order of Pinocchio's
    (Eigen's) fixed-size product in this build: rows 0 and 1 left to right, row 2 right to
    left; the compiled kernels that stand in for Pinocchio's frame calls use it, and check it
    against them when they are made (``Configuration``, ``StateEstimator``: a build that sums
    otherwise keeps the frame calls)."""
    return (
        R[0, 0] * x0 + R[0, 1] * x1 + R[0, 2] * x2,
        R[1, 0] * x0 + R[1, 1] * x1 + R[1, 2] * x2,
        R[2, 0] * x0 + (R[2, 1] * x1 + R[2, 2] * x2),
    )


def rotation_from_quat_xyzw(quat_xyzw: np.ndarray) -> np.ndarray:
    """Rotation matrix (3, 3) (body to world) of an xyzw quaternion, normalised first."""
    x, y, z, w = (np.asarray(quat_xyzw, float) / np.linalg.norm(quat_xyzw)).tolist()
    return np.array(rotation_rows_from_quaternion(x, y, z, w)).reshape(3, 3)


def world_to_base(quat_xyzw: np.ndarray, vector_world) -> np.ndarray:
    """``Rᵀ v`` (3,): a world vector in the base frame, ``R`` of the normalised xyzw quaternion."""
    r = _rows_of_normalised(quat_xyzw)
    return np.array(_rotate_transposed(r, vector_world))


def world_to_base_pair(quat_xyzw: np.ndarray, a_world, b_world) -> tuple[np.ndarray, np.ndarray]:
    """``(Rᵀ a, Rᵀ b)``: :func:`world_to_base` of two vectors, the rotation built once."""
    r = _rows_of_normalised(quat_xyzw)
    return np.array(_rotate_transposed(r, a_world)), np.array(_rotate_transposed(r, b_world))


def world_to_base_floats(quat_xyzw: np.ndarray, a_world, b_world) -> tuple[float, ...]:
    """``(*Rᵀ a, *Rᵀ b)`` as six Python floats (the same floats as :func:`world_to_base`)."""
    r = _rows_of_normalised(quat_xyzw)
    return _rotate_transposed(r, a_world) + _rotate_transposed(r, b_world)


def _rows_of_normalised(quat_xyzw: np.ndarray) -> tuple[float, ...]:
    x, y, z, w = quat_xyzw.tolist()
    s = 1.0 / math.sqrt(x * x + y * y + z * z + w * w)
    return rotation_rows_from_quaternion(x * s, y * s, z * s, w * s)


def _rotate_transposed(r: tuple[float, ...], vector) -> tuple[float, float, float]:  # noqa: ANN001
    # Python floats: the same IEEE products and sums as on NumPy scalars, ~10× cheaper
    v0, v1, v2 = vector.tolist() if isinstance(vector, np.ndarray) else vector
    return (
        r[0] * v0 + r[3] * v1 + r[6] * v2,
        r[1] * v0 + r[4] * v1 + r[7] * v2,
        r[2] * v0 + r[5] * v1 + r[8] * v2,
    )


def yaw_from_quaternion_xyzw(quat_xyzw) -> float:  # noqa: ANN001
    """Yaw [rad] (rotation about world z of the body x axis) of an xyzw quaternion."""
    # an array's entries as Python floats in one call (the same values as float() of each)
    x, y, z, w = quat_xyzw.tolist() if type(quat_xyzw) is np.ndarray else (float(c) for c in quat_xyzw)
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def wrap_angle(angle: float) -> float:
    """``angle`` wrapped to [−π, π) [rad]."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def to_yaw_frame(quat_xyzw, vector_world) -> tuple[float, float]:  # noqa: ANN001
    """(forward, lateral) of a world vector's horizontal part in the frame of the body's yaw
    (the frame a velocity command is given in)."""
    yaw = yaw_from_quaternion_xyzw(quat_xyzw)
    c, s = math.cos(yaw), math.sin(yaw)
    vx, vy = float(vector_world[0]), float(vector_world[1])
    return c * vx + s * vy, -s * vx + c * vy
