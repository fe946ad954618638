"""rollwalk.wbc: prioritized whole-body control over ξ = [q̈, λ] (paper Section IV, eq. 13–22)."""

from rollwalk.wbc.configuration import Configuration
from rollwalk.wbc.controller import TASK_NAMES, WBCConfig, WBCSolution, WholeBodyController
from rollwalk.wbc.hqp import (
    CascadeSolver,
    DaqpHierarchicalSolver,
    Equality,
    HQPError,
    HQPSolution,
    Inequality,
    Level,
    WeightedTask,
)

__all__ = [
    "TASK_NAMES",
    "CascadeSolver",
    "Configuration",
    "DaqpHierarchicalSolver",
    "Equality",
    "HQPError",
    "HQPSolution",
    "Inequality",
    "Level",
    "WBCConfig",
    "WBCSolution",
    "WeightedTask",
    "WholeBodyController",
]
