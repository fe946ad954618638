"""The plots' line thinning (rollwalk.plots.envelope): what is drawn of a long time series."""

from __future__ import annotations

import numpy as np

from rollwalk.plots import envelope


def test_a_short_series_is_drawn_as_it_is():
    t = np.arange(100) * 1e-3
    y = np.sin(t)
    t_drawn, y_drawn = envelope(t, y, max_points=100)
    assert t_drawn is t and y_drawn is y


def test_a_long_series_keeps_each_buckets_extremes_in_time_order():
    rng = np.random.default_rng(0)
    n = 60_001  # a 60 s run at 1 kHz, not a multiple of the bucket size
    t = np.arange(n) * 1e-3
    y = np.cumsum(rng.normal(size=n))
    y[12_345] += 1e3  # a one-tick spike, up
    y[54_321] -= 1e3  # and down
    t_drawn, y_drawn = envelope(t, y, max_points=4000)
    assert y_drawn.size <= 4000
    assert np.all(np.diff(t_drawn) >= 0.0)  # in time order
    assert y_drawn.max() == y.max() and y_drawn.min() == y.min()  # both spikes drawn
    assert 12.345 in t_drawn and 54.321 in t_drawn
    # every bucket's own extremes: the drawn line spans what the samples span, bucket by bucket
    size = -(-n // 2000)
    for start in range(0, n, size):
        block = y[start : start + size]
        inside = (t_drawn >= t[start]) & (t_drawn <= t[min(start + size, n) - 1])
        assert y_drawn[inside].max() == block.max() and y_drawn[inside].min() == block.min()
