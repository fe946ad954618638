"""benchmarks/peer_upkie.py: its figures from a known trajectory, and the one-line message
without Upkie's package (the side-by-side runs themselves are a benchmark, not a test)."""

from __future__ import annotations

import importlib.util

import numpy as np
import pytest

from rollwalk.benchmarks import peer_upkie


def test_figures_of_a_first_order_response() -> None:
    """v = v*(1 − e^{−(t − t₀)/τ}) after the step at t₀: 90 % at τ ln 10; steady error ≈ 0."""
    tau, target = 0.2, 1.0
    t = np.arange(0.0, 6.0, 0.001)
    v = np.where(t >= peer_upkie.STEP_S, target * (1.0 - np.exp(-(t - peer_upkie.STEP_S) / tau)), 0.0)
    pitch = 0.1 * np.sin(t)
    f = peer_upkie.figures(t, v, pitch, target)
    assert f["rise_time_s"] == pytest.approx(tau * np.log(10.0), abs=2e-3)
    assert f["steady_error"] < 1e-6 and f["final_speed"] == pytest.approx(target)
    assert f["max_pitch_rad"] == pytest.approx(0.1, rel=1e-6)
    assert np.isnan(peer_upkie.figures(t, 0.5 * v, pitch, target)["rise_time_s"])  # never 90 %


@pytest.mark.skipif(importlib.util.find_spec("upkie") is not None, reason="upkie is installed")
def test_without_upkie_it_says_what_to_install() -> None:
    with pytest.raises(SystemExit, match=r"rollwalk\[peer\]"):
        peer_upkie.run_upkie_balancer(1.0, 0.1)
