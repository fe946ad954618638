"""Sagittal rolling planner: Cart-LIPM velocity tracking by LQR (eq. 5-6) or constrained MPC.

Reference formulation (docs/architecture.md). The paper tracks only the CoM velocity ``v*``; absolute
position references would fight it (a pushed robot would roll back to "its" place). The steady
state of rolling at ``v*`` is ``x_p = x_c``, ``ẋ_p = ẋ_c = v*``, so the reference state moves with
the robot: ``x* = [x_c, v*, x_c, v*]`` evaluated at the current state. The tracking error of
eq. (6) is then

    e = x − x* = [0, ẋ_c − v*, x_p − x_c, ẋ_p − v*]                     (tracking_error)

and ``u = −K e`` uses only the translation-invariant part of the state: the closed loop on
``z = [ẋ_c − v*, x_p − x_c, ẋ_p − v*]`` is ``ż1 = −ω² z2, ż2 = z3 − z1, ż3 = u`` (stable for
the paper's weights: poles ≈ −5.4 ± 5.0j, −11.3), and ``ẋ_c → v*`` exactly.

Along an MPC horizon ``x*(t) = [x_c0 + v* t, v*, x_c0 + v* t, v*]`` is a trajectory of eq. (4)
with ``u = 0``, so the error obeys the same dynamics ``ė = A e + B u`` and the MPC is an LQ
problem in ``e`` with ``e_0 = tracking_error(x̂, v*)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple, Protocol

import daqp
import numpy as np
import scipy.linalg

from rollwalk.errors import InfeasibleProblemError
from rollwalk.models.cart_lipm import CartLIPM, propagate_scalar


def tracking_error(state: np.ndarray, velocity_ref: float) -> np.ndarray:
    """``e = x − x*`` (4,) with the moving reference ``x* = [x_c, v*, x_c, v*]`` (module doc)."""
    x_c, xd_c, x_p, xd_p = state
    return np.array([0.0, xd_c - velocity_ref, x_p - x_c, xd_p - velocity_ref])


class SagittalController(Protocol):
    """Anything that maps a Cart-LIPM state and a velocity reference to ``u = ẍ_p`` [m/s^2]."""

    def input(self, state: np.ndarray, velocity_ref: float) -> float: ...


class RollingLQR:
    """Velocity-tracking LQR of eq. (5)-(6) with the moving reference of the module doc.

    ``u = −K (x̂ − x*) = −(K_2 (ẋ_c − v*) + K_3 (x_p − x_c) + K_4 (ẋ_p − v*))``, optionally
    saturated at ``|u| ≤ input_limit`` [m/s^2].
    """

    def __init__(self, model: CartLIPM, Q: np.ndarray, R: float, input_limit: float = math.inf) -> None:
        self.model = model
        self.K = model.lqr_gain(Q, R)  # (4,)
        self.input_limit = float(input_limit)  # [m/s^2]
        self._k2, self._k3, self._k4 = (float(k) for k in self.K[1:])

    def input(self, state: np.ndarray, velocity_ref: float) -> float:
        """``u = ẍ_p`` [m/s^2] for the Cart-LIPM state ``[x_c, ẋ_c, x_p, ẋ_p]``."""
        x_c, xd_c, x_p, xd_p = state
        u = -(self._k2 * (xd_c - velocity_ref) + self._k3 * (x_p - x_c) + self._k4 * (xd_p - velocity_ref))
        lim = self.input_limit
        return lim if u > lim else (-lim if u < -lim else float(u))


@dataclass(frozen=True)
class RollingLimits:
    """Hard limits of the constrained rolling MPC."""

    zmp_offset_max: float = 0.12  # |x_p − x_c| [m] (kinematic lean limit: the legs' reach)
    wheel_acceleration_max: float = 20.0  # |ẍ_p| [m/s^2]
    friction_coefficient: float = 0.8  # μ: |ẍ_c| ≤ μ g [-]

    def offset_bound(self, model: CartLIPM) -> float:
        """Tightest bound on ``|x_p − x_c|`` [m]: friction ``|ẍ_c| = ω²|x_c − x_p| ≤ μ g`` is the
        same linear row as the offset limit, scaled, i.e. ``|x_p − x_c| ≤ μ z_c``."""
        return min(self.zmp_offset_max, self.friction_coefficient * model.gravity / model.omega**2)


class RollingPlan(NamedTuple):
    first_input: float  # u_0 = ẍ_p [m/s^2]
    inputs: np.ndarray  # (N,) [m/s^2]


class RollingMPC:
    """Constrained Cart-LIPM MPC over ``horizon`` steps of ``dt`` [s], solved by DAQP (warm start).

    Exact zero-order-hold discretization (Van Loan): the stage cost is the integral of eq. (5)'s
    ``e'Qe + R u²`` over each interval, the terminal cost the discrete ARE solution, so without
    active constraints the first input equals the sampled-data LQR (≈ eq. 6 for small ``dt``).

    Condensed QP over ``U = [u_0 … u_{N−1}]`` (N,). Invariant::

        E = S_x e_0 + S_u U          E = [e_0; …; e_N] ((N+1)·4,)
        min ½ U'HU + (F e_0)'U        H, F built once; each solve computes F e_0 only
        s.t. |u_k| ≤ a_max                           (simple bounds)
             |C S_u U + C S_x e_0| ≤ b_offset        (offsets x_p − x_c at k = 1..N)
    """

    def __init__(
        self,
        model: CartLIPM,
        Q: np.ndarray,
        R: float,
        limits: RollingLimits,
        dt: float = 0.02,
        horizon: int = 40,
    ) -> None:
        if horizon < 1:
            raise ValueError(f"horizon must be >= 1, got {horizon}")
        if not (dt > 0.0 and math.isfinite(dt)):
            raise ValueError(f"dt must be finite and > 0 [s], got {dt!r}")
        self.model = model
        self.limits = limits
        self.dt = float(dt)  # [s]
        self.horizon = int(horizon)
        n, N = 4, self.horizon
        Qm = np.diag(Q) if np.ndim(Q) == 1 else np.asarray(Q, dtype=float)
        Ad, Bd = model.discretize(dt)
        Qd, Nd, Rd = _sampled_cost(model.A, model.B, Qm, float(R), dt)
        P = scipy.linalg.solve_discrete_are(Ad, Bd[:, None], Qd, np.array([[Rd]]), s=Nd[:, None])
        self.Ad, self.Bd, self.P = Ad, Bd, P

        Sx = np.zeros(((N + 1) * n, n))
        Su = np.zeros(((N + 1) * n, N))
        Sx[:n] = np.eye(n)
        for k in range(N):
            Sx[(k + 1) * n : (k + 2) * n] = Ad @ Sx[k * n : (k + 1) * n]
            Su[(k + 1) * n : (k + 2) * n] = Ad @ Su[k * n : (k + 1) * n]
            Su[(k + 1) * n : (k + 2) * n, k] = Bd
        Qbar = np.zeros(((N + 1) * n, (N + 1) * n))
        Nbar = np.zeros(((N + 1) * n, N))
        for k in range(N):
            Qbar[k * n : (k + 1) * n, k * n : (k + 1) * n] = Qd
            Nbar[k * n : (k + 1) * n, k] = Nd
        Qbar[N * n :, N * n :] = P
        H = Su.T @ Qbar @ Su + Su.T @ Nbar + Nbar.T @ Su + Rd * np.eye(N)
        self.H = 2.0 * 0.5 * (H + H.T)  # (N, N)
        self.F = 2.0 * (Su.T @ Qbar @ Sx + Nbar.T @ Sx)  # (N, 4)
        C = np.zeros((N, (N + 1) * n))  # x_p − x_c = e_3 − e_1 at k = 1..N
        for k in range(1, N + 1):
            C[k - 1, k * n + 0] = -1.0
            C[k - 1, k * n + 2] = 1.0
        self.G = C @ Su  # (N, N)
        self.G0 = C @ Sx  # (N, 4)
        self.Sx, self.Su = Sx, Su
        self._offset = limits.offset_bound(model)  # [m]
        a = limits.wheel_acceleration_max
        self._upper = np.concatenate([np.full(N, a), np.full(N, self._offset)])
        self._lower = -self._upper
        self._solver = daqp.Model()
        flag, _ = self._solver.setup(self.H, np.zeros(N), self.G, self._upper, self._lower)
        if flag < 0:
            raise InfeasibleProblemError(f"DAQP setup of the rolling MPC failed (exit flag {flag})")
        self.last_plan: RollingPlan | None = None

    def solve(self, state: np.ndarray, velocity_ref: float) -> RollingPlan:
        """Optimal inputs from the Cart-LIPM state ``[x_c, ẋ_c, x_p, ẋ_p]`` and ``v*`` [m/s].

        Raises:
            InfeasibleProblemError: the hard limits cannot be met from this state (e.g. the
                offset already exceeds the limit by more than the inputs can recover); the
                error's ``problem`` holds ``(H, f, G, lower, upper)``.
        """
        e0 = tracking_error(state, velocity_ref)
        f = self.F @ e0
        shift = self.G0 @ e0
        N = self.horizon
        upper = self._upper.copy()
        lower = self._lower.copy()
        upper[N:] -= shift
        lower[N:] -= shift
        self._solver.update(f=f, bupper=upper, blower=lower)
        U, _, flag, _ = self._solver.solve()
        if flag < 1:
            raise InfeasibleProblemError(
                f"rolling MPC infeasible (DAQP exit flag {flag}) from state {np.round(state, 4).tolist()}",
                problem=(self.H, f, self.G, lower, upper),
            )
        plan = RollingPlan(float(U[0]), np.asarray(U))
        self.last_plan = plan
        return plan

    def input(self, state: np.ndarray, velocity_ref: float) -> float:
        """First input ``u_0`` [m/s^2] (the :class:`SagittalController` protocol)."""
        return self.solve(state, velocity_ref).first_input

    def predicted_errors(self, state: np.ndarray, velocity_ref: float, inputs: np.ndarray) -> np.ndarray:
        """Predicted tracking errors ``e_0..e_N`` ((N+1), 4) for the given inputs."""
        e = self.Sx @ tracking_error(state, velocity_ref) + self.Su @ inputs
        return e.reshape(self.horizon + 1, 4)


class MPCWithFallback:
    """:class:`RollingMPC` that falls back to a saturated :class:`RollingLQR` when infeasible.

    A planner must always produce an input: when the hard limits cannot be met from the
    estimated state (e.g. after a push the offset already exceeds its limit), the LQR input,
    saturated at the wheel-acceleration limit, is used and :attr:`failures` counts it.
    """

    def __init__(self, mpc: RollingMPC, fallback: RollingLQR) -> None:
        self.mpc = mpc
        self.fallback = fallback
        self.failures = 0  # solves that fell back

    def input(self, state: np.ndarray, velocity_ref: float) -> float:
        try:
            return self.mpc.solve(state, velocity_ref).first_input
        except InfeasibleProblemError:
            self.failures += 1
            return self.fallback.input(state, velocity_ref)


def _sampled_cost(
    A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: float, dt: float
) -> tuple[np.ndarray, np.ndarray, float]:
    """Van Loan: ``∫_0^dt x'Qx + R u² `` under ZOH = ``[x;u]' [[Q_d, N_d], [N_d', R_d]] [x;u]``."""
    n = A.shape[0]
    F = np.zeros((n + 1, n + 1))
    F[:n, :n] = A
    F[:n, n] = B
    W = np.zeros((n + 1, n + 1))
    W[:n, :n] = Q
    W[n, n] = R
    M = np.zeros((2 * (n + 1), 2 * (n + 1)))
    M[: n + 1, : n + 1] = -F.T
    M[: n + 1, n + 1 :] = W
    M[n + 1 :, n + 1 :] = F
    E = scipy.linalg.expm(M * dt)
    Phi = E[n + 1 :, n + 1 :]
    Wd = Phi.T @ E[: n + 1, n + 1 :]
    Wd = 0.5 * (Wd + Wd.T)
    return Wd[:n, :n], Wd[:n, n], float(Wd[n, n])


class SagittalSample(NamedTuple):
    """Cart-LIPM reference at one instant."""

    com_position: float  # x_c [m]
    com_velocity: float  # ẋ_c [m/s]
    com_acceleration: float  # ẍ_c [m/s^2]
    zmp_position: float  # x_p [m] (wheel contact)
    zmp_velocity: float  # ẋ_p [m/s]
    zmp_acceleration: float  # ẍ_p = u [m/s^2]


class SagittalReference:
    """Cart-LIPM reference generator: re-plans at the planner rate, samples in between.

    Each :meth:`replan` takes the internal reference state at the current time, optionally
    **re-initialises** it from the estimate, computes ``u`` (LQR or MPC) and holds it until the
    next re-plan; :meth:`sample` evaluates the exact Cart-LIPM solution under that held input.

    Re-initialisation (``reinit=True``, the default): ``x_c, ẋ_c, x_p`` are taken from the estimate
    (CoM position/velocity from the estimator, ``x_p`` from the wheel-contact positions, all well
    measured), ``ẋ_p`` is kept from the internal reference: ``RobotState`` carries no wheel-centre
    velocity and differentiating wheel positions at the planner rate amplifies noise and slip;
    ``ẋ_p`` is the integral of the planner's own input, which the WBC tracks. With
    ``reinit=False`` the reference runs open loop (pure model), the WBC closes the loop alone.
    """

    def __init__(self, model: CartLIPM, controller: SagittalController, reinit: bool = True) -> None:
        self.model = model
        self.controller = controller
        self.reinit = reinit
        self._t0 = 0.0
        self._x0 = (0.0, 0.0, 0.0, 0.0)
        self._u = 0.0
        self._omega = model.omega
        self.initialized = False

    def reset(self, time_s: float, state: np.ndarray) -> None:
        """Start the reference at ``state = [x_c, ẋ_c, x_p, ẋ_p]`` with zero input."""
        self._t0 = float(time_s)
        self._x0 = tuple(float(s) for s in state)
        self._u = 0.0
        self.initialized = True

    def internal_state(self, time_s: float) -> tuple[float, float, float, float]:
        """Internal reference state ``(x_c, ẋ_c, x_p, ẋ_p)`` at ``time_s`` under the held input."""
        x_c, xd_c, x_p, xd_p = self._x0
        return propagate_scalar(self._omega, x_c, xd_c, x_p, xd_p, self._u, time_s - self._t0)[0]

    def replan(self, time_s: float, com_x: float, com_vx: float, zmp_x: float, velocity_ref: float) -> float:
        """Re-plan at ``time_s`` from the estimate; returns the new held input ``u`` [m/s^2]."""
        if not self.initialized:
            self.reset(time_s, (com_x, com_vx, zmp_x, com_vx))
        x_c, xd_c, x_p, xd_p = self.internal_state(time_s)
        if self.reinit:
            x_c, xd_c, x_p = com_x, com_vx, zmp_x
        state = np.array((x_c, xd_c, x_p, xd_p))
        self._u = self.controller.input(state, velocity_ref)
        self._t0 = float(time_s)
        self._x0 = (x_c, xd_c, x_p, xd_p)
        return self._u

    def reframe(self, scale: float, offset: float) -> None:
        """Express the held positions in another frame along the robot: ``x ← scale·x + offset``
        for ``x_c`` and ``x_p`` (a re-anchored heading frame, :mod:`rollwalk.planning.heading`)."""
        x_c, xd_c, x_p, xd_p = self._x0
        self._x0 = (scale * x_c + offset, xd_c, scale * x_p + offset, xd_p)

    def sample(self, time_s: float) -> SagittalSample:
        """Reference at ``time_s`` (≥ the last re-plan time)."""
        x_c, xd_c, x_p, xd_p = self._x0
        (pc, vc, pp, vp), _, ac = propagate_scalar(
            self._omega, x_c, xd_c, x_p, xd_p, self._u, time_s - self._t0
        )
        return SagittalSample(pc, vc, ac, pp, vp, self._u)
