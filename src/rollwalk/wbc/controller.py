"""The whole-body controller: RobotState + TaskReferences → joint torques (eq. 13–22).

One tick: the :class:`Configuration` update, the problem of the contact pattern from the task
stack (:mod:`rollwalk.wbc.assembly`), the prioritized solve (:mod:`rollwalk.wbc.hqp`), the
fallback on failure and the safety clip.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass

import numpy as np

from rollwalk.interrupts import caused_by_interrupt
from rollwalk.references import TaskReferences
from rollwalk.robot.model import RobotModel
from rollwalk.robot.state import RobotState
from rollwalk.wbc.assembly import Assembler
from rollwalk.wbc.config import WBCConfig
from rollwalk.wbc.configuration import Configuration
from rollwalk.wbc.constraints import TorqueLimits
from rollwalk.wbc.hqp import CascadeSolver, HQPError, Level
from rollwalk.wbc.hqp_daqp import DaqpHierarchicalSolver
from rollwalk.wbc.momentum_observer import BASE_ROWS, MomentumObserver
from rollwalk.wbc.registry import build_stack
from rollwalk.wbc.scrub import PivotScrubObserver
from rollwalk.wbc.stack import StackTask
from rollwalk.wbc.tasks import WheelLock

logger = logging.getLogger(__name__)


@dataclass
class WBCSolution:
    """The last solve, for logging."""

    qdd: np.ndarray  # (nv,) [m/s², rad/s²] q̈
    forces_world: np.ndarray  # (N, 3) [N] contact forces at C, one row per wheel (left, right)
    tau: np.ndarray  # (12,) [N m]
    level_costs: np.ndarray  # (K,)
    nonholonomic_residual: float  # [m/s²] max |J_C q̈ + drift| over stance wheels
    success: bool
    fallback: bool
    message: str = "ok"  # the HQP's note, e.g. a lower level skipped for numerical trouble
    torque_ratio: float = 0.0  # max |τ_QP| / τ_max before the safety clip (≤ 1 when the QP kept 15b)
    moments: np.ndarray | None = None  # (N, 2) [N m] contact moments (about ĥ, about n) per wheel
    # (6,) [N, N m] the observed external wrench on the base (world-aligned force, moment about the
    # base origin; rollwalk.wbc.momentum_observer), NaN with wbc.external_wrench_observer="off"
    external_wrench_world: np.ndarray | None = None


class WholeBodyController:
    """Prioritized whole-body QP (paper Section IV) turning task references into torques.

    >>> wbc = WholeBodyController(RobotModel.default())
    >>> tau = wbc.compute(state, refs)  # (12,) [N m], actuated_joint_names order

    ``stack``: the constraints and tasks (:func:`rollwalk.wbc.registry.build_stack` from the robot
    and the config when not given); the config's level and weight maps place them by name.
    ``qp_failures`` counts the ticks that fell back (previous torques decayed by
    ``config.fallback_decay``; logged); ``level_skips`` the ticks where a level ≥ 2 could not be
    solved numerically and the higher levels' solution was kept; ``last_solution`` and
    ``last_timing_us`` describe the last tick.
    """

    def __init__(
        self, robot: RobotModel, config: WBCConfig | None = None, stack: list[StackTask] | None = None
    ) -> None:
        self.robot = robot
        self.config = c = config or WBCConfig()
        self.configuration = Configuration(robot)
        self.nv = robot.nv
        self.num_wheels = robot.num_wheels
        self.stack = build_stack(robot, c) if stack is None else list(stack)
        torque_limits = [t for t in self.stack if isinstance(t, TorqueLimits)]
        if len(torque_limits) != 1:
            raise ValueError("the stack needs exactly one TorqueLimits (it maps ξ to the torques)")
        self.torque_limits = torque_limits[0]
        self.effort_limit = self.torque_limits.effort_limit
        self._wheel_locks = [t for t in self.stack if isinstance(t, WheelLock)]
        self._wheels_locked = False  # last tick's refs.wheels_locked (the lock latches its angle)
        self.assembler = Assembler(self.stack, c, self.nv, self.num_wheels)
        self.num_levels = self.assembler.num_levels
        self.solver = (
            CascadeSolver(hard_rank_tol=c.hard_rank_tolerance)
            if c.solver == "cascade"
            else DaqpHierarchicalSolver()
        )
        self.qp_failures = 0
        self.level_skips = 0  # ticks where a lower level (≥ 2) was dropped; τ still valid
        self.ticks = 0
        self.last_solution: WBCSolution | None = None
        self.last_timing_us: dict[str, float] = {}
        self.last_levels: list[Level] | None = None
        self._previous_tau = np.zeros(robot.num_actuated)
        self._rolling_rows: list = []
        self._num_variables = self.nv + 3 * self.num_wheels
        self._no_moments = np.zeros((self.num_wheels, 2))
        c = self.config
        self.scrub = PivotScrubObserver(
            self.num_wheels,
            robot.wheel_width,
            c.pivot_scrub_initial,
            c.pivot_scrub_gain,
            c.pivot_scrub_max,
            c.pivot_scrub_rate,
            align_gain=c.base_kp[2] / c.base_kd[2] if c.base_kd[2] > 0 else 0.0,  # heading task k_p/k_d
        )
        self._no_moments.flags.writeable = False
        # the external generalized force of the base (wbc.external_wrench_observer)
        self.observer = (
            None
            if c.external_wrench_observer == "off"
            else MomentumObserver(robot.pin_model, c.external_wrench_gain)
        )
        self._observer_in_dynamics = c.external_wrench_observer == "on"
        # it acts in rolling double support only, from 5 of its time constants after it began
        # (a touchdown's impact has then decayed to e⁻⁵ in the estimate): _observer_acts
        self._observer_settle_s = 5.0 / c.external_wrench_gain
        self._rolling_support_since = math.nan  # [s] when the current rolling double support began
        self._observer_armed = False  # settled in it, the estimate within its deadband since
        self._observer_rows = slice(0, BASE_ROWS)
        self._applied = np.zeros(self.nv)  # Sᵀ τ + J_Cᵀ λ + J_μᵀ μ of the tick (the observer's)
        self._no_wrench = np.full(6, np.nan)
        self._no_wrench.flags.writeable = False
        self._layout = None  # the Layout of the last build_levels (None: the reference levels)
        from rollwalk.wbc.configuration_kernels import torque_outputs  # compiled by Configuration

        self._torque_outputs = torque_outputs

    def task(self, name: str, wheel: int | None = None) -> StackTask:
        """The stack's task called ``name`` (of ``wheel``)."""
        for task in self.stack:
            if task.name == name and task.wheel == wheel:
                return task
        raise KeyError(f"no task {name!r} (wheel {wheel}) in the stack")

    # ------------------------------------------------------------------ problem assembly
    def uses_line_contact(self, refs: TaskReferences) -> bool:
        """Whether the stance wheels carry contact moments (:class:`LineContact`) in this pattern."""
        return self.assembler.line_contact(refs)

    def num_variables(self, refs: TaskReferences) -> int:
        """Size of ξ in this contact pattern: the moment block exists only with line contacts
        (point-contact patterns solve the smaller problem)."""
        return self.assembler.num_variables(self.assembler.pattern(refs))

    def build_levels(self, refs: TaskReferences) -> list[Level]:
        """The prioritized problem at the current configuration (eq. 14), in the preallocated
        layout of the contact pattern (:class:`rollwalk.wbc.assembly.Layout`): one stacked,
        pre-weighted task per level plus level 0's inequalities, overwritten by the next tick of
        that pattern. The same rows, in the same order, as :meth:`build_levels_reference`."""
        layout = self.assembler.fill(self.configuration, refs)
        self._rolling_rows = layout.rolling_rows
        self._layout = layout
        self._num_variables = layout.n
        return layout.levels

    def build_levels_reference(self, refs: TaskReferences) -> list[Level]:
        """The prioritized problem at the current configuration (eq. 14), one
        :class:`WeightedTask` per task in arrays of its own (allocating; the reference for
        :meth:`build_levels`, and what diagnostics read)."""
        levels, self._rolling_rows, self._num_variables = self.assembler.reference(self.configuration, refs)
        self._layout = None
        return levels

    # ------------------------------------------------------------------ one tick
    def compute(self, state: RobotState, refs: TaskReferences) -> np.ndarray:
        """Joint torques (12,) [N m] in ``actuated_joint_names`` order, within the limits, finite."""
        timing: dict[str, float] = {}
        clock = [time.perf_counter()]

        def lap(name: str) -> None:
            now = time.perf_counter()
            timing[name] = (now - clock[0]) * 1e6
            clock[0] = now

        t_start = clock[0]
        self.ticks += 1
        config = self.configuration
        nv, nw = self.nv, self.num_wheels
        fallback = False
        try:
            # a diverged estimate or a corrupted sensor (NaN/inf): the fallback, before any
            # arithmetic on it (a NaN state used to latch NaN wheel-lock angles; h below catches the rest)
            if not (_finite(state.q) and _finite(state.v)):
                raise HQPError("non-finite state")
            config.update(state.q, state.v, moments=self.assembler.line_contact(refs))
            config.set_pivot_scrub(self.scrub.arms(state.time_s, refs, config.wheel_axis))
            if refs.wheels_locked and not self._wheels_locked:  # walking begins: hold these angles
                for lock in self._wheel_locks:
                    lock.hold(config)
            self._wheels_locked = refs.wheels_locked
            if not _finite(config.h):  # h depends on q and v: catches NaN/inf input
                raise HQPError("non-finite state")
            observer = self.observer
            if observer is not None:  # τ̂_ext from the momentum since the last tick
                observer.observe(state.time_s, config.q, config.v, config.M)
                if self._observer_in_dynamics and self._observer_acts(state.time_s, refs):
                    force = observer.force_beyond(self.config.external_force_deadband)
                    config.add_external_generalized_force(force, self._observer_rows)
            lap("configuration")
            levels = self.build_levels(refs)
            self.last_levels = levels
            lap("assembly")
            layout = self._layout
            stacked = None if layout is None else layout.stacked
            solution = self.solver.solve(levels, self._num_variables, timer=lap, stacked=stacked)
            x = solution.x
            T, t0 = self.torque_limits.torque_map
            tau = T @ x + t0
            if layout is not None and layout.rolling_index is not None:  # one compiled call
                A0, b0 = layout.hard_equalities
                finite, torque_ratio, residual = self._torque_outputs(
                    tau, self.effort_limit, x, A0, b0, layout.rolling_index
                )
            else:
                finite, torque_ratio, residual = torque_outputs_python(
                    tau, self.effort_limit, x, self._rolling_rows
                )
            if not finite:
                raise HQPError("non-finite torques")
            qdd = x[:nv]
            forces = x[nv : nv + 3 * nw].reshape(nw, 3)
            moments = x[nv + 3 * nw :].reshape(nw, 2) if x.size > nv + 3 * nw else self._no_moments
            costs = solution.level_costs
            message = solution.message
            if message != "ok":
                self.level_skips += 1
        except (HQPError, np.linalg.LinAlgError, ValueError) as error:
            if caused_by_interrupt(error):  # a Ctrl-C a library wrapped: not a QP failure
                raise KeyboardInterrupt from error
            self.qp_failures += 1
            fallback = True
            if self.qp_failures == 1 or self.qp_failures % 100 == 0:
                logger.warning(
                    "WBC QP failed at t=%.3f s (%s); fallback #%d: decayed previous torques",
                    state.time_s,
                    error,
                    self.qp_failures,
                )
            tau = self.config.fallback_decay * self._previous_tau
            qdd = np.full(nv, np.nan)
            forces = np.full((nw, 3), np.nan)
            moments = np.full((nw, 2), np.nan)
            residual = float("nan")
            costs = np.full(self.num_levels, np.nan)
            message = f"fallback: {error}"
            # the decayed torques are within the limits: the ratio and clip as for the QP's
            torque_ratio = torque_outputs_python(tau, self.effort_limit, tau[:0], [])[1]
        self._previous_tau = tau
        wrench = self._no_wrench
        if self.observer is not None:
            self.observer.applied(None if fallback else self._applied_force(tau, forces, moments))
            wrench = self.observer.wrench_world(config.base_rotation)
        self.last_solution = WBCSolution(
            qdd,
            forces,
            tau.copy(),
            costs,
            residual,
            not fallback,
            fallback,
            message,
            torque_ratio,
            moments.copy(),
            wrench,
        )
        timing["total"] = (time.perf_counter() - t_start) * 1e6
        self.last_timing_us = timing
        return tau

    def _observer_acts(self, time_s: float, refs: TaskReferences) -> bool:
        """Whether the observed external force enters this tick's dynamics: in rolling double
        support (every wheel in contact, none locked) once it has lasted ``5/K_O`` s and the
        force estimate has since been within its deadband (``wbc.external_force_deadband``) —
        then until the double support ends. Elsewhere, and until then, the planned contact
        forces miss what the observer cannot tell from a push: a touchdown the gait scheduled
        (not sensed) and the landing's slip, a swing leg's contact, a locked wheel's line
        contact. Measured with it everywhere, walking, hybrid-obstacle and hybrid-barrier fell
        in both simulators; with the 5/K_O wait alone, hybrid-obstacle still did. Only the
        force is taken, not the moment: a contact point the model puts elsewhere than the
        ground does (terrain, the tyre's width) makes a moment about the base but no force, and
        with the moment (beyond 5 N m) rolling-terrain fell in both (docs/robustness.md)."""
        if not (all(refs.wheel_contact) and not refs.wheels_locked):
            self._rolling_support_since = math.nan
            self._observer_armed = False
            return False
        if math.isnan(self._rolling_support_since):
            self._rolling_support_since = time_s
        if not self._observer_armed and time_s - self._rolling_support_since >= self._observer_settle_s:
            self._observer_armed = not self.observer.force_beyond(self.config.external_force_deadband).any()
        return self._observer_armed

    def _applied_force(self, tau: np.ndarray, forces: np.ndarray, moments: np.ndarray) -> np.ndarray:
        """``Sᵀ τ + J_Cᵀ λ + J_μᵀ μ`` (nv,): the generalized force of the commanded torques and
        of the contact forces and moments the QP planned with them, through the Jacobians of
        the equation of motion the QP solved (``force_jacobian``: with a pivoting tyre's scrub)."""
        config = self.configuration
        applied = self._applied
        applied.fill(0.0)
        applied[self.torque_limits.actuated_idx_v] = tau
        for i in range(self.num_wheels):
            applied += forces[i] @ config.force_jacobian[i]
            if moments is not self._no_moments:
                applied += moments[i] @ config.moment_jacobian[i]
        return applied


def torque_outputs_python(
    tau: np.ndarray, effort_limit: np.ndarray, x: np.ndarray, rolling_rows: list
) -> tuple[bool, float, float]:
    """The checks of a tick's torques ``tau`` (k,) [N m] from the solution ``x``: ``(finite,
    torque_ratio, residual)``. When every torque is finite: ``torque_ratio = max |τ| / τ_max``,
    the QP's own torques against ``effort_limit`` (k,) before the safety clip (tests check this
    one: the clip alone would make "within limits" true whatever the QP did), then ``tau`` is
    clipped in place to ``±effort_limit``; ``residual`` [m/s²] is ``max |A x − b|`` over the
    stance wheels' rolling rows (``rolling_rows``, :class:`Equality` blocks; 0 without). Not
    finite: ``(False, nan, nan)``, ``tau`` untouched. The controller runs it as one compiled
    call (:func:`rollwalk.wbc.configuration_kernels.torque_outputs`)."""
    if not _finite(tau):
        return False, math.nan, math.nan
    torque_ratio = float(_max(np.abs(tau) / effort_limit))
    # = np.clip(tau, −τ_max, τ_max), without np.clip's ~10 µs of Python overhead
    np.minimum(np.maximum(tau, -effort_limit, out=tau), effort_limit, out=tau)
    residual = 0.0
    for rows in rolling_rows:  # the stance wheels' eq. (20) rows of this tick
        r = rows.A @ x
        r -= rows.b
        residual = max(residual, float(_max(np.abs(r, out=r))))
    return True, torque_ratio, residual


# the ufunc reductions themselves: ndarray.all() and np.max() add ~1 µs of Python wrapper each,
# a few of which run every tick
_all = np.logical_and.reduce
_max = np.maximum.reduce
_isfinite = np.isfinite
_isfinite_float = math.isfinite


def _finite(x: np.ndarray) -> bool:
    """Every entry of the 1-D ``x`` is finite: ``x·x`` is finite only if every entry is (~0.5 µs
    against ~1 µs for the ufunc and its reduction); it overflows beyond 1e154: then each is asked."""
    return _isfinite_float(x.dot(x)) or bool(_all(_isfinite(x)))
