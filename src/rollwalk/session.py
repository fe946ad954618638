"""One closed loop advanced tick by tick under a command stream: :class:`Session`.

A session owns the :class:`rollwalk.loop.ClosedLoop` of a scenario (or of a
:class:`ScenarioConfig`) and runs its one tick (:meth:`ClosedLoop.tick`, the same function
``rollwalk run`` drives) each time :meth:`Session.step` is called::

    with Session("rolling", sim="mujoco", duration_s=2.0) as session:
        obs = session.reset(seed=0)
        while not obs.done:
            obs = session.step(Command(vx=0.5))    # None: the scenario supervisor's command
        session.push(force_world=(60.0, 0.0, 0.0), duration_s=0.1)

Driven by the scenario supervisor alone, a recording session writes the same log as
``rollwalk run`` (bitwise, tests/test_session.py). An override command replaces the
supervisor's velocity only: the supervisor still runs, so its gait events (e.g. hybrid-walk's
switch to stepping) still happen. ``rollwalk teleop`` and :mod:`rollwalk.gym` are sessions.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from rollwalk.errors import ConfigError, ScenarioError
from rollwalk.interrupts import caused_by_interrupt
from rollwalk.log import TickLog
from rollwalk.loop import ClosedLoop, log_channels
from rollwalk.planning.gait import GaitStateMachine, HybridWindow, PhaseInterval, Side
from rollwalk.references import ContactPhase, LocomotionMode
from rollwalk.scenarios.scenario import MAX_SPEED, ScenarioConfig

__all__ = ["Command", "Observation", "Session", "MAX_YAW_RATE"]

MAX_YAW_RATE = 3.0  # [rad/s] |yaw rate| a Command accepts
TIMING_CHANNELS = ("estimator_us", "planner_us", "wbc_us", "sim_us")


@dataclass(frozen=True)
class Command:
    """A command for the motion planner: the velocity in the robot's heading frame and the yaw
    rate that turns it (rollwalk.planning.heading)."""

    vx: float = 0.0  # [m/s] forward CoM velocity v_x* (heading frame)
    vy: float = 0.0  # [m/s] lateral CoM velocity v_y* (heading frame)
    yaw_rate: float = 0.0  # [rad/s] ω* about world z

    @classmethod
    def parse(cls, value: Any) -> Command:
        """A Command from a Command or a sequence [vx, vy] or [vx, vy, yaw_rate].

        Raises:
            ConfigError: another shape, a non-finite entry, |v| > MAX_SPEED, |yaw rate| > MAX_YAW_RATE.
        """
        if isinstance(value, Command):
            values = (value.vx, value.vy, value.yaw_rate)
        else:
            try:
                values = np.asarray(value, dtype=float)
            except (TypeError, ValueError):
                raise ConfigError(f"a command is [vx, vy] or [vx, vy, yaw_rate], got {value!r}") from None
            if values.shape not in ((2,), (3,)):
                raise ConfigError(
                    f"a command is [vx, vy] or [vx, vy, yaw_rate]: shape (2,) or (3,), not {values.shape}"
                )
            values = (*values.tolist(), 0.0)[:3]
        vx, vy, yaw_rate = (float(v) for v in values)
        if not all(math.isfinite(v) for v in (vx, vy, yaw_rate)):
            raise ConfigError(f"the command must be finite, got vx={vx}, vy={vy}, yaw_rate={yaw_rate}")
        if abs(vx) > MAX_SPEED or abs(vy) > MAX_SPEED:
            raise ConfigError(f"|vx|, |vy| must be ≤ {MAX_SPEED:g} m/s, got vx={vx:g}, vy={vy:g}")
        if abs(yaw_rate) > MAX_YAW_RATE:
            raise ConfigError(f"|yaw_rate| must be ≤ {MAX_YAW_RATE:g} rad/s, got {yaw_rate:g}")
        return cls(vx, vy, yaw_rate)

    def vector(self) -> np.ndarray:
        """(3,) [v_x*, v_y*, ω*] [m/s, m/s, rad/s]: what the planner tracks."""
        return np.array([self.vx, self.vy, self.yaw_rate])


class Observation:
    """The controller's view after a tick, plus what the referee said. Safe to keep: it holds the
    tick's own values (the estimator makes a fresh state each tick; the command, torques and
    contacts are copied), and what is derived from them (``command``, ``mode``, ``phase``,
    ``timings_us``, the contact arrays) is made when read, so a step pays for what is used
    (built eagerly, the observation cost 16 µs a step, 3.5 % of a tick).

    ``q``/``v`` follow Pinocchio's conventions (base position, base quaternion xyzw, joints,
    wheels as (cos, sin); base twist in the base frame): :class:`rollwalk.robot.state.RobotState`.

    Fields: ``time_s`` [s] (0 after reset: no tick has run); ``q`` (nq,), ``v`` (nv,),
    ``com_position_world`` (3,) [m], ``com_velocity_world`` (3,) [m/s],
    ``base_angular_velocity_world`` (3,) [rad/s], all estimated; ``wheel_contact_planned`` (2,)
    bool (left, right: the wheels the estimator was told are down); ``wheel_contact_true`` (2,)
    bool (the simulator's, the referee's); ``command`` (the :class:`Command` tracked this tick);
    ``mode`` (LocomotionMode name: ROLL, WALK, HYBRID); ``phase`` (ContactPhase name: DS, LS,
    RS); ``tau`` (num_actuated,) [N m] the WBC's torques; ``timings_us`` [µs] estimator_us,
    planner_us, wbc_us, sim_us of this tick; ``fall_reason`` ("" unless the robot fell);
    ``error`` ("" unless the controller raised: the session ended); ``done`` (fell, raised, or a
    recording session's log is full: reset() to go on).
    """

    __slots__ = (
        "time_s", "_state", "_command", "_mode", "_phase", "tau", "_timings", "_wheels_true",
        "fall_reason", "error", "done",
    )  # fmt: skip

    def __init__(
        self, time_s, state, command, mode, phase, tau, timings, wheels_true, fall_reason, error, done
    ):  # noqa: ANN001, PLR0913
        self.time_s, self._state, self._command = time_s, state, command
        self._mode, self._phase, self.tau, self._timings = mode, phase, tau, timings
        self._wheels_true, self.fall_reason, self.error, self.done = wheels_true, fall_reason, error, done

    q = property(lambda self: self._state.q)
    v = property(lambda self: self._state.v)
    com_position_world = property(lambda self: self._state.com_position_world)
    com_velocity_world = property(lambda self: self._state.com_velocity_world)
    base_angular_velocity_world = property(lambda self: self._state.base_angular_velocity_world)

    @property
    def wheel_contact_planned(self) -> np.ndarray:
        return np.array(self._state.wheel_contact, dtype=bool)

    @property
    def wheel_contact_true(self) -> np.ndarray:
        return np.array(self._wheels_true, dtype=bool)

    @property
    def command(self) -> Command:
        c = self._command
        return c if isinstance(c, Command) else Command(*c)

    @property
    def mode(self) -> str:
        m = self._mode
        return m if isinstance(m, str) else _NAMES[m]

    @property
    def phase(self) -> str:
        p = self._phase
        return p if isinstance(p, str) else _NAMES[p]

    @property
    def timings_us(self) -> Mapping[str, float]:
        return dict(zip(TIMING_CHANNELS, self._timings, strict=True))

    def __repr__(self) -> str:
        return (
            f"Observation(time_s={self.time_s:g}, mode={self.mode}, phase={self.phase}, "
            f"command={self.command}, done={self.done})"
        )


# enum member → name (Enum.name is a property lookup; the observation reads two a tick)
_NAMES = {member: member.name for enum in (ContactPhase, LocomotionMode) for member in enum}


def _as_config(scenario_or_config: Any) -> tuple[Any, ScenarioConfig]:
    from rollwalk.scenarios import get_scenario

    if isinstance(scenario_or_config, ScenarioConfig):
        config = copy.deepcopy(scenario_or_config)
        name = config.scenario
    elif isinstance(scenario_or_config, str):
        name, config = scenario_or_config, None
    else:
        raise ConfigError(f"Session takes a scenario name or a ScenarioConfig, got {scenario_or_config!r}")
    try:
        scenario = get_scenario(name)
    except ScenarioError as exc:
        raise ConfigError(str(exc)) from None
    return scenario, config if config is not None else scenario.defaults()


class Session:
    """The closed loop of a scenario, stepped by the caller (module docstring).

    Args:
        scenario_or_config: a registered scenario's name (its defaults) or a ScenarioConfig.
        sim, seed, duration_s: set on the config (``seed`` also seeds the sensor noise).
        overrides: dotted config keys → values, as ``--set`` (``{"command.speed": 1.0}``).
        record: keep every tick in :attr:`log` (capacity: the duration; the session is done
            when it is full). False: the log holds the last tick only and the session runs
            until it falls (teleop, Gymnasium episodes).

    Raises:
        ConfigError: an unknown scenario, key or out-of-range value.
    """

    def __init__(
        self,
        scenario_or_config: str | ScenarioConfig,
        *,
        sim: str | None = None,
        seed: int | None = None,
        duration_s: float | None = None,
        overrides: Mapping[str, Any] | None = None,
        record: bool = True,
    ) -> None:
        from rollwalk.config import set_value

        self.scenario, base = _as_config(scenario_or_config)
        for key, value in (("sim", sim), ("seed", seed), ("duration_s", duration_s)):
            if value is not None:
                set_value(base, key, value)
        for key, value in (overrides or {}).items():
            set_value(base, key, value)
        self.base_config = self.scenario.prepare(base)  # validated now, before anything is built
        self.record = bool(record)
        self.loop: ClosedLoop | None = None
        self.truncated = False

    # ------------------------------------------------------------------ lifecycle
    def reset(self, seed: int | None = None, *, rebuild: bool = True) -> Observation:
        """Build the closed loop afresh (``seed``: the run's and the noise's seed, else the
        config's) with the robot at rest; its observation (no tick has run yet). The same seed
        gives the same trajectory for the same commands.

        ``rebuild=False`` (after a first reset; ``seed`` must then be None) keeps the simulator
        objects (a viewer showing them keeps working): the robot, estimator, planner, gait and
        supervisor start over, but not bitwise as a fresh loop would (the WBC's fallback
        torque and the physics' warm start carry over)."""
        if not rebuild and self.loop is not None:
            if seed is not None:
                raise ConfigError("reset(seed=...) builds a new loop: it cannot keep the simulator")
            loop = self.loop
            loop.gait = GaitStateMachine.from_config(loop.config.planner)
            loop.supervisor = self.scenario.supervisor(loop.config)
            loop.begin(TickLog(loop.log.capacity, log_channels(loop.robot)))
            self.truncated = False
            return self._observation(initial=True)
        config = copy.deepcopy(self.base_config)
        if seed is not None:
            if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
                raise ConfigError(f"seed must be an integer, got {seed!r}")
            config.seed = int(seed)
        robot = None
        if self.loop is not None:
            robot = self.loop.robot
            self.loop.close()
        self.loop = loop = ClosedLoop(config, robot=robot, scenario=self.scenario)
        ticks = int(round(loop.config.duration_s / loop.config.timing.control_dt)) if self.record else 1
        loop.begin(TickLog(ticks, log_channels(loop.robot)))
        self.truncated = False
        return self._observation(initial=True)

    def step(self, command: Command | Sequence[float] | None = None) -> Observation:
        """Run one control tick; ``command`` (a Command, [vx, vy] or [vx, vy, yaw_rate]) replaces
        the supervisor's velocity command this tick, None keeps it.

        Raises:
            ConfigError: a malformed command, no reset() yet, or the session is done.
        """
        loop = self._running()
        override = None if command is None else Command.parse(command)
        if self.done:
            raise ConfigError("the session is done (fell, raised or its log is full): call reset()")
        log = loop.log
        if not self.record:
            log.size = 0  # the one row is rewritten every tick
        try:
            loop.tick(None if override is None else override.vector())
        except Exception as exc:  # the session ends as the runner's run would, never silently
            if caused_by_interrupt(exc):
                raise KeyboardInterrupt from None
            loop.aborted(exc)
            loop.finish()
        if self.record and log.size >= log.capacity:
            self.truncated = True
        return self._observation(override=override)

    def push(self, force_world: Sequence[float], duration_s: float = 0.1, body: str | None = None) -> None:
        """Push ``body`` (default the base link) with ``force_world`` (3,) [N] at its origin for
        ``duration_s`` [s] from now (the backend's ``apply_external_force``; a new push replaces
        one still acting)."""
        loop = self._running()
        try:
            force = np.asarray(force_world, dtype=float)
        except (TypeError, ValueError):
            raise ConfigError(f"force_world must be 3 numbers [N], got {force_world!r}") from None
        if force.shape != (3,) or not np.isfinite(force).all():
            raise ConfigError(f"force_world must be 3 finite numbers [N], got {force_world!r}")
        if not (isinstance(duration_s, (int, float)) and math.isfinite(duration_s) and duration_s > 0.0):
            raise ConfigError(f"duration_s must be a finite number > 0 [s], got {duration_s!r}")
        name = loop.robot.base_frame_name if body is None else body
        try:  # through the run's disturbances: logged (external_force) and plotted like a configured push
            loop.disturbances.push_now(
                loop.ticks_done * loop.config.timing.control_dt, name, force, float(duration_s)
            )
        except ValueError as exc:
            raise ConfigError(str(exc)) from None

    def hybrid_step(self, side: str) -> bool:
        """Schedule one hybrid step (a DS weight shift, then ``side``'s wheel — "left" or
        "right" — swings for one ``planner.step_duration`` while the other rolls, then
        rolling) from now. False (nothing scheduled) unless the gait is rolling in DS."""
        loop = self._running()
        try:
            swing = Side(side)
        except ValueError:
            raise ConfigError(f"side must be 'left' or 'right', got {side!r}") from None
        gait, t = loop.gait, loop.ticks_done * loop.config.timing.control_dt
        cur = gait.current
        if not (cur.mode is LocomotionMode.ROLL and cur.phase is ContactPhase.DS and cur.end_s == math.inf):
            return False
        shift = loop.config.hybrid.weight_shift_duration
        step = loop.config.planner.step_duration
        start = t + shift
        phases = (
            PhaseInterval(LocomotionMode.HYBRID, ContactPhase.DS, t, start, weight_shift=True),
            PhaseInterval(LocomotionMode.HYBRID, swing.stance_phase_when_swinging, start, start + step),
        )
        gait.schedule(HybridWindow(swing, t, start, start + step, (math.nan, math.nan), phases), t)
        return True

    def close(self) -> None:
        if self.loop is not None:
            self.loop.close()
            self.loop = None

    def __enter__(self) -> Session:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------ queries
    @property
    def config(self) -> ScenarioConfig:
        """The running loop's config (after reset), else the validated base config."""
        return self.loop.config if self.loop is not None else self.base_config

    @property
    def log(self) -> TickLog:
        return self._running().log

    @property
    def time_s(self) -> float:
        """[s] the time of the next tick."""
        loop = self._running()
        return loop.ticks_done * loop.config.timing.control_dt

    @property
    def done(self) -> bool:
        loop = self.loop
        return loop is not None and bool(loop.fall_reason or loop.error or self.truncated)

    def _running(self) -> ClosedLoop:
        if self.loop is None:
            raise ConfigError("the session has not been reset (call reset() first) or is closed")
        return self.loop

    def _observation(self, initial: bool = False, override: Command | None = None) -> Observation:
        loop = self.loop
        state = loop.state if loop.state is not None else loop.initial_state
        if initial or loop.refs is None:
            current = loop.gait.current
            mode, phase = current.mode, current.phase
            tau = np.zeros(loop.robot.num_actuated)
            command = Command()
            timings = (0.0, 0.0, 0.0, 0.0)
        else:
            refs = loop.refs
            mode, phase = refs.mode, refs.phase
            tau = np.array(loop.tau, dtype=float)
            if override is not None:
                command = override
            else:  # the supervisor's buffer: its values, taken now
                cmd = loop.command
                command = (float(cmd[0]), float(cmd[1]), float(cmd[2]) if len(cmd) > 2 else 0.0)
            timings = loop.timings_us
        return Observation(
            loop.time_s,
            state,
            command,
            mode,
            phase,
            tau,
            timings,
            tuple(bool(w) for w in loop.wheels_on_ground),
            loop.fall_reason,
            loop.error,
            self.done,
        )
