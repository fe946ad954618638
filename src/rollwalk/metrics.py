"""Metrics computed from a run's log (docs/scenarios.md). Nothing here reads the simulator."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from rollwalk.log import TickLog

PHASE_CODES = {"DS": 0, "LS": 1, "RS": 2}
MODE_CODES = {"ROLL": 0, "WALK": 1, "HYBRID": 2}


def percentiles(values: np.ndarray) -> dict[str, float]:
    """``{"median", "p99"}`` of finite values (NaN when there are none)."""
    values = np.asarray(values, dtype=float)
    values = values[np.isfinite(values)]
    if values.size == 0:
        return {"median": math.nan, "p99": math.nan}
    return {"median": float(np.median(values)), "p99": float(np.percentile(values, 99))}


def tilt_from_rpy(rpy: np.ndarray) -> np.ndarray:
    """Angle [rad] between the base z axis and the world vertical, from roll-pitch-yaw rows."""
    roll, pitch = rpy[:, 0], rpy[:, 1]
    return np.arccos(np.clip(np.cos(roll) * np.cos(pitch), -1.0, 1.0))


def commanded_heading(log: TickLog) -> np.ndarray | None:
    """(n,) [rad] ψ* = ∫ ω* dt from the start (the planner's reference heading, which starts at
    the initial yaw, 0 in every scenario), or None when the command never turns."""
    rate = commanded_yaw_rate(log)
    if not np.any(rate):
        return None
    t = log["time"].ravel()
    return np.cumsum(rate * np.diff(t, prepend=t[0]))


def to_heading_frame(log: TickLog, xy: np.ndarray) -> np.ndarray:
    """(n, 2) world (x, y) vectors of each tick in the commanded heading frame (forward,
    lateral): the frame the command [v_x*, v_y*] is given in; unchanged when it never turns."""
    heading = commanded_heading(log)
    if heading is None:
        return xy[:, :2]
    c, s = np.cos(heading), np.sin(heading)
    return np.stack((c * xy[:, 0] + s * xy[:, 1], -s * xy[:, 0] + c * xy[:, 1]), axis=1)


def heading_frame_velocity(log: TickLog, channel: str = "com_velocity_true") -> np.ndarray:
    """(n, 2) [m/s] a velocity channel's (forward, lateral) components in the commanded
    heading frame (:func:`to_heading_frame`)."""
    return to_heading_frame(log, log[channel])


def heading_frame_mean_velocity(log: TickLog, window: np.ndarray) -> tuple[float, float]:
    """``(forward, lateral)`` [m/s]: the true CoM's mean velocity over the ticks in ``window``
    (a boolean mask, ≥ 2 ticks), its displacement over the window divided by the time, in the
    commanded heading frame (:func:`to_heading_frame`): with a turning command the displacement
    is summed tick by tick in the frame of each tick."""
    t = log["time"].ravel()[window]
    span = float(t[-1] - t[0])
    p = log["com_position_true"][window, :2]
    heading = commanded_heading(log)
    if heading is None:
        forward, lateral = (float(v) for v in p[-1] - p[0])
    else:
        dp, h = np.diff(p, axis=0), heading[window][:-1]
        forward = float(np.sum(np.cos(h) * dp[:, 0] + np.sin(h) * dp[:, 1]))
        lateral = float(np.sum(-np.sin(h) * dp[:, 0] + np.cos(h) * dp[:, 1]))
    return forward / span, lateral / span


def yaw_rate(log: TickLog) -> np.ndarray:
    """(n,) [rad/s] the base's true yaw rate (derivative of the unwrapped yaw)."""
    t = log["time"].ravel()
    if t.size < 2:
        return np.zeros(t.size)
    return np.gradient(np.unwrap(log["base_rpy_true"][:, 2]), t)


def commanded_yaw_rate(log: TickLog) -> np.ndarray:
    """(n,) [rad/s] ω*, the command's third column (zeros for a log from before steering)."""
    command = log["command"]
    return command[:, 2] if command.shape[1] > 2 else np.zeros(command.shape[0])


def heading_error(log: TickLog) -> np.ndarray:
    """(n,) [rad] the base's true yaw minus the commanded heading ψ* (the yaw itself when the
    command never turns)."""
    yaw = np.unwrap(log["base_rpy_true"][:, 2])
    heading = commanded_heading(log)
    return yaw if heading is None else yaw - heading


def rise_time(
    time: np.ndarray, speed: np.ndarray, target: float, start_s: float, fraction: float = 0.9
) -> float:
    """Time [s] from ``start_s`` until ``speed`` first reaches ``fraction * target`` (NaN if never)."""
    if target == 0:
        return 0.0
    mask = (time >= start_s) & (np.sign(target) * speed >= fraction * abs(target))
    if not np.any(mask):
        return math.nan
    return float(time[np.argmax(mask)] - start_s)


def count_steps(phase: np.ndarray) -> int:
    """Number of completed single-support (LS or RS) phases."""
    phase = np.asarray(phase).astype(int).ravel()
    if phase.size < 2:
        return 0
    changes = np.flatnonzero(np.diff(phase) != 0)
    return int(sum(1 for k in changes if phase[k] in (PHASE_CODES["LS"], PHASE_CODES["RS"])))


def count_events(flags: np.ndarray) -> int:
    """Number of separate episodes (rising edges) in a boolean channel."""
    flags = np.asarray(flags).ravel() > 0.5
    if flags.size == 0:
        return 0
    return int(flags[0]) + int(np.count_nonzero(flags[1:] & ~flags[:-1]))


def compute_metrics(log: TickLog, *, steady_start_s: float, command_start_s: float) -> dict[str, Any]:
    """Generic metrics of a run. ``steady_start_s`` opens the window for steady-state speed figures."""
    t = log["time"].ravel()
    n = t.size
    if n == 0:
        raise ValueError("empty log")
    v_true = log["com_velocity_true"]
    v_cmd = log["command"][:, 0]
    target = float(v_cmd[-1])
    steady = t >= steady_start_s
    if not np.any(steady):
        steady = np.ones(n, dtype=bool)
    speed = heading_frame_velocity(log)[:, 0]  # forward, in the heading frame
    com = log["com_position_true"]
    base_height = log["base_position_true"][:, 2]
    # Ground under the robot may not be at z = 0 (terrain): base height is above the wheels' ground.
    ground = log["ground_height"].ravel() if "ground_height" in log else np.zeros(n)
    tilt = tilt_from_rpy(log["base_rpy_true"])
    rate = yaw_rate(log)
    est_v_err = log["com_velocity_est"] - v_true
    est_p_err = log["com_position_est"] - com
    base_v_err = log["base_velocity_est"] - log["base_velocity_true"]
    return {
        "duration_s": float(t[-1] - t[0] + (t[1] - t[0] if n > 1 else 0.0)),
        "mean_speed": float(np.mean(speed[steady])),
        "speed_error": float(np.mean(np.abs(speed[steady] - v_cmd[steady]))),
        "commanded_speed": target,
        "rise_time_s": rise_time(t, speed, target, command_start_s),
        "max_tilt_rad": float(np.max(tilt)),
        "min_base_height": float(np.min(base_height - ground)),
        "distance_x": float(com[-1, 0] - com[0, 0]),
        "lateral_shift": float(com[-1, 1] - com[0, 1]),
        "final_yaw_rad": float(log["base_rpy_true"][-1, 2]),
        "mean_yaw_rate": float(np.mean(rate[steady])),
        "yaw_rate_error": float(np.sqrt(np.mean((rate[steady] - commanded_yaw_rate(log)[steady]) ** 2))),
        "max_abs_yaw_rad": float(np.max(np.abs(log["base_rpy_true"][:, 2]))),
        "max_heading_error_rad": float(np.max(np.abs(heading_error(log)))),
        "steps": count_steps(log["phase"]),
        "non_wheel_contacts": count_events(log["non_wheel_contact"]),
        "obstacle_contacts": count_events(log["obstacle_contact"]),
        "qp_failures": int(np.nansum(log["qp_failure"])),
        "max_torque_ratio": float(np.max(np.abs(log["tau"]) / np.asarray(log.meta["effort_limit"]))),
        "estimator_com_velocity_rmse": float(np.sqrt(np.mean(np.sum(est_v_err**2, axis=1)))),
        "estimator_com_position_rmse": float(np.sqrt(np.mean(np.sum(est_p_err**2, axis=1)))),
        "estimator_base_velocity_rmse": float(np.sqrt(np.mean(np.sum(base_v_err**2, axis=1)))),
        "wbc_tick_us": percentiles(log["wbc_us"]),
        "planner_us": percentiles(log["planner_us"]),
        "estimator_us": percentiles(log["estimator_us"]),
        "sim_step_us": percentiles(log["sim_us"]),
    }
