"""Lateral push recovery by stepping: when the capture point leaves the wheels' support, step.

Rolling, the robot's only lateral authority is the ZMP between its two wheel contacts
(``y_r ≤ p ≤ y_l``, less ``DS_ZMP_MARGIN``). The LIPM ``ÿ = ω² (y − p)`` is captured in double
support only while its capture point ``ξ = y + ẏ/ω`` (``ω = sqrt(g/z_c)``) stays in that
interval (``ξ̇ = ω (ξ − p)``: with ``ξ`` beyond the last ``p`` it diverges). A lateral push moves
``ξ`` by ``Δv/ω`` (0.12 m for 0.5 m/s, 0.11 m the wheels' half distance). Beyond it the paper's
answer is the one it gives for lateral balance in general: stepping, footholds from the footstep
MPC of eq. (9)-(12).

:class:`CaptureStepTrigger` watches the estimated ``ξ`` (in the base's yaw frame, with the
planner's turn lean taken out) while the gait is rolling in DS with nothing scheduled. When
``ξ`` comes within ``trigger_inset`` of a wheel's contact line or passes it, it installs a
timetable (:meth:`GaitStateMachine.schedule_phases`) of hybrid single-support steps, at once
(no DS weight shift: the CoM is already moving toward that wheel), the first on the wheel the
robot is pushed toward. The stance must be that wheel: the other wheel, the only one that can
be lifted without moving the ZMP away from ``ξ``, steps inward (the footstep MPC keeps it
``≥ d_min`` away, no crossing), and then the pushed-side wheel steps outward, up to ``d_max``:
the lateral walking gait, whose mean speed ``(d_max − d_min)/(2 T)`` bounds what a sequence of
steps can absorb. Standing on the far wheel first instead puts the ZMP 0.22 m away from a ``ξ``
already beyond the near wheel and no landing within ``d_max`` can catch it. (Point-foot LIPM
with this footstep MPC, ZMP at the DS limit during a 0.1 s push, triggered at once: 0.45 m/s is
the largest Δv captured with 0.3 s steps, 0.55 m/s with 0.2 s, 0.70 m/s with 0.15 s; far wheel
first, 0.1 s after the push: 0.5 m/s diverges with 0.2, 0.25 and 0.3 s steps.) Hence short
steps of their own (``step_duration``, with a footstep MPC built for that ``T_s``:
``PhaseInterval.step_duration_s``) and a low lift.

The steps are hybrid (:class:`LocomotionMode.HYBRID`): the stance wheel rolls under the
Cart-LIPM in x, so the same mechanism works standing and rolling. Stepping ends at the first
step whose predicted touchdown state (eq. 9 on the stance wheel) has its capture point inside the
support the landing makes with a nominal-width step (``≥ trigger_inset`` from both wheel lines)
— the gait is told to roll (:class:`GaitEvent.ROLL`), which takes effect at that touchdown — or
after ``max_steps``. The planner's DS after stepping then holds the ZMP at the capture point and
recentres the CoM (:mod:`rollwalk.planning.planner`); the robot rolls on as before.

Measured (docs/robustness.md, standing, seed 0): PyBullet survives lateral pushes of 0.32 and
0.33 m/s by stepping, which fall without it (0.30 is held in double support, 0.35 falls
either way); in MuJoCo double support holds 0.35 m/s and 0.37 falls either way. Short of the
0.5 m/s asked.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from rollwalk.errors import ConfigError
from rollwalk.models.lipm import LIPM
from rollwalk.planning.gait import GaitEvent, GaitStateMachine, PhaseInterval
from rollwalk.references import ContactPhase, LocomotionMode
from rollwalk.robot.state import RobotState
from rollwalk.rotations import yaw_from_quaternion_xyzw


@dataclass
class CaptureStepConfig:
    """``capture_step.*``: lateral push recovery by stepping (module docstring)."""

    enabled: bool = True
    # [m] ξ this close to a wheel's contact line (inside it), or beyond it, triggers a step;
    # the planner's DS ZMP keeps DS_ZMP_MARGIN = 0.03 m from the wheels
    trigger_inset: float = 0.03
    step_duration: float = 0.2  # [s] T of each capture step (module docstring)
    lift_height: float = 0.04  # [m] swing apex above the wheel-centre height
    max_steps: int = 8  # [-] single-support steps at most in one recovery

    def validate(self) -> None:
        """ConfigError naming the key for a value out of range."""
        if not 0.0 <= self.trigger_inset <= 0.1:
            raise ConfigError(
                f"capture_step.trigger_inset={self.trigger_inset!r} is out of range; allowed: 0 … 0.1 m"
            )
        if not 0.1 <= self.step_duration <= 1.0:
            raise ConfigError(
                f"capture_step.step_duration={self.step_duration!r} is out of range; allowed: 0.1 … 1 s"
            )
        if not 0.0 < self.lift_height <= 0.2:
            raise ConfigError(
                f"capture_step.lift_height={self.lift_height!r} is out of range; allowed: (0, 0.2] m"
            )
        if not 1 <= self.max_steps <= 50:
            raise ConfigError(f"capture_step.max_steps={self.max_steps!r} is out of range; allowed: 1 … 50")


def lateral_capture_point(
    state: RobotState, omega: float, yaw_rate: float = 0.0
) -> tuple[float, float, float]:
    """``(ξ, y_left, y_right)`` [m]: the LIPM capture point ``y + ẏ/ω`` (``omega`` [1/s]) and the
    wheel centres along the base's lateral axis (left positive, from the wheel midpoint).
    ``yaw_rate`` [rad/s] is the planner's slewed ω*: turning at it, the planner rides the CoM
    ``ω ẋ/ω₀²`` inside the wheel midline (:meth:`MotionPlanner._turn_lean`), which is no push, so
    it is taken out."""
    yaw = yaw_from_quaternion_xyzw(state.base_quaternion_xyzw)
    fx, fy = math.cos(yaw), math.sin(yaw)
    lx, ly = -fy, fx
    # Python floats, one tolist() per array: the same doubles as float() of each entry
    (left_x, left_y, _), (right_x, right_y, _) = state.wheel_centre_position_world.tolist()
    mx = 0.5 * (left_x + right_x)
    my = 0.5 * (left_y + right_y)
    cx, cy, _ = state.com_position_world.tolist()
    vx, vy, _ = state.com_velocity_world.tolist()
    forward = vx * fx + vy * fy
    y = (cx - mx) * lx + (cy - my) * ly - yaw_rate * forward / omega**2
    ydot = vx * lx + vy * ly
    y_left = (left_x - mx) * lx + (left_y - my) * ly
    return y + ydot / omega, y_left, -y_left


def landing_captures(
    state: RobotState, step: PhaseInterval, time_s: float, omega: float, clearance: float, inset: float
) -> bool:
    """Will the double support that this single-support ``step`` lands in hold the robot?

    Eq. (9) on the stance wheel predicts the capture point at touchdown,
    ``ξ₁ − y_st = (ξ − y_st) e^{ω T₀}`` (``T₀`` the step's time left); it must lie inside the
    support a nominal-width landing makes (``clearance`` [m] from the stance wheel), at least
    ``inset`` [m] from both wheel lines. Used to end a capture-step recovery, and any stepping that
    returns to rolling (``hybrid-barrier``'s shift)."""
    stance = 0 if step.phase is ContactPhase.LS else 1
    side = 1.0 if stance == 0 else -1.0  # left stance: the swing wheel lands to the right
    xi, y_left, y_right = lateral_capture_point(state, omega)
    y_st = (y_left, y_right)[stance]
    xi_td = y_st + (xi - y_st) * math.exp(omega * max(step.end_s - time_s, 0.0))
    return inset <= side * (y_st - xi_td) <= clearance - inset


class CaptureStepTrigger:
    """Starts (and ends) a capture-step sequence from the estimated state (module docstring).

    Called once a control tick before the gait advances (:meth:`update`); it only ever acts on
    the gait through :meth:`GaitStateMachine.schedule_phases` and :meth:`process_event`.

    Args:
        config: the ``capture_step`` section.
        com_height: ``z_c`` [m]; gravity: ``g`` [m/s²] (the planner's).
        clearance: ``d`` [m], the nominal wheel distance (the planner's).
    """

    def __init__(
        self, config: CaptureStepConfig, com_height: float, gravity: float, clearance: float
    ) -> None:
        self.config = config
        self.lipm = LIPM(com_height, gravity)
        self.clearance = float(clearance)
        self.triggers = 0  # recoveries started
        self.steps = 0  # capture steps started
        self.times_s: list[float] = []  # [s] when each recovery started
        self._active = False
        self._last_phase: PhaseInterval | None = None
        self._ended_step: PhaseInterval | None = None

    def reset(self) -> None:
        self.triggers = self.steps = 0
        self.times_s = []
        self._active = False
        self._last_phase = self._ended_step = None

    def lateral_capture_point(self, state: RobotState, yaw_rate: float) -> tuple[float, float, float]:
        """:func:`lateral_capture_point` with this trigger's LIPM."""
        return lateral_capture_point(state, self.lipm.omega, yaw_rate)

    def update(self, time_s: float, state: RobotState, gait: GaitStateMachine, yaw_rate: float = 0.0) -> None:
        """Watch the capture point at ``time_s`` [s]; start or end a recovery on ``gait``."""
        c = self.config
        if not c.enabled:
            return
        cur = gait.current
        if self._active:
            self._follow(time_s, state, gait)
            return
        if not (cur.mode is LocomotionMode.ROLL and cur.phase is ContactPhase.DS and math.isinf(cur.end_s)):
            return  # a timetable or a request is being carried out: not ours to change
        xi, y_left, y_right = self.lateral_capture_point(state, yaw_rate)
        if xi > y_left - c.trigger_inset:
            first = ContactPhase.LS  # pushed left: stand on the left wheel, the right one steps in
        elif xi < y_right + c.trigger_inset:
            first = ContactPhase.RS
        else:
            return
        T = c.step_duration
        phases = []
        t, phase = time_s, first
        for _ in range(c.max_steps):
            phases.append(
                PhaseInterval(
                    LocomotionMode.HYBRID, phase, t, t + T, lift_height=c.lift_height, step_duration_s=T
                )
            )
            t += T
            phase = ContactPhase.RS if phase is ContactPhase.LS else ContactPhase.LS
        gait.schedule_phases(tuple(phases), time_s, time_s)
        self._active = True
        self._ended_step = None
        self.triggers += 1
        self.times_s.append(float(time_s))

    def _follow(self, time_s: float, state: RobotState, gait: GaitStateMachine) -> None:
        """During a recovery: count its steps; near the end of each, decide whether it is the last."""
        cur = gait.current
        if cur.phase is ContactPhase.DS:
            if cur.mode is LocomotionMode.ROLL:  # back to rolling: done
                self._active = False
            return
        if cur is not self._last_phase:
            self._last_phase = cur
            self.steps += 1
        if self._ended_step is cur or cur.end_s - time_s > 0.5 * self.config.step_duration:
            return
        # half-way through the step: the landing is (nearly) decided; will the DS it makes hold?
        inset = self.config.trigger_inset
        if landing_captures(state, cur, time_s, self.lipm.omega, self.clearance, inset):
            gait.process_event(GaitEvent.ROLL, time_s)  # lands, then rolls on
            self._ended_step = cur
