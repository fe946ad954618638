"""rollwalk.planning: gait state machine, template-model planners and the MotionPlanner."""

from rollwalk.planning.config import PlannerConfig
from rollwalk.planning.footsteps import FootstepQP
from rollwalk.planning.gait import (
    GaitEvent,
    GaitStateMachine,
    GaitStatus,
    HybridWindow,
    PhaseInterval,
    Side,
    plan_hybrid_window,
)
from rollwalk.planning.planner import MotionPlanner, VelocityCommand
from rollwalk.planning.rolling import (
    MPCWithFallback,
    RollingLimits,
    RollingLQR,
    RollingMPC,
    SagittalReference,
)
from rollwalk.planning.swing import Quintic, SwingTrajectory
from rollwalk.planning.walking import WalkingParams, WalkingPlanner3D
from rollwalk.references import ContactPhase, LocomotionMode, TaskReferences

__all__ = [
    "ContactPhase",
    "FootstepQP",
    "GaitEvent",
    "GaitStateMachine",
    "GaitStatus",
    "HybridWindow",
    "LocomotionMode",
    "MPCWithFallback",
    "MotionPlanner",
    "PhaseInterval",
    "PlannerConfig",
    "Quintic",
    "RollingLQR",
    "RollingLimits",
    "RollingMPC",
    "SagittalReference",
    "Side",
    "SwingTrajectory",
    "TaskReferences",
    "VelocityCommand",
    "WalkingParams",
    "WalkingPlanner3D",
    "plan_hybrid_window",
]
