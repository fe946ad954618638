"""MotionPlanner: composes the template-model planners into per-tick :class:`TaskReferences`.

Per mode (the gait state machine says which, and the contact phase):

* ROLL (DS): Cart-LIPM in x (LQR or constrained MPC, :mod:`rollwalk.planning.rolling`) for the
  CoM and both wheels; CoM y on the line between the wheels; CoM z constant; base upright, yaw 0.
* HYBRID (LS/RS, plus a DS weight shift before stepping): Cart-LIPM in x for the CoM and the
  stance wheel; footstep MPC in y (:class:`FootstepQP`); CoM y from the LIPM eq. (7) on the
  current stance foothold; swing wheel from :mod:`rollwalk.planning.swing`, travelling forward
  with the stance wheel.
* WALK: LIPMs in x and y (:class:`WalkingPlanner3D`), point feet, ``wheels_locked = True``.

Single-support state (``stepping_model``): ``"lipm"`` starts the footstep MPC and the LIPM
references from the CoM velocity, as the paper does. ``"alip"`` starts them from the velocity the
angular momentum about the stance contact implies (Gong & Grizzle's ALIP, arXiv 2008.10763):
``L = k_G + (c − p) × m ċ`` obeys ``L̇ = (c − p) × m g`` whatever the limbs do, so with
``ẏ_L = −L_x/(m H)`` and ``ẋ_L = L_y/(m H)`` (``H`` the CoM height above the ground)
``ÿ_L = ω² (y − y_p)`` holds exactly, while ``ẏ = ẏ_L + k_x/(m H)`` carries the swing leg's
centroidal momentum ``k_G``. For this robot, whose legs are 87 % of its mass, the CoM velocity
alone mispredicts the end of a step (the WBC realises ≈ 0.7 of the LIPM's lateral acceleration
in hybrid single support); a rolling stance wheel leaves ``L_x`` exact (its velocity is along
x). In hybrid mode only y uses it (x is the Cart-LIPM's); in walking both axes.

Timing: :meth:`MotionPlanner.update` may be called every control tick; the models are re-planned
every ``planner_dt`` (and at every phase change) from the estimated state, and sampled exactly
(closed-form template solutions) in between.

Double-support lateral references start from the estimated CoM state at the start of the DS
phase and keep the implied ZMP ``y − ÿ/ω²`` (reported as ``zmp_position_world``) between the
wheels:

* weight shift before single support: a rest-to-rest quintic to ``y_s + (y_mid − y_s)/cosh(ω T_1)``
  (``y_s`` the first stance wheel, ``T_1`` the first step's duration), from which, released at
  rest, the LIPM reaches the centre line when the first step ends (with the gait's half first
  step this is the apex of the periodic gait);
* after stepping: the ZMP is held at the capture point ``y + ẏ/ω`` (clamped inside the support),
  which brings the CoM to rest, plus a slow rest-to-rest recentring over ``ds_settle_duration``;
* otherwise (rolling from the start): constant, on the line between the wheels.

In walking the same applies to x (with the wheels side by side the x support is only the contact
patches: the clamp there is a tolerance, not a polygon).

Heights: with ``follow_ground_height`` the CoM height and the landing height are relative to a
low-passed ground height under the stance wheels (the robot is blind to the terrain); stance
wheel-centre height references are their measured heights (the contact decides them).
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from rollwalk.errors import ConfigError, InfeasibleProblemError
from rollwalk.models.cart_lipm import CartLIPM
from rollwalk.models.lipm import LIPM
from rollwalk.planning.config import PlannerConfig
from rollwalk.planning.curves import DS_ZMP_MARGIN, CaptureSettle, DSPlan, GroundHeight, LipmPlan
from rollwalk.planning.footsteps import FootstepQP
from rollwalk.planning.gait import GaitStatus, PhaseInterval
from rollwalk.planning.heading import HeadingFrame, ReferenceHeading, WheelHeadings
from rollwalk.planning.offset_observer import make_sagittal_reference
from rollwalk.planning.rolling import (
    MPCWithFallback,
    RollingLimits,
    RollingLQR,
    RollingMPC,
    SagittalController,
)
from rollwalk.planning.swing import Quintic, SwingTrajectory
from rollwalk.planning.walking import WalkingParams, WalkingPlanner3D
from rollwalk.references import ContactPhase, LocomotionMode, TaskReferences
from rollwalk.robot.state import RobotState

if TYPE_CHECKING:
    pass


class VelocityCommand(NamedTuple):
    """The planner's input v* = [ẋ*, ẏ*] of the paper, in the robot's heading frame, plus the
    yaw rate ω* that turns that frame (:mod:`rollwalk.planning.heading`)."""

    forward: float = 0.0  # v_x* [m/s]
    lateral: float = 0.0  # v_y* [m/s]
    yaw_rate: float = 0.0  # ω* [rad/s]


class StrideScale:
    """Integral action on the scale of one axis of the hybrid gait's command: the lateral
    (``planner.hybrid_lateral_integral_gain``) and the forward one
    (``planner.hybrid_forward_integral_gain``); on in ``hybrid-walk``, 0 = the paper.

    Lateral: the footstep MPC over-tracks a lateral command by a factor, not an offset: with
    v_y* = 0.15 m/s the gait went 0.20–0.24 m/s sideways at 0.5–2 m/s in both simulators
    (≈ 1.45×), at 0.3 m/s 0.39–0.51 m/s; per step the LIPM's predicted touchdown velocity misses
    by an amount that grows with the step (measured in MuJoCo at 0.15 m/s: +0.065 / −0.018 m/s at
    the ends of the left / right stances, from the swing wheel landing early;
    docs/architecture.md). Forward: in single support the Cart-LIPM plans from its own
    integrated wheel-contact velocity (the offset observer only acts when rolling), and the
    gait ran 0.53–0.56 m/s for 0.5 m/s with a lateral command (MuJoCo, seeds 0–1).

    After each step, with two steps recorded and the command at least ``MIN_COMMAND`` [m/s],
    the mean CoM velocity along the axis over the last two (a stride: the step-to-step sway
    cancels) corrects the scale ``s`` of the reference ``s·v*`` by ``gain·(v* − v̄)/v*``,
    ``|s − 1| ≤ limit``; the first ``SETTLE_STEPS`` after a reset (the gait's start from rest)
    are not integrated, and it resets in double support. A scale leaves a zero command zero (an
    additive correction learnt at −0.4 m/s asked +0.1 m/s once the command returned to 0, and
    the barrier's stop bounced back: MuJoCo fell 2.2 s after the shift)."""

    SETTLE_STEPS = 4  # steps after a reset not integrated: the gait's start from rest
    MIN_COMMAND = 0.05  # [m/s] strides at a smaller |v*| leave the scale as it is

    def __init__(self) -> None:
        self.scale = 1.0  # [-] on the axis's command
        self._steps: list[tuple[float, float]] = []  # (∫ v_y dt [m], duration [s]) per step
        self._sum = self._time = 0.0
        self._done = 0  # steps closed since the reset

    def reset(self) -> None:
        self.scale = 1.0
        self._steps.clear()
        self._sum = self._time = 0.0
        self._done = 0

    def add(self, velocity: float, dt: float) -> None:
        """One re-plan's share of the current step's travel along the axis."""
        self._sum += velocity * dt
        self._time += dt

    def step_done(self, command: float, gain: float, limit: float) -> None:
        """Close the step that just ended; with two steps recorded, integrate the stride's error."""
        if self._time > 0.0:
            self._steps = [*self._steps[-1:], (self._sum, self._time)]
        self._sum = self._time = 0.0
        self._done += 1
        if gain == 0.0 or len(self._steps) < 2 or self._done <= self.SETTLE_STEPS:
            return
        if abs(command) < self.MIN_COMMAND:
            return
        travel = sum(s for s, _ in self._steps)
        duration = sum(d for _, d in self._steps)
        if duration <= 0.0 or not math.isfinite(travel):
            return
        error = (command - travel / duration) / command
        self.scale = min(max(self.scale + gain * error, 1.0 - limit), 1.0 + limit)


class MotionPlanner:
    """Per-tick task references for rolling, walking and hybrid locomotion (module docstring)."""

    def __init__(self, config: PlannerConfig | None = None) -> None:
        self.config = c = PlannerConfig() if config is None else config
        self.cart = CartLIPM(c.com_height, c.gravity)
        self.lipm = LIPM(c.com_height, c.gravity)
        Q = np.diag(c.lqr_q)
        self.limits = RollingLimits(c.zmp_offset_max, c.wheel_acceleration_max, c.friction_coefficient)
        try:
            self.lqr = RollingLQR(self.cart, Q, c.lqr_r, input_limit=c.wheel_acceleration_max)
            self.mpc = (
                RollingMPC(self.cart, Q, c.lqr_r, self.limits, c.mpc_dt, c.mpc_horizon) if c.use_mpc else None
            )
        except np.linalg.LinAlgError as exc:  # PlannerConfig rules out the structural cases
            raise ConfigError(
                f"planner.lqr_q={c.lqr_q!r}, planner.lqr_r={c.lqr_r!r}: the rolling LQR's Riccati "
                f"equation has no solution ({exc})"
            ) from None
        self.controller: SagittalController = (
            self.lqr if self.mpc is None else MPCWithFallback(self.mpc, self.lqr)
        )
        self.sagittal = make_sagittal_reference(self.cart, self.controller, c)  # offset observer or not
        self.walking = WalkingPlanner3D(
            WalkingParams(
                com_height=c.com_height,
                step_duration=c.step_duration,
                horizon=c.footstep_horizon,
                clearance_y=c.clearance,
                d_min_y=c.d_min,
                d_max_y=c.d_max,
                step_length_max_x=c.step_length_max_x,
                weight_velocity=c.footstep_weight_velocity,
                weight_step=c.footstep_weight_step,
                periodic_targets=c.periodic_footstep_targets,
                gravity=c.gravity,
            )
        )
        self.footstep_failures = 0
        self._footstep_qps: dict[float, FootstepQP] = {}  # by step duration [s] (_footstep_qp_y)
        self._lat_y = LipmPlan(self.lipm)
        self._lat_x = LipmPlan(self.lipm)
        self._interval: PhaseInterval | None = None
        self._next_plan_s = -math.inf
        self._ds: DSPlan | None = None  # set at every DS phase start
        self._wheel_hold = np.zeros((2, 3))  # wheel centres at the phase start
        self._stance = 0  # stance wheel row in SS
        self._foothold = np.zeros(2)  # stance foothold (x, y) [m]
        self._footholds_y = np.zeros(0)
        self._footholds_x = np.zeros(0)
        self._swing: SwingTrajectory | None = None
        self._landing_y: float | None = None  # explicit landing y (landing_y_offset) [m]
        self._command = VelocityCommand()
        self._stride = StrideScale()  # on v_y* in the footstep MPC
        self._stride_x = StrideScale()  # on v_x* in the Cart-LIPM, hybrid single support
        self._omega2 = self.lipm.omega**2
        self._ground = GroundHeight(c)
        self.heading = ReferenceHeading(c.heading_leash, c.yaw_acceleration_max)
        self.frame = HeadingFrame()
        self.wheel_headings = WheelHeadings(2)

    def reset(self, heading_rad: float = 0.0) -> None:
        """Forget all planning state (a new run) and start the reference heading at
        ``heading_rad`` [rad] (the robot's initial yaw); failure counters are kept."""
        self.heading.reset(heading_rad)
        self.wheel_headings.reset(heading_rad)
        self.frame = HeadingFrame()
        if heading_rad != 0.0:
            self.frame.anchor(heading_rad, np.zeros(2))
        self.sagittal.initialized = False
        self._interval = None
        self._next_plan_s = -math.inf
        self._swing = None
        self._ds = None
        self._footholds_y = np.zeros(0)
        self._footholds_x = np.zeros(0)
        self._ground.initialized = False
        self._stride.reset()

    @property
    def mpc_failures(self) -> int:
        """Constrained-MPC solves that fell back to the saturated LQR (0 without MPC)."""
        return self.controller.failures if isinstance(self.controller, MPCWithFallback) else 0

    # ------------------------------------------------------------------ main entry
    def update(
        self, state: RobotState, command: VelocityCommand | tuple[float, ...], gait: GaitStatus
    ) -> TaskReferences:
        """References for ``state.time_s`` given the command ``[ẋ*, ẏ*]`` or ``[ẋ*, ẏ*, ω*]``
        (heading frame; :class:`VelocityCommand`) and the gait status.

        Raises:
            ValueError: a non-finite or out-of-range command.
        """
        vx, vy = float(command[0]), float(command[1])
        wz = float(command[2]) if len(command) > 2 else 0.0
        c = self.config
        vmax = c.velocity_max
        if not (math.isfinite(vx) and math.isfinite(vy) and abs(vx) <= vmax and abs(vy) <= vmax):
            raise ValueError(f"velocity command must be finite with |v| <= {vmax} m/s, got ({vx}, {vy})")
        if not (math.isfinite(wz) and abs(wz) <= c.yaw_rate_max):
            raise ValueError(f"yaw-rate command must be finite with |ω| <= {c.yaw_rate_max} rad/s, got {wz}")
        self._command = VelocityCommand(vx, vy, wz)
        t = float(state.time_s)
        psi = self.heading.advance(t, wz, state)
        wz = self.heading.yaw_rate  # the command, slewed (ReferenceHeading)
        cur = gait.current
        frame = self.frame
        new_phase = (
            self._interval is None
            or cur.start_s != self._interval.start_s
            or cur.phase is not self._interval.phase
            or cur.mode is not self._interval.mode
        )
        due = t >= self._next_plan_s - 1e-9
        # re-anchor the heading frame where the plan holds nothing in it: at a phase change, and
        # while rolling in double support at every re-plan (heading module docstring)
        # (in single support along the stance wheel, which rolls straight: heading docstring)
        ds = self._ds
        single = cur.phase is not ContactPhase.DS
        stance = 0 if cur.phase is ContactPhase.LS else 1
        rolling = not new_phase and not single and ds is not None and ds.curves is None
        anchor_yaw = float(self.wheel_headings.heading[stance]) if single else psi
        anchored = anchor_yaw != frame.yaw and (new_phase or (due and rolling))
        if anchored:
            wheels = state.wheel_centre_position_world
            self._reanchor(anchor_yaw, wheels[:, :2].mean(axis=0))
        local = state if frame.identity else frame.to_local(state)
        lean = 0.0 if single else self._turn_lean(local, wz)
        if lean:
            com = np.array(local.com_position_world, dtype=float)  # never the estimator's array
            com[1] -= lean
            local = replace(local, com_position_world=com)
        if new_phase:
            self._enter_phase(local, gait)
            self._next_plan_s = -math.inf
            due = True
        elif anchored:
            self._refresh_rolling_hold(local)
        if due:
            self._replan(local, gait)
            self._next_plan_s = t + c.planner_dt
        refs = self._sample(t, gait)
        if frame.identity and psi == 0.0 and wz == 0.0:
            return refs  # never steered: the world frame, bitwise
        if lean:
            refs.com_position_world[1] += lean
            # the lean's own rate, v ω̇/ω₀² (the forward speed changes slowly by comparison)
            refs.com_velocity_world[1] += lean * self.heading.yaw_acceleration / wz
        wheels = self.wheel_headings
        if single:
            wheels.single_support(stance, psi, wz, gait.time_left_s + 0.5 * c.step_duration)
        else:
            wheels.double_support(psi, wz)
        return frame.to_world(refs, psi, wz, wheels, wheels_turn=not single)

    def _turn_lean(self, local: RobotState, yaw_rate: float) -> float:
        """[m] How far inside the turn the CoM rides in double support (heading frame, y):
        turning at ω with the CoM moving forward at ẋ, the CoM accelerates toward the turn's
        centre at ``a = ω ẋ``; by the LIPM, ``ÿ = ω₀² (y − y_zmp)``, that needs the CoM ``a/ω₀²``
        inside the ZMP. The lateral models plan the CoM at ``y − lean`` and the reference is
        shifted back by ``lean``: the ZMP stays on the wheels' midline (both wheels loaded alike,
        not the outer one). At 3 m/s and 0.5 rad/s, 0.08 m of the wheels' ±0.11 m; without it
        that turn fell in 2.8 s (MuJoCo). Not in single support, where the robot turns step by
        step along straight stance-wheel paths: with the lean there too, `hybrid-walk` at 0.15
        rad/s fell at 8.7 s, without it it passes (MuJoCo)."""
        if yaw_rate == 0.0:
            return 0.0
        return yaw_rate * float(local.com_velocity_world[0]) / self._omega2

    def _reanchor(self, heading_rad: float, origin_xy: np.ndarray) -> None:
        """Move the heading frame to ``heading_rad`` at ``origin_xy`` (world); the sagittal
        reference's held positions (and its offset observer's) follow, carried over along the
        old heading (with ``reference_reinit`` the re-plan that follows re-measures them; the
        observer predicts from them, so a frame jump would read as a model error)."""
        frame = self.frame
        if self.sagittal.initialized:
            old_c, old_s, old_origin = math.cos(frame.yaw), math.sin(frame.yaw), frame.origin.copy()
        else:
            old_origin = None
        frame.anchor(heading_rad, origin_xy)
        if old_origin is not None:
            dx, dy = old_origin - frame.origin
            # a point at old-frame x along the old heading, in new-frame x: x cos Δψ + offset
            c, s = math.cos(frame.yaw), math.sin(frame.yaw)
            self.sagittal.reframe(old_c * c + old_s * s, dx * c + dy * s)

    def _refresh_rolling_hold(self, local: RobotState) -> None:
        """Rolling in double support across a re-anchoring: the DS plan's midpoint is
        re-measured in the new frame, and the wheels' layout about it — their lateral offsets
        and ``wheel_x_offset``, fixed when the phase began, in a frame along the heading — is
        kept: the soft stance-wheel task holds the stance width through a turn as it does
        rolling straight (re-measuring the wheels' positions too let them spread unopposed:
        after an S-curve at 1.5 m/s one ankle roll sat at its limit and the legs split, MuJoCo)."""
        wheels = np.array(local.wheel_centre_position_world, dtype=float)
        ds = self._ds
        mid = wheels[:, :2].mean(axis=0)
        wheels[:, 1] = mid[1] + (self._wheel_hold[:, 1] - ds.mid_y0)
        self._wheel_hold = wheels
        ds.hold = mid
        ds.mid_y0 = float(mid[1])
        ds.y_drift = 0.0

    # ------------------------------------------------------------------ phases
    def _enter_phase(self, state: RobotState, gait: GaitStatus) -> None:
        c = self.config
        prev = self._interval
        cur = gait.current
        self._interval = cur
        t = float(state.time_s)
        wheels = np.array(state.wheel_centre_position_world, dtype=float)
        self._wheel_hold = wheels.copy()
        com = state.com_position_world
        vcom = state.com_velocity_world
        leaving_walk = (
            prev is not None and prev.mode is LocomotionMode.WALK and cur.mode is not LocomotionMode.WALK
        )
        if not self.sagittal.initialized or leaving_walk:
            # the Cart-LIPM was idle (or never ran): start it at rest relative to the CoM
            self.sagittal.reset(t, (com[0], vcom[0], wheels[:, 0].mean(), vcom[0]))
        if cur.phase is not ContactPhase.DS and cur.mode is LocomotionMode.HYBRID and prev is not None:
            if prev.phase is ContactPhase.DS:
                self._stride.reset()
                self._stride_x.reset()
            else:  # a step just ended: integral action on the command's scale (StrideScale)
                self._stride.step_done(
                    self._command.lateral, c.hybrid_lateral_integral_gain, c.hybrid_lateral_scale_max
                )
                self._stride_x.step_done(
                    self._command.forward, c.hybrid_forward_integral_gain, c.hybrid_forward_scale_max
                )
        if cur.phase is ContactPhase.DS:
            self._stride.reset()
            self._stride_x.reset()
            self._swing = None
            x_p = wheels[:, 0].mean()
            wheel_x_offset = wheels[:, 0] - x_p
            mid = wheels[:, :2].mean(axis=0)
            if cur.weight_shift:
                nxt = gait.next
                s_row = 0 if nxt is None or nxt.phase is ContactPhase.LS else 1
                # at rest there, the LIPM reaches the centre line when the first step ends
                first_step = c.step_duration if nxt is None else nxt.duration_s
                gain = 1.0 / math.cosh(self.lipm.omega * first_step)
                centre_y = float(mid[1])
                if nxt is not None and nxt.landing_y_offset is not None:
                    # a step with an explicit landing closer to the stance wheel (inward): the
                    # old centre is too close to the landing wheel (the CoM would arrive with
                    # its capture point beyond it); aim halfway to the new centre
                    y_land = self._offset_landing_y(wheels, s_row, nxt.landing_y_offset)
                    new_centre = 0.5 * (wheels[s_row, 1] + y_land)
                    if abs(new_centre - wheels[s_row, 1]) < abs(centre_y - wheels[s_row, 1]):
                        centre_y = 0.5 * (centre_y + new_centre)
                target_y = wheels[s_row, 1] + (centre_y - wheels[s_row, 1]) * gain
                target_x = mid[0]
                T = max(cur.duration_s, 1e-3)
            else:
                target_x, target_y = mid
                T = c.ds_settle_duration
            stepping_before = prev is not None and prev.phase is not ContactPhase.DS
            if cur.weight_shift:
                curves = (
                    Quintic(T, com[0], vcom[0], 0.0, target_x),
                    Quintic(T, com[1], vcom[1], 0.0, target_y),
                )
            elif stepping_before:
                w = self.lipm.omega
                lo_y, hi_y = sorted((wheels[0, 1], wheels[1, 1]))
                lo_x, hi_x = sorted((wheels[0, 0], wheels[1, 0]))
                m = DS_ZMP_MARGIN
                curves = (
                    CaptureSettle(w, com[0], vcom[0], lo_x - m, hi_x + m, target_x, T),
                    CaptureSettle(w, com[1], vcom[1], lo_y + m, hi_y - m, target_y, T),
                )
            else:
                curves = None
            self._ds = DSPlan(
                curves,
                t,
                np.array((target_x, target_y)),
                s_row if cur.weight_shift else -1,
                float(mid[1]) if not cur.weight_shift else float(wheels[s_row, 1]),
                wheel_x_offset,
            )
            self._footholds_y = np.zeros(0)
            self._footholds_x = np.zeros(0)
            return
        # single support
        self._stance = 0 if cur.phase is ContactPhase.LS else 1
        swing_row = 1 - self._stance
        self._foothold = wheels[self._stance, :2].copy()
        # provisional target (nominal step); the re-plan that follows at once retargets it
        walking = cur.mode is LocomotionMode.WALK
        nominal_y = self._foothold[1] - gait.support_side * c.clearance
        self._landing_y = None
        if cur.landing_y_offset is not None and not walking:
            # an explicit lateral landing (PhaseInterval.landing_y_offset), not the footstep MPC's
            self._landing_y = nominal_y = self._offset_landing_y(wheels, self._stance, cur.landing_y_offset)
        x_target = self._foothold[0] if walking else 0.0  # hybrid: x offset from the stance wheel
        self._ground.update(state, cur.phase)
        target = np.array((x_target, nominal_y, self._ground.z + c.wheel_radius - c.touchdown_depth))
        x_follow0 = wheels[self._stance, 0]
        lift = c.lift_height if cur.lift_height is None else cur.lift_height
        rise = c.swing_rise_fraction if cur.rise_fraction is None else cur.rise_fraction
        self._swing = SwingTrajectory(
            wheels[swing_row],
            target,
            t,
            max(cur.end_s - t, 1e-3),
            lift,
            rise_fraction=rise,
            follow_x=not walking,
            x_follow_start=x_follow0,
            retarget_cutoff=c.swing_retarget_cutoff,
        )

    def _offset_landing_y(self, wheels: np.ndarray, stance_row: int, y_shift: float) -> float:
        """Landing y of a step with ``PhaseInterval.landing_y_offset``: the swing wheel's y plus
        ``y_shift``, the wheel distance kept in [d_min, d_max]."""
        c = self.config
        y_st = float(wheels[stance_row, 1])
        y = float(wheels[1 - stance_row, 1]) + float(y_shift)
        side = 1.0 if stance_row == 0 else -1.0  # left stance: the swing wheel is to the right
        dist = min(max((y_st - y) * side, c.d_min), c.d_max)
        return y_st - side * dist

    def _solve_footsteps(self, state: RobotState, T0: float, side: int, walking: bool) -> None:
        """Footholds from the footstep MPC: y only (hybrid), or x and y by
        :meth:`WalkingPlanner3D.solve` (walking). An infeasible solve keeps the previous
        footholds (counted in ``footstep_failures``); with none yet it raises."""
        com, vcom = state.com_position_world, self._stepping_velocity(state, walking)
        cmd = self._command
        try:
            if walking:
                f = self.walking.solve(
                    (com[0], vcom[0]), (com[1], vcom[1]), self._foothold, T0, side, (cmd.forward, cmd.lateral)
                )
                self._footholds_x, self._footholds_y = f.x, f.y
            else:
                self._footholds_y = self._footstep_qp_y().solve(
                    (com[1], vcom[1]), self._foothold[1], T0, side, cmd.lateral * self._stride.scale
                )
        except InfeasibleProblemError:
            self.footstep_failures += 1
            if self._footholds_y.size == 0 or (walking and self._footholds_x.size == 0):
                raise

    def _footstep_qp_y(self) -> FootstepQP:
        """The lateral footstep MPC for the current phase: the walking planner's, or one built
        (once) for the phase's own ``step_duration_s`` (e.g. a capture step's)."""
        step_duration = None if self._interval is None else self._interval.step_duration_s
        if step_duration is None:
            return self.walking.qp_y
        qp = self._footstep_qps.get(step_duration)
        if qp is None:
            base = self.walking.qp_y
            qp = self._footstep_qps[step_duration] = FootstepQP(
                com_height=self.config.com_height,
                step_duration=step_duration,
                horizon=base.horizon,
                clearance=base.clearance,
                d_min=base.d_min,
                d_max=base.d_max,
                weight_velocity=base.weight_velocity,
                weight_step=base.weight_step,
                periodic_targets=base.periodic_targets,
                gravity=self.config.gravity,
            )
        return qp

    def _stepping_velocity(self, state: RobotState, walking: bool) -> np.ndarray:
        """(3,) [m/s] the CoM velocity single support plans from: the estimate, or with
        ``stepping_model = "alip"`` the velocity the angular momentum about the stance contact
        implies, ``ċ + (k_y, −k_x, 0)/(m H)`` (y only in hybrid mode; module docstring)."""
        vcom = state.com_velocity_world
        c = self.config
        if c.stepping_model == "lipm":
            return vcom
        k = state.centroidal_angular_momentum_world
        height = max(float(state.com_position_world[2]) - self._ground.z, 0.5 * c.com_height)
        scale = 1.0 / (c.mass * height)
        out = vcom.copy()
        out[1] -= k[0] * scale
        if walking:
            out[0] += k[1] * scale
        return out

    # ------------------------------------------------------------------ re-planning
    def _replan(self, state: RobotState, gait: GaitStatus) -> None:
        t = float(state.time_s)
        com, vcom = state.com_position_world, state.com_velocity_world
        wheels = state.wheel_centre_position_world
        cur = gait.current
        mode = cur.mode
        self._ground.update(state, cur.phase)
        if mode is not LocomotionMode.WALK:
            if cur.phase is ContactPhase.DS:
                x_p = 0.5 * (wheels[0, 0] + wheels[1, 0])
            else:
                x_p = wheels[self._stance, 0]
            # the offset observer acts only when rolling somewhere (ROLL mode, v* ≠ 0)
            self.sagittal.rolling = mode is LocomotionMode.ROLL and self._command.forward != 0.0
            forward = self._command.forward
            if mode is LocomotionMode.HYBRID and cur.phase is not ContactPhase.DS:
                forward *= self._stride_x.scale  # 1 unless hybrid_forward_integral_gain (StrideScale)
            self.sagittal.replan(t, com[0], vcom[0], x_p, forward)
        if cur.phase is ContactPhase.DS:
            ds = self._ds
            if mode is not LocomotionMode.WALK and ds.curves is not None:
                if cur.weight_shift:  # the CoM goes toward the first stance wheel: follow it
                    ds.y_drift = float(wheels[ds.row, 1]) - ds.mid_y0
                else:
                    ds.y_drift = 0.5 * float(wheels[0, 1] + wheels[1, 1]) - ds.mid_y0
            return
        T0 = max(cur.end_s - t, 0.0)
        if mode is LocomotionMode.HYBRID and self.config.hybrid_lateral_integral_gain:
            self._stride.add(float(state.com_velocity_world[1]), self.config.planner_dt)
        if mode is LocomotionMode.HYBRID and self.config.hybrid_forward_integral_gain:
            self._stride_x.add(float(state.com_velocity_world[0]), self.config.planner_dt)
        vcom = self._stepping_velocity(state, mode is LocomotionMode.WALK)
        if self._landing_y is not None:
            # explicit landing: the rolling stance wheel drifts sideways (no lateral authority
            # in the WBC); the LIPM pivots on where it is, not where it was at lift-off
            self._foothold[1] = float(wheels[self._stance, 1])
        self._solve_footsteps(state, T0, gait.support_side, mode is LocomotionMode.WALK)
        fx, fy = self._footholds_x, self._footholds_y
        self._lat_y.reset(t, com[1], vcom[1], self._foothold[1])
        if mode is LocomotionMode.WALK:
            self._lat_x.reset(t, com[0], vcom[0], self._foothold[0])
            target = (fx[0], fy[0], self._ground.z + self.config.wheel_radius - self.config.touchdown_depth)
        else:
            y_land = fy[0] if self._landing_y is None else self._landing_y
            x_land = self._capture_x_offset(cur.end_s)
            target = (x_land, y_land, self._ground.z + self.config.wheel_radius - self.config.touchdown_depth)
        if self._swing is not None:
            self._swing.retarget(t, target)

    def _capture_x_offset(self, touchdown_s: float) -> float:
        """[m] hybrid swing landing ahead of the stance wheel: ``hybrid_capture_x_gain`` times the
        Cart-LIPM's predicted capture offset at touchdown, (x_c − x_p) + (ẋ_c − ẋ_p)/ω: the new
        stance wheel starts under the CoM's capture point, so the stance begins near the
        Cart-LIPM's equilibrium instead of with a sagittal correction (whose longitudinal force
        through a contact beside the CoM is what single support holds worst)."""
        c = self.config
        if c.hybrid_capture_x_gain == 0.0:
            return 0.0
        s = self.sagittal.sample(touchdown_s)
        offset = (s.com_position - s.zmp_position) + (s.com_velocity - s.zmp_velocity) / self.lipm.omega
        limit = c.hybrid_capture_x_max
        return min(max(c.hybrid_capture_x_gain * offset, -limit), limit)

    # ------------------------------------------------------------------ sampling
    def _sample(self, t: float, gait: GaitStatus) -> TaskReferences:
        # Scalars first, one array per field at the end: numpy calls dominate a tick's cost.
        c = self.config
        cur = gait.current
        mode = cur.mode
        walking = mode is LocomotionMode.WALK
        zl, zr = self._ground.wheel_z  # stance wheels: measured heights (the contact decides them)
        hold = self._wheel_hold
        cx = cvx = cax = 0.0
        zmp_x = zmp_y = 0.0
        if not walking:
            cx, cvx, cax, px, pvx, pax = self.sagittal.sample(t)
            zmp_x = px
        if cur.phase is ContactPhase.DS:
            ds = self._ds
            if ds.curves is not None:
                tau = t - ds.t0
                qx, qy = ds.curves
                cy, cvy, cay = qy(tau)
                if walking:
                    cx, cvx, cax = qx(tau)
            else:
                cy, cvy, cay = ds.hold[1], 0.0, 0.0
                if walking:
                    cx, cvx, cax = ds.hold[0], 0.0, 0.0
            if not walking:
                cy += ds.y_drift
            # the LIPM-consistent ZMP of the DS CoM reference (must lie between the wheels)
            zmp_y = cy - cay / self._omega2
            if walking:
                zmp_x = cx - cax / self._omega2
                wp = ((hold[0, 0], hold[0, 1], zl), (hold[1, 0], hold[1, 1], zr))
                wv = wa = _ZEROS23
            else:
                off = ds.wheel_x_offset
                wp = ((px + off[0], hold[0, 1], zl), (px + off[1], hold[1, 1], zr))
                wv = ((pvx, 0.0, 0.0), (pvx, 0.0, 0.0))
                wa = ((pax, 0.0, 0.0), (pax, 0.0, 0.0))
        else:
            cy, cvy, cay = self._lat_y.sample(t)
            fx, fy = self._foothold
            zmp_y = fy
            r = zl if self._stance == 0 else zr
            if walking:
                cx, cvx, cax = self._lat_x.sample(t)
                zmp_x = fx
                sp, sv, sa = self._swing.sample_tuple(t)
                st_p, st_v, st_a = (fx, fy, r), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
            else:
                sp, sv, sa = self._swing.sample_tuple(t, (px, pvx, pax))
                st_p, st_v, st_a = (px, fy, r), (pvx, 0.0, 0.0), (pax, 0.0, 0.0)
            if self._stance == 0:
                wp, wv, wa = (st_p, sp), (st_v, sv), (st_a, sa)
            else:
                wp, wv, wa = (sp, st_p), (sv, st_v), (sa, st_a)
        return TaskReferences(
            time_s=t,
            mode=mode,
            phase=cur.phase,
            phase_time_left_s=gait.time_left_s,
            com_position_world=np.array((cx, cy, self._ground.z + c.com_height)),
            com_velocity_world=np.array((cvx, cvy, 0.0)),
            com_acceleration_world=np.array((cax, cay, 0.0)),
            base_rotation_world=_EYE3.copy(),
            base_angular_velocity_world=np.zeros(3),
            wheel_centre_position_world=np.array(wp),
            wheel_centre_velocity_world=np.array(wv),
            wheel_centre_acceleration_world=np.array(wa),
            wheels_locked=walking,
            zmp_position_world=np.array((zmp_x, zmp_y, self._ground.z)),
            footholds_y_world=self._footholds_y.copy(),
        )


_EYE3 = np.eye(3)
_ZEROS23 = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
