"""Joint position limits as hard acceleration bounds of the whole-body QP.

The paper's WBC bounds torques (15b) but not joint positions; the simulators do enforce the
URDF's limits. The ankle rolls (±0.26 rad) are the tightest: in single support on a point
foot the WBC otherwise plans stance-ankle and hip-yaw motions past them, the simulator's
limit then pushes back with a torque the controller never planned, and the base drifts off
(measured in ``walking``, MuJoCo: both ankle rolls beyond their limits 18–20 % of the time,
up to 0.49 rad, from the fourth step on, when the base roll and pitch began to drift).

Per joint, the acceleration that stops the joint at its limit within the look-ahead ``h``
(constant acceleration from ``q, q̇``) bounds ``q̈``:

    2 (q_min − q − q̇ h) / h²  ≤  q̈  ≤  2 (q_max − q − q̇ h) / h².

A joint already beyond a limit (an impact, or the simulator's own compliance) would need an
arbitrarily large recovery; the bounds are clipped at ``max_recovery`` [rad/s²] so that the
rows never demand more than that and stay compatible with the torque limits.
"""

from __future__ import annotations

import numpy as np

from rollwalk.robot.model import RobotModel
from rollwalk.wbc.configuration import Configuration
from rollwalk.wbc.stack import StackTask


class JointPositionLimits(StackTask):
    """``q̈`` bounds that keep the limited joints inside ``[q_min + margin, q_max − margin]``
    (a hard inequality; its rows select the limited joints' ``q̈``, a constant matrix)."""

    name = "joint_limits"
    hard = True
    inequality = True
    constant_matrix = True

    def __init__(
        self,
        robot: RobotModel,
        horizon_s: float = 0.1,
        max_recovery: float = 100.0,
        margin: float = 0.01,
    ) -> None:
        if not horizon_s > 0.0:
            raise ValueError(f"joint-limit horizon must be > 0 [s], got {horizon_s!r}")
        if not max_recovery > 0.0:
            raise ValueError(f"joint-limit max_recovery must be > 0 [rad/s²], got {max_recovery!r}")
        if not margin >= 0.0:
            raise ValueError(f"joint-limit margin must be >= 0 [rad], got {margin!r}")
        # the revolute joints with finite limits (RobotModel's; the continuous wheels have none)
        limited = [
            k for k, j in enumerate(robot.joints) if j.nq == 1 and np.isfinite(robot.position_lower[k])
        ]
        idx_q = [robot.joints[k].idx_q for k in limited]
        idx_v = [robot.joints[k].idx_v for k in limited]
        lower = robot.position_lower[limited] + margin
        upper = robot.position_upper[limited] - margin
        self.idx_q = np.array(idx_q, dtype=np.int64)
        self.idx_v = np.array(idx_v, dtype=np.int64)
        self.lower_position = lower  # [rad] with the margin
        self.upper_position = upper
        self.horizon_s = float(horizon_s)
        self.max_recovery = float(max_recovery)
        self._gain = 2.0 / self.horizon_s**2
        self.size = len(self.idx_v)
        self._bounds_kernel = _kernels().joint_limit_bounds

    @classmethod
    def build(cls, robot, config) -> list[StackTask]:  # noqa: ANN001
        """None when ``config.joint_limits`` is off."""
        c = config
        if not c.joint_limits:
            return []
        return [cls(robot, c.joint_limit_horizon, c.joint_limit_max_recovery, c.joint_limit_margin)]

    def bounds(self, config: Configuration, upper: np.ndarray, lower: np.ndarray) -> None:
        """The tick's ``q̈`` bounds [rad/s²] into ``upper``, ``lower`` (k,)."""
        q = config.q[self.idx_q]
        drift = q + config.v[self.idx_v] * self.horizon_s
        np.multiply(self.upper_position - drift, self._gain, out=upper)
        np.multiply(self.lower_position - drift, self._gain, out=lower)
        np.maximum(upper, -self.max_recovery, out=upper)
        np.minimum(lower, self.max_recovery, out=lower)
        np.minimum(lower, upper, out=lower)  # a joint beyond both? keep the box non-empty

    def rows(self, config, refs, A, b) -> None:  # noqa: ANN001
        if A is not None:
            A[np.arange(self.size), self.idx_v] = 1.0
        # :meth:`bounds` as one compiled call (tests/wbc/test_joint_limits.py checks they agree)
        self._bounds_kernel(
            config.q, config.v, self.idx_q, self.idx_v, self.upper_position, self.lower_position,
            self.horizon_s, self._gain, self.max_recovery, b[0], b[1],
        )  # fmt: skip


def _kernels():  # noqa: ANN202
    from rollwalk.wbc import configuration_kernels  # numba: imported late

    return configuration_kernels
