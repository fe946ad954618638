"""Disturbances of a run (issue 14): pushes and actuation delay, applied to the simulator only.

* ``push.*`` (one push from ``--set``) and ``[[pushes]]`` (a TOML list): at ``time_s`` the
  simulator pushes ``body`` (the base by default) with the constant world force
  ``F = m Δv / T`` for ``T = duration_s``, ``m`` the *simulated* robot's total mass (model
  mismatch included), so the impulse ``m Δv`` changes the CoM velocity by ``Δv``.
* ``timing.actuation_delay_s``: the torques the WBC computes reach the motors that much
  later, through a FIFO of whole control ticks (a delay that is not a multiple of
  ``timing.control_dt`` is rounded, with a logged note).
* Model error (``mismatch.*``) is :mod:`rollwalk.sim.mismatch`; sensor noise scale is
  ``noise.scale`` (:class:`rollwalk.sim.backend.SensorNoise`).

The controller is told none of it. :class:`Disturbances` is built once per run by the closed
loop and called once per control tick (:meth:`Disturbances.tick`).
"""

from __future__ import annotations

import logging
import math
from collections import deque
from dataclasses import dataclass
from typing import Any

import numpy as np

LOGGER = logging.getLogger("rollwalk.sim.disturbances")

MAX_PUSH_DELTA_V = 5.0  # [m/s] per axis
MAX_PUSH_DURATION = 2.0  # [s]
MAX_ACTUATION_DELAY = 0.1  # [s]


@dataclass
class PushConfig:
    """One push (``push.*``, or an entry of ``[[pushes]]``)."""

    time_s: float | None = None  # [s] start; None: no push
    delta_v: tuple[float, float, float] = (0.0, 0.0, 0.0)  # [m/s] world CoM velocity change
    duration_s: float = 0.1  # [s] the force is constant over it
    body: str = ""  # URDF link pushed at its origin; "": the base


@dataclass
class ScheduledPush:
    start_s: float  # [s]
    end_s: float  # [s]
    body: str
    force_world: np.ndarray  # (3,) [N]
    config: PushConfig


def configured_pushes(push: PushConfig, pushes: list[PushConfig]) -> list[PushConfig]:
    """``push`` (when its time is set) and the ``pushes`` list, by start time."""
    all_pushes = ([push] if push.time_s is not None else []) + [p for p in pushes if p.time_s is not None]
    return sorted(all_pushes, key=lambda p: p.time_s)


class Disturbances:
    """The run's pushes and actuation delay (module doc). ``tick(t, tau)`` returns the torques
    to send to the simulator now and the external force [N] (3,) applied during this tick."""

    def __init__(self, config: Any, sim: Any, robot: Any, simulated_mass: float | None = None) -> None:
        if simulated_mass is None:  # the simulated robot's, model error included
            from rollwalk.sim.mismatch import simulated_mass as mass_of

            simulated_mass = mass_of(robot, config.mismatch)
        timing = config.timing
        self.sim = sim
        self.control_dt = timing.control_dt
        self.physics_dt = timing.physics_dt
        self.simulated_mass = float(simulated_mass)  # [kg]
        self.pushes: list[ScheduledPush] = []
        for p in configured_pushes(config.push, config.pushes):
            steps = max(1, int(round(p.duration_s / self.physics_dt)))
            applied = steps * self.physics_dt  # the backends push for whole physics steps
            force = self.simulated_mass * np.asarray(p.delta_v, float) / applied
            body = p.body or robot.base_frame_name
            self.pushes.append(ScheduledPush(float(p.time_s), float(p.time_s) + applied, body, force, p))
        self._next = 0
        self._active: ScheduledPush | None = None
        self.delay_ticks = actuation_delay_ticks(timing.actuation_delay_s, self.control_dt)
        self._fifo: deque[np.ndarray] = deque(np.zeros(robot.num_actuated) for _ in range(self.delay_ticks))
        self._no_force = np.zeros(3)
        mismatch = config.mismatch
        self._settings = {  # for metrics.json, beside what was applied
            "mass_scale": mismatch.mass_scale,
            "body_mass_scale": dict(mismatch.body_mass_scale),
            "com_offset": list(mismatch.com_offset),
            "noise_scale": config.noise.scale,
        }

    def push_now(self, time_s: float, body: str, force_world: np.ndarray, duration_s: float) -> None:
        """A push not in the config (``rollwalk.Session.push``, teleop): ``force_world`` (3,) [N]
        on ``body`` from ``time_s`` for ``duration_s`` [s] (whole physics steps), logged as the
        configured ones are."""
        steps = max(1, int(round(duration_s / self.physics_dt)))
        applied = steps * self.physics_dt
        force = np.array(force_world, dtype=float)
        self.sim.apply_external_force(body, force, applied)
        delta_v = tuple(float(f) for f in force * applied / self.simulated_mass)
        config = PushConfig(time_s=float(time_s), delta_v=delta_v, duration_s=applied, body=body)
        self._active = ScheduledPush(float(time_s), float(time_s) + applied, body, force, config)
        LOGGER.info(
            "push at t = %.3f s: %s N on %s for %.3f s", time_s, np.round(force, 2).tolist(), body, applied
        )

    def reset(self) -> None:
        self._next = 0
        self._active = None
        for tau in self._fifo:
            tau[:] = 0.0

    def tick(self, time_s: float, tau: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Start the pushes due at ``time_s`` (the tick's start); the delayed torques."""
        half = 0.5 * self.control_dt
        while self._next < len(self.pushes) and self.pushes[self._next].start_s <= time_s + half:
            push = self.pushes[self._next]
            self._next += 1
            self.sim.apply_external_force(push.body, push.force_world, push.end_s - push.start_s)
            self._active = push
            LOGGER.info(
                "push at t = %.3f s: %s N on %s for %.3f s (Δv %s m/s)",
                time_s,
                np.round(push.force_world, 2).tolist(),
                push.body,
                push.end_s - push.start_s,
                list(push.config.delta_v),
            )
        force = self._no_force
        active = self._active
        if active is not None:
            if time_s < active.end_s - half:
                force = active.force_world
            else:
                self._active = None
        if self.delay_ticks:
            self._fifo.append(np.array(tau, dtype=float))
            tau = self._fifo.popleft()
        return tau, force

    def summary(self) -> dict[str, Any]:
        """The applied disturbances, for metrics.json."""
        return {
            **self._settings,
            "simulated_mass_kg": self.simulated_mass,
            "actuation_delay_ticks": self.delay_ticks,
            "actuation_delay_s": self.delay_ticks * self.control_dt,
            "pushes": [
                {
                    "time_s": p.start_s,
                    "duration_s": p.end_s - p.start_s,
                    "body": p.body,
                    "delta_v": list(p.config.delta_v),
                    "force_world_N": p.force_world.tolist(),
                    "impulse_Ns": (p.force_world * (p.end_s - p.start_s)).tolist(),
                }
                for p in self.pushes
            ],
        }


def actuation_delay_ticks(delay_s: float, control_dt: float, key: str = "timing.actuation_delay_s") -> int:
    """``delay_s`` (the config value ``key``) in whole control ticks (rounded; a note is logged
    when it was not whole)."""
    ratio = delay_s / control_dt
    ticks = int(round(ratio))
    if abs(ratio - ticks) > 1e-6:
        LOGGER.warning(
            "%s=%g is not a multiple of timing.control_dt=%g: rounded to %d tick(s) = %g s",
            key,
            delay_s,
            control_dt,
            ticks,
            ticks * control_dt,
        )
    return ticks


def validate(config: Any, link_names: list[str]) -> None:
    """Range checks of ``push``, ``pushes``, ``mismatch``, ``timing.actuation_delay_s``,
    ``timing.delay_compensation_s`` and
    ``noise.scale``: one ConfigError naming the key (called by ``ScenarioConfig.validate``)."""
    from rollwalk.errors import ConfigError
    from rollwalk.sim.mismatch import MAX_COM_OFFSET, MAX_MASS_SCALE

    def need(ok: bool, key: str, value: object, allowed: str) -> None:
        if not ok:
            raise ConfigError(f"{key}={value!r} is out of range; allowed: {allowed}")

    def finite(key: str, values: Any) -> None:
        for x in values if isinstance(values, (list, tuple)) else (values,):
            if isinstance(x, float) and not math.isfinite(x):
                raise ConfigError(f"{key}={values!r}: expected a finite number")

    entries = [("push", config.push)] + [(f"pushes[{i}]", p) for i, p in enumerate(config.pushes)]
    for key, p in entries:
        finite(f"{key}.delta_v", p.delta_v)
        finite(f"{key}.duration_s", p.duration_s)
        if p.time_s is not None:
            finite(f"{key}.time_s", p.time_s)
            need(0.0 <= p.time_s <= 3600.0, f"{key}.time_s", p.time_s, "0 … 3600 s (or none: no push)")
        need(
            all(abs(v) <= MAX_PUSH_DELTA_V for v in p.delta_v),
            f"{key}.delta_v",
            p.delta_v,
            f"|each| ≤ {MAX_PUSH_DELTA_V} m/s",
        )
        need(
            0.0 < p.duration_s <= MAX_PUSH_DURATION,
            f"{key}.duration_s",
            p.duration_s,
            f"(0, {MAX_PUSH_DURATION}] s",
        )
        if p.body and p.body not in link_names:
            raise ConfigError(
                f"{key}.body={p.body!r} is not a robot link; choose one of {', '.join(link_names)}"
            )
        need(
            p.duration_s >= config.timing.physics_dt,
            f"{key}.duration_s",
            p.duration_s,
            f"≥ timing.physics_dt ({config.timing.physics_dt} s)",
        )
    pushes = configured_pushes(config.push, config.pushes)
    for a, b in zip(pushes, pushes[1:], strict=False):
        if b.time_s < a.time_s + a.duration_s:
            raise ConfigError(
                f"pushes overlap: one at {a.time_s:g} s lasts {a.duration_s:g} s, the next starts at "
                f"{b.time_s:g} s; one push at a time"
            )
    m = config.mismatch
    finite("mismatch.mass_scale", m.mass_scale)
    need(0.0 < m.mass_scale <= MAX_MASS_SCALE, "mismatch.mass_scale", m.mass_scale, f"(0, {MAX_MASS_SCALE}]")
    for name, s in m.body_mass_scale.items():
        if name not in link_names:
            raise ConfigError(
                f"mismatch.body_mass_scale.{name}: not a robot link; choose one of {', '.join(link_names)}"
            )
        finite(f"mismatch.body_mass_scale.{name}", s)
        need(0.0 < s <= MAX_MASS_SCALE, f"mismatch.body_mass_scale.{name}", s, f"(0, {MAX_MASS_SCALE}]")
    finite("mismatch.com_offset", m.com_offset)
    need(
        all(abs(c) <= MAX_COM_OFFSET for c in m.com_offset),
        "mismatch.com_offset",
        m.com_offset,
        f"|each| ≤ {MAX_COM_OFFSET} m",
    )
    for key in ("actuation_delay_s", "delay_compensation_s"):
        d = getattr(config.timing, key)
        finite(f"timing.{key}", d)
        need(0.0 <= d <= MAX_ACTUATION_DELAY, f"timing.{key}", d, f"0 … {MAX_ACTUATION_DELAY} s")
    s = config.noise.scale
    finite("noise.scale", s)
    need(0.0 <= s <= 100.0, "noise.scale", s, "0 … 100")
