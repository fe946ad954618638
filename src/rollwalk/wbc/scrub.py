"""The tyre's pivot scrub: the ground moment that resists a stance wheel turning about the normal.

The paper's contact is a point: a wheel can pivot on it for free. A cylindrical tyre of width
``w`` touches the ground along a line (both simulators put contact points across it), and to
turn its heading the edges must slide: the ground answers with a moment ``μ_s (w/2) f_z``
against the pivot rate. Turning at 0.5 rad/s without a model of it, the hip-yaw torques the
WBC plans for the lower legs' small yaw inertia cannot move the wheels: the legs twist by
0.3 rad, the wheels keep their heading and the base turns above them (MuJoCo, measured).

How large ``μ_s`` is depends on the tyre and the ground — and on the simulator: MuJoCo's
multi-point cylinder contact scrubs with ``μ_s ≈ 0.75`` (a fixed coefficient of 0.45 lagged,
1.0 led), PyBullet's contact hardly at all (a fixed 0.35 drove its wheels ahead of the base
until one slipped). So the controller *estimates* it (:class:`PivotScrubObserver`): an adaptive
Coulomb model. While a stance wheel is planned to pivot, its heading lag behind the target
(the wheel-heading task's error, as an angle) raises ``μ̂_s`` and a lead lowers it,
``dμ̂_s/dt = γ δ sign(ψ̇*)``, clipped to ``[0, max]``; the moment ``μ̂_s (w/2) f_z
tanh(ψ̇*/ε)`` then rides on the normal force in the equation of motion
(:meth:`Configuration.set_pivot_scrub`). At a constant scrub this is integral action on the
heading error, scaled by the normal force and signed by the pivot direction; with ψ̇* = 0 (no
steering) there is no moment and nothing is learnt.
"""

from __future__ import annotations

import math

import numpy as np

from rollwalk.references import TaskReferences

__all__ = ["PivotScrubObserver"]


class PivotScrubObserver:
    """``μ̂_s``, one tyre–ground coefficient (module docstring); :meth:`arms` gives the signed
    moment arms [m] ``μ̂_s (w/2) tanh(ψ̇*/ε)`` of the stance wheels (``μ_n = −arm · f_z``), or None when no
    stance wheel is to pivot."""

    def __init__(
        self,
        num_wheels: int,
        tyre_width: float,
        initial: float = 0.0,
        gain: float = 15.0,
        maximum: float = 1.5,
        rate_scale: float = 0.05,
        align_gain: float = 5.0,
    ) -> None:
        self.half_width = 0.5 * float(tyre_width)  # [m]
        self.initial = float(initial)
        self.gain = float(gain)  # γ [1/(rad s)]
        self.maximum = float(maximum)
        self.rate_scale = float(rate_scale)  # ε [rad/s]
        self.align_gain = float(align_gain)  # k [1/s]: the pivot rate asked for per rad of lag
        self.coefficient = np.full(num_wheels, self.initial)  # μ̂_s per wheel [-]
        self._arms = np.zeros(num_wheels)
        self._lags = np.zeros(num_wheels)
        self._time_s: float | None = None

    def reset(self) -> None:
        self.coefficient[:] = self.initial
        self._time_s = None

    def arms(self, time_s: float, refs: TaskReferences, wheel_axis: np.ndarray) -> np.ndarray | None:
        """Update ``μ̂_s`` from the wheels' axes ``wheel_axis`` (N, 3) (world) and return the arms.

        The pivot rate a stance wheel is asked for is its target's rate plus ``align_gain``
        times its lag (the heading task's k_p/k_d: the rate at which it closes an error): once
        ``μ̂_s`` has been learnt in a turn, a wheel left misaligned after it is pivoted back
        against the scrub too (without that, 0.03 rad of toe remained after an S-curve at
        1.5 m/s, the legs spread and the robot fell, MuJoCo). ``μ̂_s`` is learnt only while the
        command turns: a run that never steers never gets a scrub moment."""
        rates = refs.wheel_heading_rate_world
        previous, self._time_s = self._time_s, float(time_s)
        # any() on Python floats: np.any's truth (a NaN counts) without its ~2 µs wrapper, twice a tick
        turning = any(rates.tolist())
        if not turning and not any(self.coefficient.tolist()):
            return None
        if not all(refs.wheel_contact):
            # single support: the stance wheel is not to pivot (it rolls straight, the robot
            # turns step by step, rollwalk.planning.heading); a scrub moment fed forward there
            # pivoted it toward its held heading and the hybrid gait fell (MuJoCo, 0.15 rad/s)
            return None
        dt = 0.0 if previous is None else min(max(time_s - previous, 0.0), 0.05)
        headings = refs.wheel_heading_world
        arms = self._arms
        lags = self._lags
        learn, n = 0.0, 0
        for i, in_contact in enumerate(refs.wheel_contact):
            lags[i] = 0.0
            if not in_contact:
                continue
            c, s = math.cos(headings[i]), math.sin(headings[i])
            y0, y1 = float(wheel_axis[i, 0]), float(wheel_axis[i, 1])
            along, across = c * y0 + s * y1, c * y1 - s * y0  # f̂·ŷ, ĝ·ŷ (± 1 for either axle sign)
            lags[i] = math.atan2(along, abs(across)) * (1.0 if across >= 0.0 else -1.0)  # ψ* − ψ [rad]
            rate = float(rates[i])
            if rate != 0.0:
                learn += lags[i] * math.copysign(1.0, rate)
                n += 1
        if n:  # one tyre–ground coefficient: the stance wheels' mean lag (a toe-in or -out cancels)
            mu = self.coefficient[0] + self.gain * (learn / n) * dt
            if math.isfinite(mu):  # a non-finite reference teaches nothing (and is not kept)
                self.coefficient[:] = min(max(mu, 0.0), self.maximum)
        for i, in_contact in enumerate(refs.wheel_contact):
            if not in_contact:
                arms[i] = 0.0
                continue
            pivot = float(rates[i]) + self.align_gain * lags[i]  # [rad/s] asked of the wheel
            arms[i] = self.coefficient[i] * self.half_width * math.tanh(pivot / self.rate_scale)
        return arms
