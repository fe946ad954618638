"""Scenario configuration: one typed, nested dataclass that ``--set`` reaches entirely.

Each part (timing, command, terrain, obstacle, …, pass criteria) is its own dataclass, with
units on every field. A scenario object (:class:`rollwalk.scenarios.base.Scenario`, one per file
in this package, docs/scenarios.md) sets its defaults and says which parts it uses.
:meth:`ScenarioConfig.validate` is the one place that range-checks a configuration.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, is_dataclass, replace
from functools import lru_cache
from typing import Literal

from rollwalk.constants import SIDES, SIMULATORS
from rollwalk.errors import ConfigError
from rollwalk.estimation import EstimatorConfig
from rollwalk.planning.capture_step import CaptureStepConfig
from rollwalk.planning.config import PlannerConfig
from rollwalk.sim.backend import CAMERA_VIEWS, SensorNoise, checked_physics_dt
from rollwalk.sim.disturbances import PushConfig
from rollwalk.sim.disturbances import validate as validate_disturbances
from rollwalk.sim.mismatch import ModelMismatch, link_names
from rollwalk.wbc import WBCConfig


@lru_cache(maxsize=1)
def _link_names() -> list[str]:
    return link_names(_robot().urdf_path.read_text(encoding="utf-8"))


@lru_cache(maxsize=1)
def _robot():
    from rollwalk.robot import RobotModel

    return RobotModel.default()


MAX_SPEED = 6.0  # [m/s] |command| allowed: the wheels' velocity limit is 80 rad/s (6.4 m/s)
# Most heightfield cells accepted (terrain.size_x · size_y / resolution²): the default field has
# 73 thousand; building the noise takes ≈ 0.2 GB per million cells (measured: 2.4 million, 0.43 GB
# resident), and 1e6 m or 0.1 mm cells asked for hundreds of GiB (MemoryError, or the OOM killer).
MAX_TERRAIN_CELLS = 4_000_000


@dataclass
class TimingConfig:
    """Physics and control timesteps; the re-planning period is ``planner.planner_dt``."""

    physics_dt: float = 0.001  # [s]
    control_dt: float = 0.001  # [s] WBC rate (1 kHz)
    # [s] torques reach the motors this much later (a FIFO of control ticks; rollwalk.sim.disturbances)
    actuation_delay_s: float = 0.0
    # [s] the controller's figure of its actuation delay: the planner and the WBC plan from the
    # state predicted that far ahead (rollwalk.estimation.prediction); 0: no prediction
    delay_compensation_s: float = 0.0

    def ticks(self, planner_dt: float) -> tuple[int, int]:
        """(physics steps per control tick, control ticks per planner tick); checks divisibility."""
        for name, value in (
            ("timing.physics_dt", self.physics_dt),
            ("timing.control_dt", self.control_dt),
            ("planner.planner_dt", planner_dt),
        ):
            if not value > 0:
                raise ConfigError(f"{name} must be > 0, got {value}")
        per_control = self.control_dt / self.physics_dt
        per_planner = planner_dt / self.control_dt
        for label, ratio in (("control_dt/physics_dt", per_control), ("planner_dt/control_dt", per_planner)):
            if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
                raise ConfigError(f"timing: {label} = {ratio:g} must be a positive integer")
        return int(round(per_control)), int(round(per_planner))


@dataclass
class CommandConfig:
    speed: float = 0.0  # forward CoM velocity command v_x* [m/s]
    lateral_speed: float = 0.0  # lateral CoM velocity command v_y* [m/s]
    yaw_rate: float = 0.0  # ω* [rad/s] about world z; v_x*, v_y* are in the turning heading frame
    start_s: float = 0.5  # time of the step in the command [s]
    ramp_acceleration: float = 0.0  # [m/s^2] forward command ramp rate; 0: a step (the paper's Fig. 7)
    # walking in place: v* − k·(c_xy − c_xy at the walk start), clipped to ±hold_max_speed (the
    # footstep MPC of eq. 12 regulates velocity only, so the position otherwise random-walks)
    hold_position_gain: float = 0.0  # k [1/s]; 0: no position hold
    hold_max_speed: float = 0.1  # [m/s]


@dataclass
class TerrainConfig:
    kind: Literal["flat", "perlin"] = "flat"
    max_height: float = 0.08  # [m] Perlin heightfield maximum height
    seed: int = -1  # heightfield seed; -1: use the run's --seed
    size_x: float = 30.0  # [m]
    size_y: float = 6.0  # [m]
    resolution: float = 0.05  # [m] heightfield cell size
    flat_start_radius: float = 0.6  # [m] level ground around the start


@dataclass
class ObstacleConfig:
    distance: float = 4.0  # [m] from the start to the box's near face
    side: str = SIDES[0]  # one of rollwalk.constants.SIDES
    size_x: float = 0.5  # [m]
    size_y: float = 0.5  # [m]
    height: float = 0.08  # [m]
    inner_edge_y: float = 0.0  # [m] the box's edge nearest the centre line, |y| from it
    # "over" (one hybrid episode, the blocked wheel in the air over it, Fig. 8), "around" (the
    # hybrid gait shifts the robot sideways past it, as hybrid-barrier does), or "auto": over
    # when the command's speed allows a single episode (hybrid.min_episode_speed, the swing
    # within hybrid.max_swing_duration), else around
    method: str = "auto"


OBSTACLE_METHODS = ("auto", "over", "around")
BARRIER_METHODS = ("gait", "single-steps")
MAX_BARRIER_LATERAL_SPEED = 1.0  # [m/s] a step of T_s would have to reach beyond d_max


@dataclass
class BarrierConfig:
    distance: float = 3.0  # [m] from the start to the wall's near face
    side: str = SIDES[0]  # the side of the path the wall blocks
    thickness: float = 0.2  # [m] along x
    width: float = 2.0  # [m] lateral extent
    height: float = 1.0  # [m]
    overlap: float = 0.25  # [m] how far the wall reaches past the robot's centre line
    # how the robot shifts past it: "gait" (the continuous hybrid gait with a lateral command,
    # the paper's) or "single-steps" (single hybrid steps separated by rolling DS)
    method: str = "gait"
    lateral_speed: float = 0.25  # [m/s] "gait": the lateral command while shifting
    max_lateral_speed: float = 0.4  # [m/s] "gait": faster when the wall is near, up to this
    shift_time_s: float = 2.5  # [s] "gait": faster when the shift would end later after the request


@dataclass
class TrenchConfig:
    distance: float = 3.0  # [m] from the start to the trench's near edge
    width: float = 0.3  # [m] along x
    depth: float = 0.3  # [m]
    side: str = SIDES[0]
    lateral_extent: float = 0.5  # [m] from the centre line outwards, across that wheel's path
    inner_edge_y: float = 0.0  # [m] the trench's edge nearest the centre line, |y| from it


@dataclass
class HybridConfig:
    """How the supervisors time hybrid episodes (``rollwalk.scenarios.parts``, ``hybrid_barrier``)."""

    lift_clearance: float = 0.04  # [m] wheel bottom above the obstacle top while over it
    apex_extra: float = 0.02  # [m] swing apex above obstacle top + lift_clearance
    # [-] the share of the reference lift the swing wheel achieves in a hybrid step (measured,
    # MuJoCo: 0.64-0.67 at 1.5-4.5 m/s, apex 0.14-0.22 m): the supervisors' reference is scaled
    swing_tracking: float = 0.65
    # [s] longest swing the supervisor times (slow speeds need longer ones); beyond it, it
    # brakes. Measured (MuJoCo, 0.5 m box): 0.48-0.51 s swings at 2.5 m/s pass, 0.7 s at
    # 1.5 m/s clear the box and fall 0.35 s after the landing (the base sinks below 0.45 m)
    max_swing_duration: float = 0.55
    schedule_lookahead_s: float = 0.05  # [s] the timetable is fixed this long before the switch
    gap_clearance: float = 0.03  # [m] trench: wheel-centre lift reached before the near edge
    # share of T_s rising (and descending) for obstacle steps; 0.3 landed too hard in PyBullet
    # at 4.5 m/s (the wheel stopped spinning on impact and the leg odometry lost the speed)
    swing_rise_fraction: float = 0.35
    extra_margin: float = 0.03  # [m] added to the swing's x margin each side
    weight_shift_duration: float = 0.8  # [s] DS shift before the first single support
    lead_steps: int = 0  # single-support steps before the obstacle step
    trail_steps: int = 0  # after it
    # the command is held from this long before the switch to the end of the episode (the
    # window assumes one speed): ≈ 3 time constants of the rolling LQR's velocity response
    # (the robot lags the command's position by v·τ, τ ≈ 0.3 s measured)
    settle_s: float = 1.0  # [s]
    # [m/s] slowest speed at which the supervisors time a hybrid episode (below it they brake):
    # measured, both simulators, single episodes at 1.0 m/s (trench, 0.54 s swing; also before
    # the swing sizing of issue 13) and 1.5 m/s (box, 0.7 s) fell after the landing; 2.0 m/s (the
    # trench's default) passes; 10 % below that for the speed's ripple about the command
    min_episode_speed: float = 1.8
    # braking before an obstacle the supervisor cannot clear (parts.SwingOverInterval,
    # hybrid_barrier.SidestepPastWall): stopping distance v²/(2a) + v·brake_lag_s + brake_margin
    # [m/s^2] a: from an accelerating robot (box at 1.5 m, 4.5 m/s, MuJoCo) 1.5 stops in place,
    # 2.5 (the acceleration ramp) overshoots backwards to −2.5 m/s and falls
    brake_deceleration: float = 1.5
    brake_lag_s: float = 0.3  # [s] τ: the robot's lag behind the command
    brake_margin: float = 0.3  # [m] left between the robot's front and the obstacle
    # barrier: sidestep by single-step episodes (SidestepPastWall): one wheel steps out by up to
    # sidestep_step, rolling DS, the other steps in by as much, rolling DS; net shift per pair
    sidestep_step: float = 0.12  # [m] lateral landing offset per episode (d + it ≤ d_max)
    sidestep_rest_s: float = 1.2  # [s] rolling DS after each episode (the CoM recentres)
    sidestep_lead_s: float = 2.0  # [s] barrier: extra time planned before the wall
    wall_margin: float = 0.1  # [m] barrier: lateral clearance to keep


@dataclass
class SteeringConfig:
    """The ``steering`` scenario's command segments (rollwalk.scenarios.steering)."""

    segment_s: float = 3.0  # [s] each segment of the profile
    settle_s: float = 1.0  # [s] into a segment before it is judged
    turn_in_place_rate: float = 1.0  # [rad/s] the last segment's yaw rate, at rest


@dataclass
class FallConfig:
    min_base_height: float = 0.45  # [m] above the ground under the robot
    max_tilt_rad: float = 0.8  # [rad] base z axis from vertical


@dataclass
class CriteriaConfig:
    rise_fraction: float = 0.9  # of the command
    max_rise_time_s: float = 2.0  # [s]
    max_speed_error: float = 0.03  # [m/s] steady-state mean absolute error
    min_mean_speed_fraction: float = 0.0  # mean speed ≥ fraction · v* (rough terrain)
    steady_after_s: float = 3.0  # [s] after the command step, the steady-state window opens
    max_com_drift: float = 0.15  # [m] stand/walk: CoM distance from the start
    min_steps: int = 0  # walking/hybrid
    # hybrid-obstacle: once v* is reached the speed may not fall below v* − speed_margin [m/s]
    speed_margin: float = 0.5
    min_steady_window_s: float = 1.0  # [s] rolling: the shortest steady-state window judged
    # [s] the run goes on this long after the robot should have passed its obstacle (nominal
    # command kinematics); the default duration of the hybrid scenarios follows from it
    past_obstacle_s: float = 1.0
    max_abs_yaw_rad: float = 0.3  # [rad]
    # [rad] walking: |mean of yaw − ψ*| over the second half (each step swings the yaw to and fro)
    max_mean_heading_error_rad: float = 0.1
    max_lateral_speed_error: float = 0.03  # [m/s] hybrid-walk: |mean lateral speed − v_y*|
    lateral_speed_error_fraction: float = 0.25  # hybrid-walk: or this share of |v_y*|, if larger
    speed_error_fraction: float = 0.1  # hybrid-walk: |mean forward speed − v*| ≤ this share of v*
    max_yaw_rate_error: float = 0.05  # [rad/s] steering: RMS yaw-rate error per segment
    max_shift_duration_s: float = 3.0  # [s] hybrid-barrier ("gait"): from the gait request to the shift done
    max_wheel_rotation_rad: float = 0.5  # [rad] walking: locked wheels may not turn more
    max_qp_failure_fraction: float = 0.01  # of the ticks on which the WBC fell back


SNAPSHOT_SPANS = ("first-steps", "all-steps", "start")


@dataclass
class VideoConfig:
    fps: int = 30
    width: int = 640  # [px]
    height: int = 480  # [px]
    snapshots: bool = False  # plots/snapshots.png without --video too (always made with --video)
    view: str = "iso"  # the camera of the video and the snapshots: one of rollwalk.sim.backend.CAMERA_VIEWS
    # the strip's moments: around the first two steps ("first-steps"; evenly over the run when it
    # does not step), from the first lift-off to the last touchdown ("all-steps"), or evenly over
    # the first 2 s of the command ("start": an acceleration)
    snapshot_span: str = "first-steps"


@dataclass
class ScenarioConfig:
    """Everything one closed-loop run needs. Reached by ``--set key=value`` (dotted)."""

    scenario: str = "stand"
    sim: str = SIMULATORS[0]  # one of rollwalk.constants.SIMULATORS
    # a known robot (`rollwalk robots`) or a spec .toml path; its size-dependent values replace
    # the shipped defaults in Scenario.prepare (rollwalk.scenarios.robot_layer)
    robot: str = "wheeled-biped"
    seed: int = 0
    # [s]; None: the scenario's default for its command and layout (Scenario.default_duration)
    duration_s: float | None = None
    friction: float = 1.0  # ground friction coefficient μ
    use_ground_truth: bool = False  # feed the controller the simulator's state (debug only)
    referee_dt: float = 0.002  # [s] how often contacts are classified for the referee and metrics
    timing: TimingConfig = field(default_factory=TimingConfig)
    command: CommandConfig = field(default_factory=CommandConfig)
    terrain: TerrainConfig = field(default_factory=TerrainConfig)
    obstacle: ObstacleConfig = field(default_factory=ObstacleConfig)
    barrier: BarrierConfig = field(default_factory=BarrierConfig)
    trench: TrenchConfig = field(default_factory=TrenchConfig)
    steering: SteeringConfig = field(default_factory=SteeringConfig)
    hybrid: HybridConfig = field(default_factory=HybridConfig)
    noise: SensorNoise = field(
        default_factory=lambda: SensorNoise(
            gyro=0.002, accelerometer=0.02, orientation=0.001, joint_position=1e-4, joint_velocity=0.005
        )
    )
    fall: FallConfig = field(default_factory=FallConfig)
    criteria: CriteriaConfig = field(default_factory=CriteriaConfig)
    video: VideoConfig = field(default_factory=VideoConfig)
    planner: PlannerConfig = field(default_factory=lambda: PlannerConfig.from_robot_model(_robot()))
    wbc: WBCConfig = field(default_factory=WBCConfig)
    estimator: EstimatorConfig = field(default_factory=EstimatorConfig)
    # disturbances and model error, the controller not told (rollwalk.sim.disturbances, docs/robustness.md)
    push: PushConfig = field(default_factory=PushConfig)  # one push, from --set push.time_s=…
    pushes: list[PushConfig] = field(default_factory=list)  # more: [[pushes]] in a TOML file
    mismatch: ModelMismatch = field(default_factory=ModelMismatch)  # of the simulated robot only
    # lateral push recovery by stepping (rollwalk.planning.capture_step)
    capture_step: CaptureStepConfig = field(default_factory=CaptureStepConfig)

    def validate(self) -> None:
        """Range checks that the type parser cannot do (NaN, out-of-range values, names that
        must be one of a list); raises one ConfigError naming the key. The one place that
        validates a configuration: the component configs' own checks run from here too."""
        _check_finite(self)
        if self.sim not in SIMULATORS:
            raise ConfigError(f"unknown simulator {self.sim!r}; choose one of {', '.join(SIMULATORS)}")
        for section in ("obstacle", "barrier", "trench"):
            side = getattr(self, section).side
            if side not in SIDES:
                raise ConfigError(f"{section}.side={side!r} is not allowed; choose one of {', '.join(SIDES)}")
        if self.video.view not in CAMERA_VIEWS:
            raise ConfigError(
                f"video.view={self.video.view!r} is not allowed; choose one of {', '.join(CAMERA_VIEWS)}"
            )
        if self.video.snapshot_span not in SNAPSHOT_SPANS:
            raise ConfigError(
                f"video.snapshot_span={self.video.snapshot_span!r} is not allowed; choose one of "
                f"{', '.join(SNAPSHOT_SPANS)}"
            )
        if self.obstacle.method not in OBSTACLE_METHODS:
            raise ConfigError(
                f"obstacle.method={self.obstacle.method!r} is not allowed; "
                f"choose one of {', '.join(OBSTACLE_METHODS)}"
            )
        if self.barrier.method not in BARRIER_METHODS:
            raise ConfigError(
                f"barrier.method={self.barrier.method!r} is not allowed; "
                f"choose one of {', '.join(BARRIER_METHODS)}"
            )
        for key in ("lateral_speed", "max_lateral_speed"):
            value = getattr(self.barrier, key)
            if not 0.0 < value <= MAX_BARRIER_LATERAL_SPEED:
                raise ConfigError(
                    f"barrier.{key}={value:g} m/s is out of range; allowed: "
                    f"(0, {MAX_BARRIER_LATERAL_SPEED:g}] (the hybrid gait's lateral command)"
                )
        if not 0.0 < self.barrier.shift_time_s <= 60.0:
            raise ConfigError(
                f"barrier.shift_time_s={self.barrier.shift_time_s:g} s is out of range; allowed: (0, 60] s"
            )
        if self.barrier.max_lateral_speed < self.barrier.lateral_speed:
            raise ConfigError(
                f"barrier.max_lateral_speed={self.barrier.max_lateral_speed:g} m/s is below "
                f"barrier.lateral_speed={self.barrier.lateral_speed:g} m/s"
            )
        if self.duration_s is None:
            raise ConfigError("duration_s is not set (the scenario gives its default: Scenario.prepare)")
        if not 0 < self.duration_s <= 3600:
            raise ConfigError(f"duration must be in (0, 3600] s, got {self.duration_s}")
        for name, value in (
            ("command.speed", self.command.speed),
            ("command.lateral_speed", self.command.lateral_speed),
        ):
            if abs(value) > MAX_SPEED:
                raise ConfigError(f"{name}={value} m/s is out of range; allowed |v| ≤ {MAX_SPEED} m/s")
        if abs(self.command.yaw_rate) > self.planner.yaw_rate_max:
            raise ConfigError(
                f"command.yaw_rate={self.command.yaw_rate} rad/s is out of range; allowed |ω| ≤ "
                f"planner.yaw_rate_max = {self.planner.yaw_rate_max} rad/s"
            )
        if self.seed < 0:
            raise ConfigError(f"seed must be ≥ 0, got {self.seed}")
        if not 0 < self.friction <= 5:
            raise ConfigError(f"friction must be in (0, 5], got {self.friction}")
        if self.terrain.max_height < 0 or self.terrain.max_height > 0.3:
            raise ConfigError(f"terrain.max_height must be in [0, 0.3] m, got {self.terrain.max_height}")
        st = self.steering
        if not (0 < st.segment_s <= 60 and 0 <= st.settle_s):
            raise ConfigError(
                "steering.segment_s must be in (0, 60] s and steering.settle_s ≥ 0, got "
                f"{st.segment_s}, {st.settle_s}"
            )
        if self.trench.width <= 0 or self.trench.width > 1.0:
            raise ConfigError(f"trench.width must be in (0, 1] m, got {self.trench.width}")
        self.timing.ticks(self.planner.planner_dt)
        self._validate_ranges()
        validate_disturbances(self, _link_names())
        self.capture_step.validate()
        # Re-run the component configs' own checks (``--set`` assigns fields in place).
        for section in ("planner", "wbc", "estimator"):
            try:
                replace(getattr(self, section))
            except ConfigError:
                raise
            except (ValueError, TypeError) as exc:
                raise ConfigError(f"{section}: {exc}") from None

    def _validate_ranges(self) -> None:
        """Bounds on every field whose type alone admits nonsense (each error names its key)."""

        def need(ok: bool, key: str, value: object, allowed: str) -> None:
            if not ok:
                raise ConfigError(f"{key}={value!r} is out of range; allowed: {allowed}")

        t = self.timing
        checked_physics_dt(t.physics_dt, "timing.physics_dt")
        need(t.control_dt <= 0.02, "timing.control_dt", t.control_dt, "≤ 0.02 s")
        need(
            self.duration_s >= t.control_dt,
            "duration_s",
            self.duration_s,
            f"≥ timing.control_dt ({t.control_dt} s)",
        )
        need(t.control_dt <= self.referee_dt <= 0.1, "referee_dt", self.referee_dt, "control_dt … 0.1 s")
        for name in ("gyro", "accelerometer", "orientation", "joint_position", "joint_velocity"):
            value = getattr(self.noise, name)
            need(0.0 <= value <= 10.0, f"noise.{name}", value, "0 … 10")
        c = self.command
        need(0.0 <= c.start_s <= 3600.0, "command.start_s", c.start_s, "0 … 3600 s")
        need(
            0.0 <= c.ramp_acceleration <= 50.0,
            "command.ramp_acceleration",
            c.ramp_acceleration,
            "0 (a step) … 50 m/s^2",
        )
        need(
            0.0 <= c.hold_position_gain <= 10.0,
            "command.hold_position_gain",
            c.hold_position_gain,
            "0 … 10 1/s",
        )
        need(0.0 <= c.hold_max_speed <= 1.0, "command.hold_max_speed", c.hold_max_speed, "0 … 1 m/s")
        v = self.video
        need(1 <= v.fps <= 240, "video.fps", v.fps, "1 … 240")
        need(
            16 <= v.width <= 3840 and 16 <= v.height <= 2160,
            "video.width/height",
            (v.width, v.height),
            "16 … 3840 × 16 … 2160 pixels",
        )
        f = self.fall
        need(0.0 < f.max_tilt_rad <= 3.15, "fall.max_tilt_rad", f.max_tilt_rad, "0 … π rad")
        need(0.0 <= f.min_base_height < 2.0, "fall.min_base_height", f.min_base_height, "0 … 2 m")
        for name in (
            "rise_fraction",
            "max_rise_time_s",
            "max_speed_error",
            "min_mean_speed_fraction",
            "steady_after_s",
            "max_com_drift",
            "min_steps",
            "speed_margin",
            "min_steady_window_s",
            "past_obstacle_s",
            "max_abs_yaw_rad",
            "max_mean_heading_error_rad",
            "max_wheel_rotation_rad",
            "max_qp_failure_fraction",
            "max_lateral_speed_error",
            "lateral_speed_error_fraction",
            "speed_error_fraction",
            "max_shift_duration_s",
        ):
            value = getattr(self.criteria, name)
            need(value >= 0, f"criteria.{name}", value, "≥ 0")
        tr = self.terrain
        if tr.kind == "perlin":  # the heightfield's grid (flat ground has none)
            need(tr.max_height > 0, "terrain.max_height", tr.max_height, "> 0 m for terrain.kind='perlin'")
            need(tr.resolution > 0, "terrain.resolution", tr.resolution, "> 0 m")
            for name in ("size_x", "size_y"):
                value = getattr(tr, name)
                need(
                    value > tr.resolution,
                    f"terrain.{name}",
                    value,
                    f"> terrain.resolution ({tr.resolution} m)",
                )
            cells = (tr.size_x / tr.resolution + 1) * (tr.size_y / tr.resolution + 1)
            need(
                cells <= MAX_TERRAIN_CELLS,
                "terrain.size_x/size_y/resolution",
                (tr.size_x, tr.size_y, tr.resolution),
                f"a heightfield of ≤ {MAX_TERRAIN_CELLS:,} cells (this one has {cells:,.0f})",
            )
            need(tr.flat_start_radius >= 0, "terrain.flat_start_radius", tr.flat_start_radius, "≥ 0 m")
        h = self.hybrid
        need(
            0.0 < h.swing_rise_fraction <= 0.5,
            "hybrid.swing_rise_fraction",
            h.swing_rise_fraction,
            "(0, 0.5] (the share of the swing spent rising, and as much descending)",
        )
        for name in ("weight_shift_duration", "max_swing_duration"):
            value = getattr(h, name)
            need(0.0 < value <= 10.0, f"hybrid.{name}", value, "(0, 10] s")
        need(0.1 <= h.swing_tracking <= 1.0, "hybrid.swing_tracking", h.swing_tracking, "0.1 … 1")
        need(0.0 <= h.min_episode_speed <= 6.0, "hybrid.min_episode_speed", h.min_episode_speed, "0 … 6 m/s")
        need(
            0.1 <= h.brake_deceleration <= 10.0,
            "hybrid.brake_deceleration",
            h.brake_deceleration,
            "0.1 … 10 m/s^2",
        )
        for name in ("schedule_lookahead_s", "sidestep_lead_s", "settle_s", "brake_lag_s"):
            value = getattr(h, name)
            need(0.0 <= value <= 60.0, f"hybrid.{name}", value, "0 … 60 s")
        need(
            0.0 < h.apex_extra <= 1.0,
            "hybrid.apex_extra",
            h.apex_extra,
            "(0, 1] m (the swing apex must be above the clearance height it holds over the obstacle)",
        )
        for name in ("lift_clearance", "gap_clearance", "extra_margin", "wall_margin", "brake_margin"):
            value = getattr(h, name)
            need(0.0 <= value <= 1.0, f"hybrid.{name}", value, "0 … 1 m")
        need(0.0 < h.sidestep_step <= 0.5, "hybrid.sidestep_step", h.sidestep_step, "(0, 0.5] m")
        need(0.0 <= h.sidestep_rest_s <= 10.0, "hybrid.sidestep_rest_s", h.sidestep_rest_s, "0 … 10 s")
        for name in ("lead_steps", "trail_steps"):
            value = getattr(self.hybrid, name)
            need(0 <= value <= 20, f"hybrid.{name}", value, "0 … 20")
        for section, size in (
            ("obstacle", (self.obstacle.size_x, self.obstacle.size_y, self.obstacle.height)),
            ("barrier", (self.barrier.thickness, self.barrier.width, self.barrier.height)),
        ):
            need(all(0 < x <= 20 for x in size), f"{section} size", size, "(0, 20] m each")
        need(0 < self.trench.depth <= 5, "trench.depth", self.trench.depth, "(0, 5] m")
        for section in ("obstacle", "barrier", "trench"):  # ahead of the start (time to it: ≥ 0)
            value = getattr(self, section).distance
            need(value > 0, f"{section}.distance", value, "> 0 m (ahead of the start)")
        for key, value in (
            ("obstacle.inner_edge_y", self.obstacle.inner_edge_y),
            ("trench.inner_edge_y", self.trench.inner_edge_y),
            ("trench.lateral_extent", self.trench.lateral_extent),
        ):
            need(0 <= value <= 20, key, value, "0 … 20 m")
        need(
            self.planner.mpc_horizon <= 500 and self.planner.footstep_horizon <= 50,
            "planner horizons",
            (self.planner.mpc_horizon, self.planner.footstep_horizon),
            "mpc_horizon ≤ 500, footstep_horizon ≤ 50",
        )
        w = self.wbc
        need(all(x >= 0 for x in w.weights.values()), "wbc.weights", w.weights, "weights ≥ 0")
        need(
            w.external_wrench_gain * t.control_dt <= 1.0,
            "wbc.external_wrench_gain",
            w.external_wrench_gain,
            f"≤ 1/timing.control_dt = {1.0 / t.control_dt:g} 1/s (its discrete pole 1 − K_O Δt ≥ 0)",
        )
        need(0 < w.torque_limit_fraction <= 1, "wbc.torque_limit_fraction", w.torque_limit_fraction, "(0, 1]")
        need(
            0 <= w.min_normal_force < w.max_normal_force,
            "wbc.min/max_normal_force",
            (w.min_normal_force, w.max_normal_force),
            "0 ≤ min < max",
        )


def _check_finite(obj: object, prefix: str = "") -> None:
    """No NaN or infinite float anywhere in the nested config (``--set`` parses "nan" as a
    float, and a TOML file may hold one): ConfigError naming the key."""
    for f in fields(obj):
        value = getattr(obj, f.name)
        key = f"{prefix}{f.name}"
        if is_dataclass(value) and not isinstance(value, type):
            _check_finite(value, key + ".")
            continue
        if isinstance(value, list) and value and all(is_dataclass(v) for v in value):
            for i, item in enumerate(value):  # e.g. [[pushes]]
                _check_finite(item, f"{key}[{i}].")
            continue
        items = value.items() if isinstance(value, dict) else [(None, value)]
        for sub, item in items:
            values = item if isinstance(item, (tuple, list)) else (item,)
            for x in values:
                if isinstance(x, float) and not math.isfinite(x):
                    name = key if sub is None else f"{key}.{sub}"
                    raise ConfigError(f"{name}={item!r}: expected a finite number")
