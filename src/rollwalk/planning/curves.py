"""The motion planner's reference pieces (:mod:`rollwalk.planning.planner`): a LIPM plan from a
re-plan state, the double-support capture-point settle, the DS reference fixed at a phase
start, and the low-passed ground height under the stance wheels."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from rollwalk.models.lipm import LIPM
from rollwalk.planning.swing import Quintic
from rollwalk.references import ContactPhase
from rollwalk.robot.state import RobotState

if TYPE_CHECKING:
    from rollwalk.planning.config import PlannerConfig


class LipmPlan:
    """LIPM reference ``y(τ)`` from a re-plan state (one axis)."""

    __slots__ = ("lipm", "t0", "p0", "v0", "foot")

    def __init__(self, lipm: LIPM) -> None:
        self.lipm = lipm
        self.t0 = 0.0
        self.p0 = self.v0 = self.foot = 0.0

    def reset(self, t0: float, p0: float, v0: float, foot: float) -> None:
        self.t0, self.p0, self.v0, self.foot = t0, p0, v0, foot

    def sample(self, t: float) -> tuple[float, float, float]:
        return self.lipm.propagate(self.p0, self.v0, self.foot, t - self.t0)


DS_ZMP_MARGIN = 0.03  # [m] kept between the DS ZMP and the wheel contacts (y); tolerance in x


class CaptureSettle:
    """DS reference after stepping: ZMP held at the capture point, then a slow recentring.

    ``y(τ) = LIPM(y_0, ẏ_0; foot p)(τ) + q(τ)``, ``p`` the capture point ``y_0 + ẏ_0/ω``
    clamped to ``[lo, hi]``: with ``p`` at the capture point the CoM comes to rest at ``p``
    (``y − p ∝ e^{−ωτ}``) with a constant ZMP; ``q`` is a rest-to-rest quintic from 0 to
    ``target − p`` over ``T``. The ZMP of the sum is ``p + q − q̈/ω²``: inside the support
    for a slow ``q``, unlike a quintic from the landing state that would have to reverse the
    lateral velocity within ``T``.
    """

    __slots__ = ("w", "p", "a", "b", "q")

    def __init__(
        self, w: float, y0: float, yd0: float, lo: float, hi: float, target: float, T: float
    ) -> None:
        self.w = w
        xi = y0 + yd0 / w
        self.p = min(max(xi, lo), hi) if lo <= hi else 0.5 * (lo + hi)
        # y − p = a e^{ωτ} + b e^{−ωτ}; a = (ξ − p)/2 is exactly 0 when ξ is not clamped (the
        # cosh/sinh form cancels catastrophically after a few seconds: e^{ωτ} ~ 1e14 at 8 s)
        self.a = 0.5 * (xi - self.p)
        self.b = (y0 - self.p) - self.a
        self.q = Quintic(T, 0.0, 0.0, 0.0, target - self.p)

    def __call__(self, tau: float) -> tuple[float, float, float]:
        w, p = self.w, self.p
        ga = self.a * math.exp(w * tau) if self.a else 0.0
        gb = self.b * math.exp(-w * tau)
        pos = p + ga + gb
        vel = w * (ga - gb)
        qp, qv, qa = self.q(tau)
        return pos + qp, vel + qv, w * w * (pos - p) + qa


class DSPlan:
    """The double-support reference fixed when a DS phase starts (:meth:`MotionPlanner._enter_phase`).

    ``curves``: the (x, y) CoM curves (weight-shift quintics or capture-point settles), None
    to hold ``hold`` (x, y); ``row``: the first stance wheel's row in a weight shift (else −1);
    ``mid_y0``: the lateral point the CoM reference follows (the wheels' midpoint, or that
    stance wheel) at the start, ``y_drift`` how far it has moved since (rolling: the wheels
    have no lateral authority); ``wheel_x_offset``: wheel x − x_p at the start."""

    __slots__ = ("curves", "t0", "hold", "row", "mid_y0", "y_drift", "wheel_x_offset")

    def __init__(
        self,
        curves: tuple[Quintic | CaptureSettle, Quintic | CaptureSettle] | None,
        t0: float,
        hold: np.ndarray,
        row: int,
        mid_y0: float,
        wheel_x_offset: np.ndarray,
    ) -> None:
        self.curves, self.t0, self.hold, self.row = curves, t0, hold, row
        self.mid_y0, self.y_drift, self.wheel_x_offset = mid_y0, 0.0, wheel_x_offset


class GroundHeight:
    """Low-passed ground height under the stance wheel(s) [m] (``follow_ground_height``) and the
    measured wheel-centre heights (left, right) [m]."""

    __slots__ = ("config", "z", "initialized", "wheel_z")

    def __init__(self, config: PlannerConfig) -> None:
        self.config = config
        self.z = 0.0
        self.initialized = False
        self.wheel_z = (config.wheel_radius, config.wheel_radius)

    def update(self, state: RobotState, phase: ContactPhase) -> None:
        c = self.config
        z_left = float(state.wheel_centre_position_world[0, 2])
        z_right = float(state.wheel_centre_position_world[1, 2])
        self.wheel_z = (z_left, z_right)
        if not c.follow_ground_height:
            return
        if phase is ContactPhase.DS:
            measured = 0.5 * (z_left + z_right) - c.wheel_radius
        else:
            measured = (z_left if phase is ContactPhase.LS else z_right) - c.wheel_radius
        if not self.initialized:
            self.z, self.initialized = measured, True
            return
        alpha = c.planner_dt / (c.ground_filter_time + c.planner_dt)
        self.z += alpha * (measured - self.z)
