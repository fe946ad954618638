"""Steering: the reference heading and the heading frame the template models plan in.

The paper's template models (Section III: the Cart-LIPM of eq. (1)–(5) in x, the LIPM and
footstep MPC of eq. (7)–(12) in y) are planar and assume the robot rolls along world x; steering
is left as future work. rollwalk steers without touching them:

* the **reference heading** ψ*(t) integrates the yaw-rate command ω* [rad/s]
  (:class:`ReferenceHeading`); the base-yaw and wheel-heading tasks of the WBC track ψ* and ω*;
* the planner plans in a **heading frame** H (:class:`HeadingFrame`): its x axis along ψ*, its
  origin the wheel midpoint when it was anchored. The estimated state is expressed in H on the way
  in; the references return to the world on the way out. The forward command ẋ* and the lateral
  command ẏ* are therefore in the robot's heading frame. The planner re-anchors H at every phase
  change, and while rolling in double support at every re-plan (``planner_dt``): its models never
  see the rotation, and what they hold between re-plans (a quintic of a weight shift, a swing
  trajectory) stays in the frame it was planned in;
* **stepping** (single support, hybrid or walking): the stance wheel keeps the heading it
  landed with and rolls straight, and H is anchored along it; the swing wheel, in the air, turns
  to land at the heading ψ* will have half a step after touchdown (:class:`WheelHeadings`); the
  base turns on at ω*. Pivoting a loaded stance tyre meets the ground's scrub moment
  (:mod:`rollwalk.wbc.scrub`: μ_s (w/2) m g = 0.75 · 0.02 m · 256 N ≈ 3.8 N m with the whole
  weight on one tyre), which in single support only a longitudinal force at the one contact,
  0.11 m beside the CoM, can balance (≈ 35 N, 1.3 m/s² on the sagittal balance): the robot
  turns step by step, as legged robots do;
* in double support the frame's rotation adds the terms of the turn to the references: a
  wheel at ``r`` from the wheel midpoint moves at ``ω × r`` and accelerates by
  ``ω × (ω × r)`` (turning in place: the wheels roll in opposite directions), and a velocity
  ``v`` that turns at ω accelerates by ``ω × v`` (the centripetal acceleration ``v ω`` of a
  turn, which the WBC's CoM task must see or the CoM falls out of the turn).

With ω* = 0 from the start the frame is the world (ψ* = 0, origin 0) and nothing is transformed:
straight runs are bitwise the runs before steering existed.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from rollwalk.references import TaskReferences
from rollwalk.robot.state import RobotState
from rollwalk.rotations import wrap_angle, yaw_from_quaternion_xyzw

__all__ = ["HeadingFrame", "ReferenceHeading", "WheelHeadings"]


class ReferenceHeading:
    """ψ*(t) [rad]: the integral of the yaw-rate command, unwrapped (it may pass ±π).

    The rate itself (``yaw_rate``, ``yaw_acceleration``) follows the command at most at
    ``max_acceleration`` [rad/s²]: a step of the command (0.5 → −0.5 rad/s) would step the
    turn's lean and centripetal references, which no tracking survives. While turning ψ* is held
    within ``leash_rad`` of the estimated yaw, so a robot that cannot follow (a wall, a wheel
    slipping) is not left with a wound-up target; with ω* = 0 it holds its value."""

    def __init__(self, leash_rad: float = 0.3, max_acceleration: float = 2.0) -> None:
        self.leash_rad = float(leash_rad)
        self.max_acceleration = float(max_acceleration)
        self.reset()

    def reset(self, heading_rad: float = 0.0) -> None:
        self.heading_rad = float(heading_rad)
        self.yaw_rate = 0.0
        self.yaw_acceleration = 0.0
        self._time_s: float | None = None

    def advance(self, time_s: float, command: float, state: RobotState) -> float:
        """ψ* at ``time_s`` after following the yaw-rate ``command`` [rad/s] since the last call."""
        dt = 0.0 if self._time_s is None else max(time_s - self._time_s, 0.0)
        self._time_s = float(time_s)
        rate = self.yaw_rate
        if command == rate:
            self.yaw_acceleration = 0.0
            if rate == 0.0:
                return self.heading_rad  # never steered: nothing changes, not even by a rounding
        else:
            step = self.max_acceleration * dt
            new = min(max(command, rate - step), rate + step)
            self.yaw_acceleration = (new - rate) / dt if dt > 0.0 else 0.0
            self.yaw_rate = rate = new
        if dt > 0.0 and rate != 0.0:
            psi = self.heading_rad + rate * dt
            yaw = yaw_from_quaternion_xyzw(state.base_quaternion_xyzw)
            error = wrap_angle(psi - yaw)
            if abs(error) > self.leash_rad:
                psi -= error - math.copysign(self.leash_rad, error)
            self.heading_rad = psi
        return self.heading_rad


class WheelHeadings:
    """Each wheel's heading target [rad] and its rate [rad/s] (module docstring, "stepping").

    Double support: both wheels at ψ*, turning at ω*. Single support: the stance wheel keeps the
    heading it landed with and does not pivot; the swing wheel, in the air, turns to land at the
    heading ψ* will have half a step after touchdown (so over its next stance the wheel heads
    where the robot does on average)."""

    def __init__(self, num_wheels: int) -> None:
        self.heading = np.zeros(num_wheels)
        self.rate = np.zeros(num_wheels)

    def reset(self, heading_rad: float = 0.0) -> None:
        self.heading[:] = heading_rad
        self.rate[:] = 0.0

    def double_support(self, heading_rad: float, yaw_rate: float) -> None:
        self.heading[:] = heading_rad
        self.rate[:] = yaw_rate

    def single_support(self, stance: int, heading_rad: float, yaw_rate: float, lead_s: float) -> None:
        """``lead_s`` [s]: the time left in the step plus half a step."""
        for i in range(self.heading.shape[0]):
            if i == stance:
                self.rate[i] = 0.0
            else:
                self.heading[i] = heading_rad + yaw_rate * lead_s
                self.rate[i] = yaw_rate


class HeadingFrame:
    """A frame H rotated by ``yaw`` about world z, origin ``origin`` (x, y) [m] (module docstring).

    ``identity`` is true while H is the world (never anchored away from it): then
    :meth:`to_local` and :meth:`to_world` are skipped by the planner."""

    def __init__(self) -> None:
        self.yaw = 0.0
        self.origin = np.zeros(2)
        self._c, self._s = 1.0, 0.0
        self.identity = True

    def anchor(self, yaw: float, origin_xy: np.ndarray) -> None:
        """Align H with ``yaw`` [rad] at ``origin_xy`` (world, m)."""
        self.yaw = float(yaw)
        self.origin = np.array(origin_xy[:2], dtype=float)
        self._c, self._s = math.cos(self.yaw), math.sin(self.yaw)
        self.identity = False

    # ------------------------------------------------------------------ world → H
    def _vectors_to_local(self, v: np.ndarray) -> np.ndarray:
        out = np.array(v, dtype=float)
        c, s = self._c, self._s
        x, y = out[..., 0].copy(), out[..., 1].copy()
        out[..., 0] = c * x + s * y
        out[..., 1] = -s * x + c * y
        return out

    def _points_to_local(self, p: np.ndarray) -> np.ndarray:
        out = np.array(p, dtype=float)
        out[..., 0] -= self.origin[0]
        out[..., 1] -= self.origin[1]
        return self._vectors_to_local(out)

    def to_local(self, state: RobotState) -> RobotState:
        """The state's world-frame fields the planner reads, expressed in H (a new object)."""
        return replace(
            state,
            com_position_world=self._points_to_local(state.com_position_world),
            com_velocity_world=self._vectors_to_local(state.com_velocity_world),
            base_linear_velocity_world=self._vectors_to_local(state.base_linear_velocity_world),
            base_angular_velocity_world=self._vectors_to_local(state.base_angular_velocity_world),
            wheel_centre_position_world=self._points_to_local(state.wheel_centre_position_world),
            centroidal_angular_momentum_world=self._vectors_to_local(state.centroidal_angular_momentum_world),
        )

    # ------------------------------------------------------------------ H → world
    def _vectors_to_world(self, v: np.ndarray) -> np.ndarray:
        c, s = self._c, self._s
        x, y = v[..., 0].copy(), v[..., 1].copy()
        v[..., 0] = c * x - s * y
        v[..., 1] = s * x + c * y
        return v

    def _points_to_world(self, p: np.ndarray) -> np.ndarray:
        self._vectors_to_world(p)
        p[..., 0] += self.origin[0]
        p[..., 1] += self.origin[1]
        return p

    def to_world(
        self,
        refs: TaskReferences,
        heading_rad: float,
        yaw_rate: float,
        wheels: WheelHeadings,
        wheels_turn: bool = True,
    ) -> TaskReferences:
        """``refs`` (planned in H) in the world, in place: the base's orientation target at
        ``heading_rad`` [rad] turning at ``yaw_rate`` [rad/s], the wheels' heading targets from
        ``wheels``, the CoM's centripetal term, and with ``wheels_turn`` the wheel pair's
        rigid-body terms (double support; in single support the stance wheel rolls straight)."""
        if not self.identity:
            self._points_to_world(refs.com_position_world)
            self._vectors_to_world(refs.com_velocity_world)
            self._vectors_to_world(refs.com_acceleration_world)
            self._points_to_world(refs.wheel_centre_position_world)
            self._vectors_to_world(refs.wheel_centre_velocity_world)
            self._vectors_to_world(refs.wheel_centre_acceleration_world)
            self._points_to_world(refs.zmp_position_world)
        w = yaw_rate
        if w != 0.0:
            # ω × v = w (−v_y, v_x): the velocity turns with the heading
            v = refs.com_velocity_world
            refs.com_acceleration_world[0] -= w * v[1]
            refs.com_acceleration_world[1] += w * v[0]
        if w != 0.0 and wheels_turn:
            p, wv, wa = (
                refs.wheel_centre_position_world,
                refs.wheel_centre_velocity_world,
                refs.wheel_centre_acceleration_world,
            )
            mid = p[:, :2].mean(axis=0)
            vmid = wv[:, :2].mean(axis=0)
            for i in range(p.shape[0]):
                rx, ry = p[i, 0] - mid[0], p[i, 1] - mid[1]
                wv[i, 0] -= w * ry  # ω × r
                wv[i, 1] += w * rx
                wa[i, 0] += -w * vmid[1] - w * w * rx  # ω × v_mid + ω × (ω × r)
                wa[i, 1] += w * vmid[0] - w * w * ry
        c, s = math.cos(heading_rad), math.sin(heading_rad)
        refs.base_rotation_world = np.array(((c, -s, 0.0), (s, c, 0.0), (0.0, 0.0, 1.0)))
        refs.base_angular_velocity_world = np.array((0.0, 0.0, yaw_rate))
        refs.wheel_heading_world = wheels.heading.copy()
        refs.wheel_heading_rate_world = wheels.rate.copy()
        return refs
