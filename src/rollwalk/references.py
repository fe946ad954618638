"""What the motion planner hands the whole-body controller every tick.

The interface between two sibling layers (``rollwalk.planning`` produces it, ``rollwalk.wbc``
consumes it), so it lives below both; ``rollwalk.planning`` re-exports these names.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field

import numpy as np


class ContactPhase(enum.Enum):
    """Contact states of Fig. 3: double, left and right support."""

    DS = "double_support"
    LS = "left_support"
    RS = "right_support"

    @property
    def wheel_contact(self) -> tuple[bool, bool]:
        """(left, right) wheel on the ground."""
        return _WHEEL_CONTACT[self._value_]  # by value: a str's hash is cached, an Enum's is not


_WHEEL_CONTACT = {
    ContactPhase.DS.value: (True, True),
    ContactPhase.LS.value: (True, False),
    ContactPhase.RS.value: (False, True),
}


class LocomotionMode(enum.Enum):
    ROLL = "roll"  # DS only, Cart-LIPM in x
    WALK = "walk"  # alternating LS/RS, wheels locked, under-actuated LIPM in x and y
    HYBRID = "hybrid"  # alternating LS/RS, stance wheel rolls (Cart-LIPM x, footstep MPC y)


def _zeros3() -> np.ndarray:
    return np.zeros(3)


def _zeros23() -> np.ndarray:
    return np.zeros((2, 3))


@dataclass
class TaskReferences:
    """Per-tick task references in the world frame (the planner's output, docs/architecture.md).

    Wheel arrays have rows (left, right). For a stance wheel the wheel-centre reference is a
    soft target (its motion is bound by the rolling constraint); for a swing wheel it is the
    swing trajectory of ``rollwalk.planning.swing``.
    """

    time_s: float = 0.0
    mode: LocomotionMode = LocomotionMode.ROLL
    phase: ContactPhase = ContactPhase.DS
    phase_time_left_s: float = float("inf")
    com_position_world: np.ndarray = field(default_factory=_zeros3)  # [m]
    com_velocity_world: np.ndarray = field(default_factory=_zeros3)  # [m/s]
    com_acceleration_world: np.ndarray = field(default_factory=_zeros3)  # [m/s^2]
    base_rotation_world: np.ndarray = field(default_factory=lambda: np.eye(3))  # (3, 3)
    base_angular_velocity_world: np.ndarray = field(default_factory=_zeros3)  # [rad/s]
    wheel_centre_position_world: np.ndarray = field(default_factory=_zeros23)  # [m]
    wheel_centre_velocity_world: np.ndarray = field(default_factory=_zeros23)  # [m/s]
    wheel_centre_acceleration_world: np.ndarray = field(default_factory=_zeros23)  # [m/s^2]
    # [rad] (2,) yaw of each wheel's rolling direction in the world (0: along world x, the paper's
    # no-steering assumption); the WBC's wheel-heading task tracks it
    wheel_heading_world: np.ndarray = field(default_factory=lambda: np.zeros(2))
    # [rad/s] (2,) its rate (steering: the yaw-rate command, rollwalk.planning.heading); a stance
    # wheel pivoting at this rate meets the tyre's scrub moment (WBCConfig.pivot_scrub_coefficient)
    wheel_heading_rate_world: np.ndarray = field(default_factory=lambda: np.zeros(2))
    wheels_locked: bool = False  # walking: the wheels must not spin (point feet)
    posture_joint_positions: np.ndarray | None = None  # (12,) [rad]; None: the robot's nominal
    zmp_position_world: np.ndarray = field(default_factory=_zeros3)  # planner's ZMP / wheel-contact target
    footholds_y_world: np.ndarray = field(default_factory=lambda: np.zeros(0))  # planned y_p,1..N [m]

    @property
    def wheel_contact(self) -> tuple[bool, bool]:
        return self.phase.wheel_contact
