"""Cart-LIPM offset observer: model error leaves no steady rolling speed error (issue 14).

Why rolling settles at the wrong speed without it. The rolling LQR (``rolling.RollingLQR``)
holds ``u = −(K_2 (ẋ_c − v*) + K_3 (x_p − x_c) + K_4 (ẋ_p − v*))``; at a steady roll ``u = 0``:

    K_2 (ẋ_c − v*) + K_4 (ẋ_p − v*) = K_3 (x_c − x_p)

The re-planning takes ``x_c, ẋ_c, x_p`` from the estimate, but ``ẋ_p`` (the wheel-contact
velocity) is the integral of the planner's own inputs. When the simulated robot is not the
controller's model (link masses ±20 %), the WBC does not realise ``ẍ_p = u`` exactly, the
integrated ``ẋ_p`` drifts from the true wheel speed, and the loop settles where the two
velocity terms cancel with ``ẋ_c ≠ v*`` (measured: MuJoCo, all masses × 1.2: ``ẋ_c`` 1.08 m/s
with the internal ``ẋ_p`` ≈ 1.21 m/s and ``x_c − x_p`` ≈ 0.6 mm). A constant CoM offset
(``x_c`` estimated ``δ`` from the true one) adds ``K_3 δ`` on the right.

The observer. Two constant unknowns are added to eq. (4): the CoM offset ``d``
(``ẍ_c = ω² (x_c − x_p − d)``: the point the robot really balances over is ``x_p + d``) and
the wheel-contact velocity ``ẋ_p`` is estimated rather than integrated open loop. The state
``s = [x_c, ẋ_c, x_p, ẋ_p, d]`` with ``ḋ = 0`` is observed from ``y = [x_c, ẋ_c, x_p]`` at every
re-plan by a steady-state Kalman filter (gain from SciPy's discrete Riccati solver, the
model discretised exactly over ``planner_dt``). The controller is then given
``[x_c, ẋ_c, x_p + d̂, ẋ̂_p]``. A steady roll makes the innovations zero only when
``ẋ̂_p`` equals the measured wheel speed (``x_p`` advances as predicted) and ``d̂`` equals the
measured ``x_c − x_p`` (``ẋ_c`` stays constant as predicted); then the condition above reads
``(K_2 + K_4)(ẋ_c − v*) = 0``: no speed error, whatever constant error caused it. The
sampled references are those of the shifted model (CoM acceleration ``ω² (x_c − x_p − d̂)``,
zero at that steady roll) with the wheel-contact reference shifted back by ``d̂``.

A push is not a constant. ``d`` and ``b`` are estimated slowly (``offset_time_constant_s``,
``bias_time_constant_s``, 5 s each), and they are frozen in transients (:class:`OffsetObserver`):
a held input the WBC may not realise (saturation, slip), a push's CoM-velocity innovation, or
a moving command. In a transient the controller gets the plan's own integrated ``ẋ_p``, as
without the observer. Without that anti-windup, a 0.5 m/s push wound ``b̂`` up to ±2 m/s² and the
robot fell (MuJoCo, measured). Like the LQR, the observer tracks velocity, so it does not pull
a pushed robot back to where it was.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg

from rollwalk.models.cart_lipm import CartLIPM
from rollwalk.planning.rolling import SagittalController, SagittalReference, SagittalSample


def augmented_model(model: CartLIPM) -> tuple[np.ndarray, np.ndarray]:
    """``(A (6, 6), B (6,))`` of eq. (4) with two constant states: the CoM offset ``d`` and the
    input bias ``b`` (``ẍ_c = ω² (x_c − x_p − d)``, ``ẍ_p = u + b``)."""
    w2 = model.omega**2
    A = np.zeros((6, 6))
    A[:4, :4] = model.A
    A[1, 4] = -w2  # ẍ_c = ω² (x_c − x_p − d)
    A[3, 5] = 1.0  # ẍ_p = u + b
    B = np.zeros(6)
    B[:4] = model.B
    return A, B


def discretize(A: np.ndarray, B: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    n = A.shape[0]
    M = np.zeros((n + 1, n + 1))
    M[:n, :n] = A
    M[:n, n] = B
    E = scipy.linalg.expm(M * dt)
    return E[:n, :n], E[:n, n]


MEASURED = np.eye(3, 6)  # y = [x_c, ẋ_c, x_p]


class OffsetObserver:
    """Steady-state Kalman filter of ``[x_c, ẋ_c, x_p, ẋ_p, d]`` (module doc) at period ``dt``.

    The noise model is a tuning knob: measurement σ (m, m/s, m), random-walk rates of
    ``ẋ_p`` and of ``d`` chosen from time constants; :attr:`L` (5, 3) is the gain.
    """

    def __init__(
        self,
        model: CartLIPM,
        dt: float,
        offset_time_constant_s: float = 5.0,
        velocity_time_constant_s: float = 0.1,
        bias_time_constant_s: float = 5.0,
        transient_input: float = 5.0,
        transient_velocity_error: float = 0.1,
        transient_hold_s: float = 0.2,
    ) -> None:
        if not (dt > 0 and math.isfinite(dt)):
            raise ValueError(f"dt must be finite and > 0 [s], got {dt!r}")
        self.model = model
        self.dt = float(dt)
        self.A, self.B = augmented_model(model)
        self.Ad, self.Bd = discretize(self.A, self.B, self.dt)
        # measurement noise: estimator CoM position/velocity and wheel position (σ)
        R = np.diag([0.002, 0.02, 0.002]) ** 2
        # process noise: x_c, ẋ_c, x_p nearly exact (they are measured), ẋ_p and d random walks
        # whose rates set the filter's time constants (≈ σ_meas / (q √dt) per state)
        q_v = 0.02 / velocity_time_constant_s
        q_d = 0.002 / offset_time_constant_s
        q_b = 0.5 / bias_time_constant_s
        Q = np.diag([1e-4, 0.05, 1e-4, q_v, q_d, q_b]) ** 2 * self.dt
        C = MEASURED
        P = scipy.linalg.solve_discrete_are(self.Ad.T, C.T, Q, R)
        S = C @ P @ C.T + R
        self.L = P @ C.T @ np.linalg.inv(S)  # (6, 3) Kalman gain on the predicted state
        self.s = np.zeros(6)
        self.time_s = -math.inf
        self.initialized = False
        # Transients freeze d̂ and b̂ (anti-windup): a held input beyond ``transient_input``
        # [m/s^2] (the WBC may not realise it: torque limits, slip) or a CoM velocity
        # innovation beyond ``transient_velocity_error`` [m/s] (a push, an impact); they stay
        # frozen ``transient_hold_s`` [s] after the last such re-plan. Only the constants are
        # frozen: the positions and ẋ_p are corrected as always.
        self.transient_input = float(transient_input)
        self.transient_velocity_error = float(transient_velocity_error)
        self.transient_hold_s = float(transient_hold_s)
        self._frozen_until = -math.inf
        self.frozen_updates = 0  # re-plans whose bias update was skipped

    @property
    def offset(self) -> float:
        """``d̂`` [m]: the CoM offset estimate (the robot balances over ``x_p + d̂``)."""
        return float(self.s[4])

    def hold(self, time_s: float) -> None:
        """Treat ``time_s`` as a transient (freeze d̂, b̂ from now on, as after a push)."""
        self._frozen_until = max(self._frozen_until, time_s + self.transient_hold_s)

    def trust(self, time_s: float) -> float:
        """Weight 0 … 1 of the estimated ``ẋ̂_p`` against the plan's integrated one: 0 in a
        transient (while d̂, b̂ are frozen), rising to 1 over ``transient_hold_s`` after it."""
        if time_s < self._frozen_until:
            return 0.0
        return min(1.0, (time_s - self._frozen_until) / self.transient_hold_s)

    @property
    def input_bias(self) -> float:
        """``b̂`` [m/s^2]: the wheel-contact acceleration the input does not explain."""
        return float(self.s[5])

    @property
    def wheel_velocity(self) -> float:
        """``ẋ̂_p`` [m/s]."""
        return float(self.s[3])

    def reset(self, time_s: float, state: tuple[float, float, float, float], keep_offset: bool) -> None:
        d, b = (self.s[4], self.s[5]) if keep_offset else (0.0, 0.0)
        self.s = np.array([*state, d, b], dtype=float)
        self.time_s = float(time_s)
        self.initialized = True

    def update(self, time_s: float, y: tuple[float, float, float], u: float) -> np.ndarray:
        """Predict from the last update under the held input ``u``, correct with ``y``; ``s``."""
        elapsed = time_s - self.time_s
        if abs(elapsed - self.dt) <= 1e-6:
            Ad, Bd = self.Ad, self.Bd
        elif 0 < elapsed <= 10 * self.dt:
            Ad, Bd = discretize(self.A, self.B, elapsed)
        else:  # no prediction across a gap: re-seed the measured states
            self.s[:3] = y
            self.time_s = float(time_s)
            return self.s
        predicted = Ad @ self.s + Bd * u
        innovation = np.asarray(y, dtype=float) - predicted[:3]
        correction = self.L @ innovation
        if abs(u) > self.transient_input or abs(innovation[1]) > self.transient_velocity_error:
            self._frozen_until = time_s + self.transient_hold_s
        if time_s < self._frozen_until:
            correction[4:] = 0.0
            self.frozen_updates += 1
        s = predicted + correction
        if np.all(np.isfinite(s)):
            self.s = s
        else:  # a non-finite estimate: start over from the measurement
            self.s = np.array([*y, y[1], 0.0, 0.0]) if np.all(np.isfinite(y)) else np.zeros(6)
        self.time_s = float(time_s)
        return self.s


class ObservedSagittalReference(SagittalReference):
    """:class:`SagittalReference` whose re-plans see the :class:`OffsetObserver`'s estimate:
    the controller gets ``[x_c, ẋ_c, x_p + d̂, ẋ̂_p]`` (module doc)."""

    # The planner sets it before each re-plan: True when rolling somewhere (ROLL mode, v* ≠ 0).
    # Otherwise the reference is exactly the plain one and the observer only follows. In hybrid
    # stepping the wheel-contact point jumps from wheel to wheel and the CoM is not at a steady
    # roll; standing still has no speed to keep. With the observer on everywhere, hybrid-barrier
    # (MuJoCo), hybrid-walk and lateral walking (PyBullet) lost their margins and failed.
    rolling: bool = True

    def __init__(self, model: CartLIPM, controller: SagittalController, observer: OffsetObserver) -> None:
        super().__init__(model, controller, reinit=True)
        self.observer = observer
        self._d = 0.0
        self._velocity_ref = 0.0  # v* of the last re-plan

    def reset(self, time_s: float, state: np.ndarray) -> None:
        keep = self.initialized  # leaving walking: the model error is the same robot's
        super().reset(time_s, state)
        self.observer.reset(time_s, tuple(float(s) for s in state), keep_offset=keep)
        self._d = self.observer.offset
        x_c, xd_c, x_p, xd_p = self._x0
        self._x0 = (x_c, xd_c, x_p + self._d, xd_p)

    def replan(self, time_s: float, com_x: float, com_vx: float, zmp_x: float, velocity_ref: float) -> float:
        if not self.initialized:
            self.reset(time_s, (com_x, com_vx, zmp_x, com_vx))
        integrated = self.internal_state(time_s)[3]  # ẋ_p of the held plan: the plain reference's
        if velocity_ref != self._velocity_ref:  # the command moves: not a steady roll
            self.observer.hold(time_s)
            self._velocity_ref = velocity_ref
        s = self.observer.update(time_s, (com_x, com_vx, zmp_x), self._u)
        if not self.rolling:  # stepping: exactly the plain reference; the observer only follows
            self.observer.hold(time_s)
            self._d = 0.0
            state = np.array((com_x, com_vx, zmp_x, integrated))
            self._u = self.controller.input(state, velocity_ref)
        else:
            self._d = float(s[4])
            w = self.observer.trust(time_s)  # in a transient, ẋ_p as the plain reference has it
            state = np.array((com_x, com_vx, zmp_x + self._d, integrated + w * (float(s[3]) - integrated)))
            self._u = self.controller.input(state, velocity_ref) - float(s[5])  # ẍ_p = u + b̂ realised
        self._t0 = float(time_s)
        self._x0 = tuple(float(v) for v in state)
        return self._u

    def reframe(self, scale: float, offset: float) -> None:
        """The held positions and the observer's position estimates in another frame along
        the robot (``x ← scale·x + offset``; rollwalk.planning.heading)."""
        super().reframe(scale, offset)
        s = self.observer.s
        s[0], s[2] = scale * s[0] + offset, scale * s[2] + offset

    def sample(self, time_s: float) -> SagittalSample:
        pc, vc, ac, pp, vp, u = super().sample(time_s)
        return SagittalSample(pc, vc, ac, pp - self._d, vp, u)


def make_sagittal_reference(model: CartLIPM, controller: SagittalController, config) -> SagittalReference:  # noqa: ANN001
    """The planner's sagittal reference for a ``PlannerConfig``: observed (``offset_observer``,
    needs ``reference_reinit``) or the plain :class:`SagittalReference`."""
    if config.offset_observer and config.reference_reinit:
        observer = OffsetObserver(
            model,
            config.planner_dt,
            offset_time_constant_s=config.offset_time_constant_s,
            bias_time_constant_s=config.bias_time_constant_s,
        )
        return ObservedSagittalReference(model, controller, observer)
    return SagittalReference(model, controller, reinit=config.reference_reinit)
