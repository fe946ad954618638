"""Whole-body controller settings (:class:`WBCConfig`): gains, contact model, and each task's
priority level and weight per contact pattern, keyed by the task's name (eq. 14)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from rollwalk.errors import ConfigError
from rollwalk.wbc.registry import known_task_names
from rollwalk.wbc.stack import ContactPattern
from rollwalk.wbc.tasks import TASK_NAMES

__all__ = ["TASK_NAMES", "WBCConfig"]

# Largest task weight accepted: weights only matter relative to each other inside a level, and
# far beyond this they swamp the double precision of the QP (1e308 overflowed to inf, with
# numpy warnings).
MAX_WEIGHT = 1e6
# Feedback gains of the tasks (each ≥ 0; the triples per world axis).
_GAINS = (
    "com_kp",
    "com_kd",
    "base_kp",
    "base_kd",
    "swing_wheel_kp",
    "swing_wheel_kd",
    "stance_wheel_kp",
    "stance_wheel_kd",
    "posture_kp",
    "posture_kd",
    "acceleration_damping",
    "wheel_lock_gain",
    "wheel_lock_position_gain",
    "swing_wheel_spin_gain",
    "point_foot_gain",
    "rolling_velocity_gain",
    "yaw_momentum_damping",
    "yaw_momentum_heading_gain",
)
# wbc.external_wrench_observer's modes, and the largest K_O [1/s] (its discrete pole 1 − K_O Δt
# stays in [0, 1) for the control periods up to 1 ms · 1000/K_O; ScenarioConfig checks K_O Δt ≤ 1)
EXTERNAL_WRENCH_OBSERVER_MODES = ("off", "estimate", "on")
MAX_OBSERVER_GAIN = 1000.0
# Highest priority level accepted (the default stacks use 2; each level is one more QP).
MAX_LEVEL = 20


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

    ``levels`` maps each task's name (:data:`TASK_NAMES`, or a task class registered with
    :func:`rollwalk.wbc.register_task`) to its priority level (≥ 1; level 0 holds the hard
    constraints: dynamics 15a, torque limits 15b, joint position limits, friction, rolling 20);
    a task left out is disabled, except ``wheel_lock`` and ``point_foot``, which then become
    hard constraints. ``weights`` are the diagonal weights ``W`` of eq. (14) inside a level (1.0
    when left out). The line contact's tyre width is the robot's (``RobotModel.wheel_width``).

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
    into the joint velocity limits; with it they are damped, at the price of slightly inexact
    tracking when level 1 is saturated. (No push is claimed survived: push recovery is not
    measured yet.)

    Both wheels' headings (toward ``refs.wheel_heading_world``: axles perpendicular to the
    world x axis without steering, the paper's assumption) are tracked at level 1: nothing
    else holds them, and a rolling wheel goes where it heads. After a hybrid step the robot
    rolls on with a lateral CoM velocity; without the heading task the wheels toe out under it
    and the legs split (PyBullet, 4.5 m/s).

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
    cop_fraction: float = 0.8  # [-] share of the half width the centre of pressure may use
    torsion_coefficient: float = 0.3  # [-] μ_t of the pivot moment bound μ_t (w/2) f_z
    # the scrub moment μ̂_s (w/2) f_z a stance tyre pivoting at the planned heading rate meets
    # (rollwalk.wbc.scrub): μ̂_s starts at pivot_scrub_initial and is learnt from the heading lag
    # at pivot_scrub_gain [1/(rad s)] (0: fixed), within [0, pivot_scrub_max]; its sign is
    # tanh(ψ̇*/pivot_scrub_rate). Nothing of it acts without a yaw-rate command.
    pivot_scrub_initial: float = 0.0
    pivot_scrub_gain: float = 15.0
    pivot_scrub_max: float = 1.5
    pivot_scrub_rate: float = 0.05  # [rad/s]
    rolling_velocity_gain: float = 0.0  # [1/s] optional Baumgarte feedback on contact-point slip
    # the yaw_momentum task (tasks.YawMomentumTask): k̇_z = −d (k_z − I_z k_ψ e_ψ)
    yaw_momentum_damping: float = 5.0  # d [1/s]
    yaw_momentum_heading_gain: float = 0.0  # k_ψ [1/s]
    solver: str = "cascade"  # "cascade" | "daqp_hierarchical"
    # [-] the cascade's rank tolerance of the hard equalities (relative pivot): rows below it are
    # redundant and their residual accepted (CascadeSolver.hard_rank_tol; robots without a
    # lateral leg joint get 1e-3 from their robot layer, the shipped robot keeps 1e-9)
    hard_rank_tolerance: float = 1e-9
    # joint position limits as hard q̈ bounds (rollwalk.wbc.joint_limits): stop at the limit
    # within the horizon, recovery demand clipped
    joint_limits: bool = True
    joint_limit_horizon: float = 0.1  # [s]
    joint_limit_max_recovery: float = 100.0  # [rad/s²]
    joint_limit_margin: float = 0.01  # [rad] inside the URDF limits
    fallback_decay: float = 0.8  # on a QP failure: τ ← decay · τ_previous
    # the floating base's external generalized force, estimated by a generalized-momentum
    # observer (rollwalk.wbc.momentum_observer): "off" (not computed), "estimate" (computed and
    # logged, external_wrench_est, not used), "on" (also in the level-0 dynamics, eq. 13/15a)
    external_wrench_observer: str = "off"
    external_wrench_gain: float = 50.0  # [1/s] K_O: the estimate's first-order bandwidth
    # [N] the dynamics take the estimated force (not the moment) with its magnitude less this
    # (soft threshold): the estimate's noise and the contact forces' everyday error stay out
    external_force_deadband: float = 20.0
    levels: dict[str, int] = field(default_factory=_default_levels)
    weights: dict[str, float] = field(default_factory=_default_weights)
    single_support_levels: dict[str, int] = field(default_factory=_default_single_support_levels)
    single_support_weights: dict[str, float] = field(default_factory=_default_single_support_weights)

    def __post_init__(self) -> None:
        known = known_task_names()
        for levels in (self.levels, self.single_support_levels, self.weights, self.single_support_weights):
            unknown = set(levels) - set(known)
            if unknown:
                raise ValueError(f"unknown WBC tasks {sorted(unknown)}; known: {known}")
        for levels in (self.levels, self.single_support_levels):
            if any(lv < 1 for lv in levels.values()):
                raise ValueError("task levels must be ≥ 1 (level 0 is reserved for hard constraints)")
        for key, levels in (("levels", self.levels), ("single_support_levels", self.single_support_levels)):
            for name, level in levels.items():
                if level > MAX_LEVEL:
                    raise ConfigError(f"wbc.{key}.{name}={level!r} is out of range; allowed: 1 … {MAX_LEVEL}")
        for key, weights in (
            ("weights", self.weights),
            ("single_support_weights", self.single_support_weights),
        ):
            for name, weight in weights.items():
                if not (
                    isinstance(weight, int | float) and math.isfinite(weight) and 0.0 <= weight <= MAX_WEIGHT
                ):
                    raise ConfigError(
                        f"wbc.{key}.{name}={weight!r} is out of range; allowed: 0 … {MAX_WEIGHT:g} "
                        "(only the ratios inside a level matter)"
                    )
        for name in _GAINS:  # a negative PD gain pushes away from the reference
            value = getattr(self, name)
            values = value if isinstance(value, tuple | list) else (value,)
            if not all(isinstance(v, int | float) and math.isfinite(v) and v >= 0.0 for v in values):
                raise ConfigError(f"wbc.{name}={value!r} is out of range; allowed: gains ≥ 0")
        if not (math.isfinite(self.cop_fraction) and 0.0 <= self.cop_fraction <= 1.0):
            raise ConfigError(
                f"wbc.cop_fraction={self.cop_fraction!r} is out of range; allowed: 0 … 1 "
                "(the share of the tyre's half width the centre of pressure may use)"
            )
        if not (math.isfinite(self.pivot_scrub_max) and 0.0 <= self.pivot_scrub_max <= 5.0):
            raise ConfigError(f"wbc.pivot_scrub_max={self.pivot_scrub_max!r} is out of range; allowed: 0 … 5")
        initial, gain, rate = self.pivot_scrub_initial, self.pivot_scrub_gain, self.pivot_scrub_rate
        if not (math.isfinite(initial) and 0.0 <= initial <= self.pivot_scrub_max):
            raise ConfigError(
                f"wbc.pivot_scrub_initial={initial!r} is out of range; allowed: 0 … pivot_scrub_max"
            )
        if not (math.isfinite(gain) and 0.0 <= gain <= 1e3):
            raise ConfigError(f"wbc.pivot_scrub_gain={gain!r} is out of range; allowed: 0 … 1000")
        if not (math.isfinite(rate) and rate > 0.0):
            raise ConfigError(f"wbc.pivot_scrub_rate={rate!r} is out of range; allowed: > 0 rad/s")
        if not (math.isfinite(self.torsion_coefficient) and self.torsion_coefficient >= 0.0):
            raise ConfigError(
                f"wbc.torsion_coefficient={self.torsion_coefficient!r} is out of range; allowed: ≥ 0"
            )
        if self.external_wrench_observer not in EXTERNAL_WRENCH_OBSERVER_MODES:
            raise ConfigError(
                f"wbc.external_wrench_observer={self.external_wrench_observer!r} is not one of "
                f"{', '.join(EXTERNAL_WRENCH_OBSERVER_MODES)}"
            )
        gain = self.external_wrench_gain
        if not (isinstance(gain, int | float) and math.isfinite(gain) and 0.0 < gain <= MAX_OBSERVER_GAIN):
            raise ConfigError(
                f"wbc.external_wrench_gain={gain!r} is out of range; allowed: (0, {MAX_OBSERVER_GAIN:g}] 1/s"
            )
        deadband = self.external_force_deadband
        if not (isinstance(deadband, int | float) and math.isfinite(deadband) and 0.0 <= deadband <= 1e4):
            raise ConfigError(
                f"wbc.external_force_deadband={deadband!r} is out of range; allowed: 0 … 10000 N"
            )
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
        if not (1e-12 <= self.hard_rank_tolerance < 1.0):
            raise ValueError(f"hard_rank_tolerance must be in [1e-12, 1), got {self.hard_rank_tolerance!r}")
        if self.min_normal_force < 0.0 or self.friction_coefficient <= 0.0:
            raise ValueError("min_normal_force must be ≥ 0 and friction_coefficient > 0")

    def task_maps(self, pattern: ContactPattern) -> tuple[dict[str, int], dict[str, float]]:
        """The (levels, weights) maps of a contact pattern: the ``single_support_*`` ones when
        exactly one wheel is in contact (whether the wheels are locked decides which tasks are
        active, :meth:`StackTask.active`, not their levels)."""
        if pattern.single_support:
            return self.single_support_levels, self.single_support_weights
        return self.levels, self.weights

    @property
    def num_levels(self) -> int:
        """Levels of the problem: level 0 (hard) and the highest level either map uses."""
        levels = (*self.levels.values(), *self.single_support_levels.values())
        return 1 + max(levels, default=1)
