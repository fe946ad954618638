"""The one assembler of the whole-body QP: a stack of tasks → prioritized levels (eq. 14).

For a contact pattern (:class:`~rollwalk.wbc.stack.ContactPattern`), :func:`select` walks the
stack in order and gives each active task its level and weight from the config maps, keyed by
the task's name (constraints: level 0). From that one selection come both layouts:

* :func:`reference_levels` — each task's rows in arrays of its own (allocating), one
  :class:`WeightedTask` per task: what diagnostics read, and the reference of the tests;
* :class:`Layout` — the same rows in preallocated buffers, refreshed in place every tick:
  level 0 one block of equalities and one of inequalities, each level ≥ 1 one pre-weighted
  block (``A = w U``, ``b = w u``). Constant rows are written once; the tasks whose class has a
  compiled accelerator (:data:`KERNEL_KINDS`, :func:`configuration_kernels.motion_task_rows`)
  are written by one compiled call, which also weights every soft row, and level 0's
  constraints of :data:`HARD_KERNEL_CLASSES` by another (:func:`configuration_kernels.hard_rows`);
  every other task runs its Python :meth:`~rollwalk.wbc.stack.StackTask.rows`, the same method
  the reference calls.

Both orders are the stack's, level by level, so the two layouts hold the same floats in the
same rows (tests/wbc/test_level_layout.py checks it bitwise, with and without the accelerator).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import pinocchio as pin

from rollwalk.interrupts import reraise_interrupt
from rollwalk.references import TaskReferences
from rollwalk.wbc.configuration import Configuration
from rollwalk.wbc.constraints import FloatingBaseDynamics, NonholonomicConstraint, TorqueLimits
from rollwalk.wbc.hqp import Equality, Inequality, Level, WeightedTask, stack_level
from rollwalk.wbc.joint_limits import JointPositionLimits
from rollwalk.wbc.stack import ContactPattern, StackTask, num_variables
from rollwalk.wbc.tasks import (
    BaseOrientationTask,
    BasePitchTask,
    BaseRollTask,
    BaseYawTask,
    ComTask,
    PostureTask,
    StanceWheelTask,
    SwingWheelTask,
    WheelCamberTask,
    WheelHeadingTask,
)
from rollwalk.wbc.wheel_tasks import PointFootTask, SwingWheelTorqueTask, WheelRimSpeedTask

# The optional compiled accelerator, keyed by the exact task class (a subclass, e.g. one a user
# derives, runs its Python rows): the kind (its name in configuration_kernels) of
# :func:`configuration_kernels.motion_task_rows` that writes the class's rows.
KERNEL_KINDS: dict[type, str] = {
    StanceWheelTask: "WHEEL_CENTRE",
    SwingWheelTask: "WHEEL_CENTRE",
    WheelHeadingTask: "WHEEL_HEADING",
    WheelCamberTask: "WHEEL_CAMBER",
    ComTask: "COM",
    PostureTask: "POSTURE",
    BaseOrientationTask: "BASE_ORIENTATION",
    BaseRollTask: "BASE_AXIS",
    BasePitchTask: "BASE_AXIS",
    BaseYawTask: "BASE_AXIS",
    WheelRimSpeedTask: "RIM_SPEED",
    SwingWheelTorqueTask: "SWING_TORQUE",
    PointFootTask: "POINT_FOOT",
}


# The level-0 constraint classes whose refreshed rows configuration_kernels.hard_rows writes
# (the exact class; the rolling constraint in its exact form without the velocity feedback).
HARD_KERNEL_CLASSES = (FloatingBaseDynamics, NonholonomicConstraint, TorqueLimits, JointPositionLimits)


def _kernels():  # noqa: ANN202
    from rollwalk.wbc import configuration_kernels  # numba: imported with the first controller

    return configuration_kernels


class Entry(NamedTuple):
    """A task of a contact pattern's problem: its level (0: hard) and weight."""

    task: StackTask
    level: int
    weight: float


def select(stack: list[StackTask], config, pattern: ContactPattern) -> list[Entry]:  # noqa: ANN001
    """The tasks of ``stack`` active in ``pattern``, in stack order, with their level and weight
    from ``config`` (a ``WBCConfig``): a task whose name the level map lacks is left out, or is
    a hard constraint if ``hard_when_unlisted``."""
    levels, weights = config.task_maps(pattern)
    out = []
    for task in stack:
        if not task.active(pattern):
            continue
        if task.hard:
            out.append(Entry(task, 0, 1.0))
            continue
        level = levels.get(task.name)
        if level is None:
            if task.hard_when_unlisted:
                out.append(Entry(task, 0, 1.0))
            continue
        if task.inequality:
            raise ValueError(f"{task.name}: inequality tasks must be hard (level 0)")
        out.append(Entry(task, level, weights.get(task.name, 1.0)))
    return out


def task_rows(task: StackTask, config: Configuration, refs: TaskReferences, n: int) -> Equality | Inequality:
    """One task's rows over ξ of width ``n``, in new arrays."""
    A = np.zeros((task.size, n))
    b = np.zeros((2, task.size) if task.inequality else task.size)
    task.rows(config, refs, A, b)
    return Inequality(A, b[0], b[1]) if task.inequality else Equality(A, b)


def reference_levels(
    entries: list[Entry], config: Configuration, refs: TaskReferences, n: int, num_levels: int
) -> tuple[list[Level], list[Equality]]:
    """The levels (one :class:`WeightedTask` per task, each in new arrays) and the rolling
    constraints' rows (for the residual)."""
    levels: list[list[WeightedTask]] = [[] for _ in range(num_levels)]
    rolling = []
    for task, level, weight in entries:
        rows = task_rows(task, config, refs, n)
        if isinstance(task, NonholonomicConstraint):
            rolling.append(rows)
        levels[level].append(WeightedTask(task.label, rows, weight))  # level 0: weight 1
    return [Level(tasks) for tasks in levels if tasks], rolling


class Layout:
    """The preallocated problem of one contact pattern, built from its :func:`select` entries at
    the first tick of the pattern (``config``, ``refs``), refreshed by :meth:`fill`.
    ``accelerate=False`` writes every task with its Python rows (the check of the kernel)."""

    def __init__(
        self,
        entries: list[Entry],
        config: Configuration,
        refs: TaskReferences,
        n: int,
        accelerate: bool = True,
    ) -> None:
        self.n = n
        hard_eq = [e for e in entries if e.level == 0 and not e.task.inequality]
        hard_in = [e for e in entries if e.level == 0 and e.task.inequality]
        soft = sorted((e for e in entries if e.level > 0), key=lambda e: e.level)  # stable
        self._calls: list = []  # (rows, A or None, b) of the Python rows run every tick
        self.rolling_rows: list[Equality] = []
        U0, u0 = np.zeros((sum(e.task.size for e in hard_eq), n)), np.zeros(sum(e.task.size for e in hard_eq))
        mi = sum(e.task.size for e in hard_in)
        C0, bounds0 = np.zeros((mi, n)), np.zeros((2, mi))
        hard = _HardRows(U0, u0, C0, bounds0) if accelerate else None
        self._place(hard_eq, config, refs, U0, u0, accelerated=None if hard is None else hard.add)
        self._place(hard_in, config, refs, C0, bounds0, accelerated=None if hard is None else hard.add)
        self._hard = hard.finish() if hard is not None and hard.used else None
        # the rows of U0 that rolling_rows are views of (the residual the controller logs,
        # configuration_kernels.torque_outputs); None if a rolling task is not a hard equality
        self.hard_equalities = Equality(U0, u0)
        index, row = [], 0
        for e in hard_eq:
            if isinstance(e.task, NonholonomicConstraint):
                index.extend(range(row, row + e.task.size))
            row += e.task.size
        self.rolling_index = np.array(index, dtype=np.int64)
        if self.rolling_index.size != sum(rows.A.shape[0] for rows in self.rolling_rows):
            self.rolling_index = None
        self.levels = [
            Level(
                [
                    WeightedTask("hard_equalities", Equality(U0, u0)),
                    WeightedTask("hard_inequalities", Inequality(C0, bounds0[0], bounds0[1])),
                ]
            )
        ]
        m = sum(e.task.size for e in soft)
        self.U, self.u = np.zeros((m, n)), np.zeros(m)
        self.A, self.b = np.zeros((m, n)), np.zeros(m)
        self.row_weights = np.ones(m)
        ops, gains = [], []
        self._posture: PostureTask | None = None
        self._kernels = kernels = _kernels()

        def accelerated(task: StackTask, row: int) -> bool:
            """Whether the kernel writes ``task``'s rows (from ``row`` of the soft block)."""
            kind_name = KERNEL_KINDS.get(type(task)) if accelerate else None
            if kind_name is None:
                return False
            kind = getattr(kernels, kind_name)
            if kind == kernels.POSTURE:
                if self._posture is not None:
                    return False  # one posture target per layout: a second runs its Python rows
                self._posture = task
            column = task.axis if kind == kernels.BASE_AXIS else task.wheel or 0  # the world axis
            ops.append((kind, column, row, task.size))
            kp, kd = getattr(task, "kp", 0.0), getattr(task, "kd", 0.0)  # a torque task has none
            gains.append(np.concatenate([np.broadcast_to(kp, (3,)), np.broadcast_to(kd, (3,))]))
            return True

        start = 0
        for level in sorted({e.level for e in soft}):
            block = [e for e in soft if e.level == level]
            k = sum(e.task.size for e in block)
            rows = slice(start, start + k)
            row = start
            for e in block:
                self.row_weights[row : row + e.task.size] = e.weight
                row += e.task.size
            self._place(block, config, refs, self.U[rows], self.u[rows], start, accelerated)
            self.levels.append(Level([WeightedTask(f"level_{level}", Equality(self.A[rows], self.b[rows]))]))
            start += k
        # each level's stacked blocks (views of the buffers above: valid every tick), for the solver
        self.stacked = [stack_level(level, n, hard=k == 0) for k, level in enumerate(self.levels)]
        self._ops = np.array(ops, dtype=np.int64).reshape(-1, 4)
        self._gains = np.array(gains, dtype=float).reshape(-1, 6)
        nw = config.num_wheels
        self._wheel_refs = np.zeros((3, nw, 3))  # position, velocity, acceleration references
        self._heading = np.zeros((2, nw))  # wheel-heading references [rad] and rates [rad/s]
        self._com_refs = np.zeros((3, 3))
        self._base_refs = np.zeros((2, 3))  # orientation error log₃(R* Rᵀ), ω* (world)
        self._has_base = bool(np.any(np.isin(self._ops[:, 0], (kernels.BASE_ORIENTATION, kernels.BASE_AXIS))))
        posture = self._posture
        if posture is None:
            self._posture_index, self._posture_target = np.zeros((0, 3), dtype=np.int64), np.zeros(1)
        else:
            index = np.stack([posture.joint_indices, posture.idx_q, posture.idx_v], axis=1)
            self._posture_index = np.ascontiguousarray(index, dtype=np.int64)
            self._posture_target = posture.nominal.copy()

    def _place(self, entries, config, refs, A, b, offset=0, accelerated=None) -> None:  # noqa: ANN001
        """Write each entry's rows once into its views of ``A``, ``b`` (constant rows and
        matrices stay), and register what refreshes them every tick: the kernel
        (``accelerated(task, first row)`` true) or the task's Python rows."""
        start = 0
        for task, _, _ in entries:
            k = task.size
            A_k = A[start : start + k]
            # an inequality's bounds as a pair of (k,) views (indexing a tuple is cheaper)
            b_k = (
                (b[0, start : start + k], b[1, start : start + k])
                if task.inequality
                else b[start : start + k]
            )
            task.rows(config, refs, A_k, b_k)
            if isinstance(task, NonholonomicConstraint):
                self.rolling_rows.append(Equality(A_k, b_k))
            row, start = offset + start, start + k
            if task.constant or (accelerated is not None and accelerated(task, row)):
                continue
            self._calls.append((task.rows, None if task.constant_matrix else A_k, b_k))

    def fill(self, config: Configuration, refs: TaskReferences) -> list[Level]:
        """The levels at ``config`` for ``refs`` (the arrays are overwritten by the next fill)."""
        if self._hard is not None:
            self._hard.fill(config)
        for rows, A, b in self._calls:
            rows(config, refs, A, b)
        wheel_refs, com_refs = self._wheel_refs, self._com_refs
        wheel_refs[0] = refs.wheel_centre_position_world
        wheel_refs[1] = refs.wheel_centre_velocity_world
        wheel_refs[2] = refs.wheel_centre_acceleration_world
        heading = self._heading  # (2, N): the kernel does not check bounds
        heading[0] = refs.wheel_heading_world
        heading[1] = refs.wheel_heading_rate_world
        com_refs[0] = refs.com_position_world
        com_refs[1] = refs.com_velocity_world
        com_refs[2] = refs.com_acceleration_world
        if self._posture is not None:
            target = refs.posture_joint_positions
            self._posture_target[:] = self._posture.nominal if target is None else target
        if self._has_base:
            base_refs = self._base_refs
            base_refs[0] = pin.log3(refs.base_rotation_world @ config.base_rotation.T)
            base_refs[1] = refs.base_angular_velocity_world
        try:
            self._kernels.motion_task_rows(
                self._ops,
                self._gains,
                config.wheel_pose,
                config.wheel_jacobian,
                config.wheel_twist,
                config.wheel_drift,
                wheel_refs,
                heading,
                config.com_jacobian,
                config.com_state,
                com_refs,
                config.base_angular_jacobian,
                config.base_angular_velocity,
                config.base_angular_drift,
                self._base_refs,
                config.q,
                config.v,
                self._posture_target,
                self._posture_index,
                config.M,
                config.h,
                config.contact_jacobian,
                config.moment_jacobian,
                config.contact_drift,
                config.wheel_idx_v,
                self.U,
                self.u,
                self.row_weights,
                self.A,
                self.b,
            )
        except SystemError as error:  # a Ctrl-C inside the kernel (rollwalk.interrupts)
            reraise_interrupt(error)
        return self.levels


class _HardRows:
    """The level-0 rows :func:`configuration_kernels.hard_rows` refreshes in a layout: ``add``
    (the :meth:`Layout._place` callback) takes a constraint of :data:`HARD_KERNEL_CLASSES`,
    ``fill`` writes them all with one call."""

    def __init__(self, U0, u0, C0, bounds0) -> None:  # noqa: ANN001
        self.U0, self.u0, self.C0, self.bounds = U0, u0, C0, bounds0
        self.used = False
        self.dynamics_row, self.dynamics_index = -1, np.zeros(0, dtype=np.int64)
        self.rolling: list[tuple[int, int]] = []
        self.torque_row, self.torque = -1, None
        self.limit_row, self.limits = -1, None
        self.kernel = _kernels().hard_rows

    def add(self, task: StackTask, row: int) -> bool:
        kind = type(task)
        if kind is FloatingBaseDynamics and self.dynamics_row < 0:
            self.dynamics_row, self.dynamics_index = row, np.asarray(task._rows, dtype=np.int64)
        elif kind is NonholonomicConstraint and task.form == "exact" and not task.velocity_gain:
            self.rolling.append((task.wheel, row))
        elif kind is TorqueLimits and self.torque is None:
            self.torque_row, self.torque = row, task
            self.torque_map = (self.C0[row : row + task.size], task._t0)
        elif kind is JointPositionLimits and self.limits is None:
            self.limit_row, self.limits = row, task
        else:
            return False
        self.used = True
        return True

    def finish(self) -> _HardRows:
        """Freeze the kernel's arguments that do not change from tick to tick."""
        torque, limits = self.torque, self.limits
        none_i, none_f = self.dynamics_index[:0], self.u0[:0]
        self._arguments = (
            self.dynamics_row, self.dynamics_index, np.array(self.rolling, dtype=np.int64).reshape(-1, 2),
            self.torque_row,
            none_i if torque is None else torque._rows,
            none_f if torque is None else torque.effort_limit,
            none_f if torque is None else torque._t0,
            self.limit_row,
            none_i if limits is None else limits.idx_q,
            none_i if limits is None else limits.idx_v,
            none_f if limits is None else np.ascontiguousarray(limits.upper_position, dtype=float),
            none_f if limits is None else np.ascontiguousarray(limits.lower_position, dtype=float),
            0.0 if limits is None else limits.horizon_s,
            0.0 if limits is None else limits._gain,
            0.0 if limits is None else limits.max_recovery,
            self.U0, self.u0, self.C0, self.bounds,
        )  # fmt: skip
        return self

    def fill(self, config: Configuration) -> None:
        try:
            self.kernel(
                config.M, config.h, config.force_jacobian, config.moment_jacobian,
                config.contact_jacobian, config.contact_drift, config.q, config.v, *self._arguments,
            )  # fmt: skip
        except SystemError as error:  # a Ctrl-C inside the kernel (rollwalk.interrupts)
            reraise_interrupt(error)
        if self.torque is not None:  # what TorqueLimits.rows leaves: τ = T ξ + t₀ of this layout
            self.torque.torque_map = self.torque_map


class Assembler:
    """A controller's stack → the problem of each tick: one :class:`Layout` per contact pattern
    (built on the pattern's first tick), or the :func:`reference_levels`."""

    def __init__(self, stack: list[StackTask], config, nv: int, num_wheels: int) -> None:  # noqa: ANN001
        self.stack = stack
        self.config = config  # WBCConfig
        self.nv = nv
        self.num_wheels = num_wheels
        self.num_levels = config.num_levels
        self._layouts: dict[tuple, Layout] = {}

    def line_contact(self, refs: TaskReferences) -> bool:
        """Whether the stance wheels carry contact moments (``WBCConfig.contact_model``)."""
        model = self.config.contact_model
        return model == "always" or (model == "walking" and refs.wheels_locked)

    def pattern(self, refs: TaskReferences) -> ContactPattern:
        contact = tuple(bool(c) for c in refs.wheel_contact)
        return ContactPattern(contact, bool(refs.wheels_locked), self.line_contact(refs))

    def num_variables(self, pattern: ContactPattern) -> int:
        """Size of ξ in ``pattern``: the moment block exists only with line contacts."""
        return num_variables(self.nv, self.num_wheels, pattern.line_contact)

    def entries(self, pattern: ContactPattern) -> list[Entry]:
        return select(self.stack, self.config, pattern)

    def fill(self, config: Configuration, refs: TaskReferences) -> Layout:
        """The preallocated layout of ``refs``' contact pattern (built at its first tick), its
        levels filled at ``config`` (:meth:`Layout.fill`)."""
        key = (refs.phase, refs.wheels_locked)  # the phase fixes the contact flags
        layout = self._layouts.get(key)
        if layout is None:
            pattern = self.pattern(refs)
            n = self.num_variables(pattern)
            layout = self._layouts[key] = Layout(self.entries(pattern), config, refs, n)
        layout.fill(config, refs)
        return layout

    def reference(
        self, config: Configuration, refs: TaskReferences
    ) -> tuple[list[Level], list[Equality], int]:
        """(levels, rolling rows, n) of :func:`reference_levels`."""
        pattern = self.pattern(refs)
        n = self.num_variables(pattern)
        levels, rolling = reference_levels(self.entries(pattern), config, refs, n, self.num_levels)
        return levels, rolling, n
