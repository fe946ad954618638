"""The simulator protocol shared by the MuJoCo and PyBullet backends.

States crossing this boundary use **Pinocchio's conventions** (see ``rollwalk.robot.model``):
``q`` with an ``xyzw`` base quaternion and wheels as ``(cos, sin)``, ``v`` with the base twist
in the base frame. Each backend converts to its own simulator's conventions internally.
Joint vectors (12,) follow ``RobotModel.actuated_joint_names``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np

from rollwalk.robot.sensors import SensorReadings  # the robot's sensors; re-exported here
from rollwalk.sim.mismatch import ModelMismatch


@dataclass
class Contact:
    """One contact between a robot body and something else, as the simulator reports it."""

    robot_body: str  # URDF link name, e.g. "left_wheel_link"
    other: str  # "floor", "terrain", or the name of a box ("obstacle", "barrier", ...)
    position_world: np.ndarray  # (3,) [m]
    normal_force: float  # [N]


@dataclass
class SensorNoise:
    """Standard deviations of white noise added to the sensors (zero: perfect sensors)."""

    gyro: float = 0.0  # [rad/s]
    accelerometer: float = 0.0  # [m/s^2]
    orientation: float = 0.0  # [rad] small-angle noise on the IMU orientation
    joint_position: float = 0.0  # [rad]
    joint_velocity: float = 0.0  # [rad/s]
    seed: int = 0
    scale: float = 1.0  # every σ above × this (noise.scale=0: perfect sensors, 2: twice as noisy)


MIN_PHYSICS_DT = 1e-4  # [s] below this a run of seconds takes hours in Python
MAX_PHYSICS_DT = 0.01  # [s] beyond this the wheel contact and 80 rad/s wheels are not resolved


def checked_physics_dt(physics_dt: float, key: str = "physics_dt") -> float:
    """``physics_dt`` [s] as a float, or ConfigError when outside [MIN_PHYSICS_DT, MAX_PHYSICS_DT]."""
    from rollwalk.errors import ConfigError

    value = float(physics_dt)
    if not MIN_PHYSICS_DT <= value <= MAX_PHYSICS_DT:
        raise ConfigError(
            f"{key}={physics_dt!r} is out of range; allowed: {MIN_PHYSICS_DT} … {MAX_PHYSICS_DT} s"
        )
    return value


def resolve_setup(terrain, config) -> tuple:  # noqa: ANN001 - Terrain | None, SimConfig | None
    """The backends' shared set-up: ``(terrain, config, physics_dt [s], ground friction μ)``
    with the defaults filled in and ``physics_dt`` checked."""
    from rollwalk.sim.terrain import Terrain

    terrain = Terrain.flat() if terrain is None else terrain
    config = SimConfig() if config is None else config
    return terrain, config, checked_physics_dt(config.physics_dt), terrain.ground_friction(config.friction)


@dataclass(frozen=True)
class CameraView:
    """A camera following the robot, in MuJoCo's orbit convention: it looks at the pelvis
    lowered by ``target_drop_m`` from ``distance_m`` away, its viewing direction at
    ``azimuth_deg`` about +z from +x and ``elevation_deg`` above the horizon (negative: from
    above). PyBullet's ``computeViewMatrixFromYawPitchRoll`` takes yaw = azimuth − 90°."""

    distance_m: float
    azimuth_deg: float
    elevation_deg: float
    target_drop_m: float = 0.35
    # False: the camera follows x and z only and stays on the world's x axis (y = 0, where every
    # scenario starts), so a sideways motion moves the robot across the image
    follow_y: bool = True

    def target_world(self, pelvis_world: np.ndarray) -> np.ndarray:
        """The point looked at (3,) [m] for the pelvis at ``pelvis_world`` (3,) [m]."""
        target = np.asarray(pelvis_world, float) - [0.0, 0.0, self.target_drop_m]
        if not self.follow_y:
            target[1] = 0.0
        return target

    def eye_world(self, pelvis_world: np.ndarray) -> np.ndarray:
        """The camera's position (3,) [m] for the pelvis at ``pelvis_world`` (3,) [m]."""
        az, el = np.radians(self.azimuth_deg), np.radians(self.elevation_deg)
        forward = np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
        return self.target_world(pelvis_world) - self.distance_m * forward


# The views render() takes (config key video.view). "front" looks back at the robot along −x
# (the camera ahead of it, on the x axis), so lateral motion (Fig. 9–10) runs across the image;
# "rear" is the same from behind (along +x: what lies ahead, e.g. a wall, stays in view and does
# not come between the camera and the robot); "side" looks along +y (from the robot's right);
# "iso" is the default three-quarter view.
CAMERA_VIEWS: dict[str, CameraView] = {
    "iso": CameraView(2.6, 135.0, -15.0),
    "front": CameraView(3.0, 180.0, -12.0, follow_y=False),
    "rear": CameraView(3.0, 0.0, -12.0, follow_y=False),
    "side": CameraView(2.8, 90.0, -10.0),
}


def camera_view(name: str) -> CameraView:
    """The :data:`CAMERA_VIEWS` entry ``name``; ValueError names the choices."""
    try:
        return CAMERA_VIEWS[name]
    except KeyError:
        raise ValueError(f"unknown camera view {name!r}; choose one of {', '.join(CAMERA_VIEWS)}") from None


@dataclass
class SimConfig:
    physics_dt: float = 0.001  # [s]
    friction: float = 1.0  # ground friction coefficient μ
    noise: SensorNoise = field(default_factory=SensorNoise)
    # Largest image render() will be asked for; MuJoCo sizes its offscreen buffer by it (a
    # 1920 × 1080 buffer costs ≈ 100 MB more resident memory than 640 × 480 with Mesa/EGL).
    render_size: tuple[int, int] = (640, 480)  # (width, height) [px]
    # the simulated robot's masses / base CoM differ from the URDF's (rollwalk.sim.mismatch)
    mismatch: ModelMismatch = field(default_factory=ModelMismatch)


@runtime_checkable
class SimBackend(Protocol):
    """A physics simulator running the robot on some terrain."""

    physics_dt: float

    def reset(self, q: np.ndarray, v: np.ndarray | None = None) -> None:
        """Put the robot at Pinocchio configuration ``q`` (nq,) and velocity ``v`` (nv,)."""

    def set_torques(self, tau: np.ndarray) -> None:
        """Joint torques (12,) [N m] applied from the next step on (clamped at the URDF limits)."""

    def step(self, n: int = 1) -> None:
        """Advance ``n`` physics steps of ``physics_dt``."""

    def read_sensors(self) -> SensorReadings:
        """Raw sensor readings at the current time."""

    def ground_truth(self) -> tuple[np.ndarray, np.ndarray]:
        """True state ``(q, v)`` in Pinocchio conventions (for logging and debugging only)."""

    def contacts(self) -> list[Contact]:
        """Current contacts between robot bodies and anything else."""

    def apply_external_force(self, body: str, force_world: np.ndarray, duration_s: float) -> None:
        """Push ``body`` with ``force_world`` (3,) [N] at its origin for ``duration_s``."""

    def render(self, width: int = 640, height: int = 480, view: str = "iso") -> np.ndarray:
        """An RGB image (height, width, 3) uint8 of the scene, the camera following the robot
        from ``view`` (a :data:`CAMERA_VIEWS` name)."""

    def close(self) -> None:
        """Release the simulator."""
