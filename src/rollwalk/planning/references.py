"""Re-export of :mod:`rollwalk.references` (the planner → WBC interface) under its planning name."""

from rollwalk.references import ContactPhase, LocomotionMode, TaskReferences

__all__ = ["ContactPhase", "LocomotionMode", "TaskReferences"]
