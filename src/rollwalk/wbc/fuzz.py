"""WBC fuzzing (issue 14, item 5): random (state, reference, contact pattern) inputs, extreme
and non-finite values included, through :meth:`WholeBodyController.compute`.

The property checked on every input: the torques are a (12,) array, finite and within the
effort limits, and no exception escapes. ``rollwalk fuzz --n 100000`` runs the big campaign;
``tests/wbc/test_fuzz.py`` a small sample in CI. One controller instance takes the inputs in
sequence (its warm start, fallback memory and wheel-lock latch are fuzzed too); a fresh one
every ``restart_every`` inputs.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from rollwalk.references import ContactPhase, LocomotionMode, TaskReferences
from rollwalk.robot.model import RobotModel
from rollwalk.robot.state import RobotState

# values a corrupted sensor or a diverged estimate could produce
_SPECIAL = np.array([np.nan, np.inf, -np.inf, 1e300, -1e300, 1e9, -1e9, 1e-300, 0.0])


@dataclass
class FuzzReport:
    inputs: int = 0
    fallbacks: int = 0  # inputs the WBC answered with its fallback torques
    failures: list[str] = field(default_factory=list)  # property violations (first ones kept)
    failure_count: int = 0
    seconds: float = 0.0
    kinds: dict[str, int] = field(default_factory=dict)  # inputs per corruption kind
    fallback_kinds: dict[str, int] = field(default_factory=dict)  # fallbacks per kind

    @property
    def rate(self) -> float:
        """Inputs per second."""
        return self.inputs / self.seconds if self.seconds > 0 else math.nan

    def summary(self) -> str:
        kinds = ", ".join(
            f"{k} {v} ({self.fallback_kinds.get(k, 0)} fell back)" for k, v in sorted(self.kinds.items())
        )
        return (
            f"{self.inputs} inputs in {self.seconds:.1f} s ({self.rate:.0f}/s): {self.failure_count} "
            f"violation(s), {self.fallbacks} fallback(s); kinds: {kinds}"
        )


class InputGenerator:
    """Random WBC inputs: plausible states and references, then (with probability
    ``corrupt_probability``) a few entries replaced by extreme or non-finite values."""

    def __init__(self, robot: RobotModel, seed: int = 0, corrupt_probability: float = 0.5) -> None:
        self.robot = robot
        self.rng = np.random.default_rng(seed)
        self.corrupt_probability = corrupt_probability
        self._nominal_q = robot.nominal_configuration()
        self._phases = list(ContactPhase)
        self._modes = list(LocomotionMode)

    def _corrupt(self, x: np.ndarray) -> np.ndarray:
        rng = self.rng
        x = np.array(x, dtype=float)
        flat = x.reshape(-1)
        k = rng.integers(1, max(2, flat.size // 3 + 1))
        idx = rng.choice(flat.size, size=min(k, flat.size), replace=False)
        flat[idx] = rng.choice(_SPECIAL, size=idx.size)
        return x

    def _scaled(self, shape: tuple[int, ...] | int, scale: float) -> np.ndarray:
        rng = self.rng
        size = 10.0 ** rng.uniform(-3, 3) if rng.random() < 0.2 else 1.0  # sometimes far out
        return rng.normal(0.0, scale * size, shape)

    def sample(self) -> tuple[RobotState, TaskReferences, str]:
        rng, robot = self.rng, self.robot
        q = self._nominal_q.copy()
        n_act = robot.num_actuated
        joints = robot.nominal_joint_positions() + rng.normal(0, 0.3, n_act)
        quat = rng.normal(size=4)
        quat /= np.linalg.norm(quat) if rng.random() < 0.9 else 1.0  # sometimes not unit
        q = robot.configuration(rng.normal(0, 1, 3) + [0, 0, 0.6], quat / np.linalg.norm(quat), joints)
        if rng.random() < 0.1:
            q[3:7] = rng.normal(size=4)  # a quaternion that is not normalised (or zero below)
            if rng.random() < 0.2:
                q[3:7] = 0.0
        v = self._scaled(robot.nv, 1.0)
        phase = self._phases[rng.integers(len(self._phases))]
        mode = self._modes[rng.integers(len(self._modes))]
        wheels = robot.wheel_centre_positions_world(q) if rng.random() < 0.5 else self._scaled((2, 3), 0.5)
        state = RobotState(
            time_s=float(rng.uniform(0, 100)),
            q=q,
            v=v,
            com_position_world=q[0:3] + rng.normal(0, 0.05, 3),
            com_velocity_world=self._scaled(3, 1.0),
            base_linear_velocity_world=self._scaled(3, 1.0),
            base_angular_velocity_world=self._scaled(3, 1.0),
            wheel_centre_position_world=np.array(wheels, dtype=float),
            wheel_contact=rng.random(2) < 0.7,
        )
        rotation = np.linalg.qr(rng.normal(size=(3, 3)))[0] if rng.random() < 0.3 else np.eye(3)
        refs = TaskReferences(
            time_s=state.time_s,
            mode=mode,
            phase=phase,
            phase_time_left_s=float(rng.choice([rng.uniform(0, 1), math.inf])),
            com_position_world=q[0:3] + self._scaled(3, 0.05),
            com_velocity_world=self._scaled(3, 1.0),
            com_acceleration_world=self._scaled(3, 2.0),
            base_rotation_world=rotation,
            base_angular_velocity_world=self._scaled(3, 0.5),
            wheel_centre_position_world=np.array(wheels, dtype=float) + self._scaled((2, 3), 0.05),
            wheel_centre_velocity_world=self._scaled((2, 3), 1.0),
            wheel_centre_acceleration_world=self._scaled((2, 3), 2.0),
            wheel_heading_world=self._scaled(2, 0.3),
            wheel_heading_rate_world=self._scaled(2, 0.5) if rng.random() < 0.3 else np.zeros(2),
            wheels_locked=bool(rng.random() < 0.3),
            posture_joint_positions=None if rng.random() < 0.5 else joints + self._scaled(n_act, 0.1),
            zmp_position_world=self._scaled(3, 0.5),
            footholds_y_world=self._scaled(int(rng.integers(0, 4)), 0.2),
        )
        kind = "plausible"
        if rng.random() < self.corrupt_probability:
            target = rng.integers(4)
            if target == 0:
                state.q = self._corrupt(state.q)
                kind = "state.q"
            elif target == 1:
                state.v = self._corrupt(state.v)
                kind = "state.v"
            elif target == 2:
                name = str(
                    rng.choice(
                        [
                            "com_position_world",
                            "com_velocity_world",
                            "com_acceleration_world",
                            "base_rotation_world",
                            "base_angular_velocity_world",
                            "wheel_centre_position_world",
                            "wheel_centre_velocity_world",
                            "wheel_centre_acceleration_world",
                            "wheel_heading_world",
                            "wheel_heading_rate_world",
                            "zmp_position_world",
                        ]
                    )
                )
                setattr(refs, name, self._corrupt(getattr(refs, name)))
                kind = "refs"
            else:
                if refs.posture_joint_positions is None:
                    refs.posture_joint_positions = joints.copy()
                refs.posture_joint_positions = self._corrupt(refs.posture_joint_positions)
                kind = "refs.posture"
        return state, refs, kind


def check_torques(tau: object, effort_limit: np.ndarray) -> str:
    """'' when ``tau`` is a finite (12,) array within ``±effort_limit``, else what is wrong."""
    if not isinstance(tau, np.ndarray) or tau.shape != effort_limit.shape:
        return f"torques not a {effort_limit.shape} array: {type(tau).__name__} {getattr(tau, 'shape', '')}"
    if not np.all(np.isfinite(tau)):
        return "non-finite torques"
    if np.any(np.abs(tau) > effort_limit * (1 + 1e-9)):
        return f"torques beyond the limits (max ratio {np.max(np.abs(tau) / effort_limit):.3f})"
    return ""


def fuzz(
    n: int,
    seed: int = 0,
    robot: RobotModel | None = None,
    restart_every: int = 10_000,
    max_failures_kept: int = 20,
    progress=None,  # noqa: ANN001 - callable(done: int, report: FuzzReport) or None
    config=None,  # noqa: ANN001 - the WBCConfig of the controllers (None: the default)
) -> FuzzReport:
    """Run ``n`` random inputs through the WBC (built with ``config``); the :class:`FuzzReport`."""
    import logging

    from rollwalk.wbc import WholeBodyController

    robot = robot or RobotModel.default()
    gen = InputGenerator(robot, seed)
    report = FuzzReport()
    wbc_logger = logging.getLogger("rollwalk.wbc.controller")
    level = wbc_logger.level
    wbc_logger.setLevel(logging.ERROR)  # every fallback is expected here: keep the output short
    wbc = None
    start = time.perf_counter()
    # NaN/inf inputs make numpy warn on every such input: expected here, so not shown
    quiet = np.errstate(all="ignore")
    quiet.__enter__()
    try:
        for i in range(int(n)):
            if wbc is None or i % restart_every == 0:
                wbc = WholeBodyController(robot, config)
            state, refs, kind = gen.sample()
            report.kinds[kind] = report.kinds.get(kind, 0) + 1
            try:
                tau = wbc.compute(state, refs)
                problem = check_torques(tau, robot.effort_limit)
                if wbc.last_solution is not None and wbc.last_solution.fallback:
                    report.fallbacks += 1
                    report.fallback_kinds[kind] = report.fallback_kinds.get(kind, 0) + 1
            except KeyboardInterrupt:
                raise
            except Exception as exc:  # noqa: BLE001 - what the fuzzer looks for
                problem = f"{type(exc).__name__}: {exc}"
                wbc = None  # its state may be broken: a fresh controller for the next input
            report.inputs += 1
            if problem:
                report.failure_count += 1
                if len(report.failures) < max_failures_kept:
                    report.failures.append(
                        f"input {i} ({kind}, {refs.mode.name}/{refs.phase.name}): {problem}"
                    )
            if progress is not None and (i + 1) % 5000 == 0:
                report.seconds = time.perf_counter() - start
                progress(i + 1, report)
    finally:
        quiet.__exit__(None, None, None)
        wbc_logger.setLevel(level)
        report.seconds = time.perf_counter() - start
    return report
