"""Cart-LIPM: the sagittal rolling template model of the paper, eq. (1), (3)-(6).

State ``x = [x_c, ẋ_c, x_p, ẋ_p]`` (CoM position [m], CoM velocity [m/s], ZMP = wheel-contact
position [m], its velocity [m/s]); input ``u = ẍ_p`` [m/s^2] (eq. 4)::

    ẍ_c = ω² (x_c − x_p),      ω = sqrt(g / z_c)            (eq. 1)
    ẋ = A x + B u                                          (eq. 3, 4)
"""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg

from rollwalk.constants import GRAVITY
from rollwalk.models.pendulum import InvertedPendulum

STATE_DIM = 4
INPUT_DIM = 1


class CartLIPM(InvertedPendulum):
    """Cart-LIPM of eq. (4) with constant CoM height ``com_height`` [m].

    Attributes:
        A: (4, 4) state matrix of eq. (4).
        B: (4,) input vector of eq. (4).
    """

    def __init__(self, com_height: float, gravity: float = GRAVITY) -> None:
        super().__init__(com_height, gravity)
        w2 = self.omega**2
        self.A = np.array(
            [[0.0, 1.0, 0.0, 0.0], [w2, 0.0, -w2, 0.0], [0.0, 0.0, 0.0, 1.0], [0.0, 0.0, 0.0, 0.0]]
        )
        self.B = np.array([0.0, 0.0, 0.0, 1.0])

    def lqr_gain(self, Q: np.ndarray, R: float | np.ndarray) -> np.ndarray:
        """Gain ``K`` (4,) of the infinite-horizon continuous LQR of eq. (5); ``u = −K (x − x*)``.

        ``Q`` is (4, 4) or its diagonal (4,), ``R`` a positive scalar (or (1, 1)).
        """
        Q = _as_weight_matrix(Q)
        R_mat = np.atleast_2d(np.asarray(R, dtype=float))
        if R_mat.shape != (1, 1) or not R_mat[0, 0] > 0.0:
            raise ValueError(f"R must be a positive scalar, got {R!r}")
        P = scipy.linalg.solve_continuous_are(self.A, self.B[:, None], Q, R_mat)
        return (self.B @ P) / R_mat[0, 0]

    def discretize(self, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """Exact zero-order-hold discretization over ``dt`` [s]: ``(A_d (4, 4), B_d (4,))``.

        ``x_{k+1} = A_d x_k + B_d u_k`` with ``u`` constant over the interval (matrix exponential
        of the augmented system ``[[A, B], [0, 0]]``).
        """
        if not (math.isfinite(dt) and dt > 0.0):
            raise ValueError(f"dt must be finite and > 0 [s], got {dt!r}")
        M = np.zeros((STATE_DIM + 1, STATE_DIM + 1))
        M[:STATE_DIM, :STATE_DIM] = self.A
        M[:STATE_DIM, STATE_DIM] = self.B
        E = scipy.linalg.expm(M * dt)
        return E[:STATE_DIM, :STATE_DIM].copy(), E[:STATE_DIM, STATE_DIM].copy()

    def propagate(self, state: np.ndarray, u: float, tau: float) -> tuple[np.ndarray, float]:
        """Exact state after ``tau`` [s] under constant ``u = ẍ_p`` [m/s^2].

        Returns ``(state (4,), ẍ_c [m/s^2])`` at ``tau``. Closed form (scalar math, no expm):
        the offset ``ξ = x_c − x_p`` obeys ``ξ̈ = ω² ξ − u``.
        """
        x_c, xd_c, x_p, xd_p = (float(s) for s in state)
        pos, vel, acc = propagate_scalar(self.omega, x_c, xd_c, x_p, xd_p, u, tau)
        return np.array(pos), acc

    def integrate(self, state: np.ndarray, u: float, dt: float) -> np.ndarray:
        """State (4,) after ``dt`` [s] under constant input ``u`` [m/s^2] (exact)."""
        return self.propagate(state, u, dt)[0]


def propagate_scalar(
    omega: float, x_c: float, xd_c: float, x_p: float, xd_p: float, u: float, tau: float
) -> tuple[tuple[float, float, float, float], tuple[float, float], float]:
    """Exact Cart-LIPM solution after ``tau`` [s] under constant ``u`` (plain floats, fast path).

    Returns ``((x_c, ẋ_c, x_p, ẋ_p), (ẋ_c, ẋ_p), ẍ_c)``; the middle pair repeats the velocities
    for callers that only want them.
    """
    w2 = omega * omega
    c = math.cosh(omega * tau)
    s = math.sinh(omega * tau)
    xi0 = x_c - x_p - u / w2
    xid0 = xd_c - xd_p
    xi = xi0 * c + xid0 / omega * s + u / w2
    xid = xi0 * omega * s + xid0 * c
    p = x_p + xd_p * tau + 0.5 * u * tau * tau
    pd = xd_p + u * tau
    xc = p + xi
    xcd = pd + xid
    return (xc, xcd, p, pd), (xcd, pd), w2 * xi


def _as_weight_matrix(Q: np.ndarray) -> np.ndarray:
    Q = np.asarray(Q, dtype=float)
    if Q.shape == (STATE_DIM,):
        Q = np.diag(Q)
    if Q.shape != (STATE_DIM, STATE_DIM):
        raise ValueError(f"Q must be (4,) or (4, 4), got shape {Q.shape}")
    if not np.all(np.isfinite(Q)) or np.min(np.linalg.eigvalsh(0.5 * (Q + Q.T))) < 0.0:
        raise ValueError("Q must be finite, symmetric positive semi-definite")
    return Q
