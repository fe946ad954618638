"""One closed-loop run: observe → estimate → gait → plan → WBC → actuate → log (DESIGN.md §1).

The controller side (estimator, planner, WBC) sees only the sensors, the command and the
obstacle layout a perception module would give; the simulator's ground truth is used for
logging, the referee (fall detection, contacts) and — only with ``use_ground_truth`` —
as the controller's state.
"""

from __future__ import annotations

import json
import logging
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from rollwalk.config import to_dict
from rollwalk.errors import ConfigError
from rollwalk.interrupts import caused_by_interrupt
from rollwalk.log import TickLog
from rollwalk.metrics import MODE_CODES, PHASE_CODES, compute_metrics
from rollwalk.robot import RobotModel
from rollwalk.robot.state import state_from_qv
from rollwalk.scenarios.arena import build_terrain
from rollwalk.scenarios.scenario import Scenario, ScenarioConfig
from rollwalk.scenarios.supervisor import make_supervisor
from rollwalk.sim import make_backend
from rollwalk.sim.backend import SimConfig

LOGGER = logging.getLogger("rollwalk.loop")

GROUND_NAMES = ("floor", "terrain", "trench")
WHEEL_CONTACT_FORCE_MIN = 1.0  # [N] a wheel "touches" the ground above this normal force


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
        "command": 2,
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
    }


class ClosedLoop:
    """The assembled system for one scenario configuration."""

    def __init__(self, config: ScenarioConfig, robot: RobotModel | None = None) -> None:
        from rollwalk.estimation import StateEstimator
        from rollwalk.planning import GaitStateMachine, MotionPlanner
        from rollwalk.wbc import WholeBodyController

        config.validate()
        self.config = config
        self.robot = robot or RobotModel.default()
        self.physics_per_control, self.control_per_planner = config.timing.ticks(config.planner.planner_dt)
        self.terrain = build_terrain(config)
        config.noise.seed = config.seed
        self.sim = make_backend(
            config.sim,
            self.robot,
            self.terrain,
            SimConfig(
                physics_dt=config.timing.physics_dt,
                friction=config.friction,
                noise=config.noise,
                render_size=(config.video.width, config.video.height),
            ),
        )
        self.estimator = StateEstimator(self.robot, config.estimator)
        self.planner = MotionPlanner(config.planner)
        self.gait = GaitStateMachine.from_config(config.planner)
        self.supervisor = make_supervisor(config)
        self.wbc = WholeBodyController(self.robot, config.wbc)
        self._truth_data = self.robot.pin_model.createData()
        self._flat_ground = self.terrain.heightfield is None and self.terrain.trench is None

    # ------------------------------------------------------------------ pieces of one tick
    def command(self, t: float) -> np.ndarray:
        """User command [v_x*, v_y*] (m/s) at time ``t``: a step at ``command.start_s``."""
        c = self.config.command
        return np.array([c.speed, c.lateral_speed]) if t >= c.start_s else np.zeros(2)

    def _classify_contacts(self) -> tuple[np.ndarray, bool, bool]:
        """(wheel touches ground (2,), any non-wheel body touches ground, anything touches an obstacle)."""
        wheels = np.zeros(2, dtype=bool)
        non_wheel = False
        obstacle = False
        wheel_links = self.robot.wheel_frame_names
        for contact in self.sim.contacts():
            on_ground = contact.other in GROUND_NAMES
            if contact.robot_body in wheel_links:
                if on_ground and contact.normal_force > WHEEL_CONTACT_FORCE_MIN:
                    wheels[wheel_links.index(contact.robot_body)] = True
            elif on_ground:
                non_wheel = True
            if not on_ground:
                obstacle = True
        return wheels, non_wheel, obstacle

    # ------------------------------------------------------------------ the run
    def run(self, progress: bool = False, frame_callback=None) -> TickLog:
        """Run the scenario; returns the log (also kept as ``self.log``). Never raises for a
        controller failure: the run ends, ``fall_reason``/``error`` say why, the log is kept."""
        cfg, robot = self.config, self.robot
        n_ticks = int(round(cfg.duration_s / cfg.timing.control_dt))
        log = TickLog(n_ticks, log_channels(robot))
        log.meta.update(
            effort_limit=robot.effort_limit,
            joint_names=np.array(robot.actuated_joint_names),
            control_dt=cfg.timing.control_dt,
            physics_dt=cfg.timing.physics_dt,
            planner_dt=cfg.planner.planner_dt,
            scenario=cfg.scenario,
            sim=cfg.sim,
        )
        q0 = robot.nominal_configuration()
        self.sim.reset(q0, np.zeros(robot.nv))
        self.estimator.reset(q0)
        self.planner.reset()
        self.log = log
        self.fall_reason = ""
        self.fall_time_s = math.nan
        self.error = ""
        self._wall_start = time.perf_counter()
        self.interrupted = False
        self._rows_done = 0  # rows whose every channel was written
        try:
            self._run_ticks(log, n_ticks, progress, frame_callback)
        except KeyboardInterrupt:  # keep what was logged; the caller saves it, then re-raises
            self._interrupted(log)
        except Exception as exc:  # keep what was logged; the run ends as a failure, never silently
            if caused_by_interrupt(exc):  # a Ctrl-C wrapped by a library (numba, compiling or running)
                self._interrupted(log)
                return self._finish(log, progress)
            t = log.size * cfg.timing.control_dt
            LOGGER.error("run aborted at t = %.3f s: %s: %s", t, type(exc).__name__, exc)
            self.error = f"{type(exc).__name__}: {exc}"
        return self._finish(log, progress)

    def _interrupted(self, log: TickLog) -> None:
        self.interrupted = True
        self.error = "interrupted by the user"
        LOGGER.warning("run interrupted at t = %.3f s", log.size * self.config.timing.control_dt)

    def _finish(self, log: TickLog, progress: bool) -> TickLog:
        log.size = min(log.size, self._rows_done)  # an interrupted tick leaves a partial row: drop it
        if progress:
            sys.stderr.write("\n")
        self.wall_time_s = time.perf_counter() - self._wall_start
        return log

    def _run_ticks(self, log: TickLog, n_ticks: int, progress: bool, frame_callback) -> None:
        cfg, robot = self.config, self.robot
        dt = cfg.timing.control_dt
        frame_every = None if frame_callback is None else max(1, int(round(1.0 / (cfg.video.fps * dt))))
        referee_every = max(1, int(round(cfg.referee_dt / dt)))
        wheel_v = robot.actuated_idx_v[list(robot.wheel_joint_indices)]
        next_progress = 2.0
        planned_contact: tuple[bool, bool] = (True, True)
        wheels_on_ground, non_wheel, obstacle = np.ones(2, dtype=bool), False, False
        slip = np.zeros(2)
        ch = {name: log.channel(name) for name in log.names}
        from rollwalk.references import ContactPhase, LocomotionMode

        # codes by enum member: Enum.name is a property lookup, twice a tick
        phase_codes = {p: PHASE_CODES[p.name] for p in ContactPhase if p.name in PHASE_CODES}
        mode_codes = {m: MODE_CODES[m.name] for m in LocomotionMode if m.name in MODE_CODES}
        for k in range(n_ticks):
            t = k * dt
            # --- observe and estimate
            t0 = time.perf_counter()
            sensors = self.sim.read_sensors()
            q_true, v_true = self.sim.ground_truth()
            if cfg.use_ground_truth:
                state = state_from_qv(robot, t, q_true, v_true, planned_contact)
            else:
                state = self.estimator.update(sensors, planned_contact, dt)
            t1 = time.perf_counter()
            # --- gait (the supervisor may schedule mode switches) and plan; the planner
            # re-plans every planner_dt and samples its closed-form plan in between
            cmd = self.supervisor.command(t, state, self.gait)
            gait = self.gait.update(t)
            refs = self.planner.update(state, cmd, gait)
            planned_contact = refs.wheel_contact
            t2 = time.perf_counter()
            # --- whole-body control
            tau = self.wbc.compute(state, refs)
            t3 = time.perf_counter()
            self.sim.set_torques(tau)
            self.sim.step(self.physics_per_control)
            t4 = time.perf_counter()
            # --- log: ground truth at the start of the tick, what the controller used, what it did
            row = log.row()
            if k % referee_every == 0:  # the referee's view of the contacts, at its own rate
                wheels_on_ground, non_wheel, obstacle = self._classify_contacts()
                slip = self.sim.wheel_contact_slip()
            ch["time"][row, 0] = t
            ch["command"][row] = cmd
            ch["phase"][row, 0] = phase_codes[refs.phase]
            ch["mode"][row, 0] = mode_codes[refs.mode]
            ch["q_true"][row] = q_true
            ch["v_true"][row] = v_true
            ch["q_est"][row] = state.q
            ch["v_est"][row] = state.v
            ch["base_position_true"][row] = q_true[0:3]
            ch["base_velocity_est"][row] = state.base_linear_velocity_world
            ch["com_position_est"][row] = state.com_position_world
            ch["com_velocity_est"][row] = state.com_velocity_world
            ch["com_position_ref"][row] = refs.com_position_world
            ch["com_velocity_ref"][row] = refs.com_velocity_world
            ch["com_acceleration_ref"][row] = refs.com_acceleration_world
            ch["zmp_ref"][row] = refs.zmp_position_world
            footholds = refs.footholds_y_world
            ch["foothold_y_ref"][row, 0] = footholds[0] if footholds.size else math.nan
            ch["wheel_centre_ref"][row] = refs.wheel_centre_position_world
            ch["wheel_speed"][row] = v_true[wheel_v]
            ch["wheel_ground_contact"][row] = wheels_on_ground
            ch["wheel_slip"][row] = slip
            ground = 0.0 if self._flat_ground else float(self.terrain.height_at(q_true[0], q_true[1]))
            ch["non_wheel_contact"][row, 0] = non_wheel
            ch["obstacle_contact"][row, 0] = obstacle
            ch["tau"][row] = tau
            solution = self.wbc.last_solution
            ch["contact_force"][row] = solution.forces_world
            ch["contact_moment"][row] = solution.moments
            ch["nonholonomic_residual"][row, 0] = solution.nonholonomic_residual
            ch["qp_torque_ratio"][row, 0] = solution.torque_ratio
            ch["qp_failure"][row, 0] = solution.fallback
            ch["estimator_us"][row, 0] = (t1 - t0) * 1e6
            ch["planner_us"][row, 0] = (t2 - t1) * 1e6
            ch["wbc_us"][row, 0] = (t3 - t2) * 1e6
            ch["sim_us"][row, 0] = (t4 - t3) * 1e6
            self._rows_done = row + 1
            # --- video frames
            if frame_every is not None and k % frame_every == 0:
                frame_callback(self.sim.render(cfg.video.width, cfg.video.height))
            # --- referee
            reason = self._fall_reason(q_true, ground, non_wheel)
            if reason:
                self.fall_reason, self.fall_time_s = reason, t
                LOGGER.warning("fall at t = %.3f s: %s", t, reason)
                return
            if progress and t >= next_progress:
                next_progress += 2.0
                elapsed = time.perf_counter() - self._wall_start
                sys.stderr.write(
                    f"\r  t = {t:5.1f}/{cfg.duration_s:.1f} s   v = {state.com_velocity_world[0]:5.2f} m/s"
                    f"   {t / max(elapsed, 1e-9):4.1f}× real time "
                )
                sys.stderr.flush()

    def derive_truth(self, log: TickLog) -> None:
        """Fill the ground-truth channels derived from the logged true ``(q, v)`` — CoM, base
        orientation and world velocity, wheel centres, ground height under the wheels — after
        the run, so that the control loop does not pay for them."""
        robot, data = self.robot, self._truth_data
        q_all, v_all = log["q_true"], log["v_true"]
        ch = {
            name: log.channel(name)
            for name in (
                "com_position_true",
                "com_velocity_true",
                "base_rpy_true",
                "base_velocity_true",
                "wheel_centre_true",
                "ground_height",
            )
        }
        for row in range(log.size):
            truth = state_from_qv(robot, 0.0, q_all[row], v_all[row], data=data)
            ch["com_position_true"][row] = truth.com_position_world
            ch["com_velocity_true"][row] = truth.com_velocity_world
            ch["base_velocity_true"][row] = truth.base_linear_velocity_world
            ch["wheel_centre_true"][row] = truth.wheel_centre_position_world
            ch["base_rpy_true"][row] = pin.rpy.matrixToRpy(pin.Quaternion(q_all[row, 3:7]).toRotationMatrix())
        wheels = ch["wheel_centre_true"][: log.size]
        ch["ground_height"][: log.size, 0] = (
            0.0
            if self._flat_ground
            else np.mean(self.terrain.height_at(wheels[:, :, 0], wheels[:, :, 1]), axis=1)
        )

    def _fall_reason(self, q: np.ndarray, ground: float, non_wheel: bool) -> str:
        """Why the run counts as a fall ("" if it does not): base height above the ground under
        it, tilt of the base z axis from the vertical, or a non-wheel body on the ground."""
        f = self.config.fall
        if not np.isfinite(q).all():
            return "simulation state is not finite"
        if q[2] - ground < f.min_base_height:
            return f"base height {q[2] - ground:.3f} m < {f.min_base_height} m"
        qx, qy = q[3], q[4]  # xyzw: the base z axis' world z component is 1 − 2(qx² + qy²)
        tilt = math.acos(max(-1.0, min(1.0, 1.0 - 2.0 * (qx * qx + qy * qy))))
        if tilt > f.max_tilt_rad:
            return f"tilt {tilt:.2f} rad > {f.max_tilt_rad} rad"
        if non_wheel:
            return "a body other than a wheel touched the ground"
        return ""

    def snapshots(self, log: TickLog, count: int = 6) -> list[tuple[float, np.ndarray]]:
        """Frames of the run re-rendered from the logged true states, at the moments that show
        it best: around the first single-support phase when the robot stepped (like the paper's
        Fig. 8–10), else evenly spaced. Puts the simulator in the logged states: call after a run."""
        t = log["time"].ravel()
        phase = log["phase"].ravel()
        single = np.flatnonzero(phase != PHASE_CODES["DS"])
        if single.size:  # from just before the first lift-off to just after the next touchdowns
            t0 = t[single[0]]
            t1 = min(t0 + 2.0 * self.config.planner.step_duration, t[single[-1]])
            times = np.concatenate([[t0 - 0.3], np.linspace(t0, t1, count - 2), [t1 + 0.3]])
        else:
            times = np.linspace(t[0], t[-1], count)
        frames = []
        for when in np.clip(times, t[0], t[-1]):
            k = int(np.searchsorted(t, when))
            k = min(k, t.size - 1)
            self.sim.reset(log["q_true"][k], log["v_true"][k])
            frames.append((float(t[k]), self.sim.render(self.config.video.width, self.config.video.height)))
        return frames

    def close(self) -> None:
        self.sim.close()


def run_scenario(
    scenario: Scenario,
    config: ScenarioConfig,
    out_dir: str | Path | None = None,
    video: bool = False,
    progress: bool = False,
) -> RunResult:
    """Run ``scenario`` with ``config``; write its metrics, log, plots (and video) in ``out_dir``."""
    out = Path(out_dir) if out_dir is not None else None
    if out is not None:
        _prepare_output_dir(out)
    loop = ClosedLoop(config)
    writer = None
    outputs: list[Path] = []
    try:
        if video and out is not None:
            from rollwalk.video import VideoWriter

            writer = VideoWriter(out / "video.mp4", fps=config.video.fps)
        if progress:
            sys.stderr.write(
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
        log.save(out / "log.npz")
        (out / "metrics.json").write_text(json.dumps(json_ready(metrics), indent=2, default=_json_default))
        (out / "config.json").write_text(json.dumps(to_dict(config), indent=2))
        outputs += [out / "log.npz", out / "metrics.json", out / "config.json"]
        from rollwalk.plots import plot_all

        if log.size >= 2:
            outputs += plot_all(log, out / "plots", title=f"{scenario.name} [{config.sim}]")
        if snapshots:
            from rollwalk.video import snapshot_strip

            outputs.append(
                snapshot_strip(
                    [f for _, f in snapshots],
                    out / "plots" / "snapshots.png",
                    [f"t = {t:.2f} s" for t, _ in snapshots],
                )
            )
    if loop.interrupted:
        raise KeyboardInterrupt  # after saving: the CLI exits with 130, the results are on disk
    return RunResult(metrics=metrics, log=log, out_dir=out, outputs=outputs)


OUTPUT_FILES = ("metrics.json", "log.npz", "config.json", "video.mp4")


def _prepare_output_dir(out: Path) -> None:
    """Create ``out`` and remove a previous run's outputs from it (so nothing stale is left
    next to the new results); raises ConfigError when it cannot be written."""
    try:
        out.mkdir(parents=True, exist_ok=True)
        for name in OUTPUT_FILES:
            (out / name).unlink(missing_ok=True)
        for png in (out / "plots").glob("*.png"):
            png.unlink()
        probe = out / ".rollwalk-write-test"
        probe.write_text("")
        probe.unlink()
    except OSError as exc:
        raise ConfigError(f"cannot write the outputs to {out}: {exc.strerror or exc}") from None


def finalize_metrics(
    scenario: Scenario, config: ScenarioConfig, log: TickLog, loop: ClosedLoop
) -> dict[str, Any]:
    """The metrics.json content: generic figures, the scenario's verdict and run facts."""
    steady = config.command.start_s + config.criteria.steady_after_s
    m: dict[str, Any] = {
        "scenario": scenario.name,
        "sim": config.sim,
        "seed": config.seed,
        "error": loop.error or None,
        "interrupted": loop.interrupted,
    }
    if log.size < 2:  # stopped at once: no figures, a failed verdict that says why
        reason = loop.error or loop.fall_reason or "the run stopped before its second tick"
        m.update(
            success=False,
            fell=bool(loop.fall_reason),
            fall_reason=loop.fall_reason,
            duration_s=0.0,
            failure_reasons=[f"no result: {reason}"],
            wall_time_s=getattr(loop, "wall_time_s", 0.0),
        )
        return m
    m.update(compute_metrics(log, steady_start_s=steady, command_start_s=config.command.start_s))
    fell = bool(loop.fall_reason)
    com = log["com_position_true"]
    m.update(
        fell=fell,
        fall_reason=loop.fall_reason,
        fall_time_s=loop.fall_time_s if fell else None,
        completed_duration=log.size == log.capacity,
        requested_duration_s=config.duration_s,
        com_drift=float(np.linalg.norm(com[:, :2] - com[0, :2], axis=1).max()),
        wall_time_s=loop.wall_time_s,
        real_time_factor=float(m["duration_s"] / max(loop.wall_time_s, 1e-9)),
        used_ground_truth=config.use_ground_truth,
    )
    m.update(scenario_figures(config, log))
    reasons = scenario.judge(m, config)
    m["success"] = not reasons
    m["failure_reasons"] = reasons
    return m


def scenario_figures(config: ScenarioConfig, log: TickLog) -> dict[str, Any]:
    """Figures the locomotion scenarios are judged on, from the log."""
    t = log["time"].ravel()
    dt = config.timing.control_dt
    speed = log["com_velocity_true"][:, 0]
    phase = log["phase"].ravel().astype(int)
    on_ground = log["wheel_ground_contact"] > 0.5
    # the speed kept from the moment v* is first reached (within 0.05 m/s) to the end
    reached = (
        np.flatnonzero(speed >= config.command.speed - 0.05) if config.command.speed > 0 else np.zeros(0, int)
    )
    min_after = float(speed[reached[0] :].min()) if reached.size else None
    # single support: the stance wheel must stay on the ground (a few referee ticks of grace)
    stance = np.where(phase == PHASE_CODES["LS"], 0, np.where(phase == PHASE_CODES["RS"], 1, -1))
    ss = stance >= 0
    lifted = np.zeros_like(ss)
    lifted[ss] = ~on_ground[ss, stance[ss]]
    grace = max(1, int(round(0.02 / dt)))
    stance_lifted = bool(np.convolve(lifted.astype(float), np.ones(grace), "valid").max(initial=0) >= grace)
    slip = log["wheel_slip"]
    stance_slip = slip[on_ground & np.isfinite(slip)]
    wheel_rotation = np.abs(np.cumsum(log["wheel_speed"], axis=0) * dt)
    trench_drops = 0
    if config.trench.enabled:
        wheels = log["wheel_centre_true"]
        tr = config.trench
        over = (wheels[..., 0] > tr.distance) & (wheels[..., 0] < tr.distance + tr.width)
        low = wheels[..., 2] < config.planner.wheel_radius - 0.02
        from rollwalk.metrics import count_events

        trench_drops = count_events(np.any(over & low, axis=1))
    return {
        "final_x": float(log["com_position_true"][-1, 0]),
        "min_speed_after_reaching": min_after,
        "stance_wheel_lifted": stance_lifted,
        "max_stance_slip": float(stance_slip.max()) if stance_slip.size else 0.0,
        "mean_stance_slip": float(stance_slip.mean()) if stance_slip.size else 0.0,
        "max_nonholonomic_residual": float(np.nanmax(log["nonholonomic_residual"], initial=0.0)),
        "max_qp_torque_ratio": float(np.nanmax(log["qp_torque_ratio"], initial=0.0)),
        "max_wheel_rotation_rad": float(wheel_rotation.max()) if wheel_rotation.size else 0.0,
        "trench_drops": trench_drops,
        "hybrid_time_s": float(np.count_nonzero(log["mode"].ravel() == MODE_CODES["HYBRID"]) * dt),
        "time_s_first_step": float(t[np.argmax(ss)]) if ss.any() else None,
    }


def json_ready(value: Any) -> Any:
    """``value`` with NaN/inf floats as None and numpy scalars/arrays as Python (strict JSON)."""
    if isinstance(value, dict):
        return {k: json_ready(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_ready(v) for v in value]
    if isinstance(value, np.ndarray):
        return json_ready(value.tolist())
    if isinstance(value, (np.floating, np.integer, np.bool_)):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _json_default(value: Any) -> Any:
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    return str(value)
