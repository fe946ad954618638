"""State-estimator settings (:class:`EstimatorConfig`): noise models, the contact-height
reference, the outlier handling; validated on construction and by the estimator."""

from __future__ import annotations

import math
from dataclasses import dataclass

from rollwalk.errors import ConfigError

_HEIGHT_REFERENCES = ("touchdown", "flat")


@dataclass
class EstimatorConfig:
    """Noise model and options of :class:`StateEstimator`.

    The Kalman filter's process noise is a continuous white acceleration of density
    ``acceleration_noise_density`` on each world axis (it covers accelerometer noise, IMU tilt
    errors and everything unmodelled); measurement noises are per tick.
    """

    acceleration_noise_density: float = 0.2  # [m/s^2/sqrt(Hz)] process noise on the base acceleration
    kinematic_velocity_noise: float = 0.05  # [m/s] std of one stance wheel's base-velocity measurement
    contact_height_noise: float = 0.005  # [m] std of one stance wheel's contact-height pseudo-measurement
    height_reference: str = "touchdown"  # "touchdown": height held from touchdown; "flat": ground_height
    ground_height: float = 0.0  # [m] ground height for height_reference="flat"
    # [s] after a touchdown, the held height follows the wheel down (never up) for this long: the
    # gait's touchdown is scheduled, and a wheel still a few mm up would otherwise ratchet the
    # base height estimate up by that much at every step; 0: hold the height at the switch
    touchdown_settle_s: float = 0.0
    orientation_imu_weight: float = (
        0.1  # complementary filter: IMU quaternion's weight in (0, 1]; 1: IMU only
    )
    velocity_robust_sigma: float = 3.0  # beyond this [σ] a wheel's velocity noise is inflated by (d/σ)²
    velocity_gate_sigma: float = 8.0  # reject a wheel whose velocity innovation exceeds this [σ]; inf: off
    max_rejected_ticks: int = 50  # ticks with every stance wheel rejected before the filter re-locks on them
    initial_position_std: float = 1e-3  # [m] prior std of the reset base position
    initial_velocity_std: float = 0.05  # [m/s] prior std of the reset base velocity

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> None:
        """Range checks (also run by :class:`StateEstimator`, after any override); raises ConfigError."""
        positive = {
            "acceleration_noise_density": self.acceleration_noise_density,
            "kinematic_velocity_noise": self.kinematic_velocity_noise,
            "contact_height_noise": self.contact_height_noise,
            "velocity_gate_sigma": self.velocity_gate_sigma,
            "velocity_robust_sigma": self.velocity_robust_sigma,
            "initial_position_std": self.initial_position_std,
            "initial_velocity_std": self.initial_velocity_std,
        }
        for name, value in positive.items():
            if not (isinstance(value, (int, float)) and value > 0 and not math.isnan(value)):
                raise ConfigError(f"estimator.{name} must be a positive number, got {value!r}")
            if name not in ("velocity_gate_sigma", "velocity_robust_sigma") and math.isinf(value):
                raise ConfigError(f"estimator.{name} must be finite, got {value!r}")
        if self.height_reference not in _HEIGHT_REFERENCES:
            raise ConfigError(
                f"estimator.height_reference must be one of {', '.join(_HEIGHT_REFERENCES)}, "
                f"got {self.height_reference!r}"
            )
        if not (math.isfinite(self.touchdown_settle_s) and self.touchdown_settle_s >= 0.0):
            raise ConfigError(
                f"estimator.touchdown_settle_s must be finite and ≥ 0 [s], got {self.touchdown_settle_s!r}"
            )
        if not math.isfinite(self.ground_height):
            raise ConfigError(f"estimator.ground_height must be finite, got {self.ground_height!r}")
        if not (0.0 < self.orientation_imu_weight <= 1.0):
            raise ConfigError(
                f"estimator.orientation_imu_weight must be in (0, 1], got {self.orientation_imu_weight!r}"
            )
        if not (isinstance(self.max_rejected_ticks, int) and self.max_rejected_ticks >= 1):
            raise ConfigError(
                f"estimator.max_rejected_ticks must be an integer >= 1, got {self.max_rejected_ticks!r}"
            )
