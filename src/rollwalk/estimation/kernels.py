"""Compiled (numba) Kalman step of :class:`rollwalk.estimation.estimator.StateEstimator`.

Why this module exists: the filter's prediction, its robustly weighted velocity measurements
and the contact-height pseudo-measurement are ~150 scalar operations a tick; as Python floats
they were a third of the estimator's tick (its median went from 33–36 µs to 24 µs with them in
one compiled call, on the sensor streams of real runs). The arithmetic is the estimator's,
operation for operation and in the same order (no fast-math), so the estimates are the same
floats; the powers of the noise parameters are taken by the caller, in Python, for the same
reason. The derivation is in the estimator's module docstring.

Compiled on first use and cached on disk (``cache=True``); the estimator loads it when it is made.
"""

from __future__ import annotations

import math

from numba import njit


@njit(cache=True)
def _weighted_mean(meas, use, weight, out):
    """``out`` (3,) = the weighted mean of the rows ``k`` of ``meas`` (2, 3) with ``use[k]``
    (one or two), normalised weights; one row is returned as it is."""
    if use[0] and use[1]:
        wa, wb = weight[0], weight[1]
        s = 1.0 / (wa + wb)
        wa, wb = wa * s, wb * s
        for i in range(3):
            out[i] = wa * meas[0, i] + wb * meas[1, i]
    else:
        k = 0 if use[0] else 1
        for i in range(3):
            out[i] = meas[k, i]


@njit(cache=True)
def kalman_step(
    x,
    a,
    dt,
    q00,
    q01,
    q11,
    contact,
    meas,
    has_meas,
    dz,
    rv,
    g2,
    c2,
    flat,
    contact_height,
    contact_prev,
    height_noise2,
    settle_s,
    settle_left_s,
    max_rejected_ticks,
    rejected_ticks,
    scratch,
):
    """One tick of the per-axis Kalman filter, in place.

    ``x`` (5, 3): rows p, v [world], and the covariance entries P00, P01, P11 of each axis;
    ``a`` (3,) the world acceleration R f + g [m/s²]; ``q00, q01, q11`` the process noise of this
    ``dt``; ``contact`` (2,) the gait's stance flags; ``meas`` (2, 3) the base-velocity
    measurement of each wheel and ``dz`` (2,) its contact-point height relative to the base
    (both valid where ``has_meas``); ``rv`` the velocity measurement variance, ``g2``, ``c2`` the
    squared gate and robust σ; ``flat``: no touchdown heights; ``contact_height`` (2,) and
    ``contact_prev`` (2,) are updated; ``height_noise2`` the height variance; ``settle_s`` [s]
    the window after a touchdown in which a held height can only go down (``settle_left_s`` (2,)
    what is left of it per wheel, updated).

    Returns (consecutive ticks with every stance wheel rejected, measurements rejected this
    tick, whether the filter state is finite). ``scratch`` (3, 3): work rows.
    """
    p, v, P00, P01, P11 = x[0], x[1], x[2], x[3], x[4]
    half_dt2 = 0.5 * dt * dt
    for i in range(3):
        p[i] += v[i] * dt + a[i] * half_dt2
        v[i] += a[i] * dt
        P00[i] += dt * (2.0 * P01[i] + dt * P11[i]) + q00
        P01[i] += dt * P11[i] + q01
        P11[i] += q11

    ix, iy, iz = 1.0 / (P11[0] + rv), 1.0 / (P11[1] + rv), 1.0 / (P11[2] + rv)
    n_stance = 0
    n_accepted = 0
    accepted = scratch[0]  # as flags (0/1) per wheel
    weights = scratch[1]  # the weight each wheel's measurement gets this tick (0: none)
    mean = scratch[2]
    accepted[0] = accepted[1] = 0.0
    weights[0] = weights[1] = 0.0
    for k in range(2):
        if not contact[k] or not has_meas[k]:
            continue
        n_stance += 1
        ex, ey, ez = meas[k, 0] - v[0], meas[k, 1] - v[1], meas[k, 2] - v[2]
        d2 = max(ex * ex * ix, ey * ey * iy, ez * ez * iz)
        if d2 <= g2:
            accepted[k] = 1.0
            n_accepted += 1
            weights[k] = 1.0 if d2 <= c2 else c2 / d2
    rejected = 0
    if n_stance and not n_accepted:
        rejected_ticks += 1
        rejected = n_stance
        if rejected_ticks > max_rejected_ticks:
            for k in range(2):
                if contact[k] and has_meas[k]:
                    accepted[k] = 1.0
                    weights[k] = 1.0
                    n_accepted += 1
            _weighted_mean(meas, accepted > 0.0, weights, mean)
            for i in range(3):
                P11[i] = max(P11[i], (mean[i] - v[i]) ** 2)
    else:
        rejected = n_stance - n_accepted
    if n_accepted:
        rejected_ticks = 0
        total = 0.0
        for k in range(2):
            if accepted[k] > 0.0:
                total += weights[k]
        _weighted_mean(meas, accepted > 0.0, weights, mean)
        rm = rv / total
        for i in range(3):
            innov = mean[i] - v[i]
            S = P11[i] + rm
            k0, k1 = P01[i] / S, P11[i] / S
            p[i] += k0 * innov
            v[i] += k1 * innov
            P00[i] -= k0 * P01[i]
            P01[i] -= k0 * P11[i]
            P11[i] -= k1 * P11[i]

    zsum_h = 0.0
    total = 0.0
    for k in range(2):
        if not has_meas[k]:
            continue
        if contact[k] and not contact_prev[k] and not flat:
            contact_height[k] = p[2] + dz[k]  # touchdown: hold this height
            settle_left_s[k] = settle_s
        elif contact[k] and settle_left_s[k] > 0.0:
            # a scheduled touchdown can come before the wheel reaches the ground, never after
            # it: the lowest height seen while it settles is the ground's
            settle_left_s[k] -= dt
            if p[2] + dz[k] < contact_height[k]:
                contact_height[k] = p[2] + dz[k]
        w = weights[k] if accepted[k] > 0.0 else 0.0
        if w > 0.0:
            zsum_h += w * (contact_height[k] - dz[k])
            total += w
    if total > 0.0:
        S = P00[2] + height_noise2 / total
        innov = zsum_h / total - p[2]
        k0, k1 = P00[2] / S, P01[2] / S
        p[2] += k0 * innov
        v[2] += k1 * innov
        P11[2] -= k1 * P01[2]
        P01[2] -= k0 * P01[2]
        P00[2] -= k0 * P00[2]
    contact_prev[0], contact_prev[1] = contact[0], contact[1]

    finite = True
    for r in range(5):
        for i in range(3):
            if not math.isfinite(x[r, i]):
                finite = False
    return rejected_ticks, rejected, finite
