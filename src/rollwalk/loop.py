"""The closed loop of one run: observe → estimate → gait → plan → WBC → actuate → log.

The controller side (estimator, planner, WBC) sees only the sensors, the command and the
obstacle layout a perception module would give; the simulator's ground truth is used for
logging, the referee (:mod:`rollwalk.referee`: fall detection, contacts, derived truth) and —
only with ``use_ground_truth`` — as the controller's state. The scenario object
(:mod:`rollwalk.scenarios.base`) gives the arena, the supervisor, its figures and its verdict;
:mod:`rollwalk.outputs` writes the results. docs/architecture.md, "The runner".
"""

from __future__ import annotations

import logging
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from rollwalk.estimation.prediction import DelayPredictor
from rollwalk.interrupts import caused_by_interrupt
from rollwalk.log import TickLog
from rollwalk.metrics import MODE_CODES, PHASE_CODES
from rollwalk.outputs import finalize_metrics, prepare_output_dir, write_outputs
from rollwalk.referee import WHEEL_CONTACT_FORCE_MIN, Referee
from rollwalk.robot import RobotModel
from rollwalk.robot.catalog import robot_model
from rollwalk.robot.state import state_from_qv
from rollwalk.scenarios import get_scenario
from rollwalk.scenarios.base import Scenario
from rollwalk.scenarios.scenario import ScenarioConfig
from rollwalk.sim import make_backend
from rollwalk.sim.backend import SimConfig
from rollwalk.sim.disturbances import Disturbances, actuation_delay_ticks

LOGGER = logging.getLogger("rollwalk.loop")

__all__ = ["ClosedLoop", "RunResult", "finalize_metrics", "log_channels", "run_scenario"]


@dataclass
class RunResult:
    metrics: dict[str, Any]
    log: TickLog
    out_dir: Path | None = None
    outputs: list[Path] = field(default_factory=list)


def log_channels(robot: RobotModel) -> dict[str, int | tuple[int, ...]]:
    """Every channel a run logs, with its per-tick shape."""
    return {
        "time": 1,
        "command": 3,  # [v_x*, v_y*] [m/s] (heading frame), ω* [rad/s]
        "phase": 1,
        "mode": 1,
        "q_true": robot.nq,
        "v_true": robot.nv,
        "q_est": robot.nq,
        "v_est": robot.nv,
        "base_position_true": 3,
        "base_rpy_true": 3,
        "base_velocity_true": 3,
        "base_velocity_est": 3,
        "com_position_true": 3,
        "com_velocity_true": 3,
        "com_position_est": 3,
        "com_velocity_est": 3,
        "com_position_ref": 3,
        "com_velocity_ref": 3,
        "com_acceleration_ref": 3,
        "zmp_ref": 3,
        "foothold_y_ref": 1,
        "wheel_centre_true": (2, 3),
        "wheel_centre_ref": (2, 3),
        "wheel_speed": 2,
        "wheel_ground_contact": 2,
        "wheel_slip": 2,
        "ground_height": 1,
        "non_wheel_contact": 1,
        "obstacle_contact": 1,
        "tau": robot.num_actuated,
        "qp_torque_ratio": 1,
        "contact_force": (2, 3),
        "contact_moment": (2, 2),  # [N m] WBC line-contact moments (about ĥ, about n); 0 for points
        "nonholonomic_residual": 1,
        "qp_failure": 1,
        "wbc_us": 1,
        "planner_us": 1,
        "estimator_us": 1,
        "sim_us": 1,
        "external_force": 3,  # [N] world push force applied during the tick (rollwalk.sim.disturbances)
        # [N, N m] the WBC's observed external wrench on the base: world-aligned force, moment about
        # the base origin (rollwalk.wbc.momentum_observer); NaN with wbc.external_wrench_observer="off"
        "external_wrench_est": 6,
    }


class ClosedLoop:
    """The assembled system for one scenario configuration.

    ``config`` is not changed: the loop runs on ``scenario.prepare(config)`` (a validated copy
    with the default duration filled in), kept as ``self.config``. ``scenario`` defaults to the
    registered one named ``config.scenario``."""

    def __init__(
        self, config: ScenarioConfig, robot: RobotModel | None = None, scenario: Scenario | None = None
    ) -> None:
        from rollwalk.estimation import StateEstimator
        from rollwalk.planning import GaitStateMachine, MotionPlanner
        from rollwalk.planning.capture_step import CaptureStepTrigger
        from rollwalk.wbc import WholeBodyController
        from rollwalk.wbc.hqp_kernels import compile_in_background

        compile_in_background()  # a first run after an install: the HQP's kernels compile meanwhile
        self.scenario = scenario if scenario is not None else get_scenario(config.scenario)
        self.config = config = self.scenario.prepare(config)
        self.robot = robot or robot_model(config.robot)
        self.physics_per_control, self.control_per_planner = config.timing.ticks(config.planner.planner_dt)
        self.terrain = self.scenario.arena(config)
        self.referee = Referee(self.robot, self.terrain, config.fall)
        self.sim = make_backend(
            config.sim,
            self.robot,
            self.terrain,
            SimConfig(
                physics_dt=config.timing.physics_dt,
                friction=config.friction,
                noise=config.noise,
                render_size=(config.video.width, config.video.height),
                mismatch=config.mismatch,
            ),
        )
        self.disturbances = Disturbances(config, self.sim, self.robot)  # pushes, actuation delay
        self.estimator = StateEstimator(self.robot, config.estimator)
        self.planner = MotionPlanner(config.planner)
        self.gait = GaitStateMachine.from_config(config.planner)
        p = config.planner
        self.capture_step = CaptureStepTrigger(config.capture_step, p.com_height, p.gravity, p.clearance)
        self.supervisor = self.scenario.supervisor(config)
        self.wbc = WholeBodyController(self.robot, config.wbc)
        self.predictor = DelayPredictor(  # the state over the controller's figure of the delay
            self.robot,
            actuation_delay_ticks(
                config.timing.delay_compensation_s, config.timing.control_dt, "timing.delay_compensation_s"
            ),
            config.timing.control_dt,
        )

    # ------------------------------------------------------------------ pieces of one tick
    def _classify_contacts(self) -> tuple[np.ndarray, bool, bool, np.ndarray]:
        """The referee's view of the simulator's contacts (:meth:`Referee.classify_contacts`)
        and the wheels' contact slip: (wheels on the ground (2,), a non-wheel body on the
        ground, anything on an obstacle, slip (2,) [m/s]). A backend that reads both off its
        own contact arrays in one call (MuJoCo's ``referee_contacts``: the same answers) does
        it without building the contact list."""
        read = getattr(self.sim, "referee_contacts", None)
        if read is not None:
            return read(WHEEL_CONTACT_FORCE_MIN)
        return (*self.referee.classify_contacts(self.sim.contacts()), self.sim.wheel_contact_slip())

    # ------------------------------------------------------------------ the run
    def run(self, progress: bool = False, frame_callback=None) -> TickLog:
        """Run the scenario; returns the log (also kept as ``self.log``). Never raises for a
        controller failure: the run ends, ``fall_reason``/``error`` say why, the log is kept.
        A driver of :meth:`tick` (:class:`rollwalk.Session` is the other one)."""
        cfg = self.config
        n_ticks = int(round(cfg.duration_s / cfg.timing.control_dt))
        log = self.begin(TickLog(n_ticks, log_channels(self.robot)), frame_callback)
        try:
            self._run_ticks(n_ticks, progress)
        except KeyboardInterrupt:  # keep what was logged; the caller saves it, then re-raises
            self._interrupted(log)
        except Exception as exc:  # keep what was logged; the run ends as a failure, never silently
            if caused_by_interrupt(exc):  # a Ctrl-C wrapped by a library (numba, compiling or running)
                self._interrupted(log)
                return self.finish(progress)
            self.aborted(exc)
        return self.finish(progress)

    def aborted(self, exc: Exception) -> None:
        """Record ``exc`` as the reason the run ended (``self.error``)."""
        t = self.ticks_done * self.config.timing.control_dt
        LOGGER.error("run aborted at t = %.3f s: %s: %s", t, type(exc).__name__, exc)
        self.error = f"{type(exc).__name__}: {exc}"

    def _interrupted(self, log: TickLog) -> None:
        self.interrupted = True
        self.error = "interrupted by the user"
        LOGGER.warning("run interrupted at t = %.3f s", log.size * self.config.timing.control_dt)

    def finish(self, progress: bool = False) -> TickLog:
        """End the run: drop a partial last row, note the wall time; returns the log."""
        log = self.log
        log.size = min(log.size, self._rows_done)  # an interrupted tick leaves a partial row: drop it
        if progress:
            write_progress("\n")
        self.wall_time_s = time.perf_counter() - self._wall_start
        # [s] CPU time of the thread that ran the ticks (not the process's: in the bench a
        # library's worker thread ran on the free core, and the process time counted it)
        self.cpu_time_s = time.thread_time() - self._cpu_start
        return log

    def _run_ticks(self, n_ticks: int, progress: bool) -> None:
        cfg = self.config
        next_progress = 2.0
        for _ in range(n_ticks):
            if self.tick():
                return
            t = self.time_s
            if progress and t >= next_progress:
                next_progress += 2.0
                elapsed = time.perf_counter() - self._wall_start
                v = self.state.com_velocity_world[0]
                progress = write_progress(
                    f"\r  t = {t:5.1f}/{cfg.duration_s:.1f} s   v = {v:5.2f} m/s"
                    f"   {t / max(elapsed, 1e-9):4.1f}× real time "
                )

    # ------------------------------------------------------------------ one tick
    def begin(self, log: TickLog, frame_callback=None) -> TickLog:
        """Put the robot at rest in its nominal configuration (simulator, estimator, planner)
        and prepare :meth:`tick` to write into ``log`` (channels of :func:`log_channels`);
        ``frame_callback(image)`` gets a rendered frame at ``video.fps``. Returns ``log``."""
        cfg, robot = self.config, self.robot
        dt = cfg.timing.control_dt
        log.meta.update(
            effort_limit=robot.effort_limit,
            joint_names=np.array(robot.actuated_joint_names),
            control_dt=dt,
            physics_dt=cfg.timing.physics_dt,
            planner_dt=cfg.planner.planner_dt,
            scenario=cfg.scenario,
            sim=cfg.sim,
            robot=cfg.robot,
        )
        q0 = robot.nominal_configuration()
        self.sim.reset(q0, np.zeros(robot.nv))
        self.initial_state = self.estimator.reset(q0)  # the estimator's belief before the first tick
        self.planner.reset()
        self.disturbances.reset()
        self.predictor.reset()
        self.capture_step.reset()
        self.log = log
        self.fall_reason = ""
        self.fall_time_s = math.nan
        self.error = ""
        self._wall_start = time.perf_counter()
        self._cpu_start = time.thread_time()  # CPU time: what a shared machine's other work leaves out
        self.interrupted = False
        self._rows_done = 0  # rows whose every channel was written
        self.ticks_done = 0  # control ticks run (the next tick's index)
        self.time_s = 0.0  # [s] time of the last tick run
        self.state = None  # the controller's state of the last tick (RobotState)
        self.timings_us = (0.0, 0.0, 0.0, 0.0)  # [µs] estimator, planner, WBC, simulator of the last tick
        self.command = None  # (3,) [m/s, m/s, rad/s] the command of the last tick
        self.refs = None  # the planner's references of the last tick (TaskReferences)
        self.tau = None  # (num_actuated,) [N m] the torques of the last tick
        self._frame_callback = frame_callback
        self._frame_every = None if frame_callback is None else max(1, int(round(1.0 / (cfg.video.fps * dt))))
        self._referee_every = max(1, int(round(cfg.referee_dt / dt)))
        self._wheel_v = robot.actuated_idx_v[list(robot.wheel_joint_indices)]
        self._planned_contact: tuple[bool, bool] = (True, True)
        self.wheels_on_ground, self._non_wheel, self._obstacle = np.ones(2, dtype=bool), False, False
        self._slip = np.zeros(2)
        if log.names != list(log_channels(robot)):  # tick writes its row in that order
            raise ValueError("the log's channels must be log_channels(robot), in that order")
        self._row_head = np.zeros(6)  # time, command (3), phase, mode
        self._row_scalars = np.array([0.0, math.nan, 0.0, 0.0, 0.0])  # foothold, ground, contacts, ratio
        self._row_tail = np.zeros(6)  # residual, qp_failure, four stage timings
        self._nan6 = np.full(6, math.nan)
        from rollwalk.references import ContactPhase, LocomotionMode

        # codes by enum member: Enum.name is a property lookup, twice a tick
        self._phase_codes = {p: PHASE_CODES[p.name] for p in ContactPhase if p.name in PHASE_CODES}
        self._mode_codes = {m: MODE_CODES[m.name] for m in LocomotionMode if m.name in MODE_CODES}
        return log

    def tick(self, command: np.ndarray | None = None) -> str:
        """One control tick (after :meth:`begin`): observe → estimate → supervisor → gait → plan
        → WBC → actuate → log a row → referee. ``command`` (3,) [m/s, m/s, rad/s] replaces the
        supervisor's command [v_x*, v_y*, ω*] this tick ((2,): no yaw rate; the supervisor still
        runs: its gait events stand). Returns the fall reason ("" while standing; also kept as
        ``fall_reason``). Raises what the controller raises (:meth:`run` records it as the run's error)."""
        cfg, robot = self.config, self.robot
        log = self.log
        dt = cfg.timing.control_dt
        k = self.ticks_done
        t = k * dt
        # --- observe and estimate
        t0 = time.perf_counter()
        sensors = self.sim.read_sensors()
        q_true, v_true = self.sim.ground_truth()
        if cfg.use_ground_truth:
            state = state_from_qv(robot, t, q_true, v_true, self._planned_contact)
        else:
            state = self.estimator.update(sensors, self._planned_contact, dt)
        t1 = time.perf_counter()
        # --- gait (the supervisor may schedule mode switches) and plan; the planner
        # re-plans every planner_dt and samples its closed-form plan in between
        cmd = self.supervisor.command(t, state, self.gait)
        if command is not None:
            cmd = command
        # a capture point beyond the wheels: step (rollwalk.planning.capture_step)
        self.capture_step.update(t, state, self.gait, self.planner.heading.yaw_rate)
        gait = self.gait.update(t)
        ahead = self.predictor.predict(state)  # the state when this tick's torques act
        refs = self.planner.update(ahead, cmd, gait)
        self._planned_contact = refs.wheel_contact
        t2 = time.perf_counter()
        # --- whole-body control
        tau = self.wbc.compute(ahead, refs)
        self.predictor.record(self.wbc.last_solution.qdd)
        t3 = time.perf_counter()
        tau_sent, push_force = self.disturbances.tick(t, tau)  # pushes start, delayed torques
        self.sim.set_torques(tau_sent)
        self.sim.step(self.physics_per_control)
        t4 = time.perf_counter()
        self.ticks_done, self.time_s = k + 1, t
        self.state, self.command, self.refs, self.tau = state, cmd, refs, tau
        # --- log: ground truth at the start of the tick, what the controller used, what it did
        if k % self._referee_every == 0:  # the referee's view of the contacts, at its own rate
            self.wheels_on_ground, self._non_wheel, self._obstacle, self._slip = self._classify_contacts()
        non_wheel = self._non_wheel
        # [µs] estimator, planner, WBC, simulator of this tick (also kept: Session's observation)
        self.timings_us = timings = ((t1 - t0) * 1e6, (t2 - t1) * 1e6, (t3 - t2) * 1e6, (t4 - t3) * 1e6)
        solution = self.wbc.last_solution
        footholds = refs.footholds_y_world
        head, scalars, tail = self._row_head, self._row_scalars, self._row_tail
        head[0] = t
        head[1] = cmd[0]
        head[2] = cmd[1]
        head[3] = cmd[2] if len(cmd) > 2 else 0.0  # a (2,) command: no yaw rate
        head[4] = self._phase_codes[refs.phase]
        head[5] = self._mode_codes[refs.mode]
        scalars[0] = footholds[0] if footholds.size else math.nan  # foothold_y_ref
        scalars[2] = non_wheel  # [1]: ground_height, derived after the run (NaN now)
        scalars[3] = self._obstacle
        scalars[4] = solution.torque_ratio
        tail[0] = solution.nonholonomic_residual
        tail[1] = solution.fallback
        tail[2] = timings[2]  # wbc_us, planner_us, estimator_us, sim_us
        tail[3] = timings[1]
        tail[4] = timings[0]
        tail[5] = timings[3]
        nan6 = self._nan6  # derived after the run (Referee.derive_truth)
        # every channel of log_channels in its order, one write (TickLog.write_row)
        row = log.write_row(
            [
                head,  # time, command, phase, mode
                q_true,
                v_true,
                state.q,  # q_est
                state.v,  # v_est
                q_true[0:3],  # base_position_true
                nan6,  # base_rpy_true, base_velocity_true
                state.base_linear_velocity_world,  # base_velocity_est
                nan6,  # com_position_true, com_velocity_true
                state.com_position_world,
                state.com_velocity_world,
                refs.com_position_world,
                refs.com_velocity_world,
                refs.com_acceleration_world,
                refs.zmp_position_world,
                scalars[0:1],  # foothold_y_ref
                nan6,  # wheel_centre_true
                refs.wheel_centre_position_world.ravel(),
                v_true[self._wheel_v],  # wheel_speed
                self.wheels_on_ground,
                self._slip,
                scalars[1:4],  # ground_height, non_wheel_contact, obstacle_contact
                tau,
                scalars[4:5],  # qp_torque_ratio
                solution.forces_world.ravel(),
                solution.moments.ravel(),
                tail,  # nonholonomic_residual, qp_failure, wbc/planner/estimator/sim µs
                push_force,  # external_force
                solution.external_wrench_world,  # external_wrench_est
            ]
        )
        self._rows_done = row + 1
        # --- video frames
        if self._frame_every is not None and k % self._frame_every == 0:
            self._frame_callback(self.sim.render(cfg.video.width, cfg.video.height, cfg.video.view))
        # --- referee
        ground = self.referee.ground_height(q_true[0], q_true[1])
        reason = self.referee.fall_reason(q_true, ground, non_wheel)
        if reason:
            self.fall_reason, self.fall_time_s = reason, t
            LOGGER.warning("fall at t = %.3f s: %s", t, reason)
        return reason

    def derive_truth(self, log: TickLog) -> None:
        """Fill the derived ground-truth channels after the run (:meth:`Referee.derive_truth`)."""
        self.referee.derive_truth(log)

    def snapshots(self, log: TickLog, count: int = 6) -> list[tuple[float, np.ndarray]]:
        """Frames of the run re-rendered from the logged true states, at the moments that show
        it best: around the first single-support phase when the robot stepped (like the paper's
        Fig. 8–10; with ``video.snapshot_span = "all-steps"`` from the first lift-off to the last
        touchdown), else evenly spaced; with ``"start"`` evenly over the first 2 s of the command
        (the acceleration, Fig. 6). Puts the simulator in the logged states: call after a run."""
        t = log["time"].ravel()
        phase = log["phase"].ravel()
        single = np.flatnonzero(phase != PHASE_CODES["DS"])
        span = self.config.video.snapshot_span
        if span == "start":
            start = self.config.command.start_s
            times = np.linspace(max(t[0], start - 0.1), min(start + 2.0, t[-1]), count)  # a fall ends it
        elif single.size:  # from just before the first lift-off to just after the next touchdowns
            t0 = t[single[0]]
            t1 = t[single[-1]]  # video.snapshot_span "all-steps": the whole stepping (e.g. a sidestep)
            if span == "first-steps":
                t1 = min(t0 + 2.0 * self.config.planner.step_duration, t1)
            times = np.concatenate([[t0 - 0.3], np.linspace(t0, t1, count - 2), [t1 + 0.3]])
        else:
            times = np.linspace(t[0], t[-1], count)
        frames = []
        for when in np.clip(times, t[0], t[-1]):
            k = int(np.searchsorted(t, when))
            k = min(k, t.size - 1)
            self.sim.reset(log["q_true"][k], log["v_true"][k])
            video = self.config.video
            frames.append((float(t[k]), self.sim.render(video.width, video.height, video.view)))
        return frames

    def close(self) -> None:
        self.sim.close()


def write_progress(text: str) -> bool:
    """Write progress to stderr; False (stop writing) once stderr is a closed pipe or file:
    a display nobody reads must not abort the run (`rollwalk run … 2>&1 | head -1`)."""
    try:
        sys.stderr.write(text)
        sys.stderr.flush()
    except (BrokenPipeError, ValueError):  # ValueError: the file object was closed
        return False
    return True


def run_scenario(
    scenario: Scenario,
    config: ScenarioConfig,
    out_dir: str | Path | None = None,
    video: bool = False,
    progress: bool = False,
) -> RunResult:
    """Run ``scenario`` with ``config`` (not changed); write its metrics, log, plots (and
    video) in ``out_dir``. A run too short for the criteria raises ConfigError first
    (:meth:`Scenario.check`)."""
    out = Path(out_dir) if out_dir is not None else None
    config = scenario.prepare(config)
    scenario.check(config)
    if out is not None:
        prepare_output_dir(out)
    loop = ClosedLoop(config, scenario=scenario)
    writer = None
    outputs: list[Path] = []
    try:
        if video and out is not None:
            from rollwalk.video import VideoWriter

            writer = VideoWriter(out / "video.mp4", fps=config.video.fps)
        if progress:
            progress = write_progress(
                f"rollwalk: running {scenario.name} in {config.sim} for {config.duration_s:g} s\n"
            )
        log = loop.run(progress=progress, frame_callback=writer.add if writer else None)
        loop.derive_truth(log)
        snapshots = []
        # the snapshot strip needs the offscreen renderer (≈ 170 MB resident with Mesa): with --video
        # it is there anyway, otherwise only when asked for (video.snapshots)
        if out is not None and log.size and not loop.interrupted and (video or config.video.snapshots):
            try:
                snapshots = loop.snapshots(log)
            except Exception as exc:  # rendering is optional (no GL): the run's results stand
                LOGGER.warning("no snapshot strip: %s", exc)
    finally:
        if writer is not None:
            writer.close()
            outputs.append(writer.path)
        loop.close()
    metrics = finalize_metrics(scenario, config, log, loop)
    if out is not None:
        outputs += write_outputs(out, scenario, config, log, metrics, snapshots)
    if loop.interrupted:
        raise KeyboardInterrupt  # after saving: the CLI exits with 130, the results are on disk
    return RunResult(metrics=metrics, log=log, out_dir=out, outputs=outputs)
