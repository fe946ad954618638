"""Gait state machine: contact phases (Fig. 3) and locomotion modes, pure (no I/O, explicit time).

Rolling is double support (DS) only. Walking and hybrid alternate left/right single support
(LS/RS) of duration ``T_s``. Entering single support from rest at the centre between the wheels
diverges (the CoM falls away from the stance wheel, ×cosh(ω T_s) per step), so every switch to
stepping starts with a short DS *weight shift* (mode already WALK/HYBRID, ``weight_shift=True``)
during which the planner moves the CoM toward the first stance wheel, followed by a *half step*:
the first single support lasts ``first_step_fraction·T_s`` (default 0.5). Released at rest at the
apex ``h/cosh(ω T_s/2)`` from the stance wheel (``h`` half the wheel distance), the LIPM is then
exactly on the periodic in-place gait (mid-stance), and the shift is short (≈ 2 cm for
``T_s = 0.3 s``), so the DS ZMP stays well inside the support.

Events (``process_event``) express intent; phase boundaries are honoured: a request to roll while
a wheel is in the air takes effect when it lands. :meth:`GaitStateMachine.schedule` installs an
explicit timetable, e.g. from :func:`plan_hybrid_window` for stepping over an obstacle.
"""

from __future__ import annotations

import enum
import math
from collections import deque
from dataclasses import dataclass, replace

from rollwalk.errors import InfeasibleProblemError
from rollwalk.references import ContactPhase, LocomotionMode


class GaitEvent(enum.Enum):
    ROLL = "roll"  # back to rolling (DS) at the end of the current step
    WALK = "walk"  # walking with locked wheels (the robot should be at rest)
    HYBRID = "hybrid"  # stance wheel rolls, the other steps


class Side(enum.Enum):
    LEFT = "left"
    RIGHT = "right"

    @property
    def index(self) -> int:
        """Row in (left, right) wheel arrays."""
        return 0 if self is Side.LEFT else 1

    @property
    def other(self) -> Side:
        return Side.RIGHT if self is Side.LEFT else Side.LEFT

    @property
    def stance_phase_when_swinging(self) -> ContactPhase:
        """The single-support phase in which this side's wheel is in the air."""
        return ContactPhase.RS if self is Side.LEFT else ContactPhase.LS


@dataclass(frozen=True)
class PhaseInterval:
    """One contact phase on the timetable."""

    mode: LocomotionMode
    phase: ContactPhase
    start_s: float  # [s]
    end_s: float  # [s], inf while rolling with no request pending
    weight_shift: bool = False  # DS before single support: shift the CoM toward the stance wheel
    lift_height: float | None = None  # swing apex override [m] (None: the planner's default)
    rise_fraction: float | None = None  # swing rise-time share override [-]
    # hybrid single support: land the swing wheel at its own y at the phase start plus this
    # [m] (the wheel distance kept in [d_min, d_max]) instead of the footstep MPC's foothold
    # (None: the MPC's); e.g. the sidestep episodes of rollwalk.scenarios.hybrid_barrier
    landing_y_offset: float | None = None
    # [s] the T_s the footstep MPC plans the following steps with (None: the planner's
    # step_duration); the capture steps of rollwalk.planning.capture_step are shorter
    step_duration_s: float | None = None

    @property
    def duration_s(self) -> float:
        return self.end_s - self.start_s


@dataclass(frozen=True)
class GaitStatus:
    """What the planner needs from the state machine at ``time_s``."""

    time_s: float  # [s]
    current: PhaseInterval
    next: PhaseInterval | None  # the following phase if already known
    step_index: int  # single-support phases started so far

    @property
    def mode(self) -> LocomotionMode:
        return self.current.mode

    @property
    def phase(self) -> ContactPhase:
        return self.current.phase

    @property
    def time_left_s(self) -> float:
        """Time left in the current phase [s] (``T_0`` of eq. 9); inf while rolling."""
        return max(self.current.end_s - self.time_s, 0.0)

    @property
    def support_side(self) -> int:
        """The paper's ``s``: +1 left support, −1 right support, 0 in double support."""
        return _SUPPORT_SIDE[self.current.phase]

    @property
    def swing_side(self) -> Side | None:
        """The wheel in the air, None in double support."""
        return _SWING_SIDE.get(self.current.phase)


_SUPPORT_SIDE = {ContactPhase.LS: 1, ContactPhase.RS: -1, ContactPhase.DS: 0}
_SWING_SIDE = {ContactPhase.LS: Side.RIGHT, ContactPhase.RS: Side.LEFT}


def _other(phase: ContactPhase) -> ContactPhase:
    return ContactPhase.RS if phase is ContactPhase.LS else ContactPhase.LS


class GaitStateMachine:
    """Timetable of contact phases driven by events and time.

    Args:
        step_duration: ``T_s`` [s] of every single-support phase.
        weight_shift_duration: DS weight shift before the first single support [s].
        first_stance: the stance phase (LS or RS) stepping starts with on a plain request.
        first_step_fraction: duration of the first single support, in ``T_s`` (module doc).
        start_time_s: time of the initial rolling DS phase [s].
    """

    def __init__(
        self,
        step_duration: float = 0.3,
        weight_shift_duration: float = 0.4,
        first_stance: ContactPhase = ContactPhase.LS,
        start_time_s: float = 0.0,
        first_step_fraction: float = 0.5,
    ) -> None:
        if not (math.isfinite(step_duration) and step_duration > 0.0):
            raise ValueError(f"step_duration must be finite and > 0 [s], got {step_duration!r}")
        if not (math.isfinite(weight_shift_duration) and weight_shift_duration > 0.0):
            raise ValueError(f"weight_shift_duration must be > 0 [s], got {weight_shift_duration!r}")
        if first_stance is ContactPhase.DS:
            raise ValueError("first_stance must be ContactPhase.LS or ContactPhase.RS")
        if not (0.0 < first_step_fraction <= 1.0):
            raise ValueError(f"first_step_fraction must be in (0, 1], got {first_step_fraction!r}")
        self.first_step_fraction = float(first_step_fraction)
        self.step_duration = float(step_duration)
        self.weight_shift_duration = float(weight_shift_duration)
        self.first_stance = first_stance
        self._current = PhaseInterval(LocomotionMode.ROLL, ContactPhase.DS, start_time_s, math.inf)
        self._queue: deque[PhaseInterval] = deque()
        self._requested = LocomotionMode.ROLL
        self._time = float(start_time_s)
        self._step_index = 0
        self.history: list[PhaseInterval] = []  # completed phases, oldest first

    @classmethod
    def from_config(cls, config: object, start_time_s: float = 0.0) -> GaitStateMachine:
        """From any config with ``step_duration``, ``weight_shift_duration`` and
        ``first_step_fraction`` (e.g. ``rollwalk.planning.PlannerConfig``)."""
        return cls(
            step_duration=config.step_duration,
            weight_shift_duration=config.weight_shift_duration,
            start_time_s=start_time_s,
            first_step_fraction=config.first_step_fraction,
        )

    # ------------------------------------------------------------------ queries
    @property
    def current(self) -> PhaseInterval:
        return self._current

    def status(self) -> GaitStatus:
        nxt = self._queue[0] if self._queue else self._peek_generated()
        return GaitStatus(self._time, self._current, nxt, self._step_index)

    # ------------------------------------------------------------------ inputs
    def process_event(self, event: GaitEvent, time_s: float) -> GaitStatus:
        """Apply a command event at ``time_s`` (advances time first); returns the new status."""
        self.update(time_s)
        target = {
            GaitEvent.ROLL: LocomotionMode.ROLL,
            GaitEvent.WALK: LocomotionMode.WALK,
            GaitEvent.HYBRID: LocomotionMode.HYBRID,
        }[event]
        self._requested = target
        self._queue.clear()  # a command overrides any scheduled timetable
        cur = self._current
        if cur.phase is ContactPhase.DS:
            if target is LocomotionMode.ROLL:
                if cur.mode is not LocomotionMode.ROLL or cur.end_s != math.inf:
                    self._enter(PhaseInterval(LocomotionMode.ROLL, ContactPhase.DS, self._time, math.inf))
            elif cur.mode is LocomotionMode.ROLL or not cur.weight_shift:
                self._enter(
                    PhaseInterval(
                        target,
                        ContactPhase.DS,
                        self._time,
                        self._time + self.weight_shift_duration,
                        weight_shift=True,
                    )
                )
            else:  # already shifting: keep the timing, change the mode
                self._current = replace(cur, mode=target)
        # single support: the request is applied at the end of the step (_generate_next)
        return self.status()

    def schedule(self, window: HybridWindow, time_s: float) -> GaitStatus:
        """Install an explicit timetable (e.g. :func:`plan_hybrid_window`) from rolling DS.

        Raises:
            ValueError: not rolling in DS, or the window starts before ``time_s``.
        """
        return self.schedule_phases(window.phases, window.switch_time_s, time_s)

    def schedule_phases(
        self, phases: tuple[PhaseInterval, ...], switch_time_s: float, time_s: float
    ) -> GaitStatus:
        """Leave rolling DS at ``switch_time_s`` [s] for the timetable ``phases`` (consecutive,
        the first starting then), and roll on after it; :meth:`schedule` for a hybrid window,
        :mod:`rollwalk.planning.capture_step` for a push-recovery step.

        Raises:
            ValueError: not rolling in DS, or the timetable starts before ``time_s``.
        """
        self.update(time_s)
        cur = self._current
        if not (cur.mode is LocomotionMode.ROLL and cur.phase is ContactPhase.DS):
            raise ValueError(
                f"can only schedule a hybrid window while rolling, not in {cur.mode}/{cur.phase}"
            )
        if switch_time_s < self._time:
            raise ValueError(
                f"hybrid window starts at {switch_time_s:.3f} s, before now ({self._time:.3f} s)"
            )
        self._current = replace(cur, end_s=switch_time_s)
        self._queue = deque(phases)
        self._requested = LocomotionMode.ROLL  # after the window: roll on
        return self.update(time_s)

    def update(self, time_s: float) -> GaitStatus:
        """Advance to ``time_s`` (monotone), running through every phase boundary passed."""
        if time_s < self._time - 1e-12:
            raise ValueError(f"time must not go backwards: {time_s} < {self._time}")
        self._time = float(time_s)
        while self._time >= self._current.end_s - 1e-12:
            nxt = self._queue.popleft() if self._queue else self._generate_next()
            self._enter(nxt)
        return self.status()

    # ------------------------------------------------------------------ internals
    def _enter(self, interval: PhaseInterval) -> None:
        if self._current.end_s > interval.start_s:  # cut short (e.g. event in DS)
            self._current = replace(self._current, end_s=interval.start_s)
        self.history.append(self._current)
        self._current = interval
        if interval.phase is not ContactPhase.DS:
            self._step_index += 1

    def _peek_generated(self) -> PhaseInterval | None:
        if self._current.end_s == math.inf:
            return None
        return self._generate_next()

    def _generate_next(self) -> PhaseInterval:
        cur = self._current
        t = cur.end_s
        req = self._requested
        if req is LocomotionMode.ROLL:
            return PhaseInterval(LocomotionMode.ROLL, ContactPhase.DS, t, math.inf)
        if cur.phase is ContactPhase.DS:  # end of the weight shift (or of a scheduled DS)
            return PhaseInterval(req, self.first_stance, t, t + self.first_step_fraction * self.step_duration)
        return PhaseInterval(req, _other(cur.phase), t, t + self.step_duration)


@dataclass(frozen=True)
class HybridWindow:
    """When to leave rolling so that ``side``'s wheel is in the air over a world-x interval."""

    side: Side  # the wheel that must swing
    switch_time_s: float  # [s] start of the weight shift (leave rolling)
    swing_start_s: float  # [s]
    swing_end_s: float  # [s]
    swing_x_interval: tuple[float, float]  # [m] wheel-centre x that must be covered in swing
    phases: tuple[PhaseInterval, ...]  # weight shift, lead steps, the swing step, trail steps

    @property
    def end_s(self) -> float:
        return self.phases[-1].end_s


def plan_hybrid_window(
    x_now: float,
    v: float,
    obstacle_x_start: float,
    obstacle_x_end: float,
    side: Side,
    Ts: float,
    margin: float,
    *,
    t_now: float = 0.0,
    weight_shift_duration: float = 0.8,
    lead_steps: int = 0,
    trail_steps: int = 0,
    first_step_fraction: float = 0.5,
    lift_height: float | None = None,
    rise_fraction: float | None = None,
) -> HybridWindow:
    """Time a hybrid episode so that ``side``'s wheel swings over ``[obstacle_x_start, obstacle_x_end]``.

    The wheel centre is at ``x_now`` [m] at ``t_now`` [s] and moves forward at ``v`` [m/s]
    (assumed constant, as in hybrid mode the swing wheel travels at the robot's speed). It must
    be in swing while its centre is in ``[obstacle_x_start − margin, obstacle_x_end + margin]``;
    ``margin`` [m] must cover the wheel radius plus the distance needed to lift above the
    obstacle (see ``rollwalk.planning.swing``). The swing is centred on that interval.

    Sequence: DS weight shift (``weight_shift_duration``), ``lead_steps`` single-support steps
    (the first of them a half step of ``first_step_fraction·Ts``, see the module doc), the swing
    step of ``side`` (always a full ``Ts``), ``trail_steps`` more steps, then rolling DS.
    With the default ``lead_steps = 0`` only the blocked wheel leaves the ground; the first
    single support is then a full step, which needs a larger CoM shift beforehand
    (≈ 5-6 cm for ``Ts`` = 0.3-0.35 s), hence the longer default weight shift (0.8 s keeps the
    DS ZMP of the shift inside the support). ``lift_height`` and
    ``rise_fraction`` (if given) override the swing profile of the obstacle step only;
    :func:`rollwalk.planning.swing.obstacle_margin` gives the ``margin`` that profile needs.

    Raises:
        ValueError: non-finite input, ``v <= 0``, ``Ts <= 0`` or an empty interval.
        InfeasibleProblemError: the interval takes longer than ``Ts`` to cross at ``v``
            (at 4.5 m/s a 0.5 m box plus 2×0.2 m margin needs ``Ts ≥ 0.2 s``), or the episode
            would have had to start before ``t_now``.
    """
    values = (x_now, v, obstacle_x_start, obstacle_x_end, Ts, margin, t_now, weight_shift_duration)
    if not all(math.isfinite(x) for x in values):
        raise ValueError(f"plan_hybrid_window: inputs must be finite, got {values}")
    if v <= 0.0:
        raise ValueError(f"forward speed must be > 0 [m/s] to time a swing, got {v}")
    if Ts <= 0.0 or weight_shift_duration <= 0.0 or lead_steps < 0 or trail_steps < 0:
        raise ValueError("Ts and weight_shift_duration must be > 0, lead/trail steps >= 0")
    if not (0.0 < first_step_fraction <= 1.0):
        raise ValueError(f"first_step_fraction must be in (0, 1], got {first_step_fraction!r}")
    a, b = obstacle_x_start - margin, obstacle_x_end + margin
    if b <= a:
        raise ValueError(f"empty swing interval [{a}, {b}]")
    t_a = t_now + (a - x_now) / v
    t_b = t_now + (b - x_now) / v
    if t_b - t_a > Ts:
        raise InfeasibleProblemError(
            f"the swing must last {t_b - t_a:.3f} s to cover x in [{a:.3f}, {b:.3f}] m at {v:.2f} m/s, "
            f"longer than Ts = {Ts:.3f} s: raise Ts, lower the speed or the margin"
        )
    swing_start = 0.5 * (t_a + t_b) - 0.5 * Ts
    lead = [first_step_fraction * Ts] + [Ts] * (lead_steps - 1) if lead_steps else []
    switch = swing_start - sum(lead) - weight_shift_duration
    if switch < t_now - 1e-9:
        raise InfeasibleProblemError(
            f"too late: the hybrid episode should have started at {switch:.3f} s (now {t_now:.3f} s)"
        )
    swing_phase = side.stance_phase_when_swinging
    first = swing_phase if lead_steps % 2 == 0 else _other(swing_phase)
    phases = [
        PhaseInterval(LocomotionMode.HYBRID, ContactPhase.DS, switch, switch + weight_shift_duration, True)
    ]
    t, ph = switch + weight_shift_duration, first
    for k, duration in enumerate(lead + [Ts] * (1 + trail_steps)):
        if k == lead_steps:
            phases.append(
                PhaseInterval(LocomotionMode.HYBRID, ph, t, t + duration, False, lift_height, rise_fraction)
            )
        else:
            phases.append(PhaseInterval(LocomotionMode.HYBRID, ph, t, t + duration))
        t, ph = t + duration, _other(ph)
    return HybridWindow(side, switch, swing_start, swing_start + Ts, (a, b), tuple(phases))
