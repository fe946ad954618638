"""The Cart-LIPM offset observer (rollwalk.planning.offset_observer) on a Cart-LIPM plant whose
model is wrong in the two ways the observer models: a CoM offset d and a wheel-acceleration
bias b (ẍ_c = ω² (x_c − x_p − d), ẍ_p = u + b). The plain reference settles at the wrong
speed; the observed one at v*."""

from __future__ import annotations

import numpy as np
import pytest

from rollwalk.models.cart_lipm import CartLIPM
from rollwalk.planning.config import PlannerConfig
from rollwalk.planning.offset_observer import (
    ObservedSagittalReference,
    OffsetObserver,
    make_sagittal_reference,
)
from rollwalk.planning.rolling import RollingLQR, SagittalReference

V_REF = 1.0


def _roll(reference: SagittalReference, d: float, b: float, seconds: float = 25.0) -> np.ndarray:
    """Closed loop: re-plan every 10 ms from the plant's state, the plant's wheel follows the
    sampled ẍ_p plus the bias; returns the CoM velocity every 10 ms."""
    w2 = reference.model.omega**2
    x_c = xd_c = x_p = xd_p = 0.0
    dt, speeds = 0.001, []
    for k in range(int(seconds / dt)):
        t = k * dt
        if k % 10 == 0:
            reference.replan(t, x_c, xd_c, x_p, V_REF if t > 0.5 else 0.0)
            speeds.append(xd_c)
        u = reference.sample(t).zmp_acceleration
        xdd_c = w2 * (x_c - x_p - d)
        x_c, xd_c = x_c + xd_c * dt + 0.5 * xdd_c * dt * dt, xd_c + xdd_c * dt
        x_p, xd_p = x_p + xd_p * dt + 0.5 * (u + b) * dt * dt, xd_p + (u + b) * dt
    return np.array(speeds)


def _controller(model: CartLIPM) -> RollingLQR:
    c = PlannerConfig()
    return RollingLQR(model, np.diag(c.lqr_q), c.lqr_r, input_limit=c.wheel_acceleration_max)


@pytest.mark.parametrize(("d", "b"), [(0.0, -0.7), (0.01, 0.0), (-0.005, 0.5)])
def test_observer_removes_the_steady_speed_error(d: float, b: float) -> None:
    model = CartLIPM(0.54)
    plain = _roll(SagittalReference(model, _controller(model)), d, b)
    observed_ref = make_sagittal_reference(model, _controller(model), PlannerConfig())
    assert isinstance(observed_ref, ObservedSagittalReference)
    observed = _roll(observed_ref, d, b)
    assert abs(plain[-200:].mean() - V_REF) > 0.03  # the model error shows without the observer
    assert abs(observed[-200:].mean() - V_REF) < 0.005
    assert observed_ref.observer.offset == pytest.approx(d, abs=2e-3)
    assert observed_ref.observer.input_bias == pytest.approx(b, abs=0.05)


def test_no_model_error_no_change() -> None:
    model = CartLIPM(0.54)
    plain = _roll(SagittalReference(model, _controller(model)), 0.0, 0.0, seconds=6.0)
    observed = _roll(
        make_sagittal_reference(model, _controller(model), PlannerConfig()), 0.0, 0.0, seconds=6.0
    )
    np.testing.assert_allclose(observed, plain, atol=0.02)
    assert abs(observed[-50:].mean() - V_REF) < 1e-3


def test_the_observer_can_be_switched_off() -> None:
    model = CartLIPM(0.54)
    ref = make_sagittal_reference(model, _controller(model), PlannerConfig(offset_observer=False))
    assert type(ref) is SagittalReference


def test_observer_is_stable_and_freezes_its_constants_in_a_transient() -> None:
    model = CartLIPM(0.54)
    obs = OffsetObserver(model, 0.01)
    closed = (np.eye(6) - obs.L @ np.eye(3, 6)) @ obs.Ad
    assert np.max(np.abs(np.linalg.eigvals(closed))) < 1.0
    obs.reset(0.0, (0.0, 1.0, 0.0, 1.0), keep_offset=False)
    obs.update(0.01, (0.01, 1.5, 0.01), 0.0)  # a push: the CoM velocity jumps by 0.5 m/s
    assert obs.offset == 0.0 and obs.input_bias == 0.0
    assert obs.trust(0.02) == 0.0 and obs.trust(0.01 + obs.transient_hold_s * 2) == 1.0
    s = obs.update(0.02, (np.nan, 1.0, 0.0), 0.0)
    assert np.all(np.isfinite(s))
