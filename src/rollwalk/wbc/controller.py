"""The whole-body controller: RobotState + TaskReferences → joint torques (eq. 13–22)."""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field
from functools import partial

import numpy as np
import pinocchio as pin

from rollwalk.interrupts import caused_by_interrupt, reraise_interrupt
from rollwalk.references import TaskReferences
from rollwalk.robot.model import RobotModel
from rollwalk.robot.state import RobotState
from rollwalk.wbc.configuration import Configuration
from rollwalk.wbc.constraints import (
    FloatingBaseDynamics,
    FrictionPyramid,
    LineContact,
    NonholonomicConstraint,
    TorqueLimits,
    WheelLock,
    ZeroForce,
    ZeroMoment,
)
from rollwalk.wbc.hqp import (
    CascadeSolver,
    DaqpHierarchicalSolver,
    Equality,
    HQPError,
    Inequality,
    Level,
    WeightedTask,
)
from rollwalk.wbc.joint_limits import JointPositionLimits
from rollwalk.wbc.tasks import (
    NUM_WHEELS,
    AccelerationRegularizationTask,
    BaseOrientationTask,
    BaseYawTask,
    ComTask,
    ForceRegularizationTask,
    JointTorqueTask,
    PostureTask,
    WheelCamberTask,
    WheelCentreTask,
    WheelHeadingTask,
    WheelRimSpeedTask,
    num_variables,
)

logger = logging.getLogger(__name__)


class _ZeroWheelRefs:
    """Wheel-centre references that are all zero (the point-foot rows only damp velocity)."""

    wheel_centre_position_world = np.zeros((2, 3))
    wheel_centre_velocity_world = wheel_centre_acceleration_world = wheel_centre_position_world


_ZERO_REFS = _ZeroWheelRefs()

TASK_NAMES = (
    "wheel_lock",
    "point_foot",
    "com",
    "base_orientation",
    "base_yaw",
    "wheel_heading",
    "wheel_camber",
    "swing_wheel",
    "stance_wheel",
    "posture",
    "swing_wheel_torque",
    "swing_wheel_spin",
    "force_regularization",
    "acceleration_regularization",
)


def _default_levels() -> dict[str, int]:
    return {
        "wheel_lock": 1,
        "point_foot": 1,
        "com": 1,
        "base_orientation": 1,
        "swing_wheel": 1,
        "stance_wheel": 1,
        "posture": 1,
        "wheel_heading": 1,
        "swing_wheel_torque": 2,
        "force_regularization": 2,
        "acceleration_regularization": 2,
    }


def _default_single_support_levels() -> dict[str, int]:
    # as in double support, plus the swing wheel's spin and camber, both wheels' headings (WBCConfig)
    return {**_default_levels(), "swing_wheel_spin": 1, "wheel_heading": 1, "wheel_camber": 1}


def _default_single_support_weights() -> dict[str, float]:
    return {
        **_default_weights(),
        "com": 10.0,
        "swing_wheel": 1.0,
        "swing_wheel_spin": 1.0,
        "wheel_heading": 10.0,
        "wheel_camber": 10.0,
    }


def _default_weights() -> dict[str, float]:
    return {
        "wheel_lock": 10.0,
        "point_foot": 10.0,
        "com": 1.0,
        "base_orientation": 1.0,
        "swing_wheel": 10.0,
        "stance_wheel": 1.0,
        "posture": 0.05,
        "wheel_heading": 10.0,
        "swing_wheel_torque": 0.1,
        "force_regularization": 1e-3,
        "acceleration_regularization": 1e-2,
    }


@dataclass
class WBCConfig:
    """Whole-body controller settings. Gains are per axis (world x, y, z) where a triple.

    ``levels`` maps each task of :data:`TASK_NAMES` to its priority level (≥ 1; level 0 holds
    the hard constraints: dynamics 15a, torque limits 15b, joint position limits, friction,
    rolling 20); a task left out is disabled, except ``wheel_lock`` and ``point_foot``, which
    then become hard constraints. ``weights`` are the diagonal weights ``W`` of eq. (14) inside a
    level (1.0 when left out).

    Walking (wheels locked): the wheel lock (:class:`WheelLock`, velocity damping plus a hold
    of the angle latched when walking began) and the point-foot rows are level-1 tasks of
    weight 10, not hard constraints. As hard rows they made the QP infeasible whenever a wheel
    touched down rolling: in PyBullet the landing wheel spins up to 4 rad/s, the lock then asks
    200–280 rad/s², and the tick fell back (57–250 fallbacks per `walking` run, falls after 1–6
    steps); as tasks, 0 fallbacks and 23 steps in both simulators.

    The stance wheel-centre task shares level 1 with the CoM, as in the paper (Section IV): the
    planner's Cart-LIPM gives the wheel acceleration that balances the CoM. With a *fixed* CoM
    reference and the wheels at a lower level the robot is not stable: keeping the CoM and the
    base still leaves the legs' pitch as zero dynamics, an inverted pendulum (the wheels run
    away exponentially, ≈ e^{7 t}, tests/wbc/test_stand.py uses a Cart-LIPM LQR for the refs).

    The posture task also sits at level 1, with a small weight: level 1's ten tracking rows
    leave only two of the twelve free directions, and with the posture one level below, the
    legs' internal motions (hip-yaw twist, found after a push) had no damping at all and ran
    into the joint velocity limits; with it, the robot survives a 100 N × 0.2 s push at the
    pelvis (MuJoCo), at the price of slightly inexact tracking when level 1 is saturated.

    Both wheels' headings (axles perpendicular to the world x axis, the paper's no-steering
    assumption) are tracked at level 1: nothing else holds them, and a rolling wheel goes
    where it heads. After a hybrid step the robot rolls on with a lateral CoM velocity; without
    the heading task the wheels toe out under it and the legs split (PyBullet, 4.5 m/s).

    ``single_support_levels``/``single_support_weights`` replace ``levels``/``weights`` when
    exactly one wheel is in contact. There the CoM weighs 10× the other level-1 tasks: with
    the heavy lower legs (45 % of the mass) the swing leg's accelerations otherwise pull the
    CoM off its LIPM path (the lateral force no longer points at the stance wheel, the
    footstep MPC then puts the next foot under the CoM). The swing wheel's spin is set by
    the rim-speed task (:class:`WheelRimSpeedTask`) at level 1 in hybrid mode: with only the
    paper's minimum torque, at a lower level, the spin is a free reaction wheel for the
    other tasks and reverses in the air (an unspun wheel landing at 4.5 m/s skids ≈ 1 m/s).
    The swing wheel's camber (:class:`WheelCamberTask`, axle z-component → 0) is held at
    level 1 too: nothing else fixes it (the ankle roll is the leg's redundant joint), and
    without it the swing wheel tilted 0.3–0.47 in the air (walking, hybrid-barrier, and the
    passing hybrid-obstacle), landed on its rim and drove the ±0.26 rad ankle rolls into their
    limits. ``camber_stance_wheels`` adds the task on the stance wheel as well.
    """

    com_kp: tuple[float, float, float] = (60.0, 60.0, 200.0)  # [1/s²]
    com_kd: tuple[float, float, float] = (15.0, 15.0, 28.0)  # [1/s]
    base_kp: tuple[float, float, float] = (200.0, 200.0, 100.0)  # [1/s²]
    base_kd: tuple[float, float, float] = (28.0, 28.0, 20.0)  # [1/s]
    swing_wheel_kp: float = 400.0  # [1/s²]
    swing_wheel_kd: float = 40.0  # [1/s]
    stance_wheel_kp: float = 10.0  # [1/s²] horizontal, soft
    stance_wheel_kd: float = 6.0  # [1/s]
    stance_wheel_axes: int = 2  # world axes of the stance wheel-centre task: 1 (x) or 2 (x, y)
    posture_kp: float = 40.0  # [1/s²]
    posture_kd: float = 12.0  # [1/s]
    acceleration_damping: float = 0.0  # [1/s] in the q̈-regularisation task q̈ = −k q̇
    wheel_lock_gain: float = 50.0  # [1/s] walking: q̈_W = −k q̇_W − k_p (q_W − q_W,hold)
    wheel_lock_position_gain: float = 190.0  # [1/s²] k_p: the angle held since walking began
    swing_wheel_spin_gain: float = 20.0  # [1/s] hybrid swing: rim speed ẍ_C = −k ẋ_C
    point_foot_gain: float = 50.0  # [1/s] walking: stance wheel centre ẍ_W = −k ẋ_W (hard)
    # μ of the pyramid: PyBullet's wheels slip from f_t/f_n ≈ 0.5 (MuJoCo holds to 1.0); with 0.7
    # the landing after a hybrid step at 4.5 m/s skidded both wheels ≈ 2 m/s and the leg
    # odometry, which assumes rolling, lost 1 m/s of the speed
    friction_coefficient: float = 0.45
    min_normal_force: float = 5.0  # [N] f_min of a stance wheel
    max_normal_force: float = 2000.0  # [N]
    torque_limit_fraction: float = 1.0  # of the URDF effort limits
    camber_stance_wheels: bool = False  # wheel_camber also on wheels in contact (else swing only)
    nonholonomic_form: str = "exact"  # "exact" | "paper" (eq. 20 as written)
    # contact model: "point" everywhere (the paper), or a line contact across the tyre (moments
    # about the wheel heading and the normal, LineContact) for locked wheels ("walking") or always
    contact_model: str = "walking"  # "point" | "walking" | "always"
    tyre_width: float = 0.04  # [m] the collision cylinder's length (both simulators: edge contacts)
    cop_fraction: float = 0.8  # [-] share of the half width the centre of pressure may use
    torsion_coefficient: float = 0.3  # [-] μ_t of the pivot moment bound μ_t (w/2) f_z
    rolling_velocity_gain: float = 0.0  # [1/s] optional Baumgarte feedback on contact-point slip
    solver: str = "cascade"  # "cascade" | "daqp_hierarchical"
    # joint position limits as hard q̈ bounds (rollwalk.wbc.joint_limits): stop at the limit
    # within the horizon, recovery demand clipped
    joint_limits: bool = True
    joint_limit_horizon: float = 0.1  # [s]
    joint_limit_max_recovery: float = 100.0  # [rad/s²]
    joint_limit_margin: float = 0.01  # [rad] inside the URDF limits
    fallback_decay: float = 0.8  # on a QP failure: τ ← decay · τ_previous
    levels: dict[str, int] = field(default_factory=_default_levels)
    weights: dict[str, float] = field(default_factory=_default_weights)
    single_support_levels: dict[str, int] = field(default_factory=_default_single_support_levels)
    single_support_weights: dict[str, float] = field(default_factory=_default_single_support_weights)

    def __post_init__(self) -> None:
        for levels in (self.levels, self.single_support_levels):
            unknown = set(levels) - set(TASK_NAMES)
            if unknown:
                raise ValueError(f"unknown WBC tasks {sorted(unknown)}; known: {TASK_NAMES}")
            if any(lv < 1 for lv in levels.values()):
                raise ValueError("task levels must be ≥ 1 (level 0 is reserved for hard constraints)")
        if self.solver not in ("cascade", "daqp_hierarchical"):
            raise ValueError(f"solver must be 'cascade' or 'daqp_hierarchical', got {self.solver!r}")
        if self.contact_model not in ("point", "walking", "always"):
            raise ValueError(
                f"contact_model must be 'point', 'walking' or 'always', got {self.contact_model!r}"
            )
        if self.nonholonomic_form not in ("exact", "paper"):
            raise ValueError(f"nonholonomic_form must be 'exact' or 'paper', got {self.nonholonomic_form!r}")
        if self.stance_wheel_axes not in (1, 2):
            raise ValueError(f"stance_wheel_axes must be 1 or 2, got {self.stance_wheel_axes!r}")
        if not (self.joint_limit_horizon > 0.0 and self.joint_limit_max_recovery > 0.0):
            raise ValueError("joint_limit_horizon and joint_limit_max_recovery must be > 0")
        if not self.wheel_lock_position_gain >= 0.0:
            raise ValueError(f"wheel_lock_position_gain must be ≥ 0, got {self.wheel_lock_position_gain!r}")
        if not self.joint_limit_margin >= 0.0:
            raise ValueError(f"joint_limit_margin must be ≥ 0, got {self.joint_limit_margin!r}")
        if not 0.0 <= self.fallback_decay <= 1.0:
            raise ValueError(f"fallback_decay must be in [0, 1], got {self.fallback_decay!r}")
        if self.min_normal_force < 0.0 or self.friction_coefficient <= 0.0:
            raise ValueError("min_normal_force must be ≥ 0 and friction_coefficient > 0")


@dataclass
class WBCSolution:
    """The last solve, for logging."""

    qdd: np.ndarray  # (nv,) [m/s², rad/s²] q̈
    forces_world: np.ndarray  # (2, 3) [N] contact forces at C, rows (left, right)
    tau: np.ndarray  # (12,) [N m]
    level_costs: np.ndarray  # (K,)
    nonholonomic_residual: float  # [m/s²] max |J_C q̈ + drift| over stance wheels
    success: bool
    fallback: bool
    message: str = "ok"  # the HQP's note, e.g. a lower level skipped for numerical trouble
    torque_ratio: float = 0.0  # max |τ_QP| / τ_max before the safety clip (≤ 1 when the QP kept 15b)
    moments: np.ndarray | None = None  # (2, 2) [N m] contact moments (about ĥ, about n) per wheel


class WholeBodyController:
    """Prioritized whole-body QP (paper Section IV) turning task references into torques.

    >>> wbc = WholeBodyController(RobotModel.default())
    >>> tau = wbc.compute(state, refs)  # (12,) [N m], actuated_joint_names order

    ``qp_failures`` counts the ticks that fell back (previous torques decayed by
    ``config.fallback_decay``; logged); ``level_skips`` the ticks where a level ≥ 2 could not be
    solved numerically and the higher levels' solution was kept; ``last_solution`` and
    ``last_timing_us`` describe the last tick.
    """

    def __init__(self, robot: RobotModel, config: WBCConfig | None = None) -> None:
        self.robot = robot
        self.config = config or WBCConfig()
        c = self.config
        self.configuration = Configuration(robot)
        nv = robot.nv
        self.nv = nv
        self.actuated_idx_v = robot.actuated_idx_v
        self.effort_limit = robot.effort_limit * c.torque_limit_fraction
        self._negative_effort_limit = -self.effort_limit
        wheel_idx = robot.wheel_joint_indices
        posture_joints = np.array([k for k in range(robot.num_actuated) if k not in wheel_idx])
        self.dynamics = FloatingBaseDynamics()
        self.torque_limits = TorqueLimits(self.actuated_idx_v, self.effort_limit)
        self.joint_limits = (
            JointPositionLimits(
                robot, c.joint_limit_horizon, c.joint_limit_max_recovery, c.joint_limit_margin
            )
            if c.joint_limits
            else None
        )
        self.friction = [
            FrictionPyramid(i, c.friction_coefficient, c.min_normal_force, c.max_normal_force)
            for i in range(NUM_WHEELS)
        ]
        self.rolling = [
            NonholonomicConstraint(i, c.nonholonomic_form, c.rolling_velocity_gain) for i in range(NUM_WHEELS)
        ]
        self.zero_force = [ZeroForce(i) for i in range(NUM_WHEELS)]
        self.zero_moment = [ZeroMoment(i) for i in range(NUM_WHEELS)]
        self.line_contact = [
            LineContact(i, c.tyre_width, c.cop_fraction, c.torsion_coefficient) for i in range(NUM_WHEELS)
        ]
        self.wheel_lock = [
            WheelLock(
                i,
                robot.actuated_idx_v[wheel_idx[i]],
                c.wheel_lock_gain,
                robot.joints[wheel_idx[i]].idx_q,
                c.wheel_lock_position_gain,
            )
            for i in range(NUM_WHEELS)
        ]
        self._wheels_locked = False  # last tick's refs.wheels_locked (the lock latches its angle)
        self.com_task = ComTask(c.com_kp, c.com_kd)
        self.base_task = BaseOrientationTask(c.base_kp, c.base_kd)
        self.yaw_task = BaseYawTask(c.base_kp, c.base_kd)
        self.heading_tasks = [WheelHeadingTask(i, c.base_kp[2], c.base_kd[2]) for i in range(NUM_WHEELS)]
        self.camber_tasks = [WheelCamberTask(i, c.base_kp[0], c.base_kd[0]) for i in range(NUM_WHEELS)]
        self.swing_tasks = [WheelCentreTask(i, c.swing_wheel_kp, c.swing_wheel_kd) for i in range(NUM_WHEELS)]
        self.stance_tasks = [
            WheelCentreTask(i, c.stance_wheel_kp, c.stance_wheel_kd, num_axes=c.stance_wheel_axes)
            for i in range(NUM_WHEELS)
        ]
        self.posture_task = PostureTask(robot, posture_joints, c.posture_kp, c.posture_kd)
        self.swing_torque_tasks = [
            JointTorqueTask(robot, np.array([wheel_idx[i]]), name=f"swing_wheel_torque_{i}")
            for i in range(NUM_WHEELS)
        ]
        self.spin_tasks = [WheelRimSpeedTask(i, c.swing_wheel_spin_gain) for i in range(NUM_WHEELS)]
        # walking: a locked wheel still rolls on the ground when the shank pitches; holding the
        # stance wheel centre's forward velocity at 0 (with no slip) makes the contact a point
        self.point_foot = [WheelCentreTask(i, 0.0, c.point_foot_gain, num_axes=1) for i in range(NUM_WHEELS)]
        self.force_task = ForceRegularizationTask(robot.total_mass * 9.81)
        self.accel_task = AccelerationRegularizationTask(c.acceleration_damping)
        self.num_levels = 1 + max(max(c.levels.values()), max(c.single_support_levels.values(), default=1))
        self.solver = CascadeSolver() if c.solver == "cascade" else DaqpHierarchicalSolver()
        self.qp_failures = 0
        self.level_skips = 0  # ticks where a lower level (≥ 2) was dropped; τ still valid
        self.ticks = 0
        self.last_solution: WBCSolution | None = None
        self.last_timing_us: dict[str, float] = {}
        self.last_levels: list[Level] | None = None
        self._previous_tau = np.zeros(robot.num_actuated)
        self._rolling_rows: list = []
        self._plans: dict[tuple, _LevelPlan] = {}

    # ------------------------------------------------------------------ problem assembly
    def uses_line_contact(self, refs: TaskReferences) -> bool:
        """Whether the stance wheels carry contact moments (:class:`LineContact`) in this pattern."""
        model = self.config.contact_model
        return model == "always" or (model == "walking" and refs.wheels_locked)

    def num_variables(self, refs: TaskReferences) -> int:
        """Size of ξ in this contact pattern: the moment block exists only with line contacts
        (point-contact patterns solve the smaller problem)."""
        return num_variables(self.nv) if self.uses_line_contact(refs) else self.nv + 3 * NUM_WHEELS

    def build_levels(self, refs: TaskReferences) -> list[Level]:
        """The prioritized problem at the current configuration (eq. 14), in preallocated
        matrices: each contact pattern (contact flags, wheels locked) has a fixed row layout
        (:class:`_LevelPlan`, built on its first tick), which the tasks' ``fill`` methods
        overwrite in place. The same rows, in the same order, as :meth:`build_levels_reference`;
        the returned levels (one stacked, pre-weighted task per level, plus level 0's
        inequalities) are overwritten by the next tick of that pattern."""
        key = (refs.phase, refs.wheels_locked)  # the phase fixes the contact flags
        plan = self._plans.get(key)
        if plan is None:
            plan = self._plans[key] = _LevelPlan(self, refs)
        self._rolling_rows = plan.rolling_rows
        self._num_variables = plan.n
        return plan.fill(self.configuration, refs)

    def _entries(self, refs: TaskReferences):
        """The problem's rows in :meth:`build_levels_reference` order, as
        ``(hard_equalities, soft)``: ``(name, object, refs_mode)`` and
        ``(level, name, object, refs_mode, weight)``; ``refs_mode`` 0: a constraint
        (``fill(config, A, b)``), 1: a task with ``refs``, 2: a task with zero wheel refs."""
        c = self.config
        contact = refs.wheel_contact
        single = sum(bool(x) for x in contact) == 1
        level_map = c.single_support_levels if single else c.levels
        weight_map = c.single_support_weights if single else c.weights
        hard = [("floating_base_dynamics", self.dynamics, 0)]
        soft = []

        def put(task_name: str, name: str, task, mode: int = 1) -> None:
            level = level_map.get(task_name)
            if level is not None:
                soft.append((level, name, task, mode, weight_map.get(task_name, 1.0)))

        line = self.uses_line_contact(refs)
        for i in range(NUM_WHEELS):
            if contact[i]:
                hard.append((self.rolling[i].name, self.rolling[i], 0))
                put("stance_wheel", self.stance_tasks[i].name, self.stance_tasks[i])
                if refs.wheels_locked:
                    if "point_foot" in level_map:
                        put("point_foot", f"point_foot_{i}", self.point_foot[i], 2)
                    else:
                        hard.append((f"point_foot_{i}", self.point_foot[i], 2))
            else:
                hard.append((self.zero_force[i].name, self.zero_force[i], 0))
                if line:  # moment variables exist only in line-contact patterns
                    hard.append((self.zero_moment[i].name, self.zero_moment[i], 0))
                put("swing_wheel", self.swing_tasks[i].name, self.swing_tasks[i])
                if not refs.wheels_locked:
                    put("swing_wheel_torque", self.swing_torque_tasks[i].name, self.swing_torque_tasks[i])
                    put("swing_wheel_spin", self.spin_tasks[i].name, self.spin_tasks[i])
            if refs.wheels_locked:
                if "wheel_lock" in level_map:
                    put("wheel_lock", self.wheel_lock[i].name, self.wheel_lock[i], 0)
                else:
                    hard.append((self.wheel_lock[i].name, self.wheel_lock[i], 0))
        put("com", "com", self.com_task)
        put("base_orientation", "base_orientation", self.base_task)
        if "wheel_heading" in level_map:
            for task in self.heading_tasks:
                put("wheel_heading", task.name, task)
        if "wheel_camber" in level_map:
            for i, task in enumerate(self.camber_tasks):
                if not contact[i] or c.camber_stance_wheels:
                    put("wheel_camber", task.name, task)
        if "base_yaw" in level_map:
            put("base_yaw", "base_yaw", self.yaw_task)
        put("posture", "posture", self.posture_task)
        put("force_regularization", "force_regularization", self.force_task)
        put("acceleration_regularization", "acceleration_regularization", self.accel_task)
        return hard, soft

    def build_levels_reference(self, refs: TaskReferences) -> list[Level]:
        """The prioritized problem at the current configuration (eq. 14), one
        :class:`WeightedTask` per task from its ``compute`` (allocating; the reference for
        :meth:`build_levels`)."""
        config, c = self.configuration, self.config
        contact = refs.wheel_contact
        self._rolling_rows = rolling_rows = []
        hard: list[WeightedTask] = [WeightedTask("floating_base_dynamics", self.dynamics.compute(config))]
        hard.append(WeightedTask("torque_limits", self.torque_limits.compute(config)))
        if self.joint_limits is not None:
            hard.append(WeightedTask(self.joint_limits.name, self.joint_limits.compute(config)))
        levels: list[list[WeightedTask]] = [[] for _ in range(self.num_levels)]
        single = sum(bool(x) for x in contact) == 1
        level_map = c.single_support_levels if single else c.levels
        weight_map = c.single_support_weights if single else c.weights
        line = self.uses_line_contact(refs)

        def put(task_name: str, name: str, rows) -> None:
            level = level_map.get(task_name)
            if level is not None:
                levels[level].append(WeightedTask(name, rows, weight_map.get(task_name, 1.0)))

        for i in range(NUM_WHEELS):
            if contact[i]:
                rows = self.rolling[i].compute(config)
                rolling_rows.append(rows)
                hard.append(WeightedTask(self.rolling[i].name, rows))
                hard.append(WeightedTask(self.friction[i].name, self.friction[i].compute(config)))
                put("stance_wheel", self.stance_tasks[i].name, self.stance_tasks[i].compute(config, refs))
                if refs.wheels_locked:
                    rows = self.point_foot[i].compute(config, _ZERO_REFS)
                    if "point_foot" in level_map:
                        put("point_foot", f"point_foot_{i}", rows)
                    else:
                        hard.append(WeightedTask(f"point_foot_{i}", rows))
                if line:
                    hard.append(WeightedTask(self.line_contact[i].name, self.line_contact[i].compute(config)))
            else:
                hard.append(WeightedTask(self.zero_force[i].name, self.zero_force[i].compute(config)))
                if line:
                    hard.append(WeightedTask(self.zero_moment[i].name, self.zero_moment[i].compute(config)))
                put("swing_wheel", self.swing_tasks[i].name, self.swing_tasks[i].compute(config, refs))
                if not refs.wheels_locked:
                    put(
                        "swing_wheel_torque",
                        self.swing_torque_tasks[i].name,
                        self.swing_torque_tasks[i].compute(config),
                    )
                    put("swing_wheel_spin", self.spin_tasks[i].name, self.spin_tasks[i].compute(config, refs))
            if refs.wheels_locked:
                rows = self.wheel_lock[i].compute(config)
                if "wheel_lock" in level_map:
                    put("wheel_lock", self.wheel_lock[i].name, rows)
                else:
                    hard.append(WeightedTask(self.wheel_lock[i].name, rows))
        put("com", "com", self.com_task.compute(config, refs))
        put("base_orientation", "base_orientation", self.base_task.compute(config, refs))
        if "wheel_heading" in level_map:
            for task in self.heading_tasks:
                put("wheel_heading", task.name, task.compute(config, refs))
        if "wheel_camber" in level_map:
            for i, task in enumerate(self.camber_tasks):
                if not contact[i] or c.camber_stance_wheels:
                    put("wheel_camber", task.name, task.compute(config, refs))
        if "base_yaw" in level_map:
            put("base_yaw", "base_yaw", self.yaw_task.compute(config, refs))
        put("posture", "posture", self.posture_task.compute(config, refs))
        put("force_regularization", "force_regularization", self.force_task.compute(config, refs))
        put("acceleration_regularization", "acceleration_regularization", self.accel_task.compute(config))
        levels[0] = hard
        n = self.num_variables(refs)
        return [Level([_narrowed(task, n) for task in tasks]) for tasks in levels if tasks]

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
        nv = self.nv
        fallback = False
        try:
            config.update(state.q, state.v, moments=self.uses_line_contact(refs))
            if refs.wheels_locked and not self._wheels_locked:  # walking begins: hold these angles
                for lock in self.wheel_lock:
                    lock.hold(config)
            self._wheels_locked = refs.wheels_locked
            if not _all(_isfinite(config.h)):  # h depends on q and v: catches NaN/inf input
                raise HQPError("non-finite state")
            lap("configuration")
            levels = self.build_levels(refs)
            self.last_levels = levels
            lap("assembly")
            solution = self.solver.solve(levels, self._num_variables, timer=lap)
            x = solution.x
            T, t0 = self.torque_limits.torque_map
            tau = T @ x + t0
            if not _all(_isfinite(tau)):
                raise HQPError("non-finite torques")
            qdd = x[:nv]
            forces = x[nv : nv + 3 * NUM_WHEELS].reshape(NUM_WHEELS, 3)
            moments = x[nv + 3 * NUM_WHEELS :].reshape(NUM_WHEELS, 2) if x.size > nv + 6 else _NO_MOMENTS
            residual = 0.0
            for rows in self._rolling_rows:  # the stance wheels' eq. (20) rows of this tick
                r = rows.A @ x
                r -= rows.b
                residual = max(residual, float(_max(np.abs(r, out=r))))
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
            forces = np.full((NUM_WHEELS, 3), np.nan)
            moments = np.full((NUM_WHEELS, 2), np.nan)
            residual = float("nan")
            costs = np.full(self.num_levels, np.nan)
            message = f"fallback: {error}"
        # The QP's own torques against the limits, before the safety clip (tests check this one:
        # the clip alone would make "within limits" true whatever the QP did). 1 + 1e-6 tolerance.
        torque_ratio = float(_max(np.abs(tau) / self.effort_limit))
        # = np.clip(tau, −τ_max, τ_max), without np.clip's ~10 µs of Python overhead
        np.minimum(np.maximum(tau, self._negative_effort_limit, out=tau), self.effort_limit, out=tau)
        self._previous_tau = tau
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
        )
        timing["total"] = (time.perf_counter() - t_start) * 1e6
        self.last_timing_us = timing
        return tau


# the ufunc reductions themselves: ndarray.all() and np.max() add ~1 µs of Python wrapper each,
# a few of which run every tick
_all = np.logical_and.reduce
_max = np.maximum.reduce
_isfinite = np.isfinite

_NO_MOMENTS = np.zeros((NUM_WHEELS, 2))
_NO_MOMENTS.flags.writeable = False


def _narrowed(task: WeightedTask, n: int) -> WeightedTask:
    """``task`` over the first ``n`` entries of ξ (point-contact patterns have no moment block;
    the columns dropped are zero in every row there)."""
    rows = task.rows
    width = rows.A.shape[1] if isinstance(rows, Equality) else rows.C.shape[1]
    if width == n:
        return task
    if isinstance(rows, Equality):
        return task._replace(rows=Equality(rows.A[:, :n], rows.b))
    return task._replace(rows=Inequality(rows.C[:, :n], rows.upper, rows.lower))


class _LevelPlan:
    """Preallocated level matrices of one contact pattern and the fills that refresh them.

    Level 0: the hard equalities ``A₀ ξ = b₀`` (unweighted) and inequalities (torque limits,
    joint position limits, then the stance wheels' constant friction rows). Levels ≥ 1: the
    tasks' unweighted rows ``U``, ``u`` and their row-weighted copies ``A = w U``, ``b = w u``
    (the same products as weighting task by task), consecutive row blocks of one buffer each.
    Constant matrices (posture, force and acceleration regularisation, zero force, wheel lock)
    are written once, at construction. The wheel-centre, heading, camber, CoM, base-orientation
    and posture rows and the weighting are one compiled call
    (:func:`rollwalk.wbc.configuration_kernels.motion_task_rows`, the same floats as those
    tasks' ``fill``); the other rows are their objects' ``fill`` methods.
    """

    def __init__(self, wbc: WholeBodyController, refs: TaskReferences) -> None:
        config = wbc.configuration
        self.n = n = wbc.num_variables(refs)
        hard, soft = wbc._entries(refs)

        def rows_of(obj, mode):
            if mode == 0:
                return obj.compute(config)
            return obj.compute(config, refs if mode == 1 else _ZERO_REFS)

        def allocate(entries, out=None):
            """(U, u, [(obj, mode, A view, b view)]) with the constant matrices written; into
            ``out`` = (U, u) when given."""
            sizes = [rows_of(obj, mode).b.shape[0] for obj, mode in entries]
            U, u = (np.zeros((sum(sizes), n)), np.zeros(sum(sizes))) if out is None else out
            fills, start = [], 0
            for (obj, mode), k in zip(entries, sizes, strict=True):
                A, b = U[start : start + k], u[start : start + k]
                if getattr(obj, "constant_rows", False):  # A and b fixed for this pattern
                    rows = rows_of(obj, mode)
                    A[:], b[:] = rows.A[:, :n], rows.b
                    start += k
                    continue
                if getattr(obj, "constant_matrix", False):
                    A[:] = rows_of(obj, mode).A[:, :n]
                fills.append((obj.fill, mode, A, b))
                start += k
            return U, u, fills, sizes

        U0, u0, fills, _ = allocate([(obj, mode) for _, obj, mode in hard])
        self.rolling_rows = [Equality(A, b) for fill, _, A, b in fills if fill.__self__ in wbc.rolling]
        # level 0 inequalities: torque limits (filled) + constant friction rows
        contact = refs.wheel_contact
        line = wbc.uses_line_contact(refs)
        friction = []  # per stance wheel: its pyramid, then its line-contact rows (reference order)
        for i in range(NUM_WHEELS):
            if contact[i]:
                friction.append(wbc.friction[i].compute(config))
                if line:
                    friction.append(wbc.line_contact[i].compute(config))
        m_tau = len(wbc.effort_limit)
        limits = wbc.joint_limits
        m_lim = 0 if limits is None else limits.rows
        mi = m_tau + m_lim + sum(f.C.shape[0] for f in friction)
        self.C0 = np.zeros((mi, n))
        self.upper0 = np.zeros(mi)
        self.lower0 = np.zeros(mi)
        self._limits = None
        if limits is not None:  # constant rows, bounds filled per tick
            rows = slice(m_tau, m_tau + m_lim)
            self.C0[rows] = limits.matrix(wbc.nv)[:, :n]
            self._limits = (limits.fill, self.C0[rows], self.upper0[rows], self.lower0[rows])
        start = m_tau + m_lim
        for f in friction:
            k = f.C.shape[0]
            self.C0[start : start + k] = f.C[:, :n]
            self.upper0[start : start + k] = f.upper
            self.lower0[start : start + k] = -1e30 if f.lower is None else f.lower
            start += k
        self._torque = (wbc.torque_limits.fill, self.C0[:m_tau], self.upper0[:m_tau], self.lower0[:m_tau])
        level0 = Level(
            [
                WeightedTask("hard_equalities", Equality(U0, u0)),
                WeightedTask("hard_inequalities", Inequality(self.C0, self.upper0, self.lower0)),
            ]
        )
        self.fills = fills
        self._static_calls: list | None = None
        self._config = None
        self.levels = [level0]
        # levels ≥ 1: consecutive row blocks of one buffer U (unweighted) and A (weighted), so
        # that one compiled call writes the motion tasks' rows and weights every row
        by_level = [
            [(obj, mode, w) for lv, _, obj, mode, w in soft if lv == level] for level in range(wbc.num_levels)
        ]
        m_soft = sum(rows_of(obj, mode).b.shape[0] for entries in by_level[1:] for obj, mode, _ in entries)
        self.U, self.u = np.zeros((m_soft, n)), np.zeros(m_soft)
        self.A, self.b = np.zeros((m_soft, n)), np.zeros(m_soft)
        self.row_weights = np.ones(m_soft)
        # the motion tasks (with a refs argument) whose rows one compiled call writes
        # (rollwalk.wbc.configuration_kernels.motion_task_rows, loaded by the Configuration): as
        # Python fills, a few µs each, they and the weighting were half of the assembly
        from rollwalk.wbc import configuration_kernels as kernels

        compiled_kinds = {
            WheelCentreTask: kernels.WHEEL_CENTRE,
            WheelHeadingTask: kernels.WHEEL_HEADING,
            WheelCamberTask: kernels.WHEEL_CAMBER,
            ComTask: kernels.COM,
            PostureTask: kernels.POSTURE,
            BaseOrientationTask: kernels.BASE_ORIENTATION,
        }
        self._motion_task_rows = kernels.motion_task_rows
        ops, gains = [], []
        compiled = {}  # id(task) of the tasks whose rows the kernel writes
        start = 0
        for level in range(1, wbc.num_levels):
            entries = by_level[level]
            if not entries:
                continue
            k_level = sum(rows_of(obj, mode).b.shape[0] for obj, mode, _ in entries)
            block = slice(start, start + k_level)
            _, _, level_fills, level_sizes = allocate(
                [(obj, mode) for obj, mode, _ in entries], (self.U[block], self.u[block])
            )
            row = start
            for (obj, mode, w), k in zip(entries, level_sizes, strict=True):
                self.row_weights[row : row + k] = w
                kind = compiled_kinds.get(type(obj)) if mode == 1 else None
                if kind is not None:
                    ops.append((kind, getattr(obj, "wheel", 0), row, k))
                    gains.append(
                        np.concatenate([np.broadcast_to(obj.kp, (3,)), np.broadcast_to(obj.kd, (3,))])
                    )
                    compiled[id(obj)] = True
                row += k
            self.fills += [f for f in level_fills if id(f[0].__self__) not in compiled]
            self.levels.append(
                Level([WeightedTask(f"level_{level}", Equality(self.A[block], self.b[block]))])
            )
            start += k_level
        self._ops = np.array(ops, dtype=np.int64).reshape(-1, 4)
        self._gains = np.array(gains, dtype=float).reshape(-1, 6)
        posture = wbc.posture_task
        self._posture = posture
        self._posture_index = np.ascontiguousarray(
            np.stack([posture.joint_indices, posture.idx_q, posture.idx_v], axis=1), dtype=np.int64
        )
        self._posture_target = posture.nominal.copy()
        self._wheel_refs = np.zeros((3, NUM_WHEELS, 3))  # position, velocity, acceleration refs
        self._com_refs = np.zeros((3, 3))
        self._base_refs = np.zeros((2, 3))  # orientation error log₃(R* Rᵀ), ω* (world)
        self._has_base = bool(np.any(self._ops[:, 0] == kernels.BASE_ORIENTATION))

    def fill(self, config: Configuration, refs: TaskReferences) -> list[Level]:
        if self._static_calls is None or self._config is not config:
            self._bind(config)
        for call in self._static_calls:  # the fills that do not read refs, arguments bound
            call()
        for fill, A, b in self._ref_fills:
            fill(config, refs, A, b)
        wheel_refs, com_refs = self._wheel_refs, self._com_refs
        wheel_refs[0] = refs.wheel_centre_position_world
        wheel_refs[1] = refs.wheel_centre_velocity_world
        wheel_refs[2] = refs.wheel_centre_acceleration_world
        com_refs[0] = refs.com_position_world
        com_refs[1] = refs.com_velocity_world
        com_refs[2] = refs.com_acceleration_world
        target = refs.posture_joint_positions
        self._posture_target[:] = self._posture.nominal if target is None else target
        if self._has_base:
            base_refs = self._base_refs
            base_refs[0] = pin.log3(refs.base_rotation_world @ config.base_rotation.T)
            base_refs[1] = refs.base_angular_velocity_world
        try:
            self._motion_task_rows(
                self._ops,
                self._gains,
                config._wheel_pose,
                config.wheel_jacobian,
                config._wheel_twist,
                config.wheel_drift,
                wheel_refs,
                config.com_jacobian,
                config._com_buffer,
                com_refs,
                config.base_angular_jacobian,
                config.base_angular_velocity,
                config.base_angular_drift,
                self._base_refs,
                config.q,
                config.v,
                self._posture_target,
                self._posture_index,
                self.U,
                self.u,
                self.row_weights,
                self.A,
                self.b,
            )
        except SystemError as error:  # a Ctrl-C inside the kernel (rollwalk.interrupts)
            reraise_interrupt(error)
        return self.levels

    def _bind(self, config: Configuration) -> None:
        fill, C, upper, lower = self._torque
        self._static_calls = [partial(fill, config, C, upper, lower)]
        if self._limits is not None:
            fill, C, upper, lower = self._limits
            self._static_calls.append(partial(fill, config, C, upper, lower))
        self._ref_fills = []
        for fill, mode, A, b in self.fills:
            if mode == 1:
                self._ref_fills.append((fill, A, b))
            else:
                args = (config, A, b) if mode == 0 else (config, _ZERO_REFS, A, b)
                self._static_calls.append(partial(fill, *args))
        self._config = config
