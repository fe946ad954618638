"""Motion-planner parameters (:class:`PlannerConfig`): the template models, the stepping, the
geometry; defaults are the paper's weights and the shipped robot's geometry, and
:meth:`PlannerConfig.from_robot_model` derives the geometry from any :class:`RobotModel`."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace
from typing import TYPE_CHECKING

from rollwalk.constants import GRAVITY
from rollwalk.errors import ConfigError

if TYPE_CHECKING:
    from rollwalk.robot.model import RobotModel

# Largest cost weight accepted (LQR, footstep MPC): weights only matter relative to each other,
# and beyond this their products in the QP/Riccati matrices lose all precision (1e308 overflowed).
MAX_WEIGHT = 1e6
# Shortest step T_s [s]: a swing lifts the wheel and sets it down again; falling back freely from
# even a 5 cm apex takes sqrt(2 * 0.05 / g) ≈ 0.1 s, and the planner needs several re-plans per
# step (planner_dt = 0.01 s by default). 1 ms "steps" ran as 99 steps that never left the ground.
MIN_STEP_DURATION = 0.1


@dataclass(frozen=True)
class PlannerConfig:
    """Motion-planner parameters (defaults: the paper's weights, the shipped robot's geometry)."""

    # template models
    com_height: float = 0.54  # z_c [m] above flat ground
    gravity: float = GRAVITY  # g [m/s^2]
    # sagittal rolling, eq. (5): Q = diag(lqr_q), R = lqr_r; units of e = [m, m/s, m, m/s], u [m/s^2]
    lqr_q: tuple[float, float, float, float] = (1.0, 1e4, 1.0, 1e3)  # [1/m^2, s^2/m^2, 1/m^2, s^2/m^2]
    lqr_r: float = 10.0  # [s^4/m^2]
    # the constrained Cart-LIPM MPC (rollwalk.planning.rolling.RollingMPC) instead of the LQR:
    # the same weights, plus the bound on the lean below (docs/robustness.md, "the legs' reach")
    use_mpc: bool = True
    mpc_dt: float = 0.02  # MPC sampling time [s]
    mpc_horizon: int = 40  # MPC steps [-]
    zmp_offset_max: float = 0.12  # |x_p − x_c| [m]: what the legs hold (basin 0.08–0.16 m measured)
    wheel_acceleration_max: float = 20.0  # |ẍ_p| [m/s^2] (MPC hard limit; LQR saturation)
    friction_coefficient: float = 0.8  # μ [-]: |ẍ_c| ≤ μ g
    reference_reinit: bool = True  # re-initialise x_c, ẋ_c, x_p from the estimate every re-plan
    # Cart-LIPM offset observer (rollwalk.planning.offset_observer): estimates the wheel-contact
    # velocity and a constant CoM offset so model error leaves no steady speed error
    offset_observer: bool = True
    offset_time_constant_s: float = 5.0  # [s] how slowly the CoM offset estimate d̂ moves
    bias_time_constant_s: float = 5.0  # [s] how slowly the wheel-acceleration bias b̂ moves
    # stepping (walking and hybrid)
    step_duration: float = 0.3  # T_s [s]
    weight_shift_duration: float = 0.4  # DS before the first single support [s]
    first_step_fraction: float = 0.5  # first single support after the shift, in T_s [-]
    footstep_horizon: int = 3  # N [-]
    clearance: float = 0.22  # d [m], nominal inter-wheel distance
    d_min: float = 0.12  # [m]
    d_max: float = 0.40  # [m]
    footstep_weight_velocity: float = 1.0  # Q of eq. (12) [s^2/m^2]
    footstep_weight_step: float = 1.0  # R of eq. (12) [1/m^2]
    periodic_footstep_targets: bool = True  # consistent targets (FootstepQP docstring)
    step_length_max_x: float = 0.2  # walking: |Δx| bound [m]
    lift_height: float = 0.08  # swing apex above the wheel-centre height [m]
    swing_rise_fraction: float = 0.5  # share of T_s spent rising (and descending) [-]
    swing_retarget_cutoff: float = 0.2  # footholds frozen in the last share of a swing [-]
    touchdown_depth: float = 0.0  # swing target below the contact height [m]: > 0 lands before T_s ends
    ds_settle_duration: float = 1.2  # DS recentring of the CoM after stepping [s] (slow: ZMP margin)
    # geometry and timing
    wheel_radius: float = 0.08  # [m]
    follow_ground_height: bool = True  # CoM/landing heights relative to the stance wheels' ground
    ground_filter_time: float = 0.1  # low-pass time constant of that ground height [s]
    planner_dt: float = 0.01  # re-planning period [s]
    velocity_max: float = 6.0  # |v*| accepted [m/s]
    # steering (rollwalk.planning.heading): |ω*| accepted, and how far the reference heading may
    # lead the estimated yaw while turning (no wind-up when the robot cannot follow)
    yaw_rate_max: float = 3.0  # [rad/s]
    yaw_acceleration_max: float = 2.0  # [rad/s²] the reference's yaw rate follows the command so fast
    heading_leash: float = 0.3  # [rad]
    # single support: "lipm" (CoM velocity, the paper) or "alip" (angular momentum about the
    # stance contact; module docstring)
    stepping_model: str = "lipm"
    # hybrid single support: the swing wheel lands this share of the Cart-LIPM's predicted
    # capture offset (x_c − x_p) + (ẋ_c − ẋ_p)/ω ahead of the stance wheel at touchdown (0: beside
    # it, the paper), within ±hybrid_capture_x_max [m]
    hybrid_capture_x_gain: float = 0.0
    hybrid_capture_x_max: float = 0.1
    # hybrid stepping: integral action on the lateral command's scale, per step, from the mean
    # lateral CoM velocity of the last two steps (a stride): v_ref = s·v*, s ← s + g (v* − v̄)/v*
    # (strides with |v*| ≥ 0.05 m/s), |s − 1| ≤ hybrid_lateral_scale_max [-]; 0: none (the paper)
    hybrid_lateral_integral_gain: float = 0.0
    hybrid_lateral_scale_max: float = 0.5
    # the same on the forward command in hybrid single support (the Cart-LIPM's v*), from the
    # mean forward CoM velocity of a stride; |s − 1| ≤ hybrid_forward_scale_max [-]; 0: none
    hybrid_forward_integral_gain: float = 0.0
    hybrid_forward_scale_max: float = 0.3
    mass: float = 26.1  # m [kg] total mass (from_robot_model derives it)

    def __post_init__(self) -> None:
        positive = (
            "com_height",
            "gravity",
            "lqr_r",
            "mpc_dt",
            "zmp_offset_max",
            "wheel_acceleration_max",
            "friction_coefficient",
            "step_duration",
            "weight_shift_duration",
            "footstep_weight_velocity",
            "footstep_weight_step",
            "step_length_max_x",
            "ds_settle_duration",
            "wheel_radius",
            "ground_filter_time",
            "planner_dt",
            "velocity_max",
            "yaw_rate_max",
            "yaw_acceleration_max",
            "heading_leash",
            "mass",
            "offset_time_constant_s",
            "bias_time_constant_s",
        )
        for name in positive:
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ConfigError(f"planner.{name} must be a finite number > 0, got {value!r}")
        if len(self.lqr_q) != 4 or not all(math.isfinite(q) and q >= 0 for q in self.lqr_q):
            raise ConfigError(f"planner.lqr_q must be 4 finite numbers >= 0, got {self.lqr_q!r}")
        for name, values in (
            ("lqr_q", self.lqr_q),
            ("lqr_r", (self.lqr_r,)),
            ("footstep_weight_velocity", (self.footstep_weight_velocity,)),
            ("footstep_weight_step", (self.footstep_weight_step,)),
        ):
            if any(v > MAX_WEIGHT for v in values):
                shown = values if len(values) > 1 else values[0]
                raise ConfigError(
                    f"planner.{name}={shown!r} is out of range: cost weights must be ≤ {MAX_WEIGHT:g} "
                    "(only their ratios matter; larger ones overflow the solvers)"
                )
        # The Riccati equation of eq. (5) has a stabilizing solution iff (A, B) is stabilizable
        # (the Cart-LIPM is controllable) and no mode on the imaginary axis is hidden from the
        # cost. The Cart-LIPM's only such mode is the common drift of CoM and cart (λ = 0,
        # eigenvector (1, 0, 1, 0)): PBH test with the diagonal Q. (A falling mode, λ = ω, that
        # the cost does not see is still stabilized: SciPy solves that, so it is allowed.)
        q_x, _, q_p, _ = self.lqr_q
        if not (q_x > 0 or q_p > 0):
            raise ConfigError(
                f"planner.lqr_q={self.lqr_q!r} leaves the rolling LQR without a solution: the cost "
                "must see where the robot is (weight q[0], CoM position, or q[2], cart position, > 0); "
                "with velocity weights alone the drift of the whole robot is unobserved"
            )
        if self.step_duration < MIN_STEP_DURATION or self.step_duration < 5 * self.planner_dt - 1e-12:
            raise ConfigError(
                f"planner.step_duration={self.step_duration!r} s is shorter than a swing can be: "
                f"lifting a wheel and setting it down takes ≥ {MIN_STEP_DURATION} s (and the planner "
                f"needs ≥ 5 re-plans of planner_dt = {self.planner_dt} s per step); allowed ≥ "
                f"{max(MIN_STEP_DURATION, 5 * self.planner_dt):g} s"
            )
        if self.mpc_horizon < 1 or self.footstep_horizon < 1:
            raise ConfigError("planner.mpc_horizon and planner.footstep_horizon must be >= 1")
        if not (0 <= self.d_min <= self.d_max):
            raise ConfigError(
                f"planner.d_min/d_max must satisfy 0 <= d_min <= d_max, got {self.d_min}, {self.d_max}"
            )
        if not (0 < self.first_step_fraction <= 1):
            raise ConfigError(
                f"planner.first_step_fraction must be in (0, 1], got {self.first_step_fraction}"
            )
        if not (0 < self.swing_rise_fraction <= 0.5):
            raise ConfigError(
                f"planner.swing_rise_fraction must be in (0, 0.5], got {self.swing_rise_fraction}"
            )
        for axis in ("lateral", "forward"):  # the stride integrals (planner.StrideScale)
            gain = getattr(self, f"hybrid_{axis}_integral_gain")
            limit = getattr(self, f"hybrid_{axis}_scale_max")
            if not (0.0 <= gain <= 1.0 and 0.0 <= limit < 1.0):
                raise ConfigError(
                    f"planner.hybrid_{axis}_integral_gain={gain:g} / hybrid_{axis}_scale_max={limit:g} "
                    "out of range; allowed: gain 0 … 1, scale max 0 … < 1"
                )
        if not (0.0 <= self.hybrid_capture_x_gain <= 2.0 and 0.0 <= self.hybrid_capture_x_max <= 0.3):
            raise ConfigError(
                f"planner.hybrid_capture_x_gain={self.hybrid_capture_x_gain:g} / hybrid_capture_x_max="
                f"{self.hybrid_capture_x_max:g} m out of range; allowed: gain 0 … 2, max 0 … 0.3 m"
            )
        if self.stepping_model not in ("lipm", "alip"):
            raise ConfigError(f"planner.stepping_model must be 'lipm' or 'alip', got {self.stepping_model!r}")
        if not (math.isfinite(self.lift_height) and self.lift_height >= 0):
            raise ConfigError(f"planner.lift_height must be >= 0 [m], got {self.lift_height}")

    @classmethod
    def from_robot_model(cls, robot: RobotModel, **overrides: object) -> PlannerConfig:
        """Defaults, then values derived from a ``RobotModel`` (CoM height at the nominal pose,
        wheel radius, nominal inter-wheel distance), then ``overrides``."""
        q = robot.nominal_configuration()
        com = robot.com_position_world(q)
        wheels = robot.wheel_centre_positions_world(q)
        derived = {
            "com_height": float(com[2]),
            "wheel_radius": float(robot.wheel_radius),
            "clearance": float(abs(wheels[0, 1] - wheels[1, 1])),
            "mass": float(robot.total_mass),
        }
        names = {f.name for f in fields(cls)}
        unknown = set(overrides) - names
        if unknown:
            raise ConfigError(f"unknown planner option(s) {sorted(unknown)}; allowed: {sorted(names)}")
        return replace(cls(), **{**derived, **overrides})
