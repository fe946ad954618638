"""The external generalized force on the floating base: a generalized-momentum observer.

The paper's equation of motion (13) knows only the joint torques and the contact forces. A push
(or any force the model does not have) adds a generalized force ``τ_ext``:

    M(q) q̈ + h(q, q̇) = Sᵀ τ + J_Cᵀ λ + J_μᵀ μ + τ_ext,        h = C(q, q̇) q̇ + g(q).

With the generalized momentum ``p = M q̇`` and ``Ṁ = C + Cᵀ`` (Pinocchio's Coriolis matrix has
this property: ``pin.computeCoriolisMatrix``), ``ṗ = Sᵀ τ + J_Cᵀ λ + J_μᵀ μ + Cᵀ q̇ − g + τ_ext``:
the momentum's rate needs no joint acceleration. The observer of De Luca and Mattone (ICRA 2003)

    r(t) = K_O ( p(t) − ∫₀ᵗ (Sᵀ τ + J_Cᵀ λ + J_μᵀ μ + Cᵀ q̇ − g + r) ds − p(0) )

obeys ``ṙ = K_O (τ_ext − r)`` exactly: each component of ``r`` is ``τ_ext`` through a first-order
low-pass of bandwidth ``K_O`` [1/s], with no other model than the one the controller already has.
The controller's knowledge enters as the known forces: the torques it commanded, and the contact
forces and moments its QP planned for them (no force sensor; a difference between the planned
and the real contact forces is seen as external too, and the WBC then plans new ones with it).

Discrete form, one update per control tick ``k`` (explicit Euler over ``Δt = t_k − t_{k−1}``; the
known forces of tick ``k − 1`` act over that interval):

    I_k = I_{k−1} + Δt (β_{k−1} + r_{k−1}),   β = Sᵀ τ + J_Cᵀ λ + J_μᵀ μ + Cᵀ q̇ − g,
    r_k = K_O (p_k − I_k),                    I_0 = p_0 (r_0 = 0).

Its error on a trajectory without external force is O(Δt) (the integrand's change over a tick),
zero at rest; ``tests/wbc/test_momentum_observer.py`` checks both, and a constant force
recovered, on Pinocchio's own forward dynamics. When the known forces of a tick are unknown (the
QP fell back: no planned λ) the observer restarts (``r = 0``, ``I = p``) at the next tick.

Only the six floating-base rows are kept (``BASE_ROWS``): they are the whole robot's
Newton–Euler equations (the base rows of ``p`` are its total spatial momentum in the base
frame), in which a push anywhere on the robot appears as its wrench transported to the base;
and they are the rows of the WBC's level-0 dynamics (15a) that take its force
(:meth:`MomentumObserver.force_beyond`, :meth:`Configuration.add_external_generalized_force`).
The base rows of ``τ_ext`` are, with Pinocchio's free-flyer velocity ``[v_base_local,
ω_base_local]``, the external force and its moment about the base origin, both in the base frame.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

BASE_ROWS = 6  # the free-flyer's rows of the equation of motion


class MomentumObserver:
    """``τ̂_ext`` of the floating base [N, N m] from the estimated state, the commanded torques and
    the planned contact forces (module docstring). ``gain`` K_O [1/s], > 0 and below ``2/Δt``
    (the discrete filter's pole is ``1 − K_O Δt``).

    Per tick: :meth:`observe` with the state (its mass matrix given, it is the WBC's own), then
    :meth:`applied` with the known generalized force of the torques the tick commands. ``estimate``
    (nv,) is the last output, zero outside the six base rows."""

    def __init__(self, model: pin.Model, gain: float) -> None:
        if not (math.isfinite(gain) and gain > 0.0):
            raise ValueError(f"momentum observer: gain must be > 0, got {gain!r}")
        self.model = model
        self.data = model.createData()  # its own: the WBC's Configuration owns views of its data
        self.gain = float(gain)
        n = BASE_ROWS
        self.estimate = np.zeros(model.nv)
        self._r = self.estimate[:n]  # the base rows r_k (a view)
        self._p = np.zeros(n)  # p_k
        self._integral = np.zeros(n)  # I_k
        self._beta = np.zeros(n)  # β of the last tick: Cᵀ q̇ − g + the applied forces
        self._drift = np.zeros(n)  # Cᵀ q̇ − g at the last observed state
        self._step = np.zeros(n)
        self._shrunk = np.zeros(model.nv)
        self._time_s = math.nan  # of the last observe (NaN: none yet)
        self._known = False  # β of the last tick is complete (its applied forces were given)

    def reset(self) -> None:
        self._r.fill(0.0)
        self._time_s = math.nan
        self._known = False

    def observe(self, time_s: float, q: np.ndarray, v: np.ndarray, M: np.ndarray) -> np.ndarray:
        """Update with the state ``(q, v)`` at ``time_s`` [s] and its mass matrix ``M`` (nv, nv);
        returns ``estimate`` (nv,) (overwritten by the next call)."""
        n, r, integral = BASE_ROWS, self._r, self._integral
        p = np.dot(M[:n], v, out=self._p)
        dt = time_s - self._time_s
        if not math.isfinite(self._time_s):  # the first tick: I_0 = p_0
            integral[:] = p
            r.fill(0.0)
        elif self._known and dt > 0.0:  # I_k = I_{k-1} + Δt (β_{k-1} + r_{k-1}); r_k = K (p_k − I_k)
            np.add(self._beta, r, out=self._step)
            self._step *= dt
            integral += self._step
            np.subtract(p, integral, out=r)
            r *= self.gain
        else:  # no time passed since the last tick: r held, I re-anchored to it
            np.subtract(p, r / self.gain, out=integral)
        self._time_s = time_s
        # Cᵀ q̇ − g at this state (its base rows), for the interval that starts now
        model, data = self.model, self.data
        C = pin.computeCoriolisMatrix(model, data, q, v)
        np.dot(v, C[:, :n], out=self._drift)
        self._drift -= pin.computeGeneralizedGravity(model, data, q)[:n]
        self._known = False
        if not math.isfinite(float(r @ r) + float(self._drift @ self._drift)):
            self.reset()  # a finite but absurd state overflowed (M q̇, Cᵀ q̇): start again from 0
        return self.estimate

    def applied(self, generalized_force: np.ndarray | None) -> None:
        """The known generalized force ``Sᵀ τ + J_Cᵀ λ + J_μᵀ μ`` (nv,) acting from the state of
        the last :meth:`observe` until the next; None (or non-finite): unknown this tick, and
        the estimate restarts from 0 at the next :meth:`observe` (no planned λ to integrate; a
        held estimate would keep acting on the QP that has just failed)."""
        if generalized_force is None:
            self.reset()
            return
        base = generalized_force[:BASE_ROWS]
        if not math.isfinite(float(base @ base)):
            self.reset()
            return
        np.add(self._drift, base, out=self._beta)
        self._known = True

    def force_beyond(self, threshold: float) -> np.ndarray:
        """The estimate's force (its first three base rows) with its magnitude reduced by
        ``threshold`` [N] (soft thresholding: zero below it, direction kept), the moment rows
        and the rest zero: what the WBC's dynamics take (``WholeBodyController``). (nv,),
        overwritten by the next call."""
        out = self._shrunk
        x, y, z = self._r[0:3]
        size = math.sqrt(x * x + y * y + z * z)
        scale = 1.0 - threshold / size if size > threshold else 0.0
        out[0:3] = (scale * x, scale * y, scale * z)
        return out

    def wrench_world(self, rotation: np.ndarray) -> np.ndarray:
        """The base rows of ``estimate`` as a world-aligned wrench (6,): force [N] and moment
        about the base origin [N m]; ``rotation`` (3, 3) base-to-world. A new array."""
        return (rotation @ self._r.reshape(2, 3).T).T.ravel()
