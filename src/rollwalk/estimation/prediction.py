"""The state over the actuation delay: what the planner and the WBC plan from when torques act late.

With an actuation delay of ``n`` control ticks, the torques computed at tick ``k`` act from tick
``k + n`` on, and the torques of ticks ``k − n … k − 1`` act until then. The WBC planned each of
those with an acceleration q̈ (its solution, eq. 9's dynamics and the contact constraints). The
:class:`DelayPredictor` integrates the estimated state ``(q, v)`` of tick ``k`` through those
``n`` planned accelerations, oldest first, and derives the state (CoM, wheel centres, momentum)
at the time the new torques start to act, as a Smith predictor does with the controller's own
model. ``timing.delay_compensation_s`` is the controller's figure of its actuation delay (0: no
prediction, the default; ``timing.actuation_delay_s`` is the simulated delay, which the
controller is not told).

Without it the closed loop sees the effect of a torque ``n`` ticks late and its PD tasks act on
an old error: the phase lag of a pure delay ``ω d`` grows with the loop's bandwidth.
"""

from __future__ import annotations

from collections import deque

import numpy as np
import pinocchio as pin

from rollwalk.robot.state import RobotState, state_from_qv


class DelayPredictor:
    """The state ``delay_ticks`` control ticks ahead (module docstring).

    :meth:`predict` before the planner; :meth:`record` with the WBC's planned q̈ after it.
    Until ``delay_ticks`` accelerations are recorded the missing ones count as zero (the FIFO of
    the delayed torques starts with zeros too)."""

    def __init__(self, robot, delay_ticks: int, control_dt: float) -> None:  # noqa: ANN001
        if delay_ticks < 0 or not control_dt > 0.0:
            raise ValueError("delay prediction: delay_ticks ≥ 0, control_dt > 0")
        self.robot = robot
        self.delay_ticks = int(delay_ticks)
        self.dt = float(control_dt)
        self._qdd: deque[np.ndarray] = deque(maxlen=max(1, self.delay_ticks))
        self._data = robot.pin_model.createData()

    def reset(self) -> None:
        self._qdd.clear()

    @property
    def active(self) -> bool:
        return self.delay_ticks > 0

    def record(self, qdd: np.ndarray) -> None:
        """The WBC's planned q̈ (nv,) of this tick; a non-finite one (a failed QP) counts as 0."""
        if self.active:
            self._qdd.append(np.asarray(qdd, float) if np.all(np.isfinite(qdd)) else np.zeros_like(qdd))

    def integrate(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(q, v)`` advanced through the recorded accelerations, oldest first (semi-implicit
        Euler on the configuration manifold, as MuJoCo's and PyBullet's integrators step)."""
        model, dt = self.robot.pin_model, self.dt
        v = np.array(v, float)
        for qdd in self._qdd:
            v = v + dt * qdd
            q = pin.integrate(model, q, dt * v)
        return q, v

    def predict(self, state: RobotState) -> RobotState:
        """``state`` as it will be when this tick's torques start to act (itself when inactive)."""
        if not self.active:
            return state
        q, v = self.integrate(state.q, state.v)
        ahead = state.time_s + self.delay_ticks * self.dt
        return state_from_qv(self.robot, ahead, q, v, state.wheel_contact, data=self._data)
