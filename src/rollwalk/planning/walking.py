"""3-D walking in place with locked wheels: two under-actuated LIPMs (x and y), paper ref. [10].

Both directions use the relative footstep QP of :mod:`rollwalk.planning.footsteps`. In y the
step-length target is the inter-wheel clearance ``d`` and the bounds keep the feet apart; in x
the target is 0 (feet side by side) and the bounds are symmetric (``±step_length_max_x``), so
``s·(−1)^i·Δx_i ∈ [−max, max]`` holds for either support side.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from rollwalk.constants import GRAVITY
from rollwalk.models.lipm import LIPM
from rollwalk.planning.footsteps import FootstepQP


@dataclass(frozen=True)
class WalkingParams:
    """Parameters of the two footstep QPs."""

    com_height: float = 0.54  # z_c [m]
    step_duration: float = 0.3  # T_s [s]
    horizon: int = 3  # N [-]
    clearance_y: float = 0.22  # d [m]
    d_min_y: float = 0.12  # [m]
    d_max_y: float = 0.40  # [m]
    step_length_max_x: float = 0.2  # |Δx| bound [m]
    weight_velocity: float = 1.0  # Q [s^2/m^2]
    weight_step: float = 1.0  # R [1/m^2]
    periodic_targets: bool = True  # FootstepQP docstring
    gravity: float = GRAVITY  # [m/s^2]


class Footholds3D(NamedTuple):
    x: np.ndarray  # (N,) [m]
    y: np.ndarray  # (N,) [m]


class WalkingPlanner3D:
    """Footstep MPC in x and y; see the module docstring."""

    def __init__(self, params: WalkingParams = WalkingParams()) -> None:
        self.params = p = params
        self.lipm = LIPM(p.com_height, p.gravity)
        common = dict(
            com_height=p.com_height,
            step_duration=p.step_duration,
            horizon=p.horizon,
            weight_velocity=p.weight_velocity,
            weight_step=p.weight_step,
            periodic_targets=p.periodic_targets,
            gravity=p.gravity,
        )
        self.qp_y = FootstepQP(clearance=p.clearance_y, d_min=p.d_min_y, d_max=p.d_max_y, **common)
        self.qp_x = FootstepQP(clearance=0.0, d_min=-p.step_length_max_x, d_max=p.step_length_max_x, **common)

    def solve(
        self,
        com_state_x: np.ndarray,
        com_state_y: np.ndarray,
        support_xy: tuple[float, float],
        remaining_time: float,
        support_side: int,
        velocity_ref_xy: tuple[float, float] = (0.0, 0.0),
    ) -> Footholds3D:
        """Future footholds in x and y (each (N,)) [m]; arguments as :meth:`FootstepQP.solve`."""
        fx = self.qp_x.solve(com_state_x, support_xy[0], remaining_time, support_side, velocity_ref_xy[0])
        fy = self.qp_y.solve(com_state_y, support_xy[1], remaining_time, support_side, velocity_ref_xy[1])
        return Footholds3D(fx, fy)
