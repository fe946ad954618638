"""Footstep MPC on the under-actuated LIPM: eq. (9)-(12) with hard step-length bounds.

Symbols (paper → code): ``y_c, ẏ_c`` → ``com_state``; ``ŷ_{p,0}`` → ``support_y``; ``T_0`` →
``remaining_time``; ``T_s`` → ``step_duration``; ``N`` → ``horizon``; ``d`` → ``clearance``;
``s`` → ``support_side`` (+1 left support, −1 right support); ``Q, R`` → ``weight_velocity``,
``weight_step``; ``v_y*`` → ``velocity_ref``.

Step ``i`` (1..N) places foot ``y_{p,i}``; with left support (s = +1) step 1 is the right foot,
its target step length ``Δy*_1 = s·(−1)^1·d = −d`` (right foot a distance d to the right).
"""

from __future__ import annotations

import math

import daqp
import numpy as np

from rollwalk.constants import GRAVITY
from rollwalk.errors import InfeasibleProblemError
from rollwalk.models.lipm import LIPM


class FootstepQP:
    """Condensed footstep QP of eq. (12), built once; :meth:`solve` only updates vectors.

    Decision variable: the step lengths ``Δ = [Δy_1 … Δy_N]`` (``Δy_i = y_{p,i} − y_{p,i−1}``),
    so that the bounds ``d_min ≤ s·(−1)^i·Δy_i ≤ d_max`` are simple bounds. Invariant::

        y_1 = A_y(T_0) y_0 + B_y(T_0) y_{p,0}                      (eq. 9, per solve)
        y_p = y_{p,0}·1 + L Δ                                      (L lower-triangular ones)
        V   = [ẏ_{c,2} … ẏ_{c,N+1}] = M y_1 + m y_{p,0} + G Δ      (eq. 10-11; M, m, G fixed)
        cost = Q‖V − V*‖² + R‖Δ − Δ*‖²                            (eq. 12)
             = ½ Δ'HΔ + f'Δ + const,  H = 2(Q G'G + R I),  f = 2Q G'(M y_1 + m y_{p,0} − V*) − 2R Δ*

    Targets. ``periodic_targets=False`` is eq. (12) verbatim: ``V* = v*·1``, ``Δ*_i = s·(−1)^i·d``.
    Its optimum is biased: touchdown velocities of any alternating gait oscillate around the mean
    (±0.3 m/s for d = 0.22 m, T_s = 0.35 s), and ``Δ*`` has no net motion, so the velocity term
    narrows the steps and the mean velocity misses ``v*`` (≈ 50 % in closed loop). With
    ``periodic_targets=True`` (default) both targets are those of the periodic gait of width ``d``
    and mean velocity ``v*``: ``Δ*_i = s·(−1)^i·d + v*·T_s`` and ``V*_i`` the touchdown velocity of
    that gait after step i (:meth:`periodic_touchdown_velocity`). For ``v* = 0`` and ``d = 0`` both
    variants coincide; the cost is still eq. (12)'s, only with consistent targets.
    """

    def __init__(
        self,
        *,
        com_height: float,
        step_duration: float,
        horizon: int,
        clearance: float,
        d_min: float,
        d_max: float,
        weight_velocity: float,
        weight_step: float,
        periodic_targets: bool = True,
        gravity: float = GRAVITY,
    ) -> None:
        for name, value in (
            ("step_duration", step_duration),
            ("weight_velocity", weight_velocity),
            ("weight_step", weight_step),
        ):
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name} must be finite and > 0, got {value!r}")
        if not (isinstance(horizon, int | np.integer) and horizon >= 1):
            raise ValueError(f"horizon must be an integer >= 1, got {horizon!r}")
        if not (math.isfinite(d_min) and math.isfinite(d_max) and math.isfinite(clearance)):
            raise ValueError("clearance, d_min and d_max must be finite [m]")
        if d_min > d_max:
            raise ValueError(f"d_min ({d_min}) must be <= d_max ({d_max}) [m]")
        self.lipm = LIPM(com_height, gravity)
        self.step_duration = float(step_duration)  # T_s [s]
        self.horizon = N = int(horizon)
        self.clearance = float(clearance)  # d [m]
        self.d_min = float(d_min)  # [m]
        self.d_max = float(d_max)  # [m]
        self.weight_velocity = Q = float(weight_velocity)
        self.weight_step = R = float(weight_step)

        A, B = self.lipm.transition(self.step_duration)
        # Rows i = 1..N: ẏ_{c,i+1} = e2'A^i y_1 + Σ_{j≤i} e2'A^{i−j}B y_{p,j}.
        M = np.zeros((N, 2))
        S = np.zeros((N, N))
        Apow = [np.eye(2)]
        for _ in range(N):
            Apow.append(A @ Apow[-1])
        for i in range(1, N + 1):
            M[i - 1] = Apow[i][1]
            for j in range(1, i + 1):
                S[i - 1, j - 1] = (Apow[i - j] @ B)[1]
        L = np.tril(np.ones((N, N)))
        self.M = M  # (N, 2)
        self.m = S.sum(axis=1)  # (N,)
        self.G = S @ L  # (N, N)
        self.L = L
        self.H = 2.0 * (Q * self.G.T @ self.G + R * np.eye(N))  # (N, N)
        self._W = 2.0 * Q * self.G.T  # (N, N)
        alternating = np.array([(-1.0) ** i for i in range(1, N + 1)])  # (−1)^i
        self._alternating = alternating
        self.periodic_targets = bool(periodic_targets)
        # V*_i = a·σ_i·d + b·v*, Δ*_i = σ_i·d + c·v*, σ_i = s(−1)^i (linear in d and v*).
        if self.periodic_targets:
            a = self.periodic_touchdown_velocity(-1.0, 0.0)  # step_in = σ·d  ⇔  width = −σ·d
            b = self.periodic_touchdown_velocity(0.0, 1.0)
            c = self.step_duration
        else:
            a, b, c = 0.0, 1.0, 0.0
        self._target_velocity_coeffs = (a, b)
        self._target_step_velocity_coeff = c
        # Bounds on Δ for s = +1 and s = −1: s(−1)^i Δ_i ∈ [d_min, d_max].
        self._bounds = {}
        for s in (1, -1):
            sign = s * alternating
            lower = np.where(sign > 0, self.d_min, -self.d_max)
            upper = np.where(sign > 0, self.d_max, -self.d_min)
            v_offset = a * self.clearance * sign  # V* part from the gait width
            # f = W (M y_1 + m y_p0 − V*) − 2R Δ*, the side-dependent constant part of it:
            self._bounds[s] = (lower, upper, -self._W @ v_offset - 2.0 * R * self.clearance * sign)
        # f = F [y_1; ẏ_1; y_p0; v*] + f_side
        self._F = np.column_stack(
            [
                self._W @ M[:, 0],
                self._W @ M[:, 1],
                self._W @ self.m,
                -b * self._W @ np.ones(N) - 2.0 * R * c * np.ones(N),
            ]
        )
        self._A_empty = np.zeros((0, N))
        self._solver = daqp.Model()
        lower, upper, _ = self._bounds[1]
        flag, _ = self._solver.setup(self.H, np.zeros(N), self._A_empty, upper, lower)
        if flag < 0:
            raise InfeasibleProblemError(f"DAQP setup of the footstep QP failed (exit flag {flag})")
        self._side = 1
        self.last_step_lengths = np.zeros(N)  # Δ of the last solve [m]

    def periodic_touchdown_velocity(self, width: float, velocity: float) -> float:
        """Touchdown velocity [m/s] at the end of a stance reached by a step ``−width + v·T_s``
        and left by ``+width + v·T_s`` in the 2-periodic LIPM gait of mean velocity ``v`` [m/s].

        Linear in ``(width, velocity)``. E.g. in-place walking (width ``d``): standing on the foot
        reached by stepping ``−d`` (right foot), the CoM ends moving left at
        ``(d/2)·ω·tanh(ω T_s / 2)``.
        """
        A, B = self.lipm.transition(self.step_duration)
        step_in = -width + velocity * self.step_duration
        step_out = width + velocity * self.step_duration
        # Touchdown state y on foot p_1 = 0 (reached by step_in): after standing on p_1 and then
        # on p_2 = step_out, the state repeats shifted by the two steps: A(Ay) + B·p_2 = y + [D, 0].
        rhs = np.array([step_in + step_out, 0.0]) - B * step_out
        y = np.linalg.solve(A @ A - np.eye(2), rhs)
        return float((A @ y)[1])

    def targets(self, support_side: int, velocity_ref: float) -> tuple[np.ndarray, np.ndarray]:
        """``(V* (N,) [m/s], Δ* (N,) [m])``: the touchdown-velocity and step-length targets."""
        sign = support_side * self._alternating
        a, b = self._target_velocity_coeffs
        return (
            a * self.clearance * sign + b * velocity_ref,
            self.clearance * sign + self._target_step_velocity_coeff * velocity_ref,
        )

    def touchdown_state(
        self, com_state: np.ndarray, support_y: float, remaining_time: float
    ) -> tuple[float, float]:
        """``y_1 = (y_c, ẏ_c)`` at the end of the current step, eq. (9)."""
        return self.lipm.propagate(com_state[0], com_state[1], support_y, remaining_time)[:2]

    def solve(
        self,
        com_state: np.ndarray,
        support_y: float,
        remaining_time: float,
        support_side: int,
        velocity_ref: float,
    ) -> np.ndarray:
        """Future footholds ``y_{p,1..N}`` (N,) [m] minimizing eq. (12) under the step bounds.

        Args:
            com_state: ``[y_c [m], ẏ_c [m/s]]`` now.
            support_y: current support foothold ``ŷ_{p,0}`` [m].
            remaining_time: ``T_0`` [s], time left in the current step (>= 0).
            support_side: ``s``: +1 left support, −1 right support.
            velocity_ref: ``v*`` [m/s].

        Raises:
            ValueError: non-finite input, negative time, or a side other than ±1.
            InfeasibleProblemError: the solver failed (carries ``(H, f, lower, upper)``).
        """
        y_c, yd_c = float(com_state[0]), float(com_state[1])
        support_y = float(support_y)
        remaining_time = float(remaining_time)
        velocity_ref = float(velocity_ref)
        if not (
            math.isfinite(y_c)
            and math.isfinite(yd_c)
            and math.isfinite(support_y)
            and math.isfinite(velocity_ref)
            and math.isfinite(remaining_time)
        ):
            raise ValueError(
                f"footstep QP input must be finite: com_state={com_state!r}, support_y={support_y!r}, "
                f"remaining_time={remaining_time!r}, velocity_ref={velocity_ref!r}"
            )
        if remaining_time < 0.0:
            raise ValueError(f"remaining_time must be >= 0 [s], got {remaining_time!r}")
        if support_side not in (1, -1):
            raise ValueError(f"support_side must be +1 (left) or -1 (right), got {support_side!r}")
        y1 = self.lipm.propagate(y_c, yd_c, support_y, remaining_time)
        lower, upper, f_side = self._bounds[support_side]
        f = self._F @ np.array((y1[0], y1[1], support_y, velocity_ref)) + f_side
        if support_side != self._side:
            self._solver.update(f=f, bupper=upper, blower=lower)
            self._side = support_side
        else:
            self._solver.update(f=f)
        delta, _, flag, _ = self._solver.solve()
        if flag < 1:
            raise InfeasibleProblemError(
                f"footstep QP failed (DAQP exit flag {flag})", problem=(self.H, f, lower, upper)
            )
        self.last_step_lengths = delta
        return delta.cumsum() + support_y

    def predicted_velocities(
        self, com_state: np.ndarray, support_y: float, remaining_time: float, footholds: np.ndarray
    ) -> np.ndarray:
        """``ẏ_{c,2..N+1}`` (N,) [m/s] at the touchdowns after each planned step (eq. 10-11)."""
        y1 = np.array(self.touchdown_state(com_state, support_y, remaining_time))
        delta = np.diff(np.concatenate([[support_y], footholds]))
        return self.M @ y1 + self.m * support_y + self.G @ delta
