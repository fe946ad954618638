"""Swing wheel-centre trajectories: lift, (optionally) clear an obstacle, land on the foothold.

Per axis, quintic (minimum-jerk) segments with position, velocity and acceleration continuity:

* z: rise from the lift-off height to ``max(z_start, z_land) + lift_height`` during the first
  ``rise_fraction·T``, hold, descend during the last ``rise_fraction·T`` (zero vertical
  velocity and acceleration at lift-off, apex and touchdown). ``rise_fraction = 0.5`` is the
  classic up-down profile; smaller values reach clearance height sooner (obstacles).
* y (and x in walking): from the lift-off state to the foothold, zero velocity and acceleration
  at touchdown. :meth:`SwingTrajectory.retarget` refits it from the *current* sampled state to a
  new foothold over the remaining time, so MPC updates never make the reference jump.
* x in hybrid mode (``follow_x=True``): the wheel travels with the robot; the trajectory is an
  offset quintic (from the lift-off offset to ``target − x_follow``, usually 0) added to the
  forward reference ``x_follow(t)`` the caller passes to :meth:`SwingTrajectory.sample`.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np


class Quintic:
    """Quintic ``p(τ)``, ``τ ∈ [0, T]``, from ``(p0, v0, a0)`` to ``(p1, v1, a1)``; clamped outside."""

    __slots__ = ("T", "c", "p1", "v1", "a1")

    def __init__(
        self, T: float, p0: float, v0: float, a0: float, p1: float, v1: float = 0.0, a1: float = 0.0
    ) -> None:
        if not T > 0.0:
            raise ValueError(f"quintic duration must be > 0 [s], got {T!r}")
        self.T = T
        T2, T3 = T * T, T * T * T
        h = p1 - p0
        c3 = (20 * h - (8 * v1 + 12 * v0) * T - (3 * a0 - a1) * T2) / (2 * T3)
        c4 = (-30 * h + (14 * v1 + 16 * v0) * T + (3 * a0 - 2 * a1) * T2) / (2 * T3 * T)
        c5 = (12 * h - 6 * (v1 + v0) * T - (a0 - a1) * T2) / (2 * T3 * T2)
        self.c = (p0, v0, 0.5 * a0, c3, c4, c5)
        self.p1, self.v1, self.a1 = p1, v1, a1

    def __call__(self, tau: float) -> tuple[float, float, float]:
        """``(p, ṗ, p̈)`` at ``τ`` [s]; beyond ``T`` it continues with the end state (constant velocity)."""
        if tau > self.T:
            dt = tau - self.T
            return self.p1 + self.v1 * dt, self.v1, 0.0
        tau = max(tau, 0.0)
        c0, c1, c2, c3, c4, c5 = self.c
        p = c0 + tau * (c1 + tau * (c2 + tau * (c3 + tau * (c4 + tau * c5))))
        v = c1 + tau * (2 * c2 + tau * (3 * c3 + tau * (4 * c4 + tau * 5 * c5)))
        a = 2 * c2 + tau * (6 * c3 + tau * (12 * c4 + tau * 20 * c5))
        return p, v, a


class SwingSample(NamedTuple):
    position: np.ndarray  # (3,) [m] world
    velocity: np.ndarray  # (3,) [m/s]
    acceleration: np.ndarray  # (3,) [m/s^2]


class SwingTrajectory:
    """Wheel-centre swing from lift-off to touchdown at ``start_time_s + duration_s``.

    Args:
        start_position: wheel centre at lift-off (3,) [m].
        target_position: wheel centre at touchdown (3,) [m]; with ``follow_x`` its x is an
            offset from ``x_follow`` at touchdown (0: beside the stance wheel).
        start_time_s, duration_s: lift-off time and swing duration ``T`` [s].
        lift_height: apex above ``max(z_start, z_land)`` [m]; to clear a box of height ``h``
            with margin ``m`` from flat ground, ``lift_height = h + m`` (the centre is ``r``
            above the wheel's lowest point on both sides of that inequality).
        rise_fraction: share of ``T`` spent rising (and descending), in (0, 0.5].
        start_velocity: wheel-centre velocity at lift-off (3,) [m/s] (x, y used), default 0.
        follow_x: x is relative to a forward reference passed to :meth:`sample`.
        x_follow_start: ``x_follow`` at lift-off [m] (needed with ``follow_x``).
        retarget_cutoff: retargets in the last ``retarget_cutoff·T`` are ignored [-] (a late
            foothold change would need unbounded accelerations).
    """

    def __init__(
        self,
        start_position: np.ndarray,
        target_position: np.ndarray,
        start_time_s: float,
        duration_s: float,
        lift_height: float,
        rise_fraction: float = 0.5,
        start_velocity: np.ndarray | None = None,
        follow_x: bool = False,
        x_follow_start: float = 0.0,
        retarget_cutoff: float = 0.2,
    ) -> None:
        start = np.asarray(start_position, dtype=float)
        target = np.asarray(target_position, dtype=float)
        if start.shape != (3,) or target.shape != (3,):
            raise ValueError("start_position and target_position must have shape (3,)")
        if not (np.all(np.isfinite(start)) and np.all(np.isfinite(target))):
            raise ValueError("swing start and target must be finite")
        if not (math.isfinite(duration_s) and duration_s > 0.0):
            raise ValueError(f"duration_s must be > 0 [s], got {duration_s!r}")
        if not (0.0 < rise_fraction <= 0.5):
            raise ValueError(f"rise_fraction must be in (0, 0.5], got {rise_fraction!r}")
        if not (math.isfinite(lift_height) and lift_height >= 0.0):
            raise ValueError(f"lift_height must be >= 0 [m], got {lift_height!r}")
        vel = np.zeros(3) if start_velocity is None else np.asarray(start_velocity, dtype=float)
        self.start_time_s = float(start_time_s)
        self.duration_s = T = float(duration_s)
        self.end_time_s = self.start_time_s + T
        self.lift_height = float(lift_height)
        self.rise_fraction = float(rise_fraction)
        self.follow_x = follow_x
        self.retarget_cutoff = float(retarget_cutoff)
        self.target_position = target.copy()
        x0 = start[0] - x_follow_start if follow_x else start[0]
        self._x = Quintic(T, x0, 0.0 if follow_x else vel[0], 0.0, target[0])
        self._x_t0 = self.start_time_s
        self._y = Quintic(T, start[1], vel[1], 0.0, target[1])
        self._y_t0 = self.start_time_s
        self.apex_z = max(start[2], target[2]) + self.lift_height
        Tr = self.rise_fraction * T
        self._rise = Quintic(Tr, start[2], 0.0, 0.0, self.apex_z)
        self._fall = Quintic(Tr, self.apex_z, 0.0, 0.0, target[2])
        self._fall_t0 = self.end_time_s - Tr

    def retarget(self, time_s: float, target_position: np.ndarray | tuple[float, float, float]) -> bool:
        """Move the touchdown point (x, y; z if the descent has not begun) without jumps.

        Returns False (and changes nothing) in the last ``retarget_cutoff·T`` of the swing.
        """
        tx, ty, tz = (float(v) for v in target_position)
        if not (math.isfinite(tx) and math.isfinite(ty) and math.isfinite(tz)):
            raise ValueError(f"swing target must be finite, got {target_position!r}")
        remaining = self.end_time_s - time_s
        if remaining <= self.retarget_cutoff * self.duration_s:
            return False
        if time_s <= self.start_time_s:
            time_s = self.start_time_s
            remaining = self.duration_s
        tau_x, tau_y = time_s - self._x_t0, time_s - self._y_t0
        self._x = Quintic(remaining, *self._x(tau_x), tx)
        self._y = Quintic(remaining, *self._y(tau_y), ty)
        self._x_t0 = self._y_t0 = time_s
        if time_s < self._fall_t0 and tz != self.target_position[2]:
            self._fall = Quintic(self._fall.T, self.apex_z, 0.0, 0.0, tz)
        self.target_position = np.array((tx, ty, tz))
        return True

    def height(self, time_s: float) -> tuple[float, float, float]:
        """``(z, ż, z̈)`` of the wheel centre at ``time_s``."""
        if time_s < self._fall_t0:
            return self._rise(time_s - self.start_time_s)
        return self._fall(time_s - self._fall_t0)

    def sample(self, time_s: float, x_follow: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> SwingSample:
        """Wheel-centre reference at ``time_s``; ``x_follow = (x, ẋ, ẍ)`` of the forward
        reference (only with ``follow_x``). Before lift-off / after touchdown: end states held."""
        px, vx, ax = self._x(time_s - self._x_t0)
        if self.follow_x:
            px, vx, ax = px + x_follow[0], vx + x_follow[1], ax + x_follow[2]
        py, vy, ay = self._y(time_s - self._y_t0)
        pz, vz, az = self.height(time_s)
        return SwingSample(np.array((px, py, pz)), np.array((vx, vy, vz)), np.array((ax, ay, az)))

    def sample_tuple(
        self, time_s: float, x_follow: tuple[float, float, float] = (0.0, 0.0, 0.0)
    ) -> tuple[tuple[float, float, float], tuple[float, float, float], tuple[float, float, float]]:
        """As :meth:`sample`, as plain ``((x, y, z), (ẋ, ẏ, ż), (ẍ, ÿ, z̈))`` tuples (fast path)."""
        px, vx, ax = self._x(time_s - self._x_t0)
        if self.follow_x:
            px, vx, ax = px + x_follow[0], vx + x_follow[1], ax + x_follow[2]
        py, vy, ay = self._y(time_s - self._y_t0)
        pz, vz, az = self.height(time_s)
        return (px, py, pz), (vx, vy, vz), (ax, ay, az)

    def time_above(self, height: float) -> tuple[float, float] | None:
        """``(t_up, t_down)`` [s]: the interval in which the centre is at or above ``height`` [m]
        (None if it never is). The profile is monotone up, flat, monotone down."""
        if self.apex_z < height:
            return None
        t_up = _bisect(lambda t: self._rise(t)[0] - height, 0.0, self._rise.T) + self.start_time_s
        t_down = _bisect(lambda t: height - self._fall(t)[0], 0.0, self._fall.T) + self._fall_t0
        return t_up, t_down


def obstacle_margin(
    speed: float,
    step_duration: float,
    lift_height: float,
    rise_fraction: float,
    obstacle_height: float,
    wheel_radius: float,
    clearance: float = 0.01,
) -> float:
    """x margin [m] to pass to :func:`rollwalk.planning.gait.plan_hybrid_window` for a box.

    With the z profile of :class:`SwingTrajectory` (lift ``lift_height`` [m] from flat ground,
    ``rise_fraction`` of ``step_duration`` [s] rising), the wheel's lowest point is above
    ``obstacle_height + clearance`` [m] from ``t_up`` after lift-off until ``t_up`` before
    touchdown; meanwhile it travels ``speed·t_up`` [m]. The margin adds the wheel radius (its
    front reaches the box ``r`` before its centre does).

    Raises:
        ValueError: the lift is too low to clear the obstacle.
    """
    need = obstacle_height + clearance
    if not lift_height > need:
        raise ValueError(
            f"lift_height {lift_height} m cannot clear {obstacle_height} m + {clearance} m clearance"
        )
    rise = Quintic(rise_fraction * step_duration, 0.0, 0.0, 0.0, lift_height)
    t_up = _bisect(lambda t: rise(t)[0] - need, 0.0, rise.T)
    return wheel_radius + speed * t_up


def _bisect(f, lo: float, hi: float, iters: int = 60) -> float:
    """Root of an increasing ``f`` on [lo, hi] (returns an end if there is no sign change)."""
    if f(lo) >= 0.0:
        return lo
    if f(hi) <= 0.0:
        return hi
    for _ in range(iters):
        mid = 0.5 * (lo + hi)
        if f(mid) < 0.0:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)
