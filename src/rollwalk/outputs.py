"""The outputs of a run: the run directory, the metrics (generic figures, the scenario's own
figures and its verdict), metrics.json / config.json / log.npz, plots and the snapshot strip."""

from __future__ import annotations

import json
import logging
import math
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from rollwalk.config import to_dict
from rollwalk.errors import ConfigError
from rollwalk.log import TickLog
from rollwalk.metrics import MODE_CODES, PHASE_CODES, compute_metrics
from rollwalk.scenarios.base import Scenario
from rollwalk.scenarios.scenario import ScenarioConfig


class FinishedRun(Protocol):
    """What the metrics read of a finished closed loop (``rollwalk.loop.ClosedLoop`` is one;
    the outputs sit below the loop and do not import it)."""

    error: str
    interrupted: bool
    fall_reason: str
    fall_time_s: float
    wall_time_s: float


LOGGER = logging.getLogger("rollwalk.outputs")

OUTPUT_FILES = ("metrics.json", "log.npz", "config.json", "video.mp4")


def prepare_output_dir(out: Path) -> None:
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
    scenario: Scenario, config: ScenarioConfig, log: TickLog, loop: FinishedRun
) -> dict[str, Any]:
    """The metrics.json content: generic figures, the scenario's figures and verdict, run facts.
    ``config`` is the configuration the run used (``loop.config``)."""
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
    disturbances = getattr(loop, "disturbances", None)  # rollwalk.sim.disturbances: what was applied
    if disturbances is not None:
        m["disturbances"] = disturbances.summary()
    capture = getattr(loop, "capture_step", None)  # rollwalk.planning.capture_step: recoveries by stepping
    if capture is not None:
        m["capture_step_recoveries"] = capture.triggers
        m["capture_step_steps"] = capture.steps
        m["capture_step_times_s"] = capture.times_s
    m.update(locomotion_figures(config, log))
    m.update(scenario.figures(config, log))
    report = getattr(getattr(loop, "supervisor", None), "report", None)
    if callable(report):  # what the supervisor decided (e.g. why it braked before an obstacle)
        m.update(report())
    reasons = scenario.judge(m, config)
    m["success"] = not reasons
    m["failure_reasons"] = reasons
    return m


def locomotion_figures(config: ScenarioConfig, log: TickLog) -> dict[str, Any]:
    """Figures of every locomotion run, from the log (the scenarios' own: ``Scenario.figures``)."""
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
    # single support: the stance wheel, once it is on the ground, must stay there (a few referee
    # ticks of grace); until then it is landing (the step before ended with it still in the air)
    stance = np.where(phase == PHASE_CODES["LS"], 0, np.where(phase == PHASE_CODES["RS"], 1, -1))
    ss = stance >= 0
    lifted = np.zeros_like(ss)
    lifted[ss] = ~on_ground[ss, stance[ss]]
    landing_s = 0.0
    starts = np.flatnonzero(np.diff(np.concatenate(([-2], stance))) != 0)
    ends = np.append(starts[1:], stance.size)
    for k0, k1 in zip(starts, ends, strict=True):
        if stance[k0] < 0:
            continue
        down = np.flatnonzero(~lifted[k0:k1])
        if not down.size:  # never on the ground in its single support: lifted throughout
            landing_s = max(landing_s, (k1 - k0) * dt)
            continue
        lifted[k0 : k0 + down[0]] = False
        landing_s = max(landing_s, down[0] * dt)
    grace = max(1, int(round(0.02 / dt)))
    stance_lifted = bool(np.convolve(lifted.astype(float), np.ones(grace), "valid").max(initial=0) >= grace)
    slip = log["wheel_slip"]
    stance_slip = slip[on_ground & np.isfinite(slip)]
    wheel_rotation = np.abs(np.cumsum(log["wheel_speed"], axis=0) * dt)
    return {
        "final_x": float(log["com_position_true"][-1, 0]),
        "min_speed_after_reaching": min_after,
        "stance_wheel_lifted": stance_lifted,
        "max_stance_landing_s": landing_s,  # [s] longest wait, at a step's start, for its stance wheel
        "max_stance_slip": float(stance_slip.max()) if stance_slip.size else 0.0,
        "mean_stance_slip": float(stance_slip.mean()) if stance_slip.size else 0.0,
        "max_nonholonomic_residual": float(np.nanmax(log["nonholonomic_residual"], initial=0.0)),
        "max_qp_torque_ratio": float(np.nanmax(log["qp_torque_ratio"], initial=0.0)),
        "max_wheel_rotation_rad": float(wheel_rotation.max()) if wheel_rotation.size else 0.0,
        "hybrid_time_s": float(np.count_nonzero(log["mode"].ravel() == MODE_CODES["HYBRID"]) * dt),
        "time_s_first_step": float(t[np.argmax(ss)]) if ss.any() else None,
    }


def write_outputs(
    out: Path,
    scenario: Scenario,
    config: ScenarioConfig,
    log: TickLog,
    metrics: dict[str, Any],
    snapshots: list[tuple[float, np.ndarray]],
) -> list[Path]:
    """log.npz, metrics.json, config.json, the plots and the snapshot strip in ``out``."""
    log.save(out / "log.npz")
    (out / "metrics.json").write_text(json.dumps(json_ready(metrics), indent=2, default=_json_default))
    (out / "config.json").write_text(json.dumps(to_dict(config), indent=2))
    outputs = [out / "log.npz", out / "metrics.json", out / "config.json"]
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
    return outputs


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
