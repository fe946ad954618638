"""rollwalk.estimation: floating-base state estimation from IMU and joint encoders."""

from rollwalk.estimation.estimator import EstimatorConfig, StateEstimator

__all__ = ["EstimatorConfig", "StateEstimator"]
