"""3-D walking in place: two LIPM footstep MPCs in closed loop with the LIPM."""

import numpy as np
import pytest

from rollwalk.models import LIPM
from rollwalk.planning import WalkingParams, WalkingPlanner3D


def simulate(planner, com_x, com_y, steps=24, replans=3):
    p = planner.params
    lipm = LIPM(p.com_height)
    Ts = p.step_duration
    s, foot = 1, np.array([0.0, 0.11])
    xs, ys, footholds = [], [], []
    for _ in range(steps):
        for k in range(replans):
            tau = k * Ts / replans
            sx = lipm.propagate(com_x[0], com_x[1], foot[0], tau)[:2]
            sy = lipm.propagate(com_y[0], com_y[1], foot[1], tau)[:2]
            plan = planner.solve(np.array(sx), np.array(sy), tuple(foot), Ts - tau, s)
        com_x = np.array(lipm.propagate(com_x[0], com_x[1], foot[0], Ts)[:2])
        com_y = np.array(lipm.propagate(com_y[0], com_y[1], foot[1], Ts)[:2])
        foot, s = np.array([plan.x[0], plan.y[0]]), -s
        xs.append(com_x)
        ys.append(com_y)
        footholds.append(foot)
    return np.array(xs), np.array(ys), np.array(footholds)


@pytest.mark.parametrize("push_x", [0.0, 0.3, -0.3])
def test_walking_in_place_recovers_from_a_sagittal_push(push_x):
    planner = WalkingPlanner3D(WalkingParams())
    y_start = 0.11 - 0.11 / np.cosh(planner.lipm.omega * planner.params.step_duration)
    xs, ys, feet = simulate(planner, np.array([0.0, push_x]), np.array([y_start, 0.0]))
    # stops within a few steps (capture in x), back at rest, alternating lateral steps ≈ d
    assert np.max(np.abs(xs[:, 0])) < 0.5
    np.testing.assert_allclose(xs[-4:, 1], 0.0, atol=0.01)
    steps_y = np.diff(feet[:, 1])
    np.testing.assert_allclose(np.abs(steps_y[-6:]), 0.22, atol=0.01)
    assert np.all(np.abs(np.diff(np.r_[0.0, feet[:, 0]])) <= 0.2 + 1e-9)  # x step bound
    assert abs(ys[-1, 0] - ys[-3, 0]) < 0.01  # no lateral drift in steady state


class _Gait:
    def process_event(self, event, t):
        pass


class _State:
    def __init__(self):
        self.com_position_world = np.zeros(3)


def walk_with_landing_errors(hold_gain, steps=40, landing_sigma=0.005, seed=0):
    """Walk in place on the LIPM; every touchdown lands off the planned foothold by N(0, σ²)
    per axis (the swing tracking error of a real robot); the command is the walking
    supervisor's (``WalkCommand``), with or without its position hold. Returns CoM xy (steps, 2)."""
    from rollwalk.scenarios.scenario import ScenarioConfig
    from rollwalk.scenarios.walking import WalkCommand

    config = ScenarioConfig(scenario="walking")
    config.command.start_s = 0.0
    config.command.hold_position_gain = hold_gain
    supervisor, gait, state = WalkCommand(config), _Gait(), _State()
    planner = WalkingPlanner3D(WalkingParams(step_duration=0.4))
    lipm, Ts = planner.lipm, planner.params.step_duration
    rng = np.random.default_rng(seed)
    com_x = np.array([0.0, 0.0])
    com_y = np.array([0.11 - 0.11 / np.cosh(lipm.omega * Ts / 2), 0.0])
    s, foot, remaining = 1, np.array([0.0, 0.11]), Ts / 2
    com_xy = []
    for _ in range(steps):
        state.com_position_world[:2] = com_x[0], com_y[0]
        v_ref = supervisor.command(0.0, state, gait)
        plan = planner.solve(com_x, com_y, tuple(foot), remaining, s, tuple(v_ref))
        com_x = np.array(lipm.propagate(com_x[0], com_x[1], foot[0], remaining)[:2])
        com_y = np.array(lipm.propagate(com_y[0], com_y[1], foot[1], remaining)[:2])
        foot = np.array([plan.x[0], plan.y[0]]) + rng.normal(0.0, landing_sigma, 2)
        s, remaining = -s, Ts
        com_xy.append((com_x[0], com_y[0]))
    return np.array(com_xy)


def test_position_hold_keeps_a_walk_in_place_in_place():
    drift = {k: [] for k in (0.0, 0.5)}
    # 5 mm landing errors; with 10 mm the footstep QP itself turns infeasible within 40 steps
    # for some seeds, hold or not (T_s = 0.4 s: a foothold error grows ×sinh(ωT_s) ≈ 2.6 per step)
    for seed in range(6):
        for k in drift:
            xy = walk_with_landing_errors(k, seed=seed)
            drift[k].append(np.abs(xy).max())
    assert max(drift[0.5]) < 0.2  # the walking scenario's CoM-drift criterion
    assert np.mean(drift[0.5]) < 0.75 * np.mean(drift[0.0])


def test_position_hold_follows_the_commanded_path():
    """With a velocity command the hold pulls the CoM onto start + ∫v* dt, not back to the
    start: a CoM on that path gets exactly v*, one left behind gets more, clipped."""
    from rollwalk.scenarios.scenario import ScenarioConfig
    from rollwalk.scenarios.walking import WalkCommand

    config = ScenarioConfig(scenario="walking")
    config.command.start_s = 0.0
    config.command.lateral_speed = 0.1
    config.command.hold_position_gain = 0.5
    supervisor, gait, state = WalkCommand(config), _Gait(), _State()
    dt = 0.01
    for k in range(201):  # the CoM walks the commanded path exactly for 2 s
        state.com_position_world[1] = 0.1 * k * dt
        v = supervisor.command(k * dt, state, gait)
        np.testing.assert_allclose(v, (0.0, 0.1, 0.0), atol=1e-12)  # [v_x*, v_y*, ω*]
    state.com_position_world[1] = 0.1  # 0.1 m behind the path at t = 2 s
    v = supervisor.command(2.0 + dt, state, gait)
    assert v[1] == pytest.approx(0.1 + 0.5 * (0.201 - 0.1))
    state.com_position_world[1] = -1.0  # far behind: the correction is clipped
    assert supervisor.command(2.0 + 2 * dt, state, gait)[1] == pytest.approx(
        0.1 + config.command.hold_max_speed
    )
