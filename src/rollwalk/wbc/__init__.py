"""rollwalk.wbc: prioritized whole-body control over ξ = [q̈, λ, μ] (paper Section IV, eq. 13–22).

The problem is a stack of task objects (:mod:`rollwalk.wbc.tasks`, :mod:`rollwalk.wbc.constraints`,
one :class:`StackTask` class each) placed on priority levels by name through :class:`WBCConfig`,
and stacked by one assembler (:mod:`rollwalk.wbc.assembly`). A task class from outside the
package joins the stack with :func:`register_task` and an entry in ``WBCConfig.levels``.
"""

from rollwalk.wbc.config import TASK_NAMES, WBCConfig
from rollwalk.wbc.configuration import Configuration
from rollwalk.wbc.controller import WBCSolution, WholeBodyController
from rollwalk.wbc.hqp import (
    CascadeSolver,
    Equality,
    HQPError,
    HQPSolution,
    Inequality,
    Level,
    WeightedTask,
)
from rollwalk.wbc.hqp_daqp import DaqpHierarchicalSolver
from rollwalk.wbc.registry import register_task, registered_tasks
from rollwalk.wbc.stack import ContactPattern, StackTask
from rollwalk.wbc.tasks import MotionTask

__all__ = [
    "TASK_NAMES",
    "CascadeSolver",
    "Configuration",
    "ContactPattern",
    "DaqpHierarchicalSolver",
    "Equality",
    "HQPError",
    "HQPSolution",
    "Inequality",
    "Level",
    "MotionTask",
    "StackTask",
    "WBCConfig",
    "WBCSolution",
    "WeightedTask",
    "WholeBodyController",
    "register_task",
    "registered_tasks",
]
