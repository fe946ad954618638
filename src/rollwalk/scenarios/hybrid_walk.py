"""``hybrid-walk``: continuous hybrid locomotion, the LS/RS sequence of Fig. 3 while rolling.

The robot rolls up to v* = ``command.speed``; once the rolling has settled the gait switches to
hybrid stepping (one DS weight shift, then LS, RS, LS, … with no DS between steps): the stance
wheel rolls forward (Cart-LIPM in x) while the footstep MPC (eq. 12) places each step to track
the lateral command ``command.lateral_speed`` (0: stepping in place while rolling), and the swing
wheel flies its centre trajectory. It runs for as long as asked.

What makes single support hold for this leg-heavy robot (each measured, docs/architecture.md,
"Continuous hybrid stepping"):

* ``planner.stepping_model = "alip"``: the footstep MPC starts from the angular momentum about
  the stance contact instead of the CoM velocity (the swing leg's centroidal momentum otherwise
  makes every end-of-step prediction wrong);
* a CoM weight of 3 in single support (10 elsewhere): with the ALIP state the footholds balance
  the robot laterally, and the CoM task gives way to the whole-body momentum instead of forcing
  the LIPM acceleration on the base;
* steps of 0.2 s (the step-to-step amplification of a foothold error grows as e^{ω T_s}, and
  the sway and stride of the periodic gait with T_s: :func:`parts.hybrid_gait`);
* in single support the base's roll and pitch loose (weight 0.3) and its heading held apart
  (``base_yaw``, 3): with the base held at 1 on all axes the swing wheel landed 0.05 m (mean,
  up to 0.17 m) off its x reference in PyBullet, the stance wheel then drove a yaw moment and
  the robot yawed 0.9 rad and fell after 23 steps; loose on all axes it yawed 0.5 rad (29
  steps); with the heading held apart it kept |yaw| ≤ 0.01 rad for 32 steps (seed 0). In
  MuJoCo (whose tyres resist pivoting) the loose roll lets the base roll ±0.15 rad and it
  fell after 18 steps (seed 0), where the old weights pass: docs/architecture.md;
* ``estimator.touchdown_settle_s = 0.05``: without it the scheduled touchdowns ratchet the base
  height estimate up by ≈ 1 cm a step.
"""

from __future__ import annotations

from dataclasses import replace
from typing import TYPE_CHECKING

import numpy as np

from rollwalk.metrics import heading_frame_mean_velocity, to_heading_frame
from rollwalk.planning.gait import GaitEvent, GaitStateMachine
from rollwalk.references import ContactPhase
from rollwalk.robot.spec import load_spec
from rollwalk.robot.state import RobotState
from rollwalk.scenarios import parts
from rollwalk.scenarios.base import Metrics, Scenario
from rollwalk.scenarios.scenario import ScenarioConfig

if TYPE_CHECKING:
    from rollwalk.log import TickLog

SETTLE_S = 0.5  # [s] rolling at v* before the stepping starts
TRANSIENT_S = 1.0  # [s] after the stepping starts, the judged window opens


def stepping_start_s(config: ScenarioConfig) -> float:
    """[s] when the gait switches to hybrid stepping: the command at v*, then ``SETTLE_S``."""
    return parts.command_time_at_speed(config) + SETTLE_S


def start_hybrid_gait(gait: GaitStateMachine, t: float, lateral_speed: float) -> None:
    """Request the hybrid gait at ``t``; the first swing is the wheel on the side the lateral
    command [m/s] goes to (a first step inward narrowed the stance until the legs crossed: the
    barrier shifting left at 0.29 m/s, both simulators)."""
    if lateral_speed != 0.0:
        gait.first_stance = ContactPhase.RS if lateral_speed > 0.0 else ContactPhase.LS
    gait.process_event(GaitEvent.HYBRID, t)


class HybridWalkCommand(parts.StepCommand):
    """The forward command (step or ramp, :class:`parts.StepCommand`); at
    :func:`stepping_start_s` the hybrid gait request and, from then on, the lateral command.
    No lateral position hold (``walking`` has one): one that pulled the CoM onto the commanded
    path with k = 0.5 1/s made the stepping fall in MuJoCo on 3 of 3 seeds (after 27–30 steps)
    that passed or drifted without it; the stepping does not yet take lateral commands
    (docs/architecture.md, "Continuous hybrid stepping")."""

    def __init__(self, config: ScenarioConfig) -> None:
        super().__init__(config)
        self._start_s = stepping_start_s(config)
        self._stepping = False
        self._command = np.zeros(3)

    def command(self, t: float, state: RobotState, gait: GaitStateMachine) -> np.ndarray:
        out = self._command
        out[:] = super().command(t, state, gait)
        if t < self._start_s:
            out[1] = 0.0
            return out
        if not self._stepping:
            start_hybrid_gait(gait, t, out[1])
            self._stepping = True
        return out


class HybridWalk(Scenario):
    """Judged from ``TRANSIENT_S`` after the stepping starts: no fall, at least
    ``criteria.min_steps`` (16) steps, the mean forward speed within
    ``criteria.speed_error_fraction`` (10 %) of v*, the mean lateral velocity within
    max(``criteria.max_lateral_speed_error`` (0.05 m/s), ``criteria.lateral_speed_error_fraction``
    (25 %) of |v_y*|) of v_y*, the yaw within ``criteria.max_abs_yaw_rad`` (0.15 rad) of the
    heading, and the wheel centres never closer sideways than one
    tyre width (the robot's ``wheel_width``: the tyres touch, the legs cross)."""

    name = "hybrid-walk"
    modes = ("roll", "step")
    summary = "roll at 1 m/s while stepping LS/RS continuously (Fig. 3), footsteps from v_y*"
    duration_s = 10.0

    def configure(self, c: ScenarioConfig) -> None:
        c.command.speed = 1.0
        c.command.lateral_speed = 0.0
        c.command.start_s = 0.5
        c.command.ramp_acceleration = 2.0
        parts.hybrid_gait(c)
        # the footstep MPC over-tracks v_y* ≈ 1.45×: integral action on the command's scale
        # (StrideScale; not in the barrier's shift, whose command changes faster than the
        # scale learns: with it MuJoCo fell 0.8 s after every shift, wall at 4/5 m either side)
        # and in single support the Cart-LIPM ran 7–12 % fast at 0.5 m/s with a lateral command
        # (MuJoCo, seeds 0–1): the same on the forward command (StrideScale)
        c.planner = replace(c.planner, hybrid_lateral_integral_gain=0.3, hybrid_forward_integral_gain=0.3)
        c.criteria.min_steps = 16
        c.criteria.max_lateral_speed_error = 0.05
        c.criteria.max_abs_yaw_rad = 0.15

    def required_duration(self, config: ScenarioConfig) -> tuple[float, str]:
        start = stepping_start_s(config) + config.planner.weight_shift_duration
        n = config.criteria.min_steps
        need = max(start + n * config.planner.step_duration, stepping_start_s(config) + TRANSIENT_S + 1.0)
        return need, f"the stepping starts at {stepping_start_s(config):.2f} s, then {n} steps"

    def supervisor(self, config: ScenarioConfig) -> parts.Supervisor:
        return HybridWalkCommand(config)

    def figures(self, config: ScenarioConfig, log: TickLog) -> Metrics:
        t = log["time"].ravel()
        window = t >= stepping_start_s(config) + TRANSIENT_S
        if np.count_nonzero(window) < 2:
            return {"hybrid_window_s": 0.0}
        tw = t[window]
        span = float(tw[-1] - tw[0])
        # in the commanded heading frame, as the command is (the world when it never turns)
        forward, lateral = heading_frame_mean_velocity(log, window)
        wheels = log["wheel_centre_true"]
        across = to_heading_frame(log, wheels[:, 0, :2] - wheels[:, 1, :2])[window]  # left − right [m]
        stepping = log["phase"].ravel()[window] != 0
        gap = across[stepping, 1]
        return {
            "hybrid_window_s": span,
            "hybrid_mean_forward_speed": forward,
            "hybrid_mean_lateral_speed": lateral,
            "hybrid_min_wheel_gap_y": float(gap.min()) if gap.size else float("nan"),
        }

    def judge(self, metrics: Metrics, config: ScenarioConfig) -> list[str]:
        m, c = metrics, config.criteria
        reasons = super().judge(m, config)
        if m.get("hybrid_window_s", 0.0) <= 0.0:
            return reasons + ["the run ended before the judged stepping window opened"]
        if m["steps"] < c.min_steps:
            reasons.append(f"{m['steps']} steps < {c.min_steps}")
        v, vy = config.command.speed, config.command.lateral_speed
        tol_x = c.speed_error_fraction * abs(v)
        if not abs(m["hybrid_mean_forward_speed"] - v) <= tol_x:
            reasons.append(
                f"mean forward speed {m['hybrid_mean_forward_speed']:.3f} m/s, not within "
                f"{tol_x:.3f} of {v:g} m/s"
            )
        tol_y = max(c.max_lateral_speed_error, c.lateral_speed_error_fraction * abs(vy))
        if not abs(m["hybrid_mean_lateral_speed"] - vy) <= tol_y:
            reasons.append(
                f"mean lateral speed {m['hybrid_mean_lateral_speed']:.3f} m/s, not within "
                f"{tol_y:.3f} of {vy:g} m/s"
            )
        if not m["max_heading_error_rad"] <= c.max_abs_yaw_rad:  # |yaw − ψ*|; ψ* = 0 without ω*
            error = m["max_heading_error_rad"]
            reasons.append(f"yawed {error:.2f} rad off the heading > {c.max_abs_yaw_rad} rad")
        tyre = load_spec(config.robot).wheel_width
        if not m["hybrid_min_wheel_gap_y"] >= tyre:
            reasons.append(
                f"the wheel centres came {m['hybrid_min_wheel_gap_y']:.3f} m apart sideways "
                f"(< the tyre width {tyre:g} m: the legs crossed)"
            )
        return reasons
