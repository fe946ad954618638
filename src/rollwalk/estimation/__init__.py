"""rollwalk.estimation: floating-base state estimation from IMU and joint encoders."""

from rollwalk.estimation.config import EstimatorConfig
from rollwalk.estimation.estimator import StateEstimator

__all__ = ["EstimatorConfig", "StateEstimator"]
