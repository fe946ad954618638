"""The walking run uses the WBC's line contact (locked wheels) and the rolling phases the point
contact: the logged contact moments say which, and stay within the tyre's bounds."""

from __future__ import annotations

import numpy as np

from rollwalk.loop import ClosedLoop
from rollwalk.scenarios import get_scenario


def test_walking_log_shows_line_contact_moments_within_their_bounds():
    config = get_scenario("walking").defaults()
    config.duration_s = 1.3  # the weight shift and the first steps (whole run: test_stepping.py)
    loop = ClosedLoop(config)
    log = loop.run()
    n = log.size
    mode = log.channel("mode")[:n, 0]
    moments = log.channel("contact_moment")[:n]
    forces = log.channel("contact_force")[:n]
    rolling = mode == mode[0]  # the start: rolling DS before command.start_s
    assert rolling[0] and not rolling.all()
    np.testing.assert_allclose(moments[rolling], 0.0, atol=1e-9)  # point contacts
    walking = ~rolling & np.isfinite(moments).all(axis=(1, 2))
    assert np.abs(moments[walking]).max() > 0.1  # the WBC uses the tyre's moments [N m]
    w, c = loop.robot.wheel_width, loop.wbc.config  # the tyre width is the robot's
    f_z = forces[walking, :, 2]
    assert np.all(np.abs(moments[walking, :, 0]) <= c.cop_fraction * 0.5 * w * f_z + 1e-6)
    assert np.all(np.abs(moments[walking, :, 1]) <= c.torsion_coefficient * 0.5 * w * f_z + 1e-6)
